"""A LeRobot policy trained on our data drives the sim (land/lerobot_policy.py): a tiny ACT trained for a
few steps with lerobot's own classes on a dataset that collect.py made, then evaluate.py and collect.py."""

import json

import pytest
import torch

import collect
import evaluate
from land.data import load
from land.lerobot_policy import LeRobotPolicy
from land.model import CheckpointError
from land.sim import SimRobot

CHUNK = 4  # ACT plans 4 steps (2 m) at a time


@pytest.fixture(scope="module")
def tiny_act(tmp_path_factory):
    """An ACT with small dims (ResNet-18 without ImageNet weights: offline), 3 steps on 0.05 km of data."""
    from lerobot.configs.types import FeatureType
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.datasets.utils import dataset_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    tmp = tmp_path_factory.mktemp("act")
    data = tmp / "random"
    assert collect.main(["--sim", "--policy", "random", "--km", "0.05", "--out", str(data)]) == 0
    ds = LeRobotDataset("local/random", root=data, delta_timestamps={"action": [i / 2 for i in range(CHUNK)]})
    features = dataset_to_policy_features(ds.meta.features)
    config = ACTConfig(
        input_features={k: f for k, f in features.items() if k in ("observation.image", "observation.state")},
        output_features={k: f for k, f in features.items() if f.type is FeatureType.ACTION},
        chunk_size=CHUNK, n_action_steps=CHUNK, dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1,
        n_decoder_layers=1, use_vae=False, pretrained_backbone_weights=None, device="cpu")
    torch.manual_seed(0)
    policy = ACTPolicy(config)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=ds.meta.stats)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    loader = torch.utils.data.DataLoader(ds, batch_size=4, shuffle=True)
    losses = []
    for _, batch in zip(range(3), loader):
        # lerobot 0.4.4's ACT takes a device from batch["observation.state"] even when it reads no state,
        # and our datasets have none (land/data/schema.py): a placeholder, never read
        batch.setdefault("observation.state", torch.zeros(len(batch["action"]), 0))
        loss, _ = policy.forward(preprocessor(batch))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert all(map(torch.isfinite, torch.tensor(losses)))
    out = tmp / "act" / "pretrained_model"
    for part in (policy, preprocessor, postprocessor):
        part.save_pretrained(out)
    return out


def test_evaluate_drives_the_test_sidewalks_with_a_lerobot_policy(tiny_act, tmp_path):
    out = tmp_path / "eval"
    assert evaluate.main(["--sim", "--policy", f"lerobot={tiny_act}", "--km", "0.05", "--out", str(out)]) == 0
    [result] = json.loads((out / "results.json").read_text())
    assert result["policy"].startswith("lerobot") and result["checkpoint"] == str(tiny_act)
    assert abs(sum(t["metres"] for t in result["trajectories_list"]) - 50.0) < 1.0


def test_collect_records_a_lerobot_policys_drive(tiny_act, tmp_path):
    out = tmp_path / "act_data"
    assert collect.main(["--sim", "--policy", "lerobot", "--checkpoint", str(tiny_act), "--km", "0.02",
                         "--out", str(out), "--seed", "4"]) == 0
    frames = load([out])
    assert len(frames) >= 40 and (abs(frames.turn) <= 0.5).all()
    assert len(set(frames.turn.round(4))) > 1  # it steers from what it sees, not a constant


def test_the_adapter_gives_the_policy_what_lerobot_eval_would(tiny_act):
    """The same first observation through land/Sidewalk-v0 and lerobot-eval's own steps: the same action."""
    import gymnasium as gym
    from lerobot.envs.utils import preprocess_observation
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    import sim2d  # noqa: F401

    policy = ACTPolicy.from_pretrained(tiny_act)
    preprocessor, postprocessor = make_pre_post_processors(policy.config, pretrained_path=str(tiny_act))
    obs, _ = gym.make("land/Sidewalk-v0", obs_type="pixels_agent_pos").reset(seed=100000)
    with torch.inference_mode():
        expected = postprocessor(policy.select_action(preprocessor(preprocess_observation(obs) | {"task": [""]})))
    robot = SimRobot(seed=100000)
    robot.connect()
    turn = LeRobotPolicy(str(tiny_act), device="cpu")(robot.get_observation())
    assert turn == pytest.approx(max(-0.5, min(0.5, expected[0, 0].item())), abs=1e-6)


