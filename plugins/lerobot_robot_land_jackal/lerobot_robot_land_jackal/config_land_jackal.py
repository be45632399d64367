"""--robot.type=land_jackal: the options of land/jackal/driver.py's driver (collect.py's --robot PORT, --camera,
--calibration, --speed), as a registered RobotConfig."""

from dataclasses import dataclass

from lerobot.robots.config import RobotConfig

from land.jackal.protocol import STALL_TIMEOUT_S
from land.spec import SPEED_MPS


@RobotConfig.register_subclass("land_jackal")
@dataclass
class LandJackalConfig(RobotConfig):
    # The serial port of the robot side of the shim (docs/protocol.md), e.g. /dev/ttyUSB0.
    port: str
    # The front camera: a device index or path, a video or image file, or 'sim' (dry runs with the emulator).
    camera: str = "0"
    # Fisheye intrinsics of the camera (a JSON of land/jackal/camera.py's Fisheye fields); default: the authors'.
    calibration: str | None = None
    # Forward speed in m/s while autonomy is engaged (the Jackal's top speed is 2).
    speed: float = SPEED_MPS
    # Seconds without a state from the robot before the link counts as stalled.
    stall_timeout_s: float = STALL_TIMEOUT_S
