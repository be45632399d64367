"""Why LaND disengages where it does: the model or the planner? Two drives on the same test sidewalk
with the planner of land/planner.py:

  oracle  every candidate scored by the simulator's ground truth (SidewalkEnv.outcomes) instead of
          the model: the planner's upper bound, with a perfect model of disengagement;
  model   the candidates scored by the checkpoint, as LaND drives. At every step the same candidates
          are also scored by the truth, which gives the model's AUROC on the states LaND itself visits,
          and, for each disengagement, whether H - 1 steps before it (the first plan whose horizon
          reached it) a candidate the truth calls safe for the whole horizon was on offer: then the
          model ranked it wrongly; if not, sampling or the sim is to blame.

The truth costs H simulated steps per candidate, so N is small here (256, not 8192).

    python tools/diagnose.py --checkpoint runs/repro/land_seed0/model.safetensors --km 0.3
"""

import json
import sys
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from land import config, flags
from land.config import nested, option
from land.metrics import auroc, reason_counts
from land.model import load
from land.planner import Planner, PlannerConfig
from land.sim import SimRobot
from land.spec import STEP_M
from sim2d import TEST_SEED_BASE


class Truth:
    """A rollout that scores the candidates by the simulator's ground truth: logits of +-inf, so the
    planner's sigmoid gives d_hat exactly 1 where the monitor would have disengaged by step h, else 0."""

    def __init__(self, env):
        self.env = env

    def __call__(self, h0, c0, actions: torch.Tensor, chunk: int) -> torch.Tensor:
        truth = torch.from_numpy(self.env.outcomes(actions.numpy()))
        return torch.where(truth, torch.inf, -torch.inf)


def drive(planner: Planner, use_truth: bool, steps: int, seed: int, desc: str) -> dict:
    """Drive with the planner's own step (Planner.__call__), its candidates scored by the model or
    (use_truth) by the simulator; every step's candidates are also scored by the truth."""
    robot = SimRobot(seed=seed)
    robot.connect()
    env, obs = robot.env, robot.get_observation()
    if use_truth:
        planner.rollout = Truth(env)
    reasons, scores, labels, safe_on_offer = [], [], [], []
    offered = deque(maxlen=planner.horizon)  # was a truly safe candidate sampled, over the last H steps
    for _ in tqdm(range(steps), desc=desc, unit="step"):
        turn = planner(obs)
        _, _, actions, prob = planner.last
        truth = prob.numpy() > 0.5 if use_truth else env.outcomes(actions.numpy())  # (N, H): disengaged by step h
        if not use_truth:
            scores.append(prob.numpy().ravel())
            labels.append(truth.ravel())
        offered.append(bool((~truth[:, -1]).any()))
        robot.send_action(turn)
        obs = robot.get_observation()
        if obs.disengaged:
            reasons.append(obs.reason)
            safe_on_offer.append(offered[0])  # H - 1 steps before: the first plan whose horizon saw it
            offered.clear()
            planner.reset()
    metres = steps * STEP_M
    out = {"metres": metres, "disengagements": len(reasons), "reasons": reason_counts(reasons),
           "m_per_disengagement": metres / len(reasons) if reasons else None,
           "safe_candidate_on_offer_at_disengagements": float(np.mean(safe_on_offer)) if safe_on_offer else None}
    if scores:
        s, t = np.concatenate(scores), np.concatenate(labels)
        out |= {"on_policy_auroc": auroc(s, t), "on_policy_positive_rate": float(t.mean())}
    return out


@dataclass
class DiagnoseConfig:
    checkpoint: str = option("", "a LaND model trained by train.py", required=True)
    km: float = option(0.3, "engaged distance of each drive", rule=flags.POSITIVE)
    seed: int = option(TEST_SEED_BASE, "first test scene", rule=flags.at_least(0))
    out: str | None = option(None, "write the results as JSON here")
    planner: PlannerConfig = nested(PlannerConfig, "the planner (N small: the truth costs N x H steps)",
                                    default=PlannerConfig(num_samples=256))


def main(argv=None) -> int:
    args = config.parse(DiagnoseConfig, argv, __doc__)
    model, _ = load(args.checkpoint, "land")
    steps = int(round(args.km * 1000 / STEP_M))
    results = {}
    for name, use_truth in (("oracle", True), ("model", False)):
        planner = Planner(model, args.planner)
        results[name] = drive(planner, use_truth, steps, args.seed, name)
    for name, r in results.items():
        each = f"{r['m_per_disengagement']:.1f} m each" if r["m_per_disengagement"] else "none"
        line = f"{name:6s} {r['metres']:.0f} m, {r['disengagements']} disengagements ({each}) {r['reasons']}"
        offer = r["safe_candidate_on_offer_at_disengagements"]
        if offer is not None:
            line += f"; a truly safe plan was on offer H - 1 steps before {100 * offer:.0f}% of them"
        if "on_policy_auroc" in r:
            line += f"; on-policy AUROC {r['on_policy_auroc']:.3f} (positive rate {r['on_policy_positive_rate']:.2f})"
        print(line)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
