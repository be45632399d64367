"""The Jackal as a LeRobot Robot (`--robot.type=land_jackal`): importing this registers its config."""

from .config_land_jackal import LandJackalConfig
from .land_jackal import LandJackal

__all__ = ["LandJackal", "LandJackalConfig"]
