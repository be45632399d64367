"""Metrics: AUROC of the disengagement predictions, and the paper's distance-until-disengagement
statistics (IV, Table I, Fig. 7) over trajectories (stretches of engaged autonomy)."""

import numpy as np

from .spec import REASON_NAMES


def auroc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve (Mann-Whitney U, ties counted half). nan if one class is missing."""
    scores, labels = np.asarray(scores, float).ravel(), np.asarray(labels).ravel().astype(bool)
    n_pos, n_neg = labels.sum(), (~labels).sum()
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(scores, kind="mergesort")
    ranks = np.empty(len(scores))
    sorted_scores = scores[order]
    # Average rank for tied scores.
    _, first, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    avg = first + (counts - 1) / 2.0 + 1.0
    ranks[order] = np.repeat(avg, counts)
    return float((ranks[labels].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def reason_counts(reasons) -> dict[str, int]:
    """Disengagements of each reason (land.spec's codes) by name, in the order of the codes."""
    codes = [int(r) for r in reasons]
    return {REASON_NAMES[r]: codes.count(r) for r in sorted(set(codes))}


def distance_stats(metres: list[float], disengaged: list[bool], reasons: list[int]) -> dict:
    """Table I's metric and Fig. 7's summary from trajectories.

    average_m: engaged metres per disengagement (total distance / number of disengagements), the
    paper's "average distance until disengagement"; trajectories cut short by the end of the drive
    count their distance but no disengagement.
    """
    metres = np.asarray(metres, float)
    disengaged = np.asarray(disengaged, bool)
    n = int(disengaged.sum())
    counts = reason_counts(r for r, d in zip(reasons, disengaged) if d)
    return {
        "distance_m": float(metres.sum()),
        "trajectories": int(len(metres)),
        "disengagements": n,
        "average_m": float(metres.sum() / n) if n else None,  # None: no disengagement at all
        "median_m": float(np.median(metres)) if len(metres) else 0.0,
        "longest_m": float(metres.max()) if len(metres) else 0.0,
        "fraction_over_50m": float((metres > 50).mean()) if len(metres) else 0.0,
        "reasons": counts,
    }


def survival_curve(metres) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 7: for each distance x, the fraction of trajectories longer than x, as (x, fraction)
    steps: drawn with where="post", the fraction holds from each x up to the next one."""
    m = np.sort(np.asarray(metres, float))
    x = np.concatenate([[0.0], m])
    frac = 1.0 - np.arange(len(m) + 1) / max(len(m), 1)
    return x, frac


def bootstrap_average(runs: list[list[dict]], reps: int = 4000, seed: int = 0) -> np.ndarray:
    """Bootstrap replicates of Table I's figure, the mean over training seeds of each seed's metres per
    disengagement. runs: one list of trajectories ({"metres", "disengaged"}) per seed. Each replicate
    draws the seeds with replacement and, within each drawn seed, its trajectories with replacement, so
    the interval holds both the spread of training and the luck of the test drive. A draw without a
    disengagement counts as one (a lower bound on its average). Two calls with the same `seed` and
    number of runs draw the same seeds in each replicate (a paired comparison). Returns (reps,)."""
    n_seeds = len(runs)
    drawn = np.random.default_rng([seed, 0]).integers(n_seeds, size=(reps, n_seeds))  # the seed in each slot
    rng = np.random.default_rng([seed, 1])
    per_seed = np.empty((n_seeds, reps, n_seeds))  # [k, i, j]: seed k's average in replicate i, slot j
    for k, trajectories in enumerate(runs):
        metres = np.array([t["metres"] for t in trajectories], float)
        disengaged = np.array([t["disengaged"] for t in trajectories], float)
        idx = rng.integers(len(metres), size=(reps, n_seeds, len(metres)))
        per_seed[k] = metres[idx].sum(-1) / np.maximum(disengaged[idx].sum(-1), 1.0)
    return per_seed[drawn, np.arange(reps)[:, None], np.arange(n_seeds)].mean(-1)


def interval(replicates: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The percentile interval of bootstrap replicates."""
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(replicates, [tail, 100 - tail])
    return float(lo), float(hi)
