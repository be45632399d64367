"""sim2d: a pymunk top-down sidewalk world with a simulated safety monitor (paper III-A, Fig. 4)."""

from gymnasium.envs.registration import register

from .env import SidewalkEnv
from .scene import TEST_SEED_BASE, generate
from .scripted import ScriptedPolicy

# gymnasium 1.x reads no plugin entry points: importing sim2d registers the id (as gym_pusht does).
register(id="land/Sidewalk-v0", entry_point="sim2d.gym_env:SidewalkPixels")

__all__ = ["SidewalkEnv", "ScriptedPolicy", "generate", "TEST_SEED_BASE"]