def test_a_lerobot_train_output_dir_means_its_last_checkpoint(tiny_act, tmp_path):
    last = tmp_path / "train_out" / "checkpoints" / "last"
    last.mkdir(parents=True)
    last.joinpath("pretrained_model").symlink_to(tiny_act, target_is_directory=True)
    assert LeRobotPolicy(str(tmp_path / "train_out"), device="cpu").image_key == "observation.image"


@pytest.mark.parametrize("spec, message", [
    ("lerobot", "--policy lerobot needs a saved LeRobot policy"),
    ("lerobot=someone/no-such-policy", "cannot load the LeRobot policy someone/no-such-policy"),
    ("lerobot={empty}", "holds no LeRobot policy"),
])
def test_a_lerobot_policy_that_cannot_load_is_one_line_and_exit_2(spec, message, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    spec = spec.format(empty=tmp_path / "empty")
    assert evaluate.main(["--sim", "--policy", spec, "--km", "0.01", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "e").exists()  # nothing driven, nothing written


def test_a_policy_for_another_robot_is_refused_in_one_line(tiny_act, tmp_path):
    import shutil

    other = tmp_path / "other"
    shutil.copytree(tiny_act, other)
    config = json.loads((other / "config.json").read_text())
    config["input_features"]["observation.images.wrist"] = config["input_features"]["observation.image"]
    (other / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="reads .*observation.images.wrist.*: this robot gives one camera"):
        LeRobotPolicy(str(other), device="cpu")


def test_lerobots_make_env_builds_the_sidewalk_from_its_env_config():
    """--env.type=land_sidewalk (plugins/lerobot_robot_land_jackal): lerobot's make_env, a vector env of
    land/Sidewalk-v0 whose episode is one stretch of engaged autonomy."""
    import numpy as np
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.factory import make_env

    from lerobot_robot_land_jackal import LandSidewalkEnv

    assert EnvConfig.get_choice_class("land_sidewalk") is LandSidewalkEnv
    envs = make_env(LandSidewalkEnv(episode_length=6), n_envs=2)["land_sidewalk"][0]
    obs, info = envs.reset(seed=[100000, 100001])
    assert obs["pixels"].shape == (2, 96, 192, 3) and obs["agent_pos"].shape == (2, 3)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = envs.step(np.array([[0.5, 1.0], [0.0, 1.0]]))  # (turn, speed)
        steps += 1
        if terminated[0] or truncated[0]:
            break
    assert steps <= 6 and (reward[0] == -1.0) == bool(terminated[0])  # a disengagement ends it, or the limit
    envs.close()


def test_lerobot_eval_evaluates_a_policy_on_the_sidewalk_env(tiny_act, tmp_path):
    """lerobot's own evaluation script, as a user runs it, on the test sidewalks."""
    import os
    import subprocess
    import sys

    out = tmp_path / "eval"
    run = subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={tiny_act}",
                          "--env.type=land_sidewalk", "--env.episode_length=40", "--eval.n_episodes=2",
                          "--eval.batch_size=1", "--seed=100000", f"--output_dir={out}", "--policy.device=cpu"],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ, HF_HUB_OFFLINE="1"))
    assert run.returncode == 0, run.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    [task] = info["per_task"]
    assert info["overall"]["n_episodes"] == 2 and task["task_group"] == "land_sidewalk"
    assert all(r in (-1.0, 0.0) for r in task["metrics"]["sum_rewards"])  # -1: it ended at a disengagement
    assert all(os.path.getsize(v) > 1000 for v in info["overall"]["video_paths"])  # the top-down view
