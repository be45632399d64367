"""train.py --encoder mobilenet_v2 --pretrained: torchvision's ImageNet weights through its own cache;
offline, one line naming --imagenet-weights FILE. Nothing is downloaded here."""

import urllib.error
from pathlib import Path

import pytest
import torch

import train
from land import model as M


@pytest.fixture
def empty_torch_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))  # torch.hub's cache, where torchvision keeps weights
    return tmp_path / "torch" / "hub" / "checkpoints"


def _refused(capsys, small_dataset, out) -> str:
    argv = ["--data", str(small_dataset), "--encoder", "mobilenet_v2", "--pretrained", "--out", str(out)]
    assert train.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --pretrained") and "\n" not in err and "--imagenet-weights FILE" in err
    assert not out.exists()  # refused before anything was written
    return err


def test_offline_the_error_names_the_flag_for_a_local_file(empty_torch_cache, small_dataset, tmp_path, capsys,
                                                           monkeypatch):
    def no_download(*args, **kwargs):
        raise AssertionError("tried to download")

    monkeypatch.setattr(torch.hub, "download_url_to_file", no_download)
    assert "HF_HUB_OFFLINE" in _refused(capsys, small_dataset, tmp_path / "r")  # conftest sets it


def test_without_a_network_the_same_line(empty_torch_cache, small_dataset, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "0")

    def no_network(url, *args, **kwargs):
        raise urllib.error.URLError("[Errno -3] Temporary failure in name resolution")

    monkeypatch.setattr(torch.hub, "download_url_to_file", no_network)
    assert "URLError" in _refused(capsys, small_dataset, tmp_path / "r")


def test_weights_in_torchvisions_cache_are_used_offline(empty_torch_cache, small_dataset, tmp_path):
    from torchvision.models import mobilenet_v2

    torch.manual_seed(7)
    imagenet = mobilenet_v2(weights=None).state_dict()  # stands in for the real file: same names and shapes
    empty_torch_cache.mkdir(parents=True)
    cached = empty_torch_cache / "mobilenet_v2-b0353104.pth"
    torch.save(imagenet, cached)
    assert M.imagenet_weights_file() == str(cached)
    out = tmp_path / "run"
    assert train.main(["--data", str(small_dataset), "--encoder", "mobilenet_v2", "--pretrained", "--steps", "1",
                       "--batch-size", "2", "--eval-every", "1", "--eval-windows", "8", "--holdout", "0.25",
                       "--device", "cpu", "--out", str(out)]) == 0
    model, meta = M.load(out / "model.safetensors")
    assert meta["train_config"]["pretrained"] and Path(meta["model_config"]["imagenet_weights"]) == cached
    first = model.encoder.features[0][0].weight  # one Adam step (lr 1e-4) from the cached weights
    assert (first - imagenet["features.0.0.weight"]).abs().max() < 1e-3
    assert (first - M.DisengagementModel(M.ModelConfig(encoder="mobilenet_v2")).encoder.features[0][0].weight
            ).abs().max() > 1e-2  # not a fresh initialisation


def test_pretrained_needs_mobilenet_v2_and_no_file_of_its_own():
    for argv in (["--pretrained"], ["--encoder", "mobilenet_v2", "--pretrained", "--imagenet-weights", "w.pth"]):
        with pytest.raises(SystemExit) as e:
            train.parse_args(["--data", "x", *argv])
        assert e.value.code == 2
