"""The dataset as LeRobot's own tools read it: one episode a stretch however many commits it spans,
delta_timestamps windows that reach their disengagement, next.reward / next.done / the intervention
flags for lerobot-dataset-viz and HIL-SERL, the card, and the conversion of schema 1."""

import json
import subprocess
import sys

import numpy as np
import pytest

import collect
from land.data import FEATURES, DatasetError, Frame, image_stats, load, stretches
from land.data import recorder as recorder_module
from land.data.recorder import Recorder
from land.data.schema import FEATURE_DOCS, SCHEMA_KEY, SCHEMA_VERSION
from land.spec import FPS, REASON_NAMES, REASON_STREET
from land.windows import Windows
from tools import upgrade_dataset

from .conftest import ROOT

H = 8  # the paper's horizon
# Stretches (frames, ends in a disengagement): the first runs over many commits (max_buffer below).
PLAN = [(40, True), (5, True), (12, False), (9, True)]


def _image(k: int) -> np.ndarray:
    rng = np.random.default_rng(k)
    return rng.integers(0, 255, (96, 192, 3), np.uint8)


def _lerobot(root, **kw):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"local/{root.name}", root=root, **kw)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """PLAN through the Recorder, committing every 6 frames: a stretch spans up to 7 commits."""
    root = tmp_path_factory.mktemp("lr") / "plan"
    k, segments = 0, []
    write_segment = recorder_module.write_segment
    recorder_module.write_segment = lambda r, frames: (segments.append(len(frames)), write_segment(r, frames))
    try:
        with Recorder(root, max_buffer=6) as rec:
            for n, ends in PLAN:
                for t in range(n):
                    last = ends and t == n - 1
                    rec.add(Frame(_image(k), 0.01 * k, last, REASON_STREET if last else 0, (0.5 * k, 0.0, 0.0), 5))
                    k += 1
                if not ends:
                    rec.end_episode()
    finally:
        recorder_module.write_segment = write_segment
    return root, segments


def test_a_stretch_over_many_commits_is_one_episode(recorded):
    root, segments = recorded
    assert len(segments) >= 6  # the long stretch went into unfinished/ commit by commit
    ds = _lerobot(root)
    assert ds.meta.total_episodes == len(PLAN) and ds.meta.total_frames == sum(n for n, _ in PLAN)
    assert [ds.meta.episodes[e]["length"] for e in range(len(PLAN))] == [n for n, _ in PLAN]
    assert not (root / "unfinished").exists()
    frames = load([root])
    assert [(m, d) for m, d, _ in stretches(frames)] == [(0.5 * n, d) for n, d in PLAN]
    assert all((frames.image[k] == _image(k)).all() for k in range(len(frames)))  # every frame, in order


def test_a_delta_timestamps_window_reaches_its_disengagement(recorded):
    root, _ = recorded
    ahead = [k / FPS for k in range(H)]
    ds = _lerobot(root, delta_timestamps={"action": ahead, "next.done": ahead})
    end = PLAN[0][0] - 1  # the long stretch's disengagement, in its last of several commits
    item = ds[end - (H - 1)]
    assert item["next.done"].tolist() == [False] * (H - 1) + [True]
    assert not item["action_is_pad"].any() and not item["next.done_is_pad"].any()
    np.testing.assert_allclose(item["action"][:, 0], 0.01 * np.arange(end - H + 1, end + 1), rtol=1e-6)
    assert not ds[0]["next.done"].any()
    # our own training windows (eq. 1) agree: the window starting there ends on the disengagement
    w = Windows.of(load([root], images=False), H)
    _, _, labels = w.build(load([root], images=False), np.array([end - (H - 1)]), np.random.default_rng(0),
                           np.zeros(1))
    assert labels[0].tolist() == [0] * (H - 1) + [1]


