"""Does the model read the actions? Its predicted disengagement for constant turns, on the images of
a safe drive (the scripted policy on the test sidewalks).

For each checkpoint it prints the mean P(disengaged within H) of each constant turn over the images,
which turn the model finds safest on how many of them, and the spread of P over the images. A model
that reads the actions gives a turn of 0.4 rad for 2 m (a 90 deg turn off a 2 m sidewalk) a higher P
than straight ahead, and finds different turns safest on different images.

    python tools/action_sensitivity.py runs/alg1_quick/land_round1/model.safetensors
"""

import argparse
import sys

import numpy as np
import torch

from land.model import load
from sim2d import TEST_SEED_BASE, ScriptedPolicy, SidewalkEnv

TURNS = (-0.4, -0.2, 0.0, 0.2, 0.4)  # rad per 0.5 m step, held for the whole horizon


def safe_drive_images(steps: int, seed: int) -> torch.Tensor:
    env = SidewalkEnv()
    image, _ = env.reset(seed=seed)
    policy, images = ScriptedPolicy(env), []
    for _ in range(steps):
        images.append(image)
        image = env.step([policy()])[0]
    return torch.from_numpy(np.stack(images))


@torch.no_grad()
def sensitivity(checkpoint: str, images: torch.Tensor) -> np.ndarray:
    """P(disengaged), mean over the horizon, of each constant turn: (images, turns)."""
    model, _ = load(checkpoint)
    h0, c0 = model.initial_state(images)
    horizon = model.config.horizon
    return torch.stack([torch.sigmoid(model.rollout(h0, c0, torch.full((len(images), horizon), t))).mean(1)
                        for t in TURNS], 1).numpy()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoints", nargs="+", help="LaND checkpoints (model.safetensors)")
    p.add_argument("--steps", type=int, default=300, help="images: steps of the scripted drive")
    p.add_argument("--seed", type=int, default=TEST_SEED_BASE, help="the scene the drive starts in")
    args = p.parse_args()
    images = safe_drive_images(args.steps, args.seed)
    print(f"{len(images)} images of a safe drive from scene {args.seed}; turns {TURNS} rad per step")
    for checkpoint in args.checkpoints:
        prob = sensitivity(checkpoint, images)
        safest = np.bincount(prob.argmin(1), minlength=len(TURNS))
        print(f"{checkpoint}\n  mean P per turn {np.round(prob.mean(0), 3)}; safest on "
              f"{dict(zip(TURNS, safest.tolist()))} images; spread of P over images {prob.std(0).mean():.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
