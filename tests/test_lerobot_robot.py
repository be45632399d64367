"""The Jackal as a LeRobot Robot (plugins/lerobot_robot_land_jackal) against the emulated robot over a real
pseudo-terminal: registered where lerobot's scripts look, connect / get_observation / send_action /
disconnect, and lerobot-record driving it with a policy."""

import json
import os
import subprocess
import sys
import time

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from land.spec import IMAGE_HEIGHT, IMAGE_WIDTH, STEP_M
from tools.jackal_emulator import JackalEmulator

SPEED = 2.0  # m/s, as in tests/test_robot.py


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    path = tmp_path_factory.mktemp("camera") / "frame.png"
    y, x = np.mgrid[0:480, 0:640]
    cv2.imwrite(str(path), np.dstack([x % 256, y % 256, (x + y) % 256]).astype(np.uint8))
    return str(path)


def wait_until(condition, timeout_s=2.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_lerobot_teleoperate_finds_the_robot_and_parses_its_options(tmp_path):
    """What lerobot-teleoperate does first: import the plugins, parse --robot.type (lerobot-record: below)."""
    import draccus
    from lerobot.robots.utils import make_robot_from_config
    from lerobot.scripts.lerobot_teleoperate import TeleoperateConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # by the distribution's name, as the scripts' main() does
    cfg = draccus.parse(TeleoperateConfig, args=["--robot.type=land_jackal", "--robot.port=/dev/ttyUSB7",
                                                 "--robot.speed=1.5", f"--robot.calibration_dir={tmp_path}",
                                                 "--teleop.type=keyboard_rover"])
    assert type(cfg.robot).__name__ == "LandJackalConfig" and cfg.robot.type == "land_jackal"
    assert (cfg.robot.port, cfg.robot.speed, cfg.robot.camera) == ("/dev/ttyUSB7", 1.5, "0")
    robot = make_robot_from_config(cfg.robot)  # lerobot's factory finds the class by the config's name
    assert type(robot).__name__ == "LandJackal" and not robot.is_connected


def make_robot(port, camera, tmp_path, **kwargs):
    from lerobot_robot_land_jackal import LandJackal, LandJackalConfig

    return LandJackal(LandJackalConfig(port=port, camera=camera, speed=SPEED, calibration_dir=tmp_path, **kwargs))


def test_connect_observe_act_disconnect_on_the_emulated_jackal(still, tmp_path):
    from lerobot.utils.errors import DeviceNotConnectedError

    emulator = JackalEmulator()
    robot = make_robot(emulator.port, still, tmp_path)
    with pytest.raises(DeviceNotConnectedError):
        robot.get_observation()
    with emulator:
        robot.connect()
        obs = robot.get_observation()
        assert set(obs) == set(robot.observation_features)
        assert obs["front"].shape == (IMAGE_HEIGHT, IMAGE_WIDTH, 3) and obs["front"].dtype == np.uint8
        assert obs["engaged"] == 1.0 and obs["disengaged"] == 0.0
        for _ in range(10):
            sent = robot.send_action({"heading_change": 0.25, "speed": 0.3})
            robot.get_observation()
        assert sent == {"heading_change": 0.25, "speed": SPEED}  # the speed the robot drives, not the one asked
        assert emulator.speed == SPEED and np.isclose(emulator.yaw_rate, 0.25 * SPEED / STEP_M)
        robot.send_action({"linear.vel": 1.0, "angular.vel": -1.0})  # keyboard_rover's action: a full right turn
        wait_until(lambda: np.isclose(emulator.yaw_rate, -0.5 * SPEED / STEP_M))
        assert robot.send_action({"heading_change": 3.0})["heading_change"] == 0.5  # clamped, as sent
        with pytest.raises(ValueError, match="non-finite"):
            robot.send_action({"heading_change": float("nan")})
        odometry = robot.get_observation()["odometry"]
        assert odometry > 0
        emulator.flip()  # the person takes over
        wait_until(lambda: robot.get_observation()["disengaged"] == 1.0)
        commands = emulator.side.commands
        for _ in range(5):
            robot.send_action({"heading_change": 0.0})  # nothing goes out while the person drives
            assert robot.get_observation()["engaged"] == 0.0
        assert emulator.side.commands == commands
        robot.disconnect()
        robot.disconnect()  # safe twice: a stop never fails
        wait_until(lambda: emulator.speed == 0.0)
        assert not robot.is_connected


def tiny_policy(out):
    """An untrained ACT that reads this robot's camera as lerobot-record names it, with small dims (offline)."""
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    image = PolicyFeature(FeatureType.VISUAL, (3, IMAGE_HEIGHT, IMAGE_WIDTH))
    config = ACTConfig(input_features={"observation.images.front": image},
                       output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
                       chunk_size=4, n_action_steps=4, dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1,
                       n_decoder_layers=1, use_vae=False, pretrained_backbone_weights=None, device="cpu")
    stats = {"observation.images.front": {"mean": torch.full((3, 1, 1), 0.5), "std": torch.full((3, 1, 1), 0.25)},
             "action": {"mean": torch.tensor([0.0, SPEED]), "std": torch.tensor([0.3, 1.0])}}
    torch.manual_seed(0)
    for part in (ACTPolicy(config), *make_pre_post_processors(config, dataset_stats=stats)):
        part.save_pretrained(out)
    return out


def test_lerobot_record_drives_the_emulated_jackal_with_a_policy(still, tmp_path):
    policy, data = tiny_policy(tmp_path / "policy"), tmp_path / "eval_jackal"
    emulator = JackalEmulator()
    command = ["lerobot-record", "--robot.type=land_jackal", f"--robot.port={emulator.port}", f"--robot.camera={still}",
               f"--robot.speed={SPEED}", f"--robot.calibration_dir={tmp_path / 'calibration'}",
               f"--policy.path={policy}", "--policy.device=cpu", "--dataset.repo_id=local/eval_jackal",
               f"--dataset.root={data}", "--dataset.single_task=Drive along the sidewalk.", "--dataset.fps=10",
               "--dataset.num_episodes=1", "--dataset.episode_time_s=2", "--dataset.reset_time_s=0",
               "--dataset.push_to_hub=false", "--play_sounds=false"]
    with emulator:
        done = subprocess.run([os.path.join(os.path.dirname(sys.executable), command[0]), *command[1:]], cwd=tmp_path,
                              capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, done.stderr[-3000:]
        assert emulator.odometry > 0.5  # the policy drove it
        wait_until(lambda: emulator.speed == 0.0)  # and it was stopped at the end
    info = json.loads((data / "meta" / "info.json").read_text())
    assert info["robot_type"] == "land_jackal" and info["total_episodes"] == 1
    assert info["features"]["observation.state"]["names"] == ["x", "y", "yaw", "odometry", "engaged", "disengaged"]
    assert info["features"]["action"]["names"] == ["heading_change", "speed"]
    assert info["features"]["observation.images.front"]["shape"] == [IMAGE_HEIGHT, IMAGE_WIDTH, 3]
    table = pq.read_table(next((data / "data").rglob("*.parquet")))
    action, state = np.stack(table.column("action").to_numpy()), np.stack(table.column("observation.state").to_numpy())
    assert len(action) == info["total_frames"] > 3
    assert np.isfinite(action).all()  # (lerobot-record keeps the policy's action as asked, before send_action)
    assert state[-1, 3] > state[0, 3]  # the odometry in the recorded state went up