def test_reward_done_and_intervention_as_lerobot_reads_them(recorded):
    from lerobot.rl.buffer import ReplayBuffer

    root, _ = recorded
    ends = np.cumsum([n for n, _ in PLAN]) - 1
    done = np.zeros(sum(n for n, _ in PLAN), bool)
    done[[e for e, (_, d) in zip(ends, PLAN) if d]] = True
    buffer = ReplayBuffer.from_lerobot_dataset(_lerobot(root), state_keys=["observation.image"], device="cpu")
    assert buffer.dones[:len(done)].tolist() == done.tolist()
    assert buffer.rewards[:len(done)].tolist() == (-done.astype(float)).tolist()
    assert buffer.complementary_info["is_intervention"][:len(done)].tolist() == done.astype(float).tolist()
    table = _lerobot(root).hf_dataset.with_format("numpy")[:]
    assert table["intervention"].tolist() == done.tolist() and table["next.done"].tolist() == done.tolist()
    assert (table["reason"][done] == REASON_STREET).all() and (table["reason"][~done] == 0).all()


def test_image_statistics_are_the_pixels_own_not_lerobot_0_4_4s_zero_std(recorded):
    """stats.json's image mean and std are those of every pixel the dataset holds (lerobot 0.4.4's
    own function gives std 0: uint8 overflow, lerobot #3682); each episode's quantiles are numpy's."""
    from lerobot.datasets.compute_stats import DEFAULT_QUANTILES, get_feature_stats

    root, _ = recorded
    pixels = np.stack([_image(k) for k in range(sum(n for n, _ in PLAN))]).reshape(-1, 3) / 255.0
    stats = _lerobot(root).meta.stats["observation.image"]
    assert np.allclose(np.ravel(stats["mean"]), pixels.mean(0), atol=1e-6)
    assert np.allclose(np.ravel(stats["std"]), pixels.std(0), atol=1e-6)
    assert np.ravel(stats["min"]).tolist() == (pixels.min(0)).tolist()
    assert np.ravel(stats["max"]).tolist() == (pixels.max(0)).tolist()
    episode = np.stack([_image(k) for k in range(5)]).transpose(0, 3, 1, 2)  # (N, C, H, W) as lerobot samples
    ours = image_stats.image_stats(episode, DEFAULT_QUANTILES)
    by_channel = episode.transpose(1, 0, 2, 3).reshape(3, -1)
    for q in DEFAULT_QUANTILES:
        assert np.allclose(ours[f"q{int(q * 100):02d}"].ravel(), np.quantile(by_channel, q, axis=1) / 255.0)
    lerobots = get_feature_stats(episode, (0, 2, 3), keepdims=True)
    assert np.ravel(lerobots["std"]).max() < 0.01 < ours["std"].min()  # the bug this replaces, still in 0.4.4


def test_info_json_names_the_reasons_and_the_schema_and_the_card_explains_every_feature(recorded):
    root, _ = recorded
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info[SCHEMA_KEY] == SCHEMA_VERSION
    assert info["features"]["reason"]["names"] == list(REASON_NAMES)
    assert {k: info["features"][k]["dtype"] for k in FEATURES} == {k: f["dtype"] for k, f in FEATURES.items()}
    assert not any(k.startswith("observation.") and k != "observation.image" for k in info["features"])
    card = (root / "README.md").read_text()  # the card LeRobot pushes, kept beside the data
    assert set(FEATURE_DOCS) == set(FEATURES)
    for name in FEATURES:
        assert f"`{name}`" in card and FEATURE_DOCS[name] in card
    assert f"Schema version {SCHEMA_VERSION}" in card and f'"total_frames": {info["total_frames"]}' in card
    doc = (ROOT / "docs" / "dataset.md").read_text()
    assert all(f"`{name}`" in doc for name in FEATURES) and f"schema {SCHEMA_VERSION}" in doc.lower()


