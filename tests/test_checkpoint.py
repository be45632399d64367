"""Checkpoints are not trusted: a diverged, corrupted or mismatched model file is refused in one line,
at save and at load, by land/model.py and by every script that reads one."""

import json
import shutil

import pytest
import torch
from safetensors.torch import load_file, save_file

import evaluate
import plan
import train
from land import baselines
from land import model as M


def rewrite(src, dst, state_edit=None, meta_edit=None, checksum=True):
    """A copy of checkpoint src at dst, written with safetensors directly: its tensors and metadata
    edited, and (checksum=True) a valid checksum of the edited tensors."""
    meta, state = M.read_metadata(src), load_file(str(src))
    if state_edit:
        state_edit(state)
    if meta_edit:
        meta_edit(meta)
    meta.pop("weights_sha256", None)
    if checksum:
        meta["weights_sha256"] = M.weights_sha256(state)
    save_file(state, str(dst), metadata={"land": json.dumps(meta)})
    return dst


def one_line(capsys) -> str:
    """stderr, which must be one line, error: ..."""
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err, err
    return err


@pytest.fixture
def nan_checkpoint(small_checkpoint, tmp_path):
    def poison(state):
        state["lstm.weight_hh_l0"][0, 0] = float("nan")

    return rewrite(small_checkpoint, tmp_path / "nan.safetensors", poison)


# --- 1. a diverged model -------------------------------------------------------------------------
def test_a_diverged_training_stops_and_saves_nothing(small_dataset, tmp_path, capsys):
    out = tmp_path / "diverged"
    assert train.main(["--data", str(small_dataset), "--lr", "1e6", "--steps", "50", "--eval-every", "50",
                       "--out", str(out)]) == 2
    err = capsys.readouterr().err  # the progress bar, then the error
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: ") and "diverged" in last and "Traceback" not in err
    assert not (out / "model.safetensors").exists()


def test_non_finite_weights_are_not_saved_over_a_good_checkpoint(small_checkpoint, tmp_path):
    path = tmp_path / "model.safetensors"
    shutil.copy(small_checkpoint, path)
    before = path.read_bytes()
    model, meta = M.load(path)
    with torch.no_grad():
        model.output_head[0].bias.fill_(float("inf"))
    with pytest.raises(M.CheckpointError, match="non-finite weights .*output_head.0.bias"):
        M.save(path, model, "land", M.ModelConfig(**meta["model_config"]), meta["train_config"])
    assert path.read_bytes() == before and list(tmp_path.iterdir()) == [path]


def test_a_checkpoint_with_non_finite_weights_is_refused_at_load(nan_checkpoint):
    with pytest.raises(M.CheckpointError, match=r"has non-finite weights \(lstm.weight_hh_l0\)") as e:
        M.load(nan_checkpoint)
    assert str(nan_checkpoint) in str(e.value) and "\n" not in str(e.value)


# --- 2. corruption on disk ------------------------------------------------------------------------
def test_random_bytes_inside_the_weights_are_caught(small_checkpoint, tmp_path, capsys):
    path = tmp_path / "corrupted.safetensors"
    data = bytearray(small_checkpoint.read_bytes())
    start = 8 + int.from_bytes(data[:8], "little")  # the tensors follow the 8-byte length and the header
    assert len(data) - start > 20_000
    data[start + 10_000:start + 10_000 + 4096] = torch.randint(0, 256, (4096,), dtype=torch.uint8).numpy().tobytes()
    path.write_bytes(bytes(data))
    with pytest.raises(M.CheckpointError, match="is corrupted"):
        M.load(path)
    assert plan.main(["--sim", "--checkpoint", str(path), "--km", "0.03"]) == 2
    assert str(path) in one_line(capsys)


def test_a_checkpoint_from_before_checksums_loads_with_a_warning(small_checkpoint, tmp_path, capsys):
    old = rewrite(small_checkpoint, tmp_path / "old.safetensors", checksum=False)
    model, meta = M.load(old)
    assert "weights_sha256" not in meta
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"warning: {old} has no checksum") and "\n" not in err
    assert M.read_metadata(small_checkpoint)["weights_sha256"] == M.weights_sha256(load_file(str(small_checkpoint)))


# --- 3. weights that do not fit their metadata ----------------------------------------------------
@pytest.mark.parametrize("field, value", [("encoder", "mobilenet_v2"), ("lstm", 32), ("head", 64)])
def test_weights_that_do_not_fit_their_metadata_are_refused(small_checkpoint, tmp_path, capsys, field, value):
    path = rewrite(small_checkpoint, tmp_path / "mismatch.safetensors",
                   meta_edit=lambda meta: meta["model_config"].update({field: value}))
    with pytest.raises(M.CheckpointError, match="do not fit the .* model its metadata describes"):
        M.load(path)
    assert plan.main(["--sim", "--checkpoint", str(path), "--km", "0.03"]) == 2
    assert "do not fit" in one_line(capsys)


def test_a_baseline_whose_weights_do_not_fit_is_refused(tmp_path):
    path = tmp_path / "bc.safetensors"
    M.save(path, baselines.BCModel(M.ModelConfig()), "bc", M.ModelConfig(), {})
    assert baselines.load(path, "bc")[1]["method"] == "bc"  # it loads as saved ...
    wrong = rewrite(path, tmp_path / "bc_wrong.safetensors",
                    meta_edit=lambda meta: meta["model_config"].update(encoder="mobilenet_v2"))
    with pytest.raises(M.CheckpointError, match="do not fit the mobilenet_v2 model"):  # ... but not as another
        baselines.load(wrong, "bc")


# --- 4. the scripts that drive with a model -------------------------------------------------------
@pytest.mark.parametrize("script", ["plan --sim", "plan --robot", "evaluate", "train --init"])
def test_scripts_refuse_a_nan_checkpoint(script, nan_checkpoint, small_dataset, tmp_path, capsys):
    out = tmp_path / "out"
    argv = {"plan --sim": ["--sim", "--checkpoint", str(nan_checkpoint), "--km", "0.03", "--out", str(out)],
            "plan --robot": ["--robot", str(tmp_path / "no-port"), "--checkpoint", str(nan_checkpoint),
                             "--out", str(out)],
            "evaluate": ["--sim", "--policy", "straight", f"land={nan_checkpoint}", "--km", "0.03",
                         "--out", str(out)],
            "train --init": ["--data", str(small_dataset), "--init", str(nan_checkpoint), "--out", str(out)]}[script]
    main = {"plan": plan.main, "evaluate": evaluate.main, "train": train.main}[script.split()[0]]
    assert main(argv) == 2
    assert "has non-finite weights" in one_line(capsys)
    assert not out.exists()  # nothing recorded or written
