"""Reading a dataset: load() gives every frame of one or more datasets in memory (Frames), the
stretch in progress last; stretches() their lengths and endings. It changes nothing on disk, reads the
last commit whole even while a recording goes on, and refuses a damaged dataset or one of an older
schema with one line (land/data/schema.py's checks)."""

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..spec import REASON_NONE
from .schema import (
    DatasetError,
    check_files,
    check_schema,
    quiet_datasets,
    read_info,
    read_segment,
    reading,
    repo_id_for,
    unfinished_segments,
)


@dataclass
class Frames:
    """Frames of one or more datasets, in memory."""

    image: np.ndarray  # (N, 96, 192, 3) uint8
    turn: np.ndarray  # (N,) float32 heading change
    disengaged: np.ndarray  # (N,) bool, next.done
    reason: np.ndarray  # (N,) int64
    pose: np.ndarray  # (N, 3) float32
    scene_seed: np.ndarray  # (N,) int64
    episode: np.ndarray  # (N,) int64, global episode id (unique across datasets)
    stretch: np.ndarray  # (N,) int64, the stretch of engaged autonomy: one an episode (schema 2)
    source: np.ndarray  # (N,) int64, index of the dataset it came from

    def __len__(self) -> int:
        return len(self.turn)

    def stretch_bounds(self) -> np.ndarray:
        """Where each stretch starts, then len(self): stretch k is the frames bounds[k]:bounds[k + 1]."""
        return np.flatnonzero(np.r_[True, self.stretch[1:] != self.stretch[:-1], True])


def _decode(pngs: list[bytes]) -> np.ndarray:
    """PNG bytes to (N, H, W, 3) RGB, in parallel."""
    from concurrent.futures import ThreadPoolExecutor

    import cv2

    decode = lambda b: cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR),
                                    cv2.COLOR_BGR2RGB)
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        return np.stack(list(pool.map(decode, pngs, chunksize=256)))


def _columns(root: Path, images: bool) -> dict:
    """One dataset's frames as arrays: its LeRobot episodes, then the unfinished stretch (if any) as
    one more episode that ended without a disengagement."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    with reading(root):  # the last commit, whole, even while a recorder appends to it
        info = read_info(root)
        check_schema(info, root)
        check_files(root)
        segments = [read_segment(p, images) for p in unfinished_segments(root)]
        if info["total_frames"] == 0 and not segments:
            raise DatasetError(f"{root} is empty")
        table = None
        if info["total_episodes"]:
            try:
                table = LeRobotDataset(repo_id_for(root), root=root).hf_dataset.with_format("arrow")[:]
            except Exception as e:
                raise DatasetError(f"{root} does not load as a LeRobot dataset: {type(e).__name__}: {e}") from e
    parts = []
    if table is not None:
        def col(name):  # (N, width): lerobot stores shape-(1,) features as scalars
            values = table.column(name).to_numpy(zero_copy_only=False)
            return np.stack(values).reshape(len(values), -1) if values.dtype == object else values[:, None]

        n = table.num_rows
        parts.append(dict(
            image=_decode([b["bytes"] for b in table.column("observation.image").to_pylist()]) if images
            else np.zeros((n, 0, 0, 3), np.uint8),
            turn=col("action")[:, 0].astype(np.float32), disengaged=col("next.done")[:, 0].astype(bool),
            reason=col("reason")[:, 0].astype(np.int64), pose=col("pose").astype(np.float32),
            scene_seed=col("scene_seed")[:, 0].astype(np.int64), episode=table.column("episode_index").to_numpy()))
    for s in segments:
        n = len(s["heading_change"])
        parts.append(dict(
            image=s["image"] if images else np.zeros((n, 0, 0, 3), np.uint8), turn=s["heading_change"],
            disengaged=np.zeros(n, bool), reason=np.full(n, REASON_NONE, np.int64), pose=s["pose"],
            scene_seed=s["scene_seed"], episode=np.full(n, info["total_episodes"], np.int64)))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _memory_bytes() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


CACHE_BYTES = min(4 << 30, _memory_bytes() // 8)  # decoded images kept for the next load() in this process
_cache: dict[tuple, tuple[tuple, dict]] = {}  # (path, images) -> (stamp, columns), oldest first


def _stamp(root: Path) -> tuple:
    """Every file of a dataset with its size, mtime and inode: any commit, rewrite or damage since
    changes it."""
    stats = []
    for dirpath, _, names in os.walk(root):
        for name in names:
            st = os.stat(os.path.join(dirpath, name))
            stats.append((os.path.relpath(os.path.join(dirpath, name), root), st.st_size, st.st_mtime_ns, st.st_ino))
    return tuple(sorted(stats))


def _cached_columns(root: Path, images: bool) -> dict:
    """_columns, reusing this process's last decoding of the same unchanged dataset: algorithm1.py
    and reproduce.py retrain on the data the first training decoded (22,000 frames take 12 s)."""
    key = (str(root.resolve()), images)
    with reading(root):  # no commit between the stamp and the read
        stamp = _stamp(root)
        if key in _cache and _cache[key][0] == stamp:
            _cache[key] = _cache.pop(key)  # the most recently used goes last
            return _cache[key][1]
        columns = _columns(root, images)
    _cache.pop(key, None)
    _cache[key] = (stamp, columns)
    while sum(c["image"].nbytes for _, c in _cache.values()) > CACHE_BYTES and len(_cache) > 1:
        _cache.pop(next(iter(_cache)))
    if columns["image"].nbytes > CACHE_BYTES:
        _cache.pop(key)
    return columns


def load(roots, images: bool = True) -> Frames:
    """Load datasets in our format into memory (PNG decoded once, in parallel; a dataset unchanged
    since this process last loaded it is not decoded again)."""
    quiet_datasets()
    parts, offset = [], 0
    for k, root in enumerate([Path(r) for r in roots]):
        if not root.exists():
            raise DatasetError(f"{root} does not exist")
        c = dict(_cached_columns(root, images))
        episode = c.pop("episode") + offset
        parts.append(Frames(**c, episode=episode, stretch=episode, source=np.full(len(episode), k)))
        offset = int(episode.max()) + 1
    return Frames(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in Frames.__dataclass_fields__})


def stretches(frames: Frames) -> list[tuple[float, bool, int]]:
    """Each stretch of engaged autonomy: (metres, ended in a disengagement, reason), from frames alone.

    Sim frames are exactly one 0.5 m step each. On the robot a frame is saved every 0.5 m of odometry
    plus one when the person disengages, so there the distance is the odometry path of the frames.
    """
    from ..spec import STEP_M

    out = []
    bounds = frames.stretch_bounds()
    for a, b in zip(bounds[:-1], bounds[1:]):
        ended = bool(frames.disengaged[b - 1])
        if frames.scene_seed[a] >= 0:
            metres = STEP_M * (b - a)
        else:
            metres = float(np.linalg.norm(np.diff(frames.pose[a:b, :2], axis=0), axis=1).sum())
        out.append((metres, ended, int(frames.reason[b - 1]) if ended else REASON_NONE))
    return out
