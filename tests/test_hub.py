"""tools/hub.py and hub:REPO_ID checkpoints, offline (HF_HUB_OFFLINE=1, as every test runs): each Hub
action fails in one line with a non-zero exit and changes nothing local; a checkpoint already in the
Hub's cache loads by its id; the model card comes from the checkpoint's own metadata."""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import huggingface_hub
import pytest

import collect
import evaluate
from land import model as M
from land.policies import fetch
from tools import hub

from .conftest import ROOT

METRICS = {"holdout_auroc": 0.5, "frames": 0}


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "land" / "model.safetensors"
    M.save(path, M.DisengagementModel(M.ModelConfig()), "land", M.ModelConfig(), {"steps": 0}, METRICS)
    return path


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("data") / "random"
    assert collect.main(["--sim", "--policy", "random", "--km", "0.01", "--out", str(root)]) == 0
    return root


def tree_hash(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        h.update(str(p.relative_to(root)).encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


def hub_cli(*args, **env):
    """tools/hub.py as a user runs it, offline."""
    return subprocess.run([sys.executable, str(ROOT / "tools" / "hub.py"), *map(str, args)], capture_output=True,
                          text=True, timeout=120, env=os.environ | env)


def one_line_error(out, *needles):
    err = out.stderr.strip()
    assert out.returncode == 1 and len(err.splitlines()) == 1 and err.startswith("error: "), out.stderr
    for needle in needles:
        assert needle in err, err


def test_pushing_a_finished_dataset_offline_is_one_line_and_changes_nothing(dataset):
    before = tree_hash(dataset)
    one_line_error(hub_cli("push-dataset", dataset, "someone/land-data"), "push to someone/land-data failed",
                   f"the dataset is complete at {dataset}")
    assert tree_hash(dataset) == before


def test_a_damaged_dataset_is_refused_before_anything_is_sent(dataset, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    for parquet in (broken / "data").rglob("*.parquet"):
        parquet.write_bytes(parquet.read_bytes()[:100])
    out = hub_cli("push-dataset", broken, "someone/land-data")
    one_line_error(out, str(broken))
    assert "push to" not in out.stderr  # refused locally, the Hub never asked


def test_pushing_a_checkpoint_offline_is_one_line_and_changes_nothing(checkpoint):
    before = checkpoint.read_bytes()
    one_line_error(hub_cli("push-checkpoint", checkpoint, "someone/land-model"), "push to someone/land-model failed",
                   f"the checkpoint is unchanged at {checkpoint}")
    assert checkpoint.read_bytes() == before


def test_a_damaged_checkpoint_is_refused_before_anything_is_sent(checkpoint, tmp_path):
    bad = tmp_path / "model.safetensors"
    bad.write_bytes(checkpoint.read_bytes()[:-64])
    out = hub_cli("push-checkpoint", bad, "someone/land-model")
    one_line_error(out, str(bad))
    assert "push to" not in out.stderr


def test_pulling_offline_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "runs" / "model.safetensors"
    one_line_error(hub_cli("pull", "someone/not-cached", "--out", out, HF_HUB_CACHE=str(tmp_path / "cache")),
                   "cannot download hub:someone/not-cached")
    assert not out.exists()


def test_a_lerobot_policy_or_checkpoint_by_hub_id_offline_is_one_line_and_exit_2(tmp_path, capsys):
    for spec in ("land=hub:someone/not-cached", "lerobot=someone/not-cached"):
        assert evaluate.main(["--sim", "--policy", spec, "--km", "0.01", "--out", str(tmp_path / "e")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "someone/not-cached" in err, err


def cache_as_the_hub_would(cache: Path, repo_id: str, checkpoint: Path) -> None:
    """The Hub cache's layout after a download of repo_id's model.safetensors (huggingface_hub's own)."""
    repo = cache / f"models--{repo_id.replace('/', '--')}"
    commit = "0" * 40
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text(commit)
    (repo / "snapshots" / commit).mkdir(parents=True)
    (repo / "snapshots" / commit / "model.safetensors").write_bytes(checkpoint.read_bytes())


def test_a_cached_checkpoint_loads_by_hub_id_offline(checkpoint, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    cache_as_the_hub_would(cache, "someone/land-model", checkpoint)
    out = tmp_path / "runs" / "pulled" / "model.safetensors"
    pulled = hub_cli("pull", "someone/land-model", "--out", out, HF_HUB_CACHE=str(cache))
    assert pulled.returncode == 0, pulled.stderr
    assert out.read_bytes() == checkpoint.read_bytes()
    one_line_error(hub_cli("pull", "someone/land-model", "--out", out, HF_HUB_CACHE=str(cache)), "--overwrite")
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_CACHE", str(cache))
    assert Path(fetch("hub:someone/land-model")).read_bytes() == checkpoint.read_bytes()
    assert evaluate.main(["--sim", "--policy", "land=hub:someone/land-model", "--km", "0.01", "--num-samples", "8",
                          "--out", str(tmp_path / "eval")]) == 0


def test_the_model_card_is_written_from_the_checkpoints_metadata(checkpoint):
    meta = M.read_metadata(checkpoint)
    card = hub.model_card(meta, "someone/land-model")
    assert card.startswith("---\nlicense: apache-2.0\n")
    assert "a land checkpoint" in card and "| holdout_auroc | 0.5 |" in card and '"steps": 0' in card
    assert "python evaluate.py --sim --policy land=hub:someone/land-model" in card
    assert meta["schema"] in card and "kahn2020land" in card
