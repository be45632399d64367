"""The simulator behind land's interfaces: the one module of land that imports sim2d.

SimRobot is the robot interface (land/robot.py) over sim2d's SidewalkEnv, SimCamera the camera
interface (land/jackal/camera.py) rendering the sim at the Jackal's odometry pose, scripted_policy the
map-reading reference policy. Everything else in land imports this module lazily, where the sim is
asked for, so sim2d (which imports land.spec alone) is never loaded for the real robot.
"""

from dataclasses import dataclass

import numpy as np

import sim2d
from sim2d.render import CAMERA_FORWARD, world_to_top_down

from .config import option
from .robot import Observation
from .spec import REASON_NONE


class SimRobot:
    """The simulator behind the robot interface: one send_action is one 0.5 m step."""

    def __init__(self, seed: int = 0, scene_length: float | None = None):
        self.env = sim2d.SidewalkEnv() if scene_length is None else sim2d.SidewalkEnv(scene_length=scene_length)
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
        points = np.asarray(points)
        return self.env.camera.project(points[points[:, 0] > CAMERA_FORWARD + 0.05])

    def project_to_top_down(self, points: np.ndarray, pose) -> np.ndarray:
        x, y, yaw = pose
        c, s = np.cos(yaw), np.sin(yaw)
        world = np.asarray(points) @ np.array([[c, s], [-s, c]]) + np.array([x, y])
        return world_to_top_down(*self.env.pose[:2])(world)


class SimCamera:
    """The simulator's camera at the robot's odometry pose, odometry's origin put at the sidewalk's start."""

    def __init__(self, seed: int = 0):
        env = sim2d.SidewalkEnv()
        env.reset(seed=seed)
        self.camera, self.start = env.camera, env.pose

    def read(self, pose) -> np.ndarray:
        x0, y0, yaw0 = self.start
        x, y, yaw = pose
        c, s = np.cos(yaw0), np.sin(yaw0)
        return self.camera.render(x0 + c * x - s * y, y0 + s * x + c * y, yaw0 + yaw)

    def close(self) -> None:
        pass


def scripted_policy(robot, name: str = "scripted") -> sim2d.ScriptedPolicy:
    """Pure pursuit on the simulator's ground-truth map of a SimRobot (sim2d/scripted.py)."""
    env = getattr(robot, "env", None)
    if env is None:
        raise ValueError(f"the {name} policy reads the simulator's ground-truth map: use it with --sim")
    return sim2d.ScriptedPolicy(env)


@dataclass
class SimConfig:
    """the simulator (sim2d/)"""
    scene_length: float | None = option(None, f"metres per sim scene (default {sim2d.scene.SCENE_LENGTH:g}: "
                                              "sim2d/scene.py)", rule=(lambda v: v >= 50, "at least 50 m"),
                                        metavar="M")
