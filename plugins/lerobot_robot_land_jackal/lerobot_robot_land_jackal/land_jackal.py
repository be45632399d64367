"""The Jackal behind the serial shim (land/jackal/driver.py, unchanged) as a LeRobot Robot, for lerobot-teleoperate,
lerobot-record and lerobot-replay:

    lerobot-record --robot.type=land_jackal --robot.port=/dev/ttyUSB0 --policy.path=DIR ...

Observation: the 96x192 front image as "front" (-> observation.images.front), and the odometry pose
x, y, yaw, the odometry, and whether autonomy is engaged and whether the person just disengaged it
(1.0 / 0.0), as floats (-> observation.state). Action: the heading change over the next 0.5 m, and the
forward speed, as in our datasets' `action`. The driver drives at its configured speed, so
send_action() returns that speed (what the robot does); keyboard_rover's angular.vel in [-1, 1] is
taken as a heading change of that many times 0.5 rad. As in collect.py, nothing goes out while the
person drives (autonomy disengaged); the robot's watchdog stops it when commands stop, and
disconnect() sends a stop.

Run lerobot's loops at 4 Hz or more (--fps, --dataset.fps; their defaults are 30 and 60): the robot
holds still after 0.3 s without a command (land/jackal/protocol.py WATCHDOG_S), so at our datasets' 2 fps it
would stop between commands. lerobot-record names the camera observation.images.front, and lerobot
0.4.4 checks a policy's features before its --dataset.rename_map applies, so a policy trained on our
datasets (observation.image) drives the robot through collect.py --robot PORT --policy lerobot
instead, which also records the disengagements.
"""

from lerobot.robots.robot import Robot
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from land.jackal.camera import Fisheye
from land.jackal.driver import Jackal
from land.spec import IMAGE_HEIGHT, IMAGE_WIDTH, TURN_LIMIT

from .config_land_jackal import LandJackalConfig

STATE = ("x", "y", "yaw", "odometry", "engaged", "disengaged")
ROVER_TURN = "angular.vel"  # the keyboard_rover teleoperator's action


class LandJackal(Robot):
    config_class = LandJackalConfig
    name = "land_jackal"

    def __init__(self, config: LandJackalConfig):
        super().__init__(config)
        self.config = config
        fisheye = Fisheye.from_json(config.calibration) if config.calibration else None
        self.jackal = Jackal(config.port, camera=config.camera, speed=config.speed, fisheye=fisheye,
                             stall_timeout_s=config.stall_timeout_s)
        self.cameras = {"front": config.camera}  # lerobot-record counts them; the driver opens it

    @property
    def observation_features(self) -> dict:
        return {"front": (IMAGE_HEIGHT, IMAGE_WIDTH, 3)} | dict.fromkeys(STATE, float)

    @property
    def action_features(self) -> dict:
        return {"heading_change": float, "speed": float}

    @property
    def is_connected(self) -> bool:
        return self.jackal.is_connected

    @property
    def is_calibrated(self) -> bool:
        return True  # nothing to calibrate at run time: the camera's fisheye model comes from --robot.calibration

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def connect(self, calibrate: bool = True) -> None:
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        self.jackal.connect()  # a ConnectionError in one line: wrong port, no handshake, another protocol

    def get_observation(self) -> dict:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        obs = self.jackal.get_observation()
        x, y, yaw = (float(v) for v in obs.pose)
        return {"front": obs.image, "x": x, "y": y, "yaw": yaw, "odometry": float(obs.odometry),
                "engaged": float(obs.engaged), "disengaged": float(obs.disengaged)}

    def send_action(self, action: dict) -> dict:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        turn = float(action["heading_change"]) if "heading_change" in action else TURN_LIMIT * float(action[ROVER_TURN])
        self.jackal.send_action(turn)  # refuses a non-finite turn, clamps it, sends nothing while disengaged
        return {"heading_change": min(max(turn, -TURN_LIMIT), TURN_LIMIT), "speed": self.jackal.speed}

    def disconnect(self) -> None:
        self.jackal.disconnect()  # stops the robot; safe twice (unlike lerobot's robots: a stop must never fail)
