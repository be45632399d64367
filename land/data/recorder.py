"""The crash-safe recorder: appends episodes to a dataset in our one format (land/data/schema.py).

lerobot 0.4.4 writes parquet footers and episode metadata only at finalize(), so a killed writer
leaves a dataset that does not load. The Recorder therefore never writes into the live dataset: it
keeps finished frames in memory and writes them, on a background thread, into a staging copy (hard
links to the live dataset's immutable files, real copies of the few files lerobot rewrites),
finalizes it and swaps it with the live directory in one atomic rename. At any instant the live
directory is a complete, finalized dataset.

One episode is one stretch, however long it runs, and a commit still holds everything recorded
before it. A LeRobot episode must be written whole (save_episode), so a stretch still in progress at
a commit cannot be one yet. Its frames go into the same snapshot beside LeRobot's files, in
`unfinished/` (land.data.schema.UNFINISHED): one raw .npz segment a commit, immutable, appended to; when
the stretch ends, the commit that writes it as a LeRobot episode reads them back and deletes them,
in the same atomic swap. Two alternatives were weighed and dropped. Cutting a long stretch into
episodes linked by a `continued` flag (schema 1) made every LeRobot tool see several episodes, so a
delta_timestamps window at a cut was padded and never reached the disengagement. Rewriting the
unfinished episode inside LeRobot's files at every commit would re-encode its PNGs each time (a cost
that grows with the square of a stretch: a 1 km stretch on the robot is 2,000 frames, some 15 s of
writing, every 20 s), and would mean editing lerobot's files and stats by hand. Here each frame is
PNG-encoded once, as before; a stretch in progress costs a raw write (55 KB a frame) per commit and
a read back at its end. The readers (land.data.load, and scene_seeds for --resume) read
`unfinished/` as the last, cut-short stretch, so nothing committed is out of their sight; a
LeRobotDataset sees it once the stretch ends, or after a kill once the next writer opens the dataset
(collect.py --resume, or tools/upgrade_dataset.py --finish), which writes it as the episode it was.

The promises, each tested (tests/test_recorder.py, tests/test_lerobot_dataset.py) and measured
(benchmarks/kill_collect.py):
- One writer per dataset: an OS lock (`.NAME.writer`, flock) held for the whole recording; only
  its holder cleans up what a killed writer left. Readers (land.data.load) never change
  anything and read the last commit whole: the swap waits while one holds `.NAME.lock` shared.
- A kill -9 loses at most the frames of the last 2 x `commit_every_s` seconds. lerobot's writer is
  slower than the simulator (70-230 frames/s against 600-1500), so the producer waits for it: a
  batch is handed over when it is `commit_every_s` old or when it holds as many frames as the
  writer, at its measured speed, can commit in half that time. On a robot (2 frames/s) nothing
  ever waits. (A reader holding the shared lock for long, such as a load() of a large dataset,
  holds the swap back and can stretch one commit past the bound; so can the commit that ends a
  long stretch, which writes all its frames through lerobot: in the sim at most a 250 m scene, 500
  frames, a few seconds.)
- A failed write (a full disk, a vanished drive) or a signal during the final save leaves the last
  commit intact and says so in one line.
"""

import contextlib
import ctypes
import errno
import fcntl
import os
import re
import shutil
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from ..spec import FPS
from . import image_stats
from .schema import (
    FEATURES,
    SCHEMA_KEY,
    SCHEMA_VERSION,
    TASK,
    UNFINISHED,
    DatasetError,
    Frame,
    card_text,
    check_files,
    check_schema,
    quiet_datasets,
    read_info,
    repo_id_for,
    segment_frames,
    segment_length,
    sibling,
    unfinished_segments,
    write_segment,
)

# lerobot's stats take a histogram of next.done and the intervention flags, and numpy says once
# that it casts the bools to uint8 (right, and nothing to act on).
warnings.filterwarnings("ignore", "Converting input from bool", RuntimeWarning)

INITIAL_FRAMES_PER_S = 50.0  # the writer's speed assumed until a batch has been timed (measured: 70-230)
BATCH_TIME_SHARE = 0.5  # a batch should take at most this share of commit_every_s to write
MIN_BATCH = 16  # frames: below this the fixed cost of a commit dominates


