"""land/data/streaming.py and train.py --stream: the frames of load(), their images read from disk on demand."""

import os
import shutil

import numpy as np
import pytest
from safetensors.torch import load_file

import train
from land.data import DatasetError, Frame, load
from land.data.schema import write_segment
from land.data.streaming import load_lazy


def _same_frames(lazy, memory):
    for name in memory.__dataclass_fields__:
        if name != "image":
            assert np.array_equal(getattr(lazy, name), getattr(memory, name)), name
    assert lazy.image.shape == memory.image.shape and len(lazy.image) == len(memory.image)
    rng = np.random.default_rng(0)
    idx = np.r_[rng.integers(0, len(memory), 100), 0, len(memory) - 1]
    assert np.array_equal(lazy.image[idx], memory.image[idx])  # a batch, as train.py takes one
    assert np.array_equal(lazy.image[5:40], memory.image[5:40])  # a block, as the Kendall baseline encodes
    assert np.array_equal(lazy.image[-1], memory.image[-1]) and np.array_equal(lazy.image[np.int64(3)],
                                                                               memory.image[3])


def test_lazy_frames_are_the_loaded_frames(small_dataset, tmp_path):
    memory = load([small_dataset, small_dataset])  # two datasets: episode ids go on across them
    _same_frames(load_lazy([small_dataset, small_dataset]), memory)
    cache = tmp_path / "cache"
    _same_frames(load_lazy([small_dataset, small_dataset], cache=cache), memory)
    [copy] = cache.glob("*.npy")  # the same dataset twice: one raw copy
    assert copy.stat().st_size > len(memory) // 2 * 96 * 192 * 3
    built = copy.stat().st_mtime_ns
    load_lazy([small_dataset], cache=cache)
    assert copy.stat().st_mtime_ns == built  # read again, not decoded again
    with pytest.raises(IndexError):
        load_lazy([small_dataset]).image[np.array([len(memory)])]


def test_the_unfinished_stretch_and_a_changed_dataset(small_dataset, tmp_path):
    """A recording in progress: its unfinished stretch comes last, as load() gives it; a dataset that
    changed gets a new raw copy, and its old one goes."""
    root = tmp_path / "recording"
    shutil.copytree(small_dataset, root)
    cache = tmp_path / "cache"
    load_lazy([root], cache=cache)
    [old] = cache.glob("*.npy")
    rng = np.random.default_rng(1)
    write_segment(root, [Frame(rng.integers(0, 256, (96, 192, 3), dtype=np.uint8), 0.1 * k, False, 0,
                               (0.0, 0.0, 0.0), 5) for k in range(7)])
    memory = load([root])
    _same_frames(load_lazy([root], cache=cache), memory)
    assert memory.image[-7:].any()  # the stretch in progress is read
    os.utime(next((root / "data").glob("*/*.parquet")), ns=(1, 1))  # as a recorder's commit rewrites it
    load_lazy([root], cache=cache)
    [new] = cache.glob("*.npy")
    assert new != old


def test_bad_input_is_one_line(tmp_path, small_dataset, capsys):
    with pytest.raises(DatasetError, match="does not exist"):
        load_lazy([small_dataset, tmp_path / "nowhere"])
    assert train.main(["--data", str(tmp_path / "nowhere"), "--stream", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "does not exist" in err and "\n" not in err
    assert not (tmp_path / "r").exists()


def test_training_with_stream_gives_the_same_weights(small_dataset, tmp_path):
    """The same windows, the same images, so the same model, bit for bit: --stream only moves the
    decoding to the batch that needs it (and --stream-cache to a raw copy made once)."""
    argv = ["--data", str(small_dataset), "--steps", "20", "--batch-size", "8", "--eval-every", "10",
            "--device", "cpu", "--holdout", "0.25"]
    runs = {}
    for name, extra in [("memory", []), ("stream", ["--stream"]),
                        ("cache", ["--stream-cache", str(tmp_path / "cache")])]:
        assert train.main(argv + extra + ["--out", str(tmp_path / name)]) == 0
        runs[name] = load_file(str(tmp_path / name / "model.safetensors"))
    for name in ("stream", "cache"):
        assert runs[name].keys() == runs["memory"].keys()
        assert all(np.array_equal(runs[name][k].numpy(), runs["memory"][k].numpy()) for k in runs["memory"])
