"""The policies every stage can drive with: the reference points (straight, random, scripted) and the
learned ones (land; bc and kendall come with the baselines). make_policy() is the one registry."""

import numpy as np

from .spec import TURN_LIMIT

REFERENCE = ("straight", "random", "scripted")


class Straight:
    """Always 0: drives straight ahead."""

    def __call__(self, obs) -> float:
        return 0.0


class Random:
    """A uniformly random heading change in [-0.5, 0.5] rad every step."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs) -> float:
        return float(self.rng.uniform(-TURN_LIMIT, TURN_LIMIT))


def make_policy(name: str, robot=None, checkpoint: str | None = None, seed: int = 0, **planner_kwargs):
    """A policy by name. `scripted` reads the simulator's map, so it needs a SimRobot."""
    if name == "straight":
        return Straight()
    if name == "random":
        return Random(seed)
    if name == "scripted":
        env = getattr(robot, "env", None)
        if env is None:
            raise ValueError("the scripted policy reads the simulator's ground-truth map: use it with --sim")
        from sim2d import ScriptedPolicy

        return ScriptedPolicy(env)
    if name == "land":
        from .model import load
        from .planner import Planner, PlannerConfig

        if checkpoint is None:
            raise ValueError("--policy land needs --checkpoint (a model trained by train.py)")
        model, _ = load(checkpoint, "land")
        return Planner(model, PlannerConfig(seed=seed, **planner_kwargs))
    raise ValueError(f"unknown policy '{name}'")
