"""Exact per-episode image statistics for lerobot's save_episode: right, and a fraction of its time.

lerobot 0.4.4 computes an episode's image statistics with RunningQuantileStats, on the uint8
pixels themselves. Two things follow:
- the standard deviation is 0 (or near it) for every image feature: `batch**2` overflows in uint8,
  the variance comes out negative and is clamped (lerobot issue #3682, fixed by PR #3697 after
  0.4.4). A LeRobot policy that normalises images by mean and std divides by epsilon;
- it is the writer's largest cost: float means over every pixel and a 5000-bin histogram a channel,
  43% of save_episode for our 8-frame random-driving episodes (docs/quick_experiments.md).

A uint8 channel takes 256 values, so one bincount a channel gives min, max, mean, std and every
quantile exactly. `install()` puts this in place of lerobot's function for image features (the
images are sampled as lerobot samples them); every other feature still goes through lerobot's own.
"""

import numpy as np

_installed = False
# Images the episode writer keeps in memory until their episode is written (land/data/episode_writer.py),
# by the file path lerobot gave them: the statistics sample them from here instead of reading files.
IN_MEMORY: dict[str, np.ndarray] = {}


def sample_images(paths: list[str]) -> np.ndarray:
    """lerobot's compute_stats.sample_images (the same frames, (N, C, H, W) uint8), from IN_MEMORY where
    the images are there, else from their files (lerobot's own)."""
    from lerobot.datasets import compute_stats

    if not all(p in IN_MEMORY for p in paths):
        return compute_stats.sample_images(paths)
    chosen = [IN_MEMORY[paths[i]] for i in compute_stats.sample_indices(len(paths))]
    return np.stack([compute_stats.auto_downsample_height_width(np.ascontiguousarray(image.transpose(2, 0, 1)))
                     for image in chosen])


def image_stats(images: np.ndarray, quantiles: list[float]) -> dict[str, np.ndarray]:
    """Per-channel statistics of (N, C, H, W) uint8 images, in lerobot's form: values in [0, 1],
    shape (C, 1, 1), count = N. Quantiles are numpy's default (linear between order statistics)."""
    n, c = images.shape[:2]
    counts = np.stack([np.bincount(images[:, k].ravel(), minlength=256) for k in range(c)])  # (C, 256)
    values = np.arange(256, dtype=np.float64)
    total = counts.sum(1)
    mean = counts @ values / total
    std = np.sqrt(np.maximum((counts * (values[None] - mean[:, None]) ** 2).sum(1) / total, 0.0))
    cumulative = counts.cumsum(1)

    def order_statistic(i: np.ndarray) -> np.ndarray:  # the i-th smallest value of each channel
        return np.array([np.searchsorted(cumulative[k], i[k], side="right") for k in range(c)], np.float64)

    stats = {
        "min": (counts > 0).argmax(1).astype(np.float64),
        "max": 255.0 - (counts[:, ::-1] > 0).argmax(1),
        "mean": mean,
        "std": std,
    }
    for q in quantiles:
        position = q * (total - 1)
        below = np.floor(position).astype(np.int64)
        low, high = order_statistic(below), order_statistic(np.minimum(below + 1, total - 1))
        stats[f"q{int(q * 100):02d}"] = low + (position - below) * (high - low)
    stats = {k: (v / 255.0).reshape(c, 1, 1) for k, v in stats.items()}
    stats["count"] = np.array([n])
    return stats


def install() -> None:
    """Route lerobot's save_episode through compute_episode_stats below (idempotent)."""
    global _installed
    if _installed:
        return
    from lerobot.datasets import compute_stats, lerobot_dataset

    lerobots = compute_stats.compute_episode_stats

    def compute_episode_stats(episode_data: dict, features: dict, quantile_list: list[float] | None = None) -> dict:
        quantiles = quantile_list or compute_stats.DEFAULT_QUANTILES
        is_image = {k: features[k]["dtype"] in ("image", "video") for k in episode_data}
        others = lerobots({k: v for k, v in episode_data.items() if not is_image[k]}, features, quantile_list)
        return {k: image_stats(sample_images(episode_data[k]), quantiles) if is_image[k] else others[k]
                for k in episode_data if is_image[k] or k in others}

    lerobot_dataset.compute_episode_stats = compute_episode_stats
    _installed = True
