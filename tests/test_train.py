"""train.py: it learns, its checkpoints round-trip, and bad input gets a clear error."""

import json
import shutil

import numpy as np
import pytest
import torch

import train
from land import model as M


def test_a_briefly_trained_model_predicts_disengagement_better_than_chance(small_checkpoint):
    meta = M.read_metadata(small_checkpoint)
    assert meta["metrics"]["holdout_auroc"] > 0.6  # chance is 0.5
    assert meta["metrics"]["holdout_windows"] > 50
    log = [json.loads(line) for line in (small_checkpoint.parent / "log.jsonl").read_text().splitlines()]
    losses = [r["loss"] for r in log if "loss" in r]
    assert np.mean(losses[-3:]) < np.mean(losses[:3])  # the training loss went down
    assert (small_checkpoint.parent / "curves.png").stat().st_size > 10_000


def test_checkpoint_holds_weights_and_both_configs(small_checkpoint):
    model, meta = M.load(small_checkpoint, "land")
    assert meta["schema"] == M.SCHEMA and meta["method"] == "land"
    assert meta["model_config"]["encoder"] == "patch_cnn" and meta["model_config"]["horizon"] == 4
    assert meta["train_config"]["steps"] == 400 and meta["train_config"]["lr"] == 1e-4
    image = torch.randint(0, 255, (2, 96, 192, 3), dtype=torch.uint8)
    out = model(image, torch.zeros(2, 4))
    assert out.shape == (2, 4) and torch.isfinite(out).all()


def test_finetuning_starts_from_the_checkpoint(small_dataset, small_checkpoint, tmp_path):
    out = tmp_path / "ft"
    assert train.main(["--data", str(small_dataset), "--init", str(small_checkpoint), "--steps", "1",
                       "--eval-every", "1", "--out", str(out)]) == 0
    before, _ = M.load(small_checkpoint)
    after, meta = M.load(out / "model.safetensors")
    assert meta["train_config"]["init"] == str(small_checkpoint)
    diffs = [float((a - b).abs().max()) for a, b in zip(before.state_dict().values(), after.state_dict().values())]
    assert max(diffs) < 1e-2  # one small step away from the checkpoint, not a fresh initialisation


def test_finetuning_can_weigh_the_newest_run_more(small_dataset, small_checkpoint, tmp_path):
    newest = tmp_path / "newest"  # a copy stands in for a new run: the last --data is the newest
    shutil.copytree(small_dataset, newest)
    out = tmp_path / "ft"
    assert train.main(["--data", str(small_dataset), str(newest), "--init", str(small_checkpoint), "--steps", "2",
                       "--eval-every", "2", "--newest-share", "0.5", "--out", str(out)]) == 0
    _, meta = M.load(out / "model.safetensors")
    assert meta["train_config"]["newest_share"] == 0.5
    assert meta["metrics"]["holdout_windows"] > 0  # the older data still holds some out


def test_wise_keeps_its_mix_of_the_start_and_the_finetuned_weights(small_dataset, small_checkpoint, tmp_path):
    args = ["--data", str(small_dataset), "--init", str(small_checkpoint), "--steps", "3", "--eval-every", "3",
            "--lr", "1e-2", "--seed", "4"]
    assert train.main(args + ["--out", str(tmp_path / "ft")]) == 0
    assert train.main(args + ["--wise", "0.25", "--out", str(tmp_path / "wise")]) == 0  # the same 3 steps
    start = M.load(small_checkpoint)[0].state_dict()
    tuned = M.load(tmp_path / "ft" / "model.safetensors")[0].state_dict()
    wise, meta = M.load(tmp_path / "wise" / "model.safetensors")
    moved = [k for k, v in start.items() if v.is_floating_point() and not torch.equal(v, tuned[k])]
    assert len(moved) > 10  # finetuning changed the weights, and the kept model is a quarter of the way there
    for k in moved:
        torch.testing.assert_close(wise.state_dict()[k], 0.75 * start[k] + 0.25 * tuned[k], rtol=1e-5, atol=1e-6)
    assert meta["train_config"]["wise"] == 0.25 and meta["metrics"]["wise"] == 0.25
    tuned_meta = M.read_metadata(tmp_path / "ft" / "model.safetensors")
    assert meta["metrics"]["holdout_loss"] != tuned_meta["metrics"]["holdout_loss"]  # evaluated again, as kept


def test_wise_needs_a_start(small_dataset, tmp_path, capsys):
    args = ["--data", str(small_dataset), "--steps", "1", "--wise", "0.5", "--out", str(tmp_path / "r")]
    assert train.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "--wise" in err and "--init" in err and "\n" not in err


