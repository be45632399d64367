"""sim2d: a pymunk top-down sidewalk world with a simulated safety monitor (paper III-A, Fig. 4)."""

from .env import SidewalkEnv
from .scene import TEST_SEED_BASE, generate
from .scripted import ScriptedPolicy

__all__ = ["SidewalkEnv", "ScriptedPolicy", "generate", "TEST_SEED_BASE"]
