"""The authors' real-robot rollouts: files written in their layout (h5py, H.264 through PyAV) are
converted by tools/convert_hdf5.py into our format, malformed ones refused, and the result trains
(train.py), is summarised (evaluate.py --dataset) and replayed (tools/offline_eval.py)."""

import contextlib
import io
import json
import shutil
from pathlib import Path

import av
import cv2
import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

import evaluate
import train
from land.data import load, read_info, stretches
from land.jackal.camera import Preprocess
from land.model import read_metadata
from land.spec import REASON_HUMAN, REASON_NONE
from tools import convert_hdf5, offline_eval

W, H = 320, 240  # the calibration's 4:3 at half size: quick to encode, the intrinsics scale with it


def raw_frames(n: int, seed: int) -> list[np.ndarray]:
    """BGR fisheye stand-ins: white grid lines (to be bent by the rectification), their vertical ones
    shifted 2 px a frame, on a tint that changes too, so each frame can be told from the others."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        f = np.empty((H, W, 3), np.uint8)
        f[:] = (20 + 9 * k, int(rng.integers(30, 60)), 90)
        f[::30], f[:, 2 * k::40] = 255, 255
        out.append(f)
    return out


def h264(frames) -> np.ndarray:
    """An MP4 file (H.264, lossless luma) as the uint8 array the authors store."""
    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as c:
        s = c.add_stream("libx264", rate=2)
        s.width, s.height, s.pix_fmt, s.options = W, H, "yuv420p", {"qp": "0"}
        for f in frames:
            for packet in s.encode(av.VideoFrame.from_ndarray(f, format="bgr24")):
                c.mux(packet)
        for packet in s.encode():
            c.mux(packet)
    return np.frombuffer(buf.getvalue(), np.uint8)


def write_rollout(path: Path, n: int, collisions=(), seed=0, column=False, **replace) -> dict:
    """One rollout file in the authors' layout; `replace` swaps a key's value (None deletes it)."""
    rng = np.random.default_rng(seed)
    frames = raw_frames(n, seed)
    values = {"images/front": h264(frames), "collision": np.isin(np.arange(n), collisions).astype(np.float32),
              "commands/turn": rng.uniform(-0.4, 0.4, n).astype(np.float32),
              "commands/dt": rng.uniform(0.35, 0.6, n).astype(np.float32)}
    values.update(replace)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        for key, v in values.items():
            if v is not None:
                f[key] = v[:, None] if column and key != "images/front" else v  # the authors store (N, 1)
    return {**values, "frames": frames}


def run(main, argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


GOOD = {  # name: (steps, collision steps); sorted by name, as the converter takes them
    "a_ends_disengaged.hdf5": (14, [13]),
    "b_ends_undisengaged.hdf5": (10, []),
    "c_two_stretches.hdf5": (16, [6, 7, 15]),  # a disengagement inside (two set steps), one at the end
    "sub/d_column_arrays.hdf5": (12, [11]),
    "sub/e_column_arrays.hdf5": (12, [11]),
}
BAD = {  # name: what the one-line refusal says
    "m_missing_key.hdf5": "no key 'commands/dt'",
    "n_undecodable.hdf5": "images/front does not decode as a video",
    "o_lengths.hdf5": "keys of different lengths (collision 9, commands/turn 8, commands/dt 9)",
    "p_fewer_frames.hdf5": "images/front holds 8 frames, the other keys 9 steps",
    "q_not_hdf5.hdf5": "not a readable HDF5 file",
}


@pytest.fixture(scope="module")
def authors(tmp_path_factory):
    """A folder of rollouts in the authors' layout, good and malformed, converted once."""
    folder = tmp_path_factory.mktemp("hdf5s")
    written = {name: write_rollout(folder / name, n, c, seed=i, column=name.startswith("sub/"))
               for i, (name, (n, c)) in enumerate(GOOD.items())}
    write_rollout(folder / "m_missing_key.hdf5", 9, **{"commands/dt": None})
    noise = np.random.default_rng(0).integers(0, 255, 5000, np.uint8)
    write_rollout(folder / "n_undecodable.hdf5", 9, **{"images/front": noise})
    write_rollout(folder / "o_lengths.hdf5", 9, **{"commands/turn": np.zeros(8, np.float32)})
    write_rollout(folder / "p_fewer_frames.hdf5", 9, **{"images/front": h264(raw_frames(8, 0))})
    (folder / "q_not_hdf5.hdf5").write_text("a note someone left in the folder\n")
    out = tmp_path_factory.mktemp("data") / "berkeley"
    code, stdout, stderr = run(convert_hdf5.main, [str(folder), "--out", str(out)])
    return dict(folder=folder, written=written, out=out, code=code, stdout=stdout, stderr=stderr)


