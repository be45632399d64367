"""The policies every stage can drive with: the reference points (straight, random, scripted) and the
learned ones (land; bc and kendall come with the baselines; lerobot, a LeRobot PreTrainedPolicy, in
land/lerobot_policy.py). make_policy() is the one registry."""

from dataclasses import replace

import numpy as np

from .spec import TURN_LIMIT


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


class Noisy:
    """The scripted policy plus temporally correlated noise: a stand-in for an imperfect autonomy
    stack under test, to bootstrap Alg. 1 with data from all along the sidewalk (sim only)."""

    def __init__(self, scripted, std: float = 0.3, correlation: float = 0.8, seed: int = 0):
        self.scripted, self.std, self.rho = scripted, std, correlation
        self.rng, self.noise = np.random.default_rng(seed), 0.0

    def __call__(self, obs) -> float:
        self.noise = self.rho * self.noise + self.std * np.sqrt(1 - self.rho**2) * self.rng.standard_normal()
        return float(np.clip(self.scripted(obs) + self.noise, -TURN_LIMIT, TURN_LIMIT))


HUB = "hub:"  # a checkpoint named hub:USER/NAME is the model.safetensors that tools/hub.py pushed there


def one_line(e: Exception) -> str:
    """An exception from a library (the Hub's, lerobot's) as `Type: first line`, for a one-line error."""
    msg = str(e).strip().splitlines()[0] if str(e).strip() else ""
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def fetch(checkpoint: str) -> str:
    """The local path of a checkpoint: itself, or for hub:REPO_ID the Hub's copy (downloaded, or cached)."""
    if not checkpoint.startswith(HUB):
        return checkpoint
    from huggingface_hub import hf_hub_download

    from .model import CheckpointError

    repo_id = checkpoint[len(HUB):]
    try:
        return hf_hub_download(repo_id, "model.safetensors")
    except Exception as e:  # offline and not cached, no such repo, no permission: one line
        raise CheckpointError(f"cannot download {checkpoint} ({one_line(e)})") from None


def make_policy(name: str, robot=None, checkpoint: str | None = None, seed: int = 0, planner=None):
    """A policy by name. `scripted` reads the simulator's map, so it needs a SimRobot; `land` plans
    with the given PlannerConfig (default: the paper's settings). `seed` seeds every policy's
    randomness, the planner's sampling noise included (it replaces the config's seed). A checkpoint
    may be hub:REPO_ID (fetch())."""
    if name == "straight":
        return Straight()
    if name == "random":
        return Random(seed)
    if name in ("scripted", "noisy"):
        from .sim import scripted_policy  # the one module of land that imports sim2d

        scripted = scripted_policy(robot, name)
        return scripted if name == "scripted" else Noisy(scripted, seed=seed)
    if name == "land":
        from .model import load
        from .planner import Planner, PlannerConfig

        if checkpoint is None:
            raise ValueError("--policy land needs --checkpoint (a model trained by train.py)")
        model, _ = load(fetch(checkpoint), "land")
        return Planner(model, replace(planner or PlannerConfig(), seed=seed))
    if name in ("bc", "kendall"):
        from . import baselines

        if checkpoint is None:
            raise ValueError(f"--policy {name} needs --checkpoint (trained by train.py --method {name})")
        return baselines.POLICIES[name](baselines.load(fetch(checkpoint), name)[0])
    if name == "lerobot":
        from .lerobot_policy import LeRobotPolicy
        from .model import CheckpointError

        if checkpoint is None:
            raise ValueError("--policy lerobot needs a saved LeRobot policy (a directory or a Hub id): "
                             "lerobot=DIR in evaluate.py, --checkpoint DIR in collect.py")
        try:
            return LeRobotPolicy(checkpoint.removeprefix(HUB))  # LeRobot loads Hub ids itself
        except CheckpointError:
            raise
        except Exception as e:  # a missing file, no network for a Hub id, a foreign config: one line
            raise CheckpointError(f"cannot load the LeRobot policy {checkpoint} ({one_line(e)})") from None
    raise ValueError(f"unknown policy '{name}'")