class _WriterLock:
    """An exclusive flock on `.NAME.writer`, held until release() or the process ends (a kill frees it)."""

    def __init__(self, root: Path):
        self.fd = os.open(sibling(root, "writer"), os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self.fd)
            raise DatasetError(f"{root} is being recorded by another program (pid {holder}): "
                               "one writer per dataset; wait for it or choose another --out") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = None


@contextlib.contextmanager
def _no_readers(root: Path):
    """Hold `.NAME.lock` exclusively: no reader is between its first and last file of the snapshot."""
    fd = os.open(sibling(root, "lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _exchange(a: Path, b: Path) -> None:
    """Atomically swap two directories (Linux renameat2 RENAME_EXCHANGE); elsewhere two renames."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if hasattr(libc, "renameat2"):
            at_fdcwd, rename_exchange = -100, 2
            if libc.renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
                return
    # Not atomic: a crash between the renames leaves `b` at `previous`, which _recover() puts back.
    previous = sibling(b, "previous")
    os.rename(b, previous)
    os.rename(a, b)
    os.rename(previous, a)


def _recover(root: Path) -> None:
    """Undo what a killed recorder left behind: a half-written staging copy, a half-done swap.
    Only the holder of the writer lock may call this."""
    staging, previous = sibling(root, "staging"), sibling(root, "previous")
    if previous.exists():
        if not root.exists() and staging.exists():
            os.rename(staging, root)  # the swap had finalized staging, then died between renames
        shutil.rmtree(previous, ignore_errors=True)
    shutil.rmtree(staging, ignore_errors=True)


_REWRITTEN = {"meta/info.json", "meta/stats.json", "meta/tasks.parquet", "README.md"}  # rewritten in place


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


def _last_episode(root: Path) -> list[dict]:
    """The last episode's metadata, as a one-row stand-in for meta.episodes: all that lerobot 0.4.4's
    writer reads of it when it goes on appending is episodes[-1] (the file indices and frame count to
    continue from). lerobot's load_episodes reads every episode file through `datasets` instead, a
    cost that grew with each commit and made the recording writer-bound (random driving: a stretch
    of 8 frames, so thousands of episodes)."""
    import pyarrow.parquet as pq

    last = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))[-1]  # zero-padded: in order
    columns = [c for c in pq.read_schema(last).names if not c.startswith("stats/")]
    table = pq.read_table(last, columns=columns)
    return [{c: table.column(c)[-1].as_py() for c in columns}]


_STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s)


@contextlib.contextmanager
def _signals_deferred():
    """Hold Ctrl-C, SIGTERM and SIGHUP until the block is done, then handle them as they would have
    been. Masking them in the main thread (pthread_sigmask) did not hold them: the kernel hands a
    signal to any thread that does not mask it (tqdm's monitor, BLAS threads), and Python then runs
    the handler in the main thread all the same. A KeyboardInterrupt between creating the writer
    and starting it left an unstarted writer, and the final save waited for it for ever (a CI run).
    A handler that only notes the signal holds it, whichever thread it came to."""
    if threading.current_thread() is not threading.main_thread():  # only its handlers raise
        yield
        return
    arrived = []
    previous = {s: signal.signal(s, lambda signum, _frame: arrived.append(signum)) for s in _STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
        for s in arrived:
            signal.raise_signal(s)  # now, to the handler it was meant for


def _why(e: BaseException, where: Path) -> str:
    """The cause in a few words. pyarrow's OSErrors carry the errno only in their text, and PIL says
    "image file is truncated" for a PNG cut short by a full disk, so the free space is asked too."""
    code = getattr(e, "errno", None) or re.search(r"\[errno (\d+)\]", str(e), re.IGNORECASE)
    code = int(code.group(1)) if isinstance(code, re.Match) else code
    with contextlib.suppress(OSError):
        if shutil.disk_usage(where).free < 1 << 20:
            code = errno.ENOSPC
    if code == errno.ENOSPC:
        return "no space left on the disk"
    return os.strerror(code) if code else f"{type(e).__name__}: {e}"


def _row(f: Frame) -> dict:
    """A frame in FEATURES (land/data/schema.py says what each is)."""
    return {
        "observation.image": f.image,
        "action": np.array([f.heading_change, f.speed], np.float32),
        "next.reward": np.array([-1.0 if f.disengaged else 0.0], np.float32),
        "next.done": np.array([bool(f.disengaged)]),
        "intervention": np.array([bool(f.disengaged)]),
        "complementary_info.is_intervention": np.array([bool(f.disengaged)]),
        "reason": np.array([f.reason]),
        "scene_seed": np.array([f.scene_seed]),
        "pose": np.asarray(f.pose, np.float32),
        "task": TASK,
    }


class Recorder:
    """Appends episodes to a LeRobot dataset at `root`, crash-safe (see the module docstring).

    add(frame) appends to the current episode; end_episode() closes it; close() commits the rest.
    Every error is a DatasetError with a one-line message that says what the dataset still holds.
    """

    def __init__(self, root, resume: bool = False, commit_every_s: float = 20.0, max_buffer: int = 3000,
                 robot_type: str = "sim2d"):
        if not commit_every_s > 0:  # also refuses nan
            raise DatasetError(f"commit interval must be a positive number of seconds, got {commit_every_s}")
        self.root = Path(root).resolve()
        self.staging = sibling(self.root, "staging")
        self.commit_every_s, self.max_buffer = commit_every_s, max_buffer
        self.committed_frames = self.committed_episodes = 0  # what the live dataset holds, unfinished/ too
        self.failed: DatasetError | None = None  # the first write that failed; nothing is written after it
        # Finished stretches not yet handed to the writer, as (its first frames are in unfinished/,
        # the rest); the stretch in progress: its frames not yet handed over, and whether earlier ones are.
        self._episodes: list[tuple[bool, list[Frame]]] = []
        self._current: list[Frame] = []
        self._current_unfinished = False
        try:
            self.root.parent.mkdir(parents=True, exist_ok=True)
            self._lock = _WriterLock(self.root)
        except OSError as e:
            raise DatasetError(f"cannot record into {self.root}: {_why(e, self.root.parent)}") from None
        try:
            self.dataset = self._open(resume, robot_type)
        except BaseException as e:
            shutil.rmtree(self.staging, ignore_errors=True)
            self._lock.release()
            if isinstance(e, OSError):
                why = _why(e, self.root.parent)
                raise DatasetError(f"cannot record into {self.root}: {why}; nothing in it was changed") from None
            raise
        self._last_commit = time.monotonic()
        self.batch_cap = min(max_buffer, max(MIN_BATCH, int(INITIAL_FRAMES_PER_S * BATCH_TIME_SHARE * commit_every_s)))
        self._in_flight = 0  # frames handed to the writer, not yet committed
        self._worker: threading.Thread | None = None
        self._done = threading.Event()
        self._error: BaseException | None = None
        self._closed = False

    def _open(self, resume: bool, robot_type: str):
        from .episode_writer import InMemoryImagesDataset

        quiet_datasets()
        image_stats.install()  # exact image statistics (lerobot 0.4.4's std is 0), at a fraction of the cost
        _recover(self.root)
        if self.root.exists() and not resume:
            raise DatasetError(f"{self.root} already exists: pass --resume to append to it, or choose another path")
        if resume and not self.root.exists():
            raise DatasetError(f"--resume: {self.root} does not exist")
        if not resume:
            return self._create(robot_type)
        info = read_info(self.root)
        check_schema(info, self.root)
        check_files(self.root)
        left = sum(segment_length(p, self.root) for p in unfinished_segments(self.root))
        if left:  # a killed recorder's stretch in progress: it ended there, the next commit writes it
            self._episodes.append((True, []))
        self.committed_frames = info["total_frames"] + left
        self.committed_episodes = info["total_episodes"] + bool(left)
        if info["total_episodes"] == 0:  # killed in its first stretch: lerobot cannot open it, start afresh
            dataset = self._create(info["robot_type"])
            if left:
                shutil.copytree(self.root / UNFINISHED, self.staging / UNFINISHED, copy_function=os.link)
            return dataset
        _clone(self.root, self.staging)
        return InMemoryImagesDataset(repo_id_for(self.root), root=self.staging)

    def _create(self, robot_type: str):
        from lerobot.datasets.utils import write_info

        from .episode_writer import InMemoryImagesDataset

        ds = InMemoryImagesDataset.create(repo_id_for(self.root), fps=FPS, features=FEATURES, root=self.staging,
                                          robot_type=robot_type, use_videos=False)
        ds.meta.info[SCHEMA_KEY] = SCHEMA_VERSION
        write_info(ds.meta.info, ds.root)
        return ds

    # frames ----------------------------------------------------------------------------------
    def add(self, frame: Frame) -> None:
        self._current.append(frame)
        if frame.disengaged:
            self.end_episode()
        elif self._due():
            self.commit()  # a long stretch: what there is of it goes into unfinished/

    def end_episode(self) -> None:
        if self._current or self._current_unfinished:
            self._episodes.append((self._current_unfinished, self._current))
        self._current, self._current_unfinished = [], False
        if self._due():
            self.commit()

    def _due(self) -> bool:
        return self.buffered > 0 and (time.monotonic() - self._last_commit > self.commit_every_s
                                      or self.buffered >= self.batch_cap)

    @property
    def buffered(self) -> int:
        """Frames recorded and not yet handed to the writer."""
        return sum(len(frames) for _, frames in self._episodes) + len(self._current)

    @property
    def unsaved(self) -> int:
        """Frames recorded and not yet in the live dataset."""
        return self.buffered + self._in_flight

    # commits ---------------------------------------------------------------------------------
    def commit(self, wait: bool = False) -> None:
        """Hand the finished episodes, and the stretch in progress so far, to the writer thread (waits
        for the previous batch first)."""
        self._join()
        with _signals_deferred():  # a signal here must neither drop nor double a batch, nor strand a writer
            batch, self._episodes = self._episodes, []
            segment, self._current = self._current, []
            self._current_unfinished |= bool(segment)
            self._last_commit = time.monotonic()
            if batch or segment:
                self._in_flight = sum(len(frames) for _, frames in batch) + len(segment)
                self._done = threading.Event()
                self._worker = threading.Thread(target=self._write, args=(batch, segment, self._done, self._closed),
                                                daemon=True)
                self._worker.start()
        if wait:
            self._join()

    def _join(self) -> None:
        if self.failed is not None:
            raise self.failed
        # Poll the Event's flag, not Thread.join() (a KeyboardInterrupt inside join() can leave the
        # thread marked finished while it still runs, CPython gh-90882, and a second writer would
        # start) and not Event.wait(): a KeyboardInterrupt that lands just after wait() took the
        # Event's lock leaves that lock held, and the next wait() and the writer's set() block on it
        # for ever (seen: a Ctrl-C during a commit hung the final save). is_set() and sleep() take no
        # lock.
        if self._worker is not None:
            while not self._done.is_set():
                time.sleep(0.02)
            self._worker = None
        if self._error is not None:
            lost = self._in_flight + self.buffered
            self._episodes, self._current, self._in_flight = [], [], 0
            self.failed = DatasetError(
                f"cannot write {self.root} ({_why(self._error, self.root.parent)}): it keeps its last commit, "
                f"{self.committed_episodes} episodes and {self.committed_frames} frames; {lost} newer frames "
                "were not saved")
            self._error = None
            raise self.failed
        self._in_flight = 0

    def _write(self, batch, segment, done: threading.Event, final: bool) -> None:
        try:
            quiet_datasets()  # lerobot's own loaders switch the bars back on when they finish
            started = time.monotonic()
            ds, written = self.dataset, 0
            for from_unfinished, frames in batch:
                if from_unfinished:  # the stretch that was in progress: its first frames, a segment at a time
                    for path in unfinished_segments(self.staging):
                        for f in segment_frames(path):
                            ds.add_frame(_row(f))
                            written += 1
                    shutil.rmtree(self.staging / UNFINISHED)  # hard links: the live snapshot keeps its own
                for f in frames:
                    ds.add_frame(_row(f))
                ds.save_episode()
                written += len(frames)
            if segment:
                write_segment(self.staging, segment)
            frames_done = time.monotonic()
            ds.finalize()
            (self.staging / "README.md").write_text(card_text(ds.meta.info))
            os.sync()  # on disk before it becomes the live dataset (power loss, not just kill -9)
            with _no_readers(self.root):
                if self.root.exists():
                    _exchange(self.staging, self.root)
                    shutil.rmtree(self.staging)  # now the previous snapshot
                else:
                    os.rename(self.staging, self.root)
            left = sum(segment_length(p, self.root) for p in unfinished_segments(self.root))
            self.committed_frames = ds.meta.total_frames + left
            self.committed_episodes = ds.meta.total_episodes + bool(left)
            if not final:
                self._reopen()
            if written:
                self._pace(written, frames_done - started, time.monotonic() - frames_done)
        except BaseException as e:  # surfaced to the recording thread at the next commit
            self._error = e
        finally:
            done.set()

    def _reopen(self) -> None:
        """Continue appending: a fresh staging copy, and the writer put back into the state lerobot
        leaves it in when it reopens a dataset to resume (new data and episode files), without
        reloading the frames. Its parquet writers were closed by finalize(). A dataset with no
        episode yet is only its info.json (and unfinished/), which the clone restores as it was."""
        _clone(self.root, self.staging)
        ds = self.dataset
        ds.latest_episode = None
        ds.meta.latest_episode = None
        if ds.meta.total_episodes:
            ds.meta.episodes = _last_episode(self.staging)

    def _pace(self, frames: int, frames_s: float, fixed_s: float) -> None:
        """The next batch's size: what the writer, at the speed just measured, commits in
        BATCH_TIME_SHARE of the commit interval (fixed costs first: finalize, sync, swap, re-clone)."""
        per_frame = frames_s / max(frames, 1)
        budget = BATCH_TIME_SHARE * self.commit_every_s - fixed_s
        self.batch_cap = int(min(self.max_buffer, max(MIN_BATCH, budget / max(per_frame, 1e-6))))

    def close(self) -> None:
        """Commit everything, including an unfinished episode, and wait until it is on disk.

        A signal during this final save stops it and exits with one line: the live dataset keeps
        its last commit (a first Ctrl-C only says how much is left; a second one, SIGTERM or SIGHUP
        stop)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.failed is None:
                if self._current or self._current_unfinished:  # the stretch in progress ends here
                    self._episodes.append((self._current_unfinished, self._current))
                    self._current, self._current_unfinished = [], False
                with self._final_save_signals():
                    if self.unsaved and threading.current_thread() is threading.main_thread():
                        print(f"saving the last {self.unsaved} frames to {self.root}", file=sys.stderr, flush=True)
                    self.commit(wait=True)
        finally:
            if self._worker is None:  # a writer still running owns the staging copy
                self._discard_writer()
                shutil.rmtree(self.staging, ignore_errors=True)
            self._lock.release()

    def _discard_writer(self) -> None:
        """Stop lerobot's writers without letting them write: after a failure their destructors would
        flush buffered episode metadata into a new file in the staging copy."""
        ds = self.dataset
        with contextlib.suppress(Exception):
            ds.stop_image_writer()
        ds.meta.metadata_buffer = []
        for path in [p for p in image_stats.IN_MEMORY if p.startswith(str(ds.root))]:  # an unwritten episode's
            del image_stats.IN_MEMORY[path]
        for owner in (ds, ds.meta):
            if getattr(owner, "writer", None) is not None:
                with contextlib.suppress(Exception):
                    owner.writer.close()
                owner.writer = None

    @contextlib.contextmanager
    def _final_save_signals(self):
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        asked = []

        def stop(signum, _frame):
            if signum == signal.SIGINT and not asked:
                asked.append(signum)
                print(f"\nstill saving the last {self.unsaved} frames to {self.root}; Ctrl-C again to stop now "
                      f"and keep only its last commit ({self.committed_frames} frames)", file=sys.stderr, flush=True)
                return
            print(f"\nstopped during the final save ({signal.Signals(signum).name}): {self.root} keeps its last "
                  f"commit, {self.committed_episodes} episodes and {self.committed_frames} frames; "
                  f"{self.unsaved} newer frames were not saved", file=sys.stderr, flush=True)
            os._exit(128 + signum)  # the writer thread dies with the process; the live directory is whole

        previous = {s: signal.signal(s, stop) for s in _STOP_SIGNALS}
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