def test_mobilenet_v2_is_one_flag_away():
    m = M.DisengagementModel(M.ModelConfig(encoder="mobilenet_v2"))
    out = m(torch.randint(0, 255, (1, 96, 192, 3), dtype=torch.uint8), torch.zeros(1, 4))
    assert out.shape == (1, 4) and m.encoder.out_features == 1280 * 3 * 6


def _error(capsys, argv):
    assert train.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
    return err


def test_bad_input_gets_a_clear_error(tmp_path, capsys, small_dataset):
    import collect

    assert "does not exist" in _error(capsys, ["--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r")])
    clean = tmp_path / "clean"  # the scripted policy on a short stretch: no disengagement at all
    assert collect.main(["--sim", "--policy", "scripted", "--km", "0.1", "--out", str(clean)]) == 0
    capsys.readouterr()
    assert "no disengagement" in _error(capsys, ["--data", str(clean), "--out", str(tmp_path / "r")])
    assert "does not exist" in _error(capsys, ["--data", str(small_dataset), "--init", str(tmp_path / "x.safetensors"),
                                               "--out", str(tmp_path / "r")])
    foreign = tmp_path / "foreign.safetensors"
    from safetensors.torch import save_file

    save_file({"w": torch.zeros(2)}, str(foreign))
    assert "not a LaND checkpoint" in _error(capsys, ["--data", str(small_dataset), "--init", str(foreign),
                                                      "--out", str(tmp_path / "r")])


def test_an_empty_dataset_is_refused(tmp_path, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from land.data import FEATURES

    root = tmp_path / "empty"
    LeRobotDataset.create("local/empty", fps=2, features=FEATURES, root=root, use_videos=False).finalize()
    err = _error(capsys, ["--data", str(root), "--out", str(tmp_path / "r")])
    assert "empty" in err or "does not load" in err


@pytest.mark.parametrize("flag, value", [
    ("--steps", "0"), ("--holdout", "1.5"), ("--holdout", "nan"), ("--holdout", "-0.1"), ("--lr", "nan"),
    ("--lr", "0"), ("--lr", "-1e-4"), ("--lr", "inf"), ("--l2", "-1"), ("--l2", "nan"), ("--horizon", "0"),
    ("--rl-steps", "0"), ("--batch-size", "1"), ("--eval-every", "0"), ("--eval-windows", "0"), ("--seed", "-1"),
    ("--device", "gpu"), ("--wise", "1.5"), ("--wise", "-0.1")])
def test_bad_settings_are_refused_in_one_line(flag, value, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        train.main(["--data", str(tmp_path), "--out", str(tmp_path / "r"), f"{flag}={value}"])  # = takes -1e-4
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert f"error: {flag} must be" in err and "\n" not in err


def test_an_existing_run_is_replaced_only_with_overwrite(small_dataset, small_checkpoint, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(small_checkpoint.parent, run)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    argv = ["--data", str(small_dataset), "--steps", "1", "--eval-every", "1", "--out", str(run)]
    assert "pass --overwrite" in _error(capsys, argv)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before  # untouched
    assert train.main(argv + ["--overwrite"]) == 0
    assert (run / "model.safetensors").read_bytes() != before["model.safetensors"]


def test_mirrored_and_colour_jittered_windows_are_real_windows_of_another_world():
    import torch

    images = torch.randint(0, 256, (64, 96, 192, 3), dtype=torch.uint8)
    jittered = train.jitter_colours(images, 0.3, torch.Generator().manual_seed(0))
    ratio = jittered.float().mean((1, 2)) / images.float().mean((1, 2))  # per image and channel
    assert jittered.dtype == torch.uint8 and jittered.shape == images.shape
    assert ((ratio > 0.45) & (ratio < 1.75)).all() and ratio.std() > 0.05  # gains in [0.7, 1.3]^2, varied
    # the same gains as the plain broadcast of one gain per image and channel, to the bit
    g = torch.Generator().manual_seed(0)
    gains = 1 + 0.3 * (2 * torch.rand(64, 1, 1, 3, generator=g) - 1)
    gains = gains * (1 + 0.3 * (2 * torch.rand(64, 1, 1, 1, generator=g) - 1))
    assert torch.equal(jittered, (images.float() * gains).clamp(0, 255).to(torch.uint8))


def test_training_with_mirror_and_colour_jitter_runs(small_dataset, tmp_path):
    out = tmp_path / "augmented"
    assert train.main(["--data", str(small_dataset), "--steps", "4", "--batch-size", "8", "--eval-every", "4",
                       "--mirror", "--colour-jitter", "0.2", "--out", str(out)]) == 0
    assert (out / "model.safetensors").exists()