def episodes(root: Path) -> dict:
    """The converted columns, read straight from the parquet files."""
    table = pq.read_table(sorted((root / "data").glob("*/*.parquet")))
    col = lambda name: np.stack(table.column(name).to_numpy(zero_copy_only=False))
    return {name: col(name) for name in ("episode_index", "action", "pose", "next.done", "reason", "scene_seed")}


def expected(written: dict, turn_sign=-1.0):
    """Per converted episode: (source rollout, its frame indices, ends disengaged)."""
    out = []
    for name, (n, coll) in GOOD.items():
        parts, start = [], 0
        for t in range(n):
            if t in coll and (t == 0 or t - 1 not in coll):
                parts.append((start, t + 1, True))
                start = t + 1
            elif t in coll:
                start = t + 1  # a step inside a run of collision steps is dropped
        if start < n:
            parts.append((start, n, False))
        out += [(name, np.arange(a, b), d) for a, b, d in parts]
    return out


def test_each_rollout_becomes_its_stretches_with_labels_actions_and_poses(authors):
    assert authors["code"] == 0, authors["stderr"]
    e, want = episodes(authors["out"]), expected(authors["written"])
    assert len(want) == 6 and sum(d for _, _, d in want) == 5 and e["episode_index"].max() + 1 == 6
    assert read_info(authors["out"])["robot_type"] == "jackal" and (e["scene_seed"] == -1).all()
    for ep, (name, idx, ended) in enumerate(want):
        rows = e["episode_index"] == ep
        src = authors["written"][name]
        turn, dt = src["commands/turn"][idx], src["commands/dt"][idx]
        assert rows.sum() == len(idx)
        assert e["next.done"][rows].ravel().tolist() == [False] * (len(idx) - 1) + [ended]
        assert e["reason"][rows].ravel()[-1] == (REASON_HUMAN if ended else REASON_NONE)
        np.testing.assert_allclose(e["action"][rows, 0], -turn, rtol=1e-6)  # the authors' right-positive, flipped
        np.testing.assert_allclose(e["action"][rows, 1], 0.5 / dt, rtol=1e-5)  # the speed 0.5 m a step implies
        pose = e["pose"][rows]
        steps = np.linalg.norm(np.diff(pose[:, :2], axis=0), axis=1)
        np.testing.assert_allclose(steps, 0.5, rtol=1e-4)
        # yaw += turn, then a 0.5 m step along the new yaw (the authors' path model)
        heading = np.arctan2(*np.diff(pose[:, :2], axis=0).T[::-1])
        np.testing.assert_allclose(np.angle(np.exp(1j * (heading - pose[:-1, 2]))), -turn[:-1], atol=1e-4)
    frames = load([authors["out"]], images=False)
    assert [round(m, 3) for m, _, _ in stretches(frames)] == [0.5 * (len(i) - 1) for _, i, _ in want]


def test_images_are_the_authors_rectified_and_resized_frames(authors):
    frames = load([authors["out"]])
    preprocess = Preprocess()
    for ep, (name, idx, _) in enumerate(expected(authors["written"])):
        src = [preprocess(authors["written"][name]["frames"][t]).astype(float) for t in idx]
        got = frames.image[frames.episode == ep].astype(float)
        err = np.abs(got[:, None] - np.stack(src)[None]).mean(axis=(2, 3, 4))  # (converted, source)
        assert (err.argmin(1) == np.arange(len(idx))).all()  # each frame is its own step's, in order
        assert err.diagonal().max() < 6  # what H.264's colour conversion and subsampling leave
    raw = authors["written"]["a_ends_disengaged.hdf5"]["frames"][0]
    plain = cv2.cvtColor(cv2.resize(raw, (192, 144), interpolation=cv2.INTER_LANCZOS4)[24:120], cv2.COLOR_BGR2RGB)
    assert np.abs(frames.image[0].astype(float) - plain).mean() > 10  # rectified, not only resized


def test_each_malformed_file_is_refused_in_one_line_and_the_rest_converted(authors):
    refusals = [line for line in authors["stderr"].splitlines() if line.startswith("refused ")]
    assert len(refusals) == len(BAD)
    for name, why in BAD.items():
        [line] = [r for r in refusals if str(authors["folder"] / name) in r]
        assert why in line, line
    first = authors["stdout"].splitlines()[0]
    assert first.endswith("5 rollouts (5 refused) -> 6 episodes, 63 frames, 0.032 km, 5 disengagements"), first
    assert "the paper's dataset: 17.4 km, 34800 samples, 1926 disengagements" in authors["stdout"]
    assert "1 frames dropped" in authors["stdout"]


