"""The path features of the action embedding (land/model.py): the paper's path model, the same numbers
in the planner's rollout as in the model, old checkpoints still load as the paper's model."""

import numpy as np
import pytest
import torch

import train
from land import model as M
from land.planner import Planner, PlannerConfig, paths_of
from land.rollout import FastRollout


def test_path_features_follow_the_papers_path_model():
    actions = (torch.rand(50, 4, generator=torch.Generator().manual_seed(0)) - 0.5)
    f = M.path_features(actions).numpy()
    path = paths_of(actions.numpy())[:, 1:]  # (B, H, 2): yaw += turn; pos += 0.5 (cos yaw, sin yaw)
    ahead = 0.5 * np.arange(1, 5)
    assert np.allclose(f[..., 0], actions.numpy() / 0.5)
    assert np.allclose(f[..., 1], np.cumsum(actions.numpy(), 1), atol=1e-6)
    assert np.allclose(f[..., 2], path[..., 0] - ahead, atol=1e-5)
    assert np.allclose(f[..., 3], path[..., 1], atol=1e-5)
    straight = M.path_features(torch.zeros(1, 4))[0]
    assert torch.allclose(straight, torch.zeros(4, 4), atol=1e-6)  # straight ahead: no lag, no offset


@pytest.mark.parametrize("fused", [True, False, ("rollout",), ("rollout_by_halves",), ("step",), ("embed", "step")])
def test_the_planners_rollout_of_a_path_model_equals_the_model(fused):
    torch.manual_seed(0)
    model = M.DisengagementModel(M.ModelConfig(action_features="path")).eval()
    h0, c0 = torch.randn(2, 1, 64)
    actions = torch.rand(3000, 4) - 0.5
    rollout = FastRollout(model, fused)
    assert "embed" not in rollout.fused  # the stage kernel embeds scalars only; the whole rollout takes both
    if fused and rollout.kernels is not None and fused not in (("step",), ("embed", "step")):
        assert rollout.fused == (fused if fused is not True else ("rollout",))
    with torch.no_grad():
        assert torch.allclose(rollout(h0, c0, actions, 1024), model.rollout(h0, c0, actions), atol=1e-5)


def test_a_checkpoint_without_the_field_loads_as_the_papers_model(tmp_path):
    """Checkpoints written before action_features existed hold the paper's model (turn)."""
    import json

    from safetensors import safe_open
    from safetensors.torch import save_file

    path = tmp_path / "old.safetensors"
    M.save(path, M.DisengagementModel(M.ModelConfig()), "land", M.ModelConfig(), {})
    with safe_open(str(path), "pt") as f:
        tensors, metadata = {k: f.get_tensor(k) for k in f.keys()}, f.metadata()
    land = json.loads(metadata["land"])
    del land["model_config"]["action_features"]
    save_file(tensors, str(path), {**metadata, "land": json.dumps(land)})
    loaded, meta = M.load(path, "land")
    assert "action_features" not in meta["model_config"]
    assert loaded.config.action_features == "turn" and loaded.action_embedding[0].in_features == 1


def test_train_with_path_features_and_plan_with_them(small_dataset, tmp_path):
    out = tmp_path / "run"
    assert train.main(["--data", str(small_dataset), "--action-features", "path", "--steps", "20",
                       "--eval-every", "10", "--out", str(out)]) == 0
    model, meta = M.load(out / "model.safetensors", "land")
    assert meta["model_config"]["action_features"] == "path" and model.action_embedding[0].in_features == 4
    planner = Planner(model, PlannerConfig(num_samples=256))
    obs = type("Obs", (), {"image": np.zeros((96, 192, 3), np.uint8)})()
    assert abs(planner(obs)) <= 0.5


def test_unknown_action_features_are_refused(small_dataset, tmp_path, capsys):
    with pytest.raises(SystemExit):
        train.main(["--data", str(small_dataset), "--action-features", "curvature", "--out", str(tmp_path / "r")])
    assert "argument --action-features: invalid choice: 'curvature' (choose from 'turn', 'path')" in \
        capsys.readouterr().err
    with pytest.raises(ValueError, match="--action-features must be one of turn, path, not curvature"):
        train.train(train.TrainConfig(data=[str(small_dataset)], action_features="curvature", out=str(tmp_path / "r")))
