"""The Jackal as a LeRobot Robot (`--robot.type=land_jackal`) and the sidewalk simulator as a LeRobot env
(`--env.type=land_sidewalk`): importing this registers both configs."""

from .config_land_jackal import LandJackalConfig
from .config_land_sidewalk import LandSidewalkEnv
from .land_jackal import LandJackal

__all__ = ["LandJackal", "LandJackalConfig", "LandSidewalkEnv"]
