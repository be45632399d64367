"""The registered gymnasium env (sim2d/gym_env.py): check_env, LeRobot's observation shape, a vector env,
and the world underneath unchanged."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from lerobot.envs.utils import preprocess_observation

import sim2d  # noqa: F401  (registers land/Sidewalk-v0)
from land.spec import IMAGE_HEIGHT, IMAGE_WIDTH
from sim2d import ScriptedPolicy, SidewalkEnv

from .conftest import ROOT

SCENE_M = 60.0  # short scenes: a truncation (scene end) comes after about 115 steps


@pytest.mark.parametrize("obs_type", ["pixels", "pixels_agent_pos"])
def test_the_registered_env_passes_gymnasiums_check_env(obs_type):
    env = gym.make("land/Sidewalk-v0", obs_type=obs_type, scene_length=SCENE_M)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    # agent_pos is a map pose, unbounded: gymnasium warns of its infinite bounds and nothing else
    allowed = "infinity" if obs_type == "pixels_agent_pos" else None
    unexpected = [str(w.message) for w in caught if allowed is None or allowed not in str(w.message)]
    assert not unexpected, unexpected


def test_a_fresh_interpreter_finds_the_id_through_the_module_prefix():
    """Without importing sim2d first, as a LeRobot user would write it (the package is installed)."""
    code = ("import gymnasium as gym; e = gym.make('sim2d:land/Sidewalk-v0', scene_length=60); "
            "print(e.reset(seed=1)[0]['pixels'].shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/", timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"({IMAGE_HEIGHT}, {IMAGE_WIDTH}, 3)"
    assert "land" in subprocess.run([sys.executable, "-c", "import land; print(land.__file__)"], cwd="/",
                                    capture_output=True, text=True).stdout  # importable from anywhere
    assert str(ROOT) in subprocess.run([sys.executable, "-c", "import sim2d; print(sim2d.__file__)"], cwd="/",
                                       capture_output=True, text=True).stdout


def test_observations_become_what_a_lerobot_policy_reads():
    env = gym.make("land/Sidewalk-v0", obs_type="pixels_agent_pos", scene_length=SCENE_M)
    obs, _ = env.reset(seed=3)
    batch = preprocess_observation(obs)  # lerobot-eval's own conversion
    assert set(batch) == {"observation.image", "observation.state"}  # the dataset's feature names
    assert batch["observation.image"].shape == (1, 3, IMAGE_HEIGHT, IMAGE_WIDTH)
    assert batch["observation.image"].dtype == torch.float32 and 0 <= batch["observation.image"].min()
    np.testing.assert_allclose(batch["observation.state"][0].numpy(), env.unwrapped.sim.pose, rtol=1e-6)


def test_the_world_underneath_is_sidewalk_env_step_for_step():
    env, sim = gym.make("land/Sidewalk-v0", scene_length=SCENE_M), SidewalkEnv(scene_length=SCENE_M)
    obs, info = env.reset(seed=5)
    image, sim_info = sim.reset(seed=5)
    np.testing.assert_array_equal(obs["pixels"], image)
    scripted, disengaged, truncated = ScriptedPolicy(sim), 0, 0
    for t in range(200):  # along the sidewalk to its end, with a sharp turn now and then
        a = np.array([0.5 if t % 25 == 24 else scripted(None)], np.float32)
        obs, reward, term, trunc, info = env.step(a)
        image, sim_reward, _, sim_trunc, sim_info = sim.step(a)
        np.testing.assert_array_equal(obs["pixels"], image)
        assert (reward, trunc, term) == (sim_reward, sim_trunc, False)  # never terminates by default
        assert info["disengaged"] == sim_info["disengaged"] and np.array_equal(info["pose"], sim_info["pose"])
        assert info["is_success"] == trunc
        disengaged += info["disengaged"]
        truncated += trunc
    assert disengaged > 0 and truncated > 0  # both kinds of step were compared


def test_terminate_on_disengagement_makes_an_episode_one_stretch():
    env = gym.make("land/Sidewalk-v0", terminate_on_disengagement=True, scene_length=SCENE_M)
    env.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.5, 0.5, 1).astype(np.float32))
        assert terminated == info["disengaged"] and (reward == -1.0) == terminated
        if terminated:
            break
    assert terminated
    odometry, pose = info["odometry"], env.unwrapped.sim.pose
    again, info = env.reset()  # no seed: on from where the person put the robot back
    np.testing.assert_array_equal(again["pixels"], obs["pixels"])
    assert info["odometry"] == odometry and np.array_equal(env.unwrapped.sim.pose, pose)
    _, info = env.reset(seed=2)  # a seed: the scene afresh
    assert info["odometry"] == 0.0


def test_a_vector_env_steps_its_sidewalks_side_by_side():
    envs = gym.make_vec("land/Sidewalk-v0", num_envs=2, vectorization_mode="sync", obs_type="pixels_agent_pos",
                        scene_length=SCENE_M)
    obs, info = envs.reset(seed=[10, 11])
    assert obs["pixels"].shape == (2, IMAGE_HEIGHT, IMAGE_WIDTH, 3) and obs["pixels"].dtype == np.uint8
    assert obs["agent_pos"].shape == (2, 3) and list(info["scene_seed"]) == [10, 11]
    assert not np.array_equal(obs["pixels"][0], obs["pixels"][1])
    for _ in range(5):
        obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 1), np.float32))
    assert reward.shape == (2,) and obs["pixels"].shape[0] == 2
    batch = preprocess_observation(obs)
    assert batch["observation.image"].shape == (2, 3, IMAGE_HEIGHT, IMAGE_WIDTH)
    envs.close()


def test_a_wrong_obs_type_is_refused_in_one_line():
    with pytest.raises(ValueError, match="obs_type must be one of pixels, pixels_agent_pos, not 'state'"):
        gym.make("land/Sidewalk-v0", obs_type="state")
