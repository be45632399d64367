"""The small robot interface that the simulator and the Jackal both offer (lerobot's Robot verbs:
connect, get_observation, send_action, disconnect), so collect.py, plan.py and evaluate.py run
unchanged on either (`--sim` or `--robot PORT`)."""

import argparse
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .spec import REASON_NONE


@dataclass
class Observation:
    image: np.ndarray  # (96, 192, 3) uint8, what the model sees
    engaged: bool  # autonomy is engaged; while False the person drives and nothing is sent
    disengaged: bool  # the monitor disengaged since the previous observation: the last action failed
    reason: int  # land.spec.REASON_*; REASON_HUMAN where only a person knows why
    pose: np.ndarray  # (x, y, yaw): sim pose or odometry
    odometry: float  # metres driven in total
    new_stretch: bool = False  # a fresh stretch of engaged autonomy starts here
    scene_seed: int = -1  # the sim scene, -1 on the robot


class Robot(Protocol):
    def connect(self) -> None: ...

    def get_observation(self) -> Observation: ...

    def send_action(self, heading_change: float) -> None:
        """Drive the next 0.5 m changing heading by `heading_change` rad (in [-0.5, 0.5])."""

    def disconnect(self) -> None: ...


class SimRobot:
    """The simulator behind the robot interface: one send_action is one 0.5 m step."""

    def __init__(self, seed: int = 0, scene_length: float | None = None):
        from sim2d import SidewalkEnv

        self.env = SidewalkEnv() if scene_length is None else SidewalkEnv(scene_length=scene_length)
        self.seed = seed
        self._obs: Observation | None = None

    def connect(self) -> None:
        image, info = self.env.reset(seed=self.seed)
        self._obs = self._observation(image, info, False, True)

    def get_observation(self) -> Observation:
        return self._obs

    def send_action(self, heading_change: float) -> None:
        # At the end of a scene (truncated) the env chains on into the next one: the robot stays
        # engaged, so that is no new stretch; drive() sees the new scene_seed and ends the episode.
        image, _, _, _, info = self.env.step([heading_change])
        self._obs = self._observation(image, info, info["disengaged"], info["disengaged"])

    def _observation(self, image, info, disengaged: bool, new_stretch: bool) -> Observation:
        return Observation(
            image=image,
            engaged=True,  # the simulated monitor resets and re-engages at once
            disengaged=disengaged,
            reason=info["reason"] if disengaged else REASON_NONE,
            pose=self.env.pose,  # after a disengagement: where the person put the robot back
            odometry=info["odometry"],
            new_stretch=new_stretch,
            scene_seed=self.env.scene.seed,
        )

    def disconnect(self) -> None:
        self._obs = None

    # for the viewers (Fig. 8): the top-down view and where robot-frame ground points appear
    def top_down(self) -> np.ndarray:
        return self.env.render()

    def project_to_camera(self, points: np.ndarray) -> np.ndarray:
        """Camera pixels of robot-frame ground points; those not in front of the camera are left out."""
        from sim2d.render import CAMERA_FORWARD

        points = np.asarray(points)
        return self.env.camera.project(points[points[:, 0] > CAMERA_FORWARD + 0.05])

    def project_to_top_down(self, points: np.ndarray, pose) -> np.ndarray:
        from sim2d.render import world_to_top_down

        x, y, yaw = pose
        c, s = np.cos(yaw), np.sin(yaw)
        world = np.asarray(points) @ np.array([[c, s], [-s, c]]) + np.array([x, y])
        return world_to_top_down(*self.env.pose[:2])(world)


def _scene_length(text: str) -> float:
    value = float(text)
    if not value >= 50:  # also refuses nan
        raise argparse.ArgumentTypeError("must be at least 50 m")
    return value


def add_sim_arguments(parser) -> None:
    """The simulator's options, for every script that can drive it."""
    parser.add_argument("--scene-length", type=_scene_length, metavar="M",
                        help="metres per sim scene (default 250: sim2d/scene.py)")


def make_robot(sim: bool, port: str | None = None, seed: int = 0, scene_length: float | None = None,
               **jackal_kwargs) -> Robot:
    """The simulator (`--sim`) or the Jackal behind the serial shim (`--robot PORT`); the Jackal's
    options (camera, speed, calibration: land/jackal.py) are ignored in the sim."""
    if sim:
        return SimRobot(seed=seed, scene_length=scene_length)
    from .jackal import Jackal  # the serial shim (docs/protocol.md)

    return Jackal(port, **jackal_kwargs)
