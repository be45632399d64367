"""The one dataset format of the project: LeRobot v3.0 (lerobot 0.4.4), written through its API.

Every (image, heading change, disengaged) episode, from the simulator or the Jackal, uses FEATURES.
One episode is one stretch of engaged autonomy; frames are STEP_M apart. An episode ends with the
frame on which the monitor disengaged (disengaged = 1), or when the scene or the collection ended,
or when the recorder committed a long stretch early (the next episode then has continued = 1).

Crash safety. lerobot 0.4.4 writes parquet footers and episode metadata only at finalize(), so a
killed writer leaves a dataset that does not load. The Recorder therefore never writes into the
live dataset: it keeps finished frames in memory and, every `commit_every_s`, writes them into a
staging copy (hard links to the live dataset's immutable parquet files, real copies of the few
files lerobot rewrites), finalizes it and swaps it with the live directory in one atomic rename.
At any instant the live directory is a complete, finalized dataset; a kill -9 loses only what was
not yet committed (at most about `commit_every_s` of driving).
"""

import contextlib
import ctypes
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .spec import FPS, IMAGE_HEIGHT, IMAGE_WIDTH, REASON_NONE, SPEED_MPS

os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")


def _quiet_datasets() -> None:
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


def _read_info(root: Path) -> dict:
    import json

    try:
        return json.loads((root / "meta" / "info.json").read_text())
    except (OSError, ValueError) as e:
        raise DatasetError(f"{root} is not a LeRobot dataset (no readable meta/info.json)") from e