def test_lerobot_dataset_viz_draws_the_disengagements(recorded, tmp_path):
    import rerun as rr

    root, _ = recorded
    out = subprocess.run(
        [sys.executable, "-m", "lerobot.scripts.lerobot_dataset_viz", "--repo-id", f"local/{root.name}", "--root",
         str(root), "--episode-index", "0", "--mode", "local", "--save", "1", "--output-dir", str(tmp_path),
         "--num-workers", "0"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    [rrd] = tmp_path.glob("*.rrd")
    recording = rr.dataframe.load_recording(str(rrd))
    for entity, value in [("/next.done", 1.0), ("/next.reward", -1.0)]:
        table = recording.view(index="frame_index", contents=entity).select().read_all().to_pydict()
        column = next(k for k in table if k.startswith(entity))
        seen = [v[0] for v in table[column]]
        assert len(seen) == PLAN[0][0] and seen[-1] == value and set(seen[:-1]) == {0.0}


def test_a_collected_stretch_longer_than_the_commit_interval_is_one_episode(tmp_path):
    # The map-reading policy is never disengaged: each 50 m scene is one stretch of 100 frames, and
    # with a commit every second (25 frames a batch at first) each spans several commits.
    written = []
    write_segment = recorder_module.write_segment
    recorder_module.write_segment = lambda r, frames: (written.append(len(frames)), write_segment(r, frames))
    try:
        assert collect.main(["--sim", "--policy", "scripted", "--km", "0.15", "--scene-length", "50",
                             "--commit-every", "1", "--out", str(tmp_path / "s")]) == 0
    finally:
        recorder_module.write_segment = write_segment
    assert len(written) > 3  # commits inside the stretches
    ds = _lerobot(tmp_path / "s")
    lengths = [ds.meta.episodes[e]["length"] for e in range(ds.meta.total_episodes)]
    assert len(lengths) == 3 and sum(lengths) == 300 and min(lengths) >= 99  # a scene's change is its own frame


def _v1_dataset(root):
    """A dataset in schema 1, written as the recorder of schema 1 did: its first stretch cut into
    two episodes linked by `continued`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset.create("local/old", fps=FPS, features=upgrade_dataset.V1_FEATURES, root=root,
                               robot_type="jackal", use_videos=False)
    k = 0
    for n, disengaged, continued in [(6, False, 0), (4, True, 1), (3, True, 0), (5, False, 0)]:
        for t in range(n):
            last = disengaged and t == n - 1
            ds.add_frame({"observation.image": _image(k), "observation.state": np.array([k, -k, 0.1], np.float32),
                          "action": np.array([0.02 * k, 0.8], np.float32), "disengaged": np.array([int(last)]),
                          "reason": np.array([5 if last else 0]), "continued": np.array([continued]),
                          "scene_seed": np.array([-1]), "task": "t"})
            k += 1
        ds.save_episode()
    ds.finalize()


def test_schema_1_converts_with_one_command_and_is_refused_with_a_line_naming_it(tmp_path, capsys):
    old, new = tmp_path / "old", tmp_path / "new"
    _v1_dataset(old)
    with pytest.raises(DatasetError, match=f"schema 1.*python tools/upgrade_dataset.py {old} NEW_DIR"):
        load([old])
    before = sorted(p.stat().st_mtime_ns for p in old.rglob("*") if p.is_file())
    capsys.readouterr()
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.05", "--out", str(old), "--resume"]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert "tools/upgrade_dataset.py" in line
    out = subprocess.run([sys.executable, "tools/upgrade_dataset.py", str(old), str(new)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "4 episodes, 18 frames" in out.stdout and "3 episodes (one a stretch), 18 frames" in out.stdout
    assert sorted(p.stat().st_mtime_ns for p in old.rglob("*") if p.is_file()) == before  # IN only read
    frames = load([new])
    assert [d for _, d, _ in stretches(frames)] == [True, True, False]
    assert [m for m, _, _ in stretches(frames)] == pytest.approx(np.sqrt(2) * np.array([9, 2, 4]))  # odometry
    assert all((frames.image[k] == _image(k)).all() for k in range(18))
    np.testing.assert_allclose(frames.pose[:, :2], np.stack([np.arange(18), -np.arange(18)], 1))
    np.testing.assert_allclose(frames.turn, 0.02 * np.arange(18), rtol=1e-6)
    table = _lerobot(new).hf_dataset.with_format("numpy")[:]
    assert np.flatnonzero(table["next.done"]).tolist() == [9, 12] == np.flatnonzero(table["intervention"]).tolist()
    assert table["next.reward"][[9, 12]].tolist() == [-1, -1] and (table["action"][:, 1] == np.float32(0.8)).all()
    assert json.loads((new / "meta" / "info.json").read_text())["robot_type"] == "jackal"
    for argv, why in [([str(new), str(tmp_path / "again")], "already in schema 2"),
                      ([str(old), str(new)], "already exists"), ([str(tmp_path / "none"), str(tmp_path / "x")],
                                                                 "does not exist")]:
        assert upgrade_dataset.main(argv) == 2 and why in capsys.readouterr().err


def test_the_in_memory_writer_writes_what_lerobots_own_writer_writes(tmp_path, monkeypatch):
    """land/data/episode_writer.py against lerobot 0.4.4's LeRobotDataset, fed the same frames: the same
    parquet schema (with the Hugging Face features in its metadata), the same columns, the same pixels
    (the PNG bytes come from another encoder), the same episode metadata and statistics."""
    import pyarrow.parquet as pq
    from lerobot.datasets import lerobot_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from land.data.episode_writer import InMemoryImagesDataset
    from land.data.recorder import _row

    image_stats.install()
    roots, image_files, write_image = {}, [], lerobot_dataset.write_image
    monkeypatch.setattr(lerobot_dataset, "write_image",
                        lambda *a, **k: (image_files.append(a[1]), write_image(*a, **k)))
    for name, cls in (("lerobot", LeRobotDataset), ("ours", InMemoryImagesDataset)):
        ds = cls.create(f"local/{name}", fps=FPS, features=FEATURES, root=tmp_path / name, use_videos=False)
        k = 0
        for n in (7, 1, 12):  # a one-frame episode too
            for t in range(n):
                ds.add_frame(_row(Frame(_image(k), 0.01 * k, t == n - 1, REASON_STREET * (t == n - 1), (k, 0, 0), 3)))
                k += 1
            ds.save_episode()
        ds.finalize()
        roots[name] = tmp_path / name
    assert len(image_files) == 20 and all("lerobot" in str(f) for f in image_files)  # none of ours went to a file
    assert not image_stats.IN_MEMORY  # every image written and let go
    theirs, ours = (pq.read_table(roots[n] / "data/chunk-000/file-000.parquet") for n in ("lerobot", "ours"))
    assert ours.schema.equals(theirs.schema)  # and the features in its metadata; only the first episode's
    features = [json.loads(t.schema.metadata[b"huggingface"]) for t in (theirs, ours)]  # `datasets` fingerprint
    assert features[0].pop("fingerprint") and features[0] == features[1]  # is not written
    for name in theirs.column_names:
        if name == "observation.image":
            a, b = (_lerobot(roots[n]) for n in ("lerobot", "ours"))
            for i in range(len(a)):
                assert np.array_equal(a[i]["observation.image"].numpy(), b[i]["observation.image"].numpy())
            assert theirs[name].to_pylist()[3]["path"] == ours[name].to_pylist()[3]["path"] == "frame-000003.png"
        else:
            assert ours[name].equals(theirs[name]), name
    episodes = [pq.read_table(roots[n] / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
                for n in ("lerobot", "ours")]
    for e_theirs, e_ours in zip(*episodes):
        assert e_theirs.keys() == e_ours.keys()
        for key in e_theirs:
            assert np.allclose(e_theirs[key], e_ours[key]) if "stats" in key else e_theirs[key] == e_ours[key], key
    assert json.loads((roots["ours"] / "meta/stats.json").read_text()) == \
        json.loads((roots["lerobot"] / "meta/stats.json").read_text())
