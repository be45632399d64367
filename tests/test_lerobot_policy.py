"""A LeRobot policy trained on our data drives the sim (land/lerobot_policy.py): a tiny ACT trained for a
few steps with lerobot's own classes on a dataset that collect.py made, then evaluate.py and collect.py."""

import json
import math

import pytest
import torch

import collect
import evaluate
from land import baselines
from land.data import load
from land.lerobot_policy import LeRobotPolicy
from land.model import CheckpointError
from land.sim import SimRobot
from tools import train_act


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    data = tmp_path_factory.mktemp("act") / "random"
    assert collect.main(["--sim", "--policy", "random", "--km", "0.05", "--out", str(data)]) == 0
    return data


@pytest.fixture(scope="module")
def tiny_act(tiny_data):
    """An ACT with small dims (ResNet-18 without ImageNet weights: offline), 3 steps on 0.05 km of data,
    by tools/train_act.py: lerobot's own classes and processors."""
    out = tiny_data.parent / "act"
    assert train_act.main(["--data", str(tiny_data), "--out", str(out), "--steps", "3", "--batch-size", "4",
                           "--dim-model", "32", "--layers", "1", "--no-vae", "--log-every", "1"]) == 0
    log = json.loads((out / "train_log.json").read_text())["log"]
    assert len(log) == 3 and all(math.isfinite(r["loss"]) for r in log)
    return out


def test_act_imitates_behavioural_clonings_frames_and_leaves_out_actions_near_a_disengagement(tiny_data):
    frames = train_act.Imitation([str(tiny_data)])
    loaded = load([tiny_data], images=False)
    keep = baselines.bc_keep(loaded)
    assert len(frames) == keep.sum() > 0
    margin_pads = 0
    for i, j in enumerate(frames.frames):
        item = frames[i]
        assert item["action"].shape == (train_act.CHUNK, 2)
        for k in range(train_act.CHUNK):
            in_stretch = j + k < len(loaded) and loaded.stretch[j + k] == loaded.stretch[j]
            if in_stretch:  # a heading change that was driven: imitated unless within 2 m of the disengagement
                assert bool(item["action_is_pad"][k]) == (not keep[j + k])
                assert abs(item["action"][k, 0] - loaded.turn[j + k]) < 1e-6
                margin_pads += not keep[j + k]
            else:
                assert item["action_is_pad"][k]
    assert margin_pads > 0  # random driving's stretches are short: some chunks reach the margin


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
