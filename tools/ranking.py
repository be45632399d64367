"""Does the model rank the planner's candidates as the truth does? An offline probe of what the
planner needs: at states an imperfect driver visits, K candidate sequences drawn as the planner
draws them (land/planner.py, from a fresh plan), each scored by the simulator's ground truth
(SidewalkEnv.outcomes) once and cached; a model is then scored on them in one forward pass.

  within-state AUROC  for states where some candidates fail and some do not, how well the model's
                      cost (sum_h d_hat, eq. 2) separates them, averaged over those states;
  pick fails          how often the candidate the model finds cheapest fails within H, where a
                      candidate safe for the whole horizon was on offer (the planner's regret).

The probe drives the noisy policy (the scripted one plus correlated noise) on training-palette
scenes from --seed (90000 by default: no training run draws them) so that near-edge states are
common. A research diagnostic: the simulator's truth is never used by training or planning.

    python tools/ranking.py runs/alg1_quick/land_round1/model.safetensors
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from land.metrics import auroc
from land.model import load
from land.planner import Planner, PlannerConfig
from land.policies import Noisy
from sim2d import ScriptedPolicy, SidewalkEnv


def probe(states: int, candidates: int, horizon: int, seed: int) -> dict:
    """{images (S, 96, 192, 3), actions (S, K, H), fails (S, K)}: the candidates and their truth."""
    env = SidewalkEnv()
    image, _ = env.reset(seed=seed)
    driver = Noisy(ScriptedPolicy(env), std=0.4, seed=seed)
    sampler = Planner.__new__(Planner)  # only its sampling (no model): the same filtered noise
    sampler.config, sampler.horizon = PlannerConfig(num_samples=candidates), horizon
    sampler.generator = torch.Generator().manual_seed(seed)
    images, actions, fails = [], [], []
    for _ in range(states):
        seqs = sampler.sample(torch.zeros(horizon), sampler.noise()).numpy()
        images.append(image)
        actions.append(seqs)
        fails.append(env.outcomes(seqs)[:, -1])  # disengaged by the end of the horizon
        image = env.step([driver(None)])[0]
    return {"images": np.stack(images), "actions": np.stack(actions).astype(np.float32), "fails": np.stack(fails)}


@torch.no_grad()
def score(checkpoint, data: dict) -> dict:
    """The probe's figures for a checkpoint (a path) or a model."""
    model = load(checkpoint, "land")[0] if isinstance(checkpoint, (str, Path)) else checkpoint
    model.eval()
    images, actions, fails = torch.from_numpy(data["images"]), torch.from_numpy(data["actions"]), data["fails"]
    costs = []
    for s in range(0, len(images), 64):
        h0, c0 = model.initial_state(images[s:s + 64])
        b, k, h = actions[s:s + 64].shape
        h0, c0 = h0.repeat_interleave(k, 0), c0.repeat_interleave(k, 0)
        prob = torch.sigmoid(model.rollout(h0, c0, actions[s:s + 64].reshape(b * k, h)))
        costs.append(prob.sum(1).reshape(b, k).numpy())  # eq. 2 without the goal term
    cost = np.concatenate(costs)
    mixed = fails.any(1) & ~fails.all(1)
    within = [auroc(cost[i], fails[i]) for i in np.flatnonzero(mixed)]
    pick = fails[np.arange(len(cost)), cost.argmin(1)]
    return {"within_state_auroc": float(np.mean(within)), "pick_fails": float(pick[mixed].mean()),
            "pooled_auroc": auroc(cost.ravel(), fails.ravel()), "mixed_states": int(mixed.sum())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoints", nargs="+", help="LaND models trained by train.py")
    p.add_argument("--states", type=int, default=600, help="states visited by the noisy driver")
    p.add_argument("--candidates", type=int, default=64, help="K candidates per state")
    p.add_argument("--seed", type=int, default=90_000, help="first scene of the probe")
    p.add_argument("--cache", default="runs/ranking_probe.npz", help="the probe is built once and kept here")
    args = p.parse_args(argv)
    cache = Path(args.cache)
    horizon = load(args.checkpoints[0], "land")[0].config.horizon
    if cache.exists():
        data = dict(np.load(cache))
    else:
        data = probe(args.states, args.candidates, horizon, args.seed)
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, **data)
    print(f"{len(data['fails'])} states; {data['fails'].mean():.2f} of the candidates fail")
    for checkpoint in args.checkpoints:
        r = score(checkpoint, data)
        print(f"{checkpoint}: within-state AUROC {r['within_state_auroc']:.3f}, pick fails {r['pick_fails']:.3f} "
              f"(of {r['mixed_states']} states with a choice), pooled AUROC {r['pooled_auroc']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
