"""The one dataset format of the project: LeRobot v3.0 (lerobot 0.4.4), written through its API.

Every (image, heading change, disengaged) episode, from the simulator or the Jackal, uses FEATURES.
One episode is one stretch of engaged autonomy; frames are STEP_M apart. An episode ends with the
frame on which the monitor disengaged (disengaged = 1), or when the scene or the collection ended,
or when the recorder committed a long stretch early (the next episode then has continued = 1).

Writing is land/recorder.py (crash-safe, one writer at a time). Reading is load(): it changes
nothing on disk, reads the last commit whole even while a recording goes on, and refuses a damaged
dataset (a missing, empty or truncated parquet file) with one line naming the file.
"""

import contextlib
import fcntl
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .spec import IMAGE_HEIGHT, IMAGE_WIDTH, REASON_NONE, SPEED_MPS

os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")


def quiet_datasets() -> None:
    """lerobot's writer maps every episode through `datasets`, which draws a bar each time."""
    import datasets

    datasets.disable_progress_bars()

TASK = "Drive along the sidewalk without being disengaged."
FEATURES = {
    "observation.image": {"dtype": "image", "shape": (IMAGE_HEIGHT, IMAGE_WIDTH, 3),
                          "names": ["height", "width", "channels"]},
    # Sim pose, or the robot's odometry pose. Three numbers: lerobot-dataset-viz 0.4.4 cannot show a
    # one-dimensional action or state (lerobot issue #3415), so neither is one-dimensional here.
    "observation.state": {"dtype": "float32", "shape": (3,), "names": ["x", "y", "yaw"]},
    "action": {"dtype": "float32", "shape": (2,), "names": ["heading_change", "speed"]},
    "disengaged": {"dtype": "int64", "shape": (1,), "names": None},
    "reason": {"dtype": "int64", "shape": (1,), "names": None},  # land.spec.REASON_*
    "continued": {"dtype": "int64", "shape": (1,), "names": None},  # episode continues the previous stretch
    "scene_seed": {"dtype": "int64", "shape": (1,), "names": None},  # sim scene, -1 on the robot
}
CARD = dict(
    dataset_description=(
        "Disengagement data in the format of LaND: Learning to Navigate from Disengagements (Kahn, Abbeel, "
        "Levine, 2020). Each episode is one stretch of engaged autonomy; frames are 0.5 m apart and hold the "
        "96x192 camera image, the commanded heading change, and whether the safety monitor disengaged."
    ),
    paper="https://arxiv.org/abs/2010.04689",
    url="https://sites.google.com/view/sidewalk-learning",
    citation_bibtex=(
        "@article{kahn2020land,\n  title={LaND: Learning to Navigate from Disengagements},\n"
        "  author={Kahn, Gregory and Abbeel, Pieter and Levine, Sergey},\n"
        "  journal={arXiv preprint arXiv:2010.04689},\n  year={2020}\n}"
    ),
    license="apache-2.0",
)


class DatasetError(Exception):
    """A dataset that cannot be used as asked: the message says why, in one line."""


def repo_id_for(root: Path) -> str:
    return f"local/{Path(root).name}"


def check_schema(info_features: dict, root: Path) -> None:
    """Refuse a dataset whose features differ from ours."""
    for name, want in FEATURES.items():
        have = info_features.get(name)
        if have is None:
            raise DatasetError(f"{root} is not a LaND dataset: it has no feature '{name}'")
        if have["dtype"] != want["dtype"] or tuple(have["shape"]) != tuple(want["shape"]):
            raise DatasetError(
                f"{root} has another schema: '{name}' is {have['dtype']}{list(have['shape'])}, "
                f"expected {want['dtype']}{list(want['shape'])}"
            )


def read_info(root: Path) -> dict:
    try:
        return json.loads((root / "meta" / "info.json").read_text())
    except (OSError, ValueError) as e:
        raise DatasetError(f"{root} is not a LeRobot dataset (no readable meta/info.json)") from e


def sibling(root: Path, what: str) -> Path:
    """`.NAME.what` beside the dataset: the recorder's staging copy and the locks live outside it."""
    return root.parent / f".{root.name}.{what}"


def check_files(root: Path) -> None:
    """Refuse a damaged dataset before lerobot reads it: lerobot takes a missing file for one still
    to download and says "Cannot reach huggingface.co", or logs pages of errors for a truncated one."""
    import pyarrow.parquet as pq

    info = read_info(root)

    def rows(rel: str) -> int:
        path = root / rel
        if not path.is_file():
            raise DatasetError(f"{root} is damaged: {rel} is missing")
        try:
            return pq.read_metadata(path).num_rows
        except Exception as e:  # zero bytes, a truncated footer, not parquet at all
            raise DatasetError(f"{root} is damaged: {rel} is not a readable parquet file ({e})") from None

    listed = lambda sub: sorted(p.relative_to(root).as_posix() for p in (root / sub).glob("*/*.parquet"))  # noqa: E731
    rows("meta/tasks.parquet")
    episodes = listed("meta/episodes")
    if sum(rows(rel) for rel in episodes) != info["total_episodes"]:
        raise DatasetError(f"{root} is damaged: meta/episodes holds another number of episodes than "
                           f"info.json's {info['total_episodes']}")
    referenced = set()
    for rel in episodes:
        table = pq.read_table(root / rel, columns=["data/chunk_index", "data/file_index"])
        for chunk, file in zip(*(table.column(c).to_pylist() for c in table.column_names)):
            referenced.add(info["data_path"].format(chunk_index=chunk, file_index=file))
    data = set(listed("data"))
    for rel in sorted(referenced | data):
        rows(rel)
    if sum(rows(rel) for rel in data) != info["total_frames"]:
        raise DatasetError(f"{root} is damaged: its data files hold another number of frames than "
                           f"info.json's {info['total_frames']}")


