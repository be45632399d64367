"""The recorder under faults, tried for real: other programs on a live dataset, a full disk (a real
tmpfs), signals during the final save, damaged files, a broken policy."""

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import collect
from land.data import DatasetError, load
from land.data.recorder import Recorder
from land.drive import run
from land.sim import SimRobot

from .conftest import ROOT, interruptible
from .test_collect import _collector, _info, _wait_for_commits

ENV = dict(os.environ, PYTHONUNBUFFERED="1")  # HF_HUB_OFFLINE: conftest.py


def _collect(*argv, timeout=300):
    """collect.py in its own process, as a user runs it."""
    return subprocess.run([sys.executable, "collect.py", "--sim", *argv], cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=timeout)


def _last_line(stderr: str) -> str:
    """The last line a person reads (the progress bar redraws with carriage returns)."""
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip() and "collect " not in line]
    return lines[-1] if lines else ""


class _Stderr:
    """A child's stderr, read as it comes (tqdm draws without newlines, so readline would block)."""

    def __init__(self, proc):
        self.text, self.proc = "", proc
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self):
        while chunk := os.read(self.proc.stderr.fileno(), 4096).decode(errors="replace"):
            self.text += chunk

    def wait_for(self, needle: str, timeout: float = 120) -> None:
        deadline = time.monotonic() + timeout
        while needle not in self.text:
            assert time.monotonic() < deadline and self.proc.poll() is None, self.text[-2000:]
            time.sleep(0.05)


def test_a_live_dataset_survives_readers_and_a_second_writer(tmp_path):
    root = tmp_path / "live"
    proc = _collector(root)
    _wait_for_commits(root, 20, proc)
    second = _collect("--policy", "straight", "--km", "0.05", "--out", str(root), "--resume")
    assert second.returncode == 2 and "being recorded by another program" in _last_line(second.stderr)
    seen = []
    for _ in range(2):  # readers while it records: each gets one whole commit and changes nothing
        frames = load([root])
        assert np.array_equal(np.unique(frames.episode), np.arange(frames.episode.max() + 1))
        seen.append(len(frames))
        evaluated = subprocess.run([sys.executable, "evaluate.py", "--dataset", str(root), "--out",
                                    str(tmp_path / f"stats{len(seen)}")], cwd=ROOT, env=ENV, capture_output=True,
                                   text=True, timeout=300)
        assert evaluated.returncode == 0, evaluated.stderr[-2000:]
        assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err[-2000:]
    final = load([root])
    assert len(final) >= max(seen) and final.episode.max() + 1 == _info(root)["total_episodes"]
    assert not (tmp_path / ".live.staging").exists()


