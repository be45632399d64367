"""The small robot interface that the simulator and the Jackal both offer (lerobot's Robot verbs:
connect, get_observation, send_action, disconnect), so collect.py, plan.py and evaluate.py run
unchanged on either (`--sim` or `--robot PORT`): SimRobot in land/sim.py, Jackal in land/jackal/driver.py,
picked by land/drive.make_robot. This module imports neither."""

from dataclasses import dataclass
from typing import Protocol

import numpy as np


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