@contextlib.contextmanager
def reading(root: Path):
    """Hold `.NAME.lock` shared while reading, so a recorder's commit cannot swap the dataset between
    its first and its last file. Where the lock cannot be made (a read-only disk), read without it:
    nobody can be recording there."""
    try:
        fd = os.open(sibling(root, "lock"), os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)


def scene_seeds(root: Path) -> np.ndarray:
    """The sim scenes a dataset holds (-1 for robot frames), read without the images."""
    import pyarrow.parquet as pq

    with reading(root):
        check_files(root)
        files = sorted((root / "data").glob("*/*.parquet"))
        return np.concatenate([pq.read_table(f, columns=["scene_seed"]).column(0).to_numpy() for f in files])


@dataclass
class Frame:
    image: np.ndarray  # (96, 192, 3) uint8
    heading_change: float
    disengaged: bool
    reason: int
    pose: Sequence[float]  # x, y, yaw
    scene_seed: int = -1
    speed: float = SPEED_MPS


def push_to_hub(root, repo_id: str, private: bool = False) -> None:
    """Upload a finished dataset with a card that names the paper. Raises DatasetError with the cause."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    try:
        ds = LeRobotDataset(repo_id_for(root), root=root)
        ds.repo_id = repo_id
        ds.push_to_hub(tags=["LaND", "disengagement", "navigation"], private=private, **CARD)
    except Exception as e:  # no token, no network, no permission: one line, the data stays local
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise DatasetError(f"push to {repo_id} failed ({type(e).__name__}: {msg}); the dataset is complete at {root}")


# --- loading ----------------------------------------------------------------------------------
@dataclass
class Frames:
    """Frames of one or more datasets, in memory, episodes stitched into stretches."""

    image: np.ndarray  # (N, 96, 192, 3) uint8
    turn: np.ndarray  # (N,) float32 heading change
    disengaged: np.ndarray  # (N,) bool
    reason: np.ndarray  # (N,) int64
    pose: np.ndarray  # (N, 3) float32
    scene_seed: np.ndarray  # (N,) int64
    episode: np.ndarray  # (N,) int64, global episode id (unique across datasets)
    stretch: np.ndarray  # (N,) int64, episodes joined where `continued` links them
    source: np.ndarray  # (N,) int64, index of the dataset it came from

    def __len__(self) -> int:
        return len(self.turn)


def load(roots, images: bool = True) -> Frames:
    """Load datasets in our format into memory (PNG decoded once, in parallel)."""
    from concurrent.futures import ThreadPoolExecutor

    import cv2
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    quiet_datasets()
    parts = []
    episode_offset = stretch_offset = 0
    for k, root in enumerate([Path(r) for r in roots]):
        if not root.exists():
            raise DatasetError(f"{root} does not exist")
        with reading(root):  # the last commit, whole, even while a recorder appends to it
            info = read_info(root)
            check_schema(info["features"], root)
            if info["total_frames"] == 0:
                raise DatasetError(f"{root} is empty")
            check_files(root)
            try:
                table = LeRobotDataset(repo_id_for(root), root=root).hf_dataset.with_format("arrow")[:]
            except Exception as e:
                raise DatasetError(f"{root} does not load as a LeRobot dataset: {type(e).__name__}: {e}") from e

        def col(name):  # (N, width): lerobot stores shape-(1,) features as scalars
            values = table.column(name).to_numpy(zero_copy_only=False)
            return np.stack(values).reshape(len(values), -1) if values.dtype == object else values[:, None]

        episode = table.column("episode_index").to_numpy()
        continued = col("continued")[:, 0].astype(bool)
        first = np.r_[True, episode[1:] != episode[:-1]]
        stretch = np.cumsum(first & ~continued) - 1
        if images:
            pngs = [b["bytes"] for b in table.column("observation.image").to_pylist()]
            decode = lambda b: cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR),  # noqa: E731
                                            cv2.COLOR_BGR2RGB)
            with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
                image = np.stack(list(pool.map(decode, pngs, chunksize=256)))
        else:
            image = np.zeros((len(episode), 0, 0, 3), np.uint8)
        action = col("action")
        parts.append(Frames(
            image=image,
            turn=action[:, 0].astype(np.float32),
            disengaged=col("disengaged")[:, 0].astype(bool),
            reason=col("reason")[:, 0],
            pose=col("observation.state").astype(np.float32),
            scene_seed=col("scene_seed")[:, 0],
            episode=episode + episode_offset,
            stretch=stretch + stretch_offset,
            source=np.full(len(episode), k),
        ))
        episode_offset += int(episode.max()) + 1
        stretch_offset += int(stretch.max()) + 1
    return Frames(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in Frames.__dataclass_fields__})


def stretches(frames: Frames) -> list[tuple[float, bool, int]]:
    """Each stretch of engaged autonomy: (metres, ended in a disengagement, reason), from frames alone.

    Sim frames are exactly one 0.5 m step each. On the robot a frame is saved every 0.5 m of odometry
    plus one when the person disengages, so there the distance is the odometry path of the frames.
    """
    from .spec import STEP_M

    out = []
    bounds = np.flatnonzero(np.r_[True, frames.stretch[1:] != frames.stretch[:-1], True])
    for a, b in zip(bounds[:-1], bounds[1:]):
        ended = bool(frames.disengaged[b - 1])
        if frames.scene_seed[a] >= 0:
            metres = STEP_M * (b - a)
        else:
            metres = float(np.linalg.norm(np.diff(frames.pose[a:b, :2], axis=0), axis=1).sum())
        out.append((metres, ended, int(frames.reason[b - 1]) if ended else REASON_NONE))
    return out