@pytest.fixture
def small_disk(tmp_path):
    """A real 3 MB tmpfs (needs root, as on CI)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=True)


def test_a_full_disk_ends_in_one_line_and_keeps_the_last_commit(small_disk):
    root = small_disk / "ds"
    full = _collect("--policy", "random", "--km", "5", "--commit-every", "1", "--out", str(root))
    line = _last_line(full.stderr)
    assert full.returncode == 1 and "Traceback" not in full.stderr, full.stderr[-2000:]
    assert "no space left" in line and "keeps its last commit" in line
    kept = len(load([root]))
    assert kept > 0 and f"and {kept} frames" in line
    again = _collect("--policy", "random", "--km", "5", "--commit-every", "1", "--out", str(root), "--resume")
    line = _last_line(again.stderr)
    assert again.returncode == 1 and "Traceback" not in again.stderr and "no space left" in line
    assert len(load([root])) >= kept and f"and {len(load([root]))} frames" in line
    assert not (small_disk / ".ds.staging").exists()


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """100 frames committed: the 'last commit' that a stopped final save must leave."""
    root = tmp_path_factory.mktemp("base") / "ds"
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root)]) == 0
    return root


@pytest.mark.parametrize("signals, code", [([signal.SIGTERM], 143), ([signal.SIGINT, signal.SIGINT], 130)])
def test_a_signal_during_the_final_save_keeps_the_last_commit(base, tmp_path, signals, code):
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    # Two minutes between commits (a first batch of up to 3,000 frames): all 2,500 new frames wait
    # for the final save, several seconds, in which both signals arrive.
    proc = subprocess.Popen([sys.executable, "collect.py", "--sim", "--policy", "straight", "--km", "1.25",
                             "--commit-every", "120", "--out", str(root), "--resume"], cwd=ROOT, env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=interruptible)
    err = _Stderr(proc)
    err.wait_for("saving the last 2500 frames")
    for k, sig in enumerate(signals):
        if k:
            err.wait_for("Ctrl-C again to stop now")
        proc.send_signal(sig)
    assert proc.wait(timeout=60) == code
    time.sleep(0.2)
    line = _last_line(err.text)
    assert "Traceback" not in err.text and "stopped during the final save" in line, err.text[-2000:]
    assert "keeps its last commit" in line and "and 100 frames; 2500 newer frames were not saved" in line
    assert len(load([root])) == 100
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root), "--resume"]) == 0
    assert len(load([root])) == 200 and not (tmp_path / ".ds.staging").exists()


@pytest.mark.parametrize("damage", ["truncated", "zero bytes", "deleted"])
def test_a_damaged_dataset_is_refused_in_one_line_and_left_as_it_is(base, tmp_path, capsys, damage):
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    data = sorted((root / "data").glob("*/*.parquet"))[0]
    if damage == "deleted":
        data.unlink()
    else:
        data.write_bytes(data.read_bytes()[:data.stat().st_size // 2] if damage == "truncated" else b"")
    name = data.relative_to(root).as_posix()
    with pytest.raises(DatasetError, match=f"damaged: {name}"):
        load([root])
    before = {p: p.stat().st_mtime_ns for p in root.rglob("*")}
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root), "--resume"]) == 2
    assert f"damaged: {name}" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in root.rglob("*")} == before


def test_a_dataset_loaded_again_is_not_decoded_again_unless_it_changed(base, tmp_path, monkeypatch):
    """load() keeps this process's decoding of an unchanged dataset; a commit or damage since is read."""
    from land.data import loader

    root = tmp_path / "ds"
    shutil.copytree(base, root)
    decoded = []
    columns = loader._columns
    monkeypatch.setattr(loader, "_columns", lambda *a: (decoded.append(a[0]), columns(*a))[1])
    first, again = load([root]), load([root])
    assert decoded == [root] and np.array_equal(first.image, again.image) and np.array_equal(first.turn, again.turn)
    again.image[:] = 0  # a caller's frames are its own copy, not the cache's
    assert np.array_equal(load([root]).image, first.image) and len(decoded) == 1
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root), "--resume"]) == 0
    assert len(load([root])) == 2 * len(first) and len(decoded) == 2  # a new commit is read
    data = sorted((root / "data").glob("*/*.parquet"))[0]
    data.write_bytes(data.read_bytes()[:data.stat().st_size // 2])
    with pytest.raises(DatasetError, match="damaged"):  # and so is damage
        load([root])


def test_a_reader_leaves_a_killed_writers_staging_copy_to_the_next_writer(base, tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    staging = tmp_path / ".ds.staging"
    shutil.copytree(base, staging)  # as a writer killed mid-commit leaves it (it may still be running)
    assert len(load([root])) == 100 and staging.exists()
    Recorder(root, resume=True).close()  # the writer lock's holder cleans up
    assert not staging.exists() and len(load([root])) == 100


def _hashes(images):
    return {hashlib.sha1(image.tobytes()).hexdigest() for image in images}


def test_a_resumed_collection_goes_on_at_new_scenes_with_new_randomness(tmp_path):
    root = tmp_path / "ds"
    assert collect.main(["--sim", "--policy", "random", "--km", "0.05", "--out", str(root), "--seed", "4"]) == 0
    first = load([root])
    assert collect.main(["--sim", "--policy", "random", "--km", "0.05", "--out", str(root), "--seed", "4",
                         "--resume"]) == 0
    both = load([root])
    assert len(both) == 2 * len(first)
    new = slice(len(first), None)
    assert both.scene_seed[new].min() > first.scene_seed.max()
    assert not np.allclose(both.turn[new], first.turn)
    assert _hashes(first.image).isdisjoint(_hashes(both.image[new]))


def test_a_broken_policy_stops_the_drive_in_one_line_and_keeps_the_recording(tmp_path, capsys):
    steps = iter(range(10**6))

    def policy(_obs):  # a diverged model: fine for 40 steps, then nan
        return 0.0 if next(steps) < 40 else float("nan")

    recorder = Recorder(tmp_path / "ds")
    _, status = run(SimRobot(seed=2), policy, 1000.0, recorder, "test")
    assert status == 1 and "non-finite heading change" in capsys.readouterr().err
    assert len(load([tmp_path / "ds"])) == 40


KILLED_IN_A_STRETCH = """
import os, signal, sys
import numpy as np
from land.data import Frame
from land.data.recorder import Recorder
rec = Recorder(sys.argv[1], max_buffer=8)
for k in range(int(sys.argv[2])):  # a finished stretch (disengaged at frame 4), then one that goes on
    rec.add(Frame(np.full((96, 192, 3), k, np.uint8), 0.01 * k, k == 4, 1 if k == 4 else 0, (k, 0, 0), 2))
rec.commit(wait=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.parametrize("frames, finished", [(30, 1), (4, 0)])  # a stretch after a finished one; the first
def test_a_kill_in_a_long_stretch_keeps_it_and_the_next_writer_makes_it_one_episode(tmp_path, frames, finished):
    from land.data import push_to_hub

    from .test_collect import _lerobot

    root = tmp_path / "ds"
    child = subprocess.run([sys.executable, "-c", KILLED_IN_A_STRETCH, str(root), str(frames)], cwd=ROOT, env=ENV,
                           capture_output=True, text=True, timeout=300)
    assert child.returncode == -signal.SIGKILL, child.stderr[-2000:]
    assert (root / "unfinished").is_dir() and _info(root)["total_episodes"] == finished
    seen = load([root])  # every committed frame, the stretch in progress as one cut short
    assert len(seen) == frames and not seen.disengaged[finished * 5:].any()
    assert (seen.image[:, 0, 0, 0] == np.arange(frames)).all()
    with pytest.raises(DatasetError, match="--finish"):
        push_to_hub(root, "someone/x")
    done = subprocess.run([sys.executable, "tools/upgrade_dataset.py", "--finish", str(root)], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and f"({finished + 1} episodes, {frames} frames)" in done.stdout, done.stderr
    ds = _lerobot(root)
    assert ds.meta.total_episodes == finished + 1 and ds.meta.total_frames == frames
    assert not (root / "unfinished").exists()
    again = load([root])
    assert (again.image == seen.image).all() and (again.episode == seen.episode).all()


def test_many_commits_of_short_stretches_read_back_whole_in_lerobot_and_in_ours(tmp_path):
    """The writer goes on after each commit from a one-row stand-in for lerobot's episode metadata
    (recorder._last_episode); lerobot itself must then see every episode, contiguous, in order."""
    from lerobot.datasets.utils import load_episodes

    from land.data import Frame
    from land.data.recorder import _last_episode

    from .test_collect import _lerobot

    root, k = tmp_path / "ds", 0
    with Recorder(root) as rec:
        for commit in range(4):
            for _ in range(5):  # five stretches of 3 frames, each ending in a disengagement
                for j in range(3):
                    rec.add(Frame(np.full((96, 192, 3), k % 256, np.uint8), 0.01 * k, j == 2, 1 if j == 2 else 0,
                                  (k, 0, 0), 7))
                    k += 1
            rec.commit(wait=True)
            full = load_episodes(root)[-1]
            assert {key: full[key] for key in _last_episode(root)[0]} == _last_episode(root)[0]
    ds = _lerobot(root)
    assert ds.meta.total_episodes == 20 and ds.meta.total_frames == 60 == len(ds)
    assert [int(ds[i]["episode_index"]) for i in range(0, 60, 3)] == list(range(20))
    assert [int(ds[i]["index"]) for i in range(60)] == list(range(60))
    seen = load([root])
    assert (seen.image[:, 0, 0, 0] == np.arange(60)).all() and seen.disengaged.sum() == 20


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_commits_hand_over_waits_until_it_is_done(sig):
    """The hand-over of a batch to the writer thread must not be cut: a KeyboardInterrupt between
    creating the writer and starting it left an unstarted writer that the final save waited for, for
    ever (CI, a Ctrl-C test that hung). Another thread that does not block the signal, as tqdm's
    monitor thread does not, is where the kernel delivers it while the main thread holds it: here
    it is sent to that thread directly."""
    from land.data.recorder import _signals_deferred

    # both raise KeyboardInterrupt, as land.drive.run has them (SIGINT too: a shell that started the
    # tests in the background left it ignored)
    previous = {s: signal.signal(s, signal.default_int_handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        def spin(until):  # busy: the main thread gets the GIL back often, and with it the signal
            while time.monotonic() < until:
                pass

        other = threading.Thread(target=spin, args=(time.monotonic() + 2,), daemon=True)
        other.start()
        inside = False
        with pytest.raises(KeyboardInterrupt):
            with _signals_deferred():
                inside = True
                signal.pthread_kill(other.ident, sig)
                deadline = time.monotonic() + 0.5
                while time.monotonic() < deadline:  # bytecode runs: a pending handler would run here
                    pass
                inside = False
        assert not inside, "the signal was handled inside the hand-over"
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