# --- atomic directory swap ------------------------------------------------------------------------
def _exchange(a: Path, b: Path) -> None:
    """Atomically swap two directories (Linux renameat2 RENAME_EXCHANGE); elsewhere two renames."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if hasattr(libc, "renameat2"):
            at_fdcwd, rename_exchange = -100, 2
            if libc.renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
                return
    # Not atomic: a crash between the renames leaves `b` at `previous`, which _recover() puts back.
    previous = _sibling(b, "previous")
    os.rename(b, previous)
    os.rename(a, b)
    os.rename(previous, a)


@contextlib.contextmanager
def _sigint_deferred():
    """Hold SIGINT (Ctrl-C) until the block is done; threads started inside never receive it."""
    main = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
    if main:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if main:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _sibling(root: Path, what: str) -> Path:
    return root.parent / f".{root.name}.{what}"


def _recover(root: Path) -> None:
    """Undo what a killed recorder left behind: a half-written staging copy, a half-done swap."""
    staging, previous = _sibling(root, "staging"), _sibling(root, "previous")
    if previous.exists():
        if not root.exists() and staging.exists():
            os.rename(staging, root)  # the swap had finalized staging, then died between renames
        shutil.rmtree(previous, ignore_errors=True)
    shutil.rmtree(staging, ignore_errors=True)


_REWRITTEN = {"meta/info.json", "meta/stats.json", "meta/tasks.parquet"}  # lerobot rewrites these in place


def _clone(src: Path, dst: Path) -> None:
    """Hard-link copy of a dataset; the files lerobot rewrites in place are copied for real."""
    for path in src.rglob("*"):
        rel = path.relative_to(src)
        target = dst / rel
        if path.is_dir():
            target.mkdir(parents=True, exist_ok=True)
        elif rel.as_posix() in _REWRITTEN or rel.parts[0] == "images":
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            os.link(path, target)


# --- recording ------------------------------------------------------------------------------------
@dataclass
class Frame:
    image: np.ndarray  # (96, 192, 3) uint8
    heading_change: float
    disengaged: bool
    reason: int
    pose: Sequence[float]  # x, y, yaw
    scene_seed: int = -1
    speed: float = SPEED_MPS


class Recorder:
    """Appends episodes to a LeRobot dataset at `root`, crash-safe (see the module docstring).

    add(frame) appends to the current episode; end_episode() closes it; close() commits the rest.
    Commits run on a background thread so a robot's control loop never waits for PNG encoding.
    """

    def __init__(self, root, resume: bool = False, commit_every_s: float = 20.0, max_buffer: int = 3000,
                 robot_type: str = "sim2d"):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        _quiet_datasets()
        self.root = Path(root).resolve()
        self.staging = _sibling(self.root, "staging")
        self.commit_every_s, self.max_buffer = commit_every_s, max_buffer
        self.root.parent.mkdir(parents=True, exist_ok=True)
        _recover(self.root)
        if self.root.exists() and not resume:
            raise DatasetError(f"{self.root} already exists: pass --resume to append to it, or choose another path")
        if resume and not self.root.exists():
            raise DatasetError(f"--resume: {self.root} does not exist")
        if resume:
            check_schema(_read_info(self.root)["features"], self.root)
            _clone(self.root, self.staging)
            self.dataset = LeRobotDataset(repo_id_for(self.root), root=self.staging)
            self.dataset.start_image_writer(num_processes=0, num_threads=2)
            self.committed_frames = self.dataset.meta.total_frames
            self.committed_episodes = self.dataset.meta.total_episodes
        else:
            self.dataset = LeRobotDataset.create(
                repo_id_for(self.root), fps=FPS, features=FEATURES, root=self.staging, robot_type=robot_type,
                use_videos=False, image_writer_threads=2,
            )
            self.committed_frames = self.committed_episodes = 0
        self._episodes: list[tuple[bool, list[Frame]]] = []  # finished, not yet committed: (continued, frames)
        self._current: list[Frame] = []
        self._continued = False  # the current episode continues a stretch committed early
        self._last_commit = self._current_since = time.monotonic()
        self._worker: threading.Thread | None = None
        self._error: BaseException | None = None

    # frames ----------------------------------------------------------------------------------
    def add(self, frame: Frame) -> None:
        if not self._current:
            self._current_since = time.monotonic()
        self._current.append(frame)
        if frame.disengaged:
            self.end_episode()
        elif len(self._current) >= self.max_buffer or time.monotonic() - self._current_since > self.commit_every_s:
            self._split()  # a long stretch: commit what there is, continue in a new episode

    def end_episode(self) -> None:
        if self._current:
            self._episodes.append((self._continued, self._current))
        self._current, self._continued = [], False
        if time.monotonic() - self._last_commit > self.commit_every_s or self.buffered >= self.max_buffer:
            self.commit()

    def _split(self) -> None:
        self._episodes.append((self._continued, self._current))
        self._current, self._continued = [], True
        self.commit()

    @property
    def buffered(self) -> int:
        return sum(len(frames) for _, frames in self._episodes) + len(self._current)

    # commits ---------------------------------------------------------------------------------
    def commit(self, wait: bool = False) -> None:
        """Hand the finished episodes to the writer thread (waits for the previous batch first)."""
        self._join()
        with _sigint_deferred():  # a Ctrl-C here must neither drop nor double a batch
            batch, self._episodes = self._episodes, []
            self._last_commit = time.monotonic()
            if batch:
                self._done = threading.Event()
                self._worker = threading.Thread(target=self._write, args=(batch, self._done), daemon=True)
                self._worker.start()
        if wait:
            self._join()

    def _join(self) -> None:
        # Wait on an Event, not Thread.join(): a KeyboardInterrupt inside join() can leave the thread
        # marked finished while it still runs (CPython gh-90882), and a second writer would start.
        if self._worker is not None:
            while not self._done.wait(0.1):
                pass
            self._worker = None
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _write(self, batch, done: threading.Event) -> None:
        try:
            _quiet_datasets()  # lerobot's own loaders switch the bars back on when they finish
            ds = self.dataset
            for continued, frames in batch:
                for f in frames:
                    ds.add_frame({
                        "observation.image": f.image,
                        "observation.state": np.asarray(f.pose, np.float32),
                        "action": np.array([f.heading_change, f.speed], np.float32),
                        "disengaged": np.array([int(f.disengaged)]),
                        "reason": np.array([f.reason]),
                        "continued": np.array([int(continued)]),
                        "scene_seed": np.array([f.scene_seed]),
                        "task": TASK,
                    })
                ds.save_episode()
            ds.finalize()
            os.sync()  # on disk before it becomes the live dataset (power loss, not just kill -9)
            if self.root.exists():
                _exchange(self.staging, self.root)
                shutil.rmtree(self.staging)  # now the previous snapshot
            else:
                os.rename(self.staging, self.root)
            self.committed_frames = ds.meta.total_frames
            self.committed_episodes = ds.meta.total_episodes
            # Continue appending: a fresh staging copy, and the writer put back into the state
            # lerobot leaves it in when it reopens a dataset to resume (new data and episode files),
            # without reloading the frames. Its parquet writers were closed by finalize().
            _clone(self.root, self.staging)
            from lerobot.datasets.utils import load_episodes

            ds.latest_episode = None
            ds.meta.latest_episode = None
            ds.meta.episodes = load_episodes(self.staging)
        except BaseException as e:  # surfaced to the recording thread at the next commit
            self._error = e
        finally:
            done.set()

    def close(self) -> None:
        """Commit everything, including an unfinished episode, and wait until it is on disk."""
        try:
            if self._current:
                self._episodes.append((self._continued, self._current))
                self._current = []
            self.commit(wait=True)
        finally:
            self.dataset.stop_image_writer()
            shutil.rmtree(self.staging, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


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

    _quiet_datasets()
    parts = []
    episode_offset = stretch_offset = 0
    for k, root in enumerate([Path(r) for r in roots]):
        if not root.exists():
            raise DatasetError(f"{root} does not exist")
        _recover(root)
        check_schema(_read_info(root)["features"], root)
        try:
            ds = LeRobotDataset(repo_id_for(root), root=root)
        except Exception as e:
            raise DatasetError(f"{root} does not load as a LeRobot dataset: {type(e).__name__}: {e}") from e
        if ds.meta.total_frames == 0:
            raise DatasetError(f"{root} is empty")
        table = ds.hf_dataset.with_format("arrow")[:]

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