def test_speed_and_turn_sign_flags_and_a_failed_push(tmp_path):
    src = write_rollout(tmp_path / "in" / "r.hdf5", 8, [7], seed=3)
    out = tmp_path / "fast"
    code, stdout, stderr = run(convert_hdf5.main, [str(tmp_path / "in"), "--out", str(out), "--speed", "2",
                                                   "--turn-sign", "1", "--push-to-hub", "nobody/land-test"])
    assert code == 1 and stderr.strip().splitlines()[-1].startswith("error: push to nobody/land-test failed")
    assert "note: --speed 2 gives" in stderr  # frames stay one a recorded step
    e = episodes(out)  # the dataset is whole on disk all the same
    np.testing.assert_allclose(e["action"][:, 0], src["commands/turn"], rtol=1e-6)
    np.testing.assert_allclose(e["action"][:, 1], 2.0)
    steps = np.linalg.norm(np.diff(e["pose"][:, :2], axis=0), axis=1)
    np.testing.assert_allclose(steps, 2.0 * src["commands/dt"][:-1], rtol=1e-4)


def test_no_rollouts_or_an_existing_dataset_is_refused_in_one_line(authors, tmp_path):
    (tmp_path / "empty").mkdir()
    for argv, why in [([str(tmp_path / "empty"), "--out", str(tmp_path / "x")], "no .hdf5 or .h5 files"),
                      ([str(authors["folder"]), "--out", str(authors["out"])], "already exists"),
                      ([str(authors["folder"] / "q_not_hdf5.hdf5"), "--out", str(tmp_path / "y")], "every one of")]:
        code, _, stderr = run(convert_hdf5.main, argv)
        assert code == 2 and stderr.strip().splitlines()[-1].startswith("error: ") and why in stderr


def test_train_evaluate_and_offline_eval_on_the_converted_data(authors, tmp_path):
    data, run_dir = str(authors["out"]), tmp_path / "run"
    assert run(train.main, ["--data", data, "--steps", "6", "--batch-size", "8", "--eval-every", "3",
                            "--holdout", "0.35", "--out", str(run_dir)])[0] == 0
    code, stdout, _ = run(evaluate.main, ["--dataset", data, "--out", str(tmp_path / "eval")])
    [r] = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert code == 0 and r["disengagements"] == 5 and r["trajectories"] == 6 and r["reasons"] == {"human": 5}
    assert r["distance_m"] == pytest.approx(0.5 * (63 - 6))  # odometry between frames, per stretch

    rrd = tmp_path / "replay.rrd"
    code, stdout, stderr = run(offline_eval.main, ["--data", data, "--checkpoint", str(run_dir / "model.safetensors"),
                                                   "--out", str(tmp_path / "off"), "--rrd", str(rrd), "--replay", "2",
                                                   "--num-samples", "64", "--no-fused-kernels"])
    assert code == 0, stderr
    summary = json.loads((tmp_path / "off" / "offline_eval.json").read_text())
    meta = read_metadata(run_dir / "model.safetensors")
    assert summary["scored"].startswith("the checkpoint's holdout")
    assert summary["auroc"] == pytest.approx(meta["metrics"]["holdout_auroc"])  # train.py's own split and windows
    rows = summary["rollouts"]
    assert all((row["auroc"] is None) == (not row["disengaged"]) for row in rows)
    assert "| rollout | episode | frames | disengaged | windows | AUROC |" in stdout

    import rerun as rr

    recording = rr.dataframe.load_recording(str(rrd))
    entities = {c.entity_path for c in recording.schema().component_columns()}
    assert {"/camera", "/plan/candidates", "/plan/planned", "/plan/recorded", "/turn/planned",
            "/turn/recorded"} <= entities
    table = recording.view(index="frame", contents="/turn/**").select().read_all().to_pydict()
    frames = load([data], images=False)
    replayed = np.flatnonzero(np.isin(frames.stretch, [row["stretch"] for row in rows[:2]]))
    assert table["frame"] == replayed.tolist() and summary["replayed_frames"] == len(replayed)
    recorded = [v[0] for v in table["/turn/recorded:Scalars:scalars"]]
    np.testing.assert_allclose(recorded, frames.turn[replayed], rtol=1e-6)
    planned = np.array([v[0] for v in table["/turn/planned:Scalars:scalars"]])
    assert np.isfinite(planned).all() and (np.abs(planned) <= 0.5).all()

    unseen = tmp_path / "unseen"  # the same frames under another name: data the model was not trained on
    shutil.copytree(data, unseen)
    argv = ["--data", str(unseen), "--checkpoint", str(run_dir / "model.safetensors"), "--out", str(tmp_path / "o2"),
            "--replay", "0"]
    assert run(offline_eval.main, argv)[0] == 0
    whole = json.loads((tmp_path / "o2" / "offline_eval.json").read_text())
    assert whole["scored"].startswith("every stretch") and len(whole["rollouts"]) == 6 > len(rows)
    code, _, stderr = run(offline_eval.main, argv[:2] + ["--checkpoint", str(tmp_path / "none.safetensors")])
    assert code == 2 and stderr.strip() == f"error: checkpoint {tmp_path / 'none.safetensors'} does not exist"
