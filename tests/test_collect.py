"""collect.py and the dataset: real LeRobot datasets on disk, real subprocesses, real kills."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import collect
from land.data import FEATURES, DatasetError, Frame, load, stretches
from land.data.recorder import Recorder
from land.spec import REASON_NONE

from .conftest import ROOT, interruptible


def _info(root):
    return json.loads((root / "meta" / "info.json").read_text())


def _lerobot(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"local/{root.name}", root=root)


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    root = tmp_path_factory.mktemp("c") / "random"
    assert collect.main(["--sim", "--policy", "random", "--km", "0.1", "--out", str(root), "--seed", "3"]) == 0
    return root


def test_collection_reloads_with_the_right_features_shapes_and_episode_ends(collected):
    ds = _lerobot(collected)
    assert ds.meta.total_frames == 200  # 0.1 km, a frame every 0.5 m
    for name, spec in FEATURES.items():
        assert ds.meta.features[name]["dtype"] == spec["dtype"]
        assert tuple(ds.meta.features[name]["shape"]) == spec["shape"]
    item = ds[0]
    assert tuple(item["observation.image"].shape) == (3, 96, 192)  # lerobot gives CHW floats
    assert tuple(item["action"].shape) == (2,)
    frames = load([collected])
    assert frames.image.shape == (200, 96, 192, 3) and frames.image.dtype == np.uint8
    assert frames.image.std() > 10  # real pictures, not blank
    assert np.all(np.abs(frames.turn) <= 0.5)
    # Every episode but the last ends with the frame on which the monitor disengaged, and only there.
    ends = np.flatnonzero(np.r_[frames.episode[1:] != frames.episode[:-1], True])
    assert frames.disengaged[ends[:-1]].all()
    assert frames.disengaged.sum() in (len(ends) - 1, len(ends))
    assert (frames.reason[frames.disengaged] != REASON_NONE).all()
    assert (frames.reason[~frames.disengaged] == REASON_NONE).all()
    assert ds.meta.total_episodes == len(ends) == len(stretches(frames))
    assert ds.fps == 2  # 1 m/s and a frame every 0.5 m


def test_resume_appends_and_an_existing_path_is_refused_untouched(collected, capsys):
    before = _info(collected)
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(collected)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert _info(collected) == before
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(collected), "--resume",
                         "--seed", "9"]) == 0
    after = _lerobot(collected)
    assert after.meta.total_frames == before["total_frames"] + 100
    frames = load([collected])
    assert np.all(np.diff(frames.episode) >= 0) and frames.episode.max() == after.meta.total_episodes - 1
    assert set(np.unique(frames.scene_seed)) >= {3, 9}


def test_a_dataset_with_another_schema_is_refused_and_left_untouched(tmp_path, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "foreign"
    ds = LeRobotDataset.create("x/foreign", fps=10, root=root, use_videos=False,
                               features={"action": {"dtype": "float32", "shape": (1,), "names": None}})
    ds.add_frame({"action": np.zeros(1, np.float32), "task": "t"})
    ds.save_episode()
    ds.finalize()
    before = sorted(p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file())
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root), "--resume"]) == 2
    assert "not a LaND dataset" in capsys.readouterr().err
    assert sorted(p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()) == before
    with pytest.raises(DatasetError, match="not a LaND dataset"):
        load([root])


@pytest.mark.parametrize("argv, message", [
    (["--km", "-1"], "must be positive"),
    (["--km", "nan"], "must be positive and finite"),
    (["--commit-every", "0"], "at least 1 second"),
    (["--commit-every", "-5"], "at least 1 second"),
    (["--commit-every", "nan"], "at least 1 second"),
    (["--policy", "warp"], "unknown policy"),
    (["--scene-length", "10"], "at least 50 m"),
])
def test_bad_input_gets_a_one_line_error(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    try:
        code = collect.main(["--sim", "--out", str(out)] + argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    assert code == 2 and message in capsys.readouterr().err
    assert not out.exists()


def test_push_without_network_fails_clearly_after_the_dataset_is_complete(tmp_path, capsys):
    root = tmp_path / "pushed"
    code = collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root),
                         "--push-to-hub", "someone/land-sim"])
    err = capsys.readouterr().err
    assert code == 3 and "push to someone/land-sim failed" in err and "complete at" in err
    assert _lerobot(root).meta.total_frames == 100


@pytest.mark.parametrize("scene_seed, metres", [
    (0, 12.5),  # the sim: 25 frames of one 0.5 m step each
    (-1, 12.0),  # the robot: the odometry path from the first frame to the disengagement frame
])
def test_a_long_stretch_committed_early_is_one_episode(tmp_path, scene_seed, metres):
    image = np.zeros((96, 192, 3), np.uint8)
    with Recorder(tmp_path / "long", max_buffer=10) as rec:
        for k in range(25):
            rec.add(Frame(image, 0.1, k == 24, 2 if k == 24 else 0, (k * 0.5, 0.0, 0.0), scene_seed))
            if k == 19:
                rec.commit(wait=True)
                assert rec.committed_frames == 20 and rec.committed_episodes == 1  # committed, unfinished
    frames = load([tmp_path / "long"])
    assert len(np.unique(frames.episode)) == 1 and _lerobot(tmp_path / "long").meta.total_episodes == 1
    assert stretches(frames) == [(metres, True, 2)]  # one stretch ending in a disengagement


def _collector(out, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")  # HF_HUB_OFFLINE: conftest.py
    return subprocess.Popen([sys.executable, "collect.py", "--sim", "--policy", "random", "--km", "100",
                             "--commit-every", "1", "--out", str(out), *extra], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)


def _wait_for_commits(root, episodes, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        try:
            if _info(root)["total_episodes"] >= episodes:
                return _info(root)["total_episodes"]
        except (OSError, ValueError):
            pass
        time.sleep(0.2)
    raise AssertionError("no commits")


def test_a_killed_collection_loses_no_saved_episode(tmp_path):
    root = tmp_path / "killed"
    proc = _collector(root)
    saved = _wait_for_commits(root, 30, proc)
    time.sleep(1.3)  # let it be in the middle of writing the next commit
    saved = max(saved, _info(root)["total_episodes"])
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    ds = _lerobot(root)  # loads as it is, with no repair step
    assert ds.meta.total_episodes >= saved
    assert len(ds.hf_dataset) == ds.meta.total_frames
    frames = load([root])  # and the stretch it was in, as far as it was committed
    left = int((frames.episode == ds.meta.total_episodes).sum())
    assert frames.episode.max() + 1 == ds.meta.total_episodes + bool(left) and len(frames) == len(ds) + left
    # the next run writes that stretch as an episode and appends to it
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root), "--resume"]) == 0
    assert _lerobot(root).meta.total_frames == len(frames) + 100 and not (root / "unfinished").exists()


def test_ctrl_c_keeps_every_finished_episode(tmp_path):
    root = tmp_path / "interrupted"
    proc = _collector(root)
    saved = _wait_for_commits(root, 10, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err
    ds = _lerobot(root)
    assert ds.meta.total_episodes >= saved
    assert not (root.parent / f".{root.name}.staging").exists()


def test_every_recorded_image_is_the_one_the_robot_saw(tmp_path):
    # Scene 8 has sun glare with the sun behind the robot at the start: the camera once returned its
    # shared buffer there, so every frame the recorder held pointed at the latest render.
    from sim2d import SidewalkEnv

    root = tmp_path / "glare"
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(root), "--seed", "8"]) == 0
    frames = load([root])
    env = SidewalkEnv()
    image, _ = env.reset(seed=8)
    assert env.scene.style.glare > 0
    seen = [image]
    for _ in range(len(frames) - 1):
        seen.append(env.step([0.0])[0])
    np.testing.assert_array_equal(frames.image, np.stack(seen))
