"""Knowing when it does not know (the paper's first item of future work): an ensemble of K
disengagement models (train.py run K times with different seeds), a planner that can penalise their
disagreement, and a robot that stops and asks the person when its chosen plan is too uncertain.

    d_hat      the members' mean P(disengaged by t+h), in eq. 2's place
    spread     their standard deviation per step; PlannerConfig.disagreement weights it in the cost
    u_t        the chosen plan's uncertainty: the spread of P(disengaged within H) for the executed
               mean sequence (the members' last step: labels stay 1 after a disengagement)
    ask        when u_t exceeds a threshold the robot asks: the person drives the next takeover_m
               and autonomy re-engages; each is a request, never a disengagement

Calibration: reliability() and ece() of predicted probabilities against what happened.
"""

import numpy as np
import torch

from .data import Frames
from .model import DisengagementModel, load
from .planner import Planner, PlannerConfig
from .rollout import FastRollout
from .spec import STEP_M
from .windows import Windows


def load_members(paths) -> list[DisengagementModel]:
    """The ensemble's models, one LaND checkpoint each (CheckpointError in one line if one is bad)."""
    members = [load(p, "land")[0] for p in paths]
    if len({m.config.horizon for m in members}) != 1:
        raise ValueError("the ensemble's members must share one horizon H")
    return members


class EnsemblePlanner(Planner):
    """The planner of land/planner.py on K models: the same sampling, update and MPC loop; the cost
    sees the members' mean and, weighted by config.disagreement, their spread."""

    def __init__(self, members: list[DisengagementModel], config: PlannerConfig = PlannerConfig()):
        super().__init__(members[0], config)  # member 0's fused-kernel choice serves all (same sizes)
        self.members = [m.eval() for m in members]
        stages = self.choice["fused"] if config.fused else ()
        self.rollouts = [self.rollout] + [FastRollout(m, stages) for m in members[1:]]
        self.uncertainty = self.plan_prob = float("nan")

    def predict(self, states: list, actions: torch.Tensor) -> torch.Tensor:
        """Every member's P(disengaged by t+h) for N sequences from its (h0, c0): (K, N, H)."""
        return torch.stack([torch.sigmoid(rollout(h0, c0, actions, self.config.chunk))
                            for rollout, (h0, c0) in zip(self.rollouts, states)])

    @torch.inference_mode()
    def __call__(self, obs) -> float:
        image = torch.from_numpy(np.ascontiguousarray(obs.image))[None]
        states = [m.initial_state(image) for m in self.members]  # each image encoded once per member
        actions = self.sample(self.mean, self.noise())
        probs = self.predict(states, actions)
        prob, spread = probs.mean(0), probs.std(0, correction=0)
        self.mean = self.update(actions, self.cost(prob, actions, spread))
        plan = self.predict(states, self.mean[None])[:, 0, -1]  # each member's P(disengaged within H)
        self.uncertainty, self.plan_prob = float(plan.std(correction=0)), float(plan.mean())
        self.last = (*states[0], actions, prob)
        return float(self.mean[0])


class StopAndAsk:
    """A policy that drives with `planner` and, when the chosen plan's uncertainty (planner's
    `score`: uncertainty, or plan_prob for a single model's own P) exceeds `threshold`, asks: the
    person (`person`, a policy) drives the next `takeover_m` metres. Counts the requests, the
    person's metres and the disengagements during the person's driving; logs every autonomous step's
    uncertainty, plan P and whether its action ended in a disengagement."""

    def __init__(self, planner, person, threshold: float, takeover_m: float = 2.0, score: str = "uncertainty"):
        self.planner, self.person, self.threshold, self.score = planner, person, threshold, score
        self.takeover_steps = max(1, round(takeover_m / STEP_M))
        self.requests, self.person_m, self.person_failures = 0, 0.0, 0
        self.log = {"uncertainty": [], "plan_prob": [], "failed": []}  # per autonomous step
        self.left, self.last_was_person = 0, False

    def reset(self) -> None:
        self.planner.reset()
        self.left = 0

    def __call__(self, obs) -> float:
        if obs.disengaged:  # the last step's action failed: whose was it?
            if self.last_was_person:
                self.person_failures += 1
            elif self.log["failed"]:
                self.log["failed"][-1] = True
        if self.left == 0:
            turn = self.planner(obs)
            value = getattr(self.planner, self.score)
            if not value > self.threshold:
                for key, v in (("uncertainty", self.planner.uncertainty), ("plan_prob", self.planner.plan_prob),
                               ("failed", False)):
                    self.log[key].append(v)
                self.last_was_person = False
                return turn
            self.requests += 1
            self.left = self.takeover_steps
            self.planner.reset()  # the person's driving makes the warm start stale
        self.left -= 1
        self.person_m += STEP_M
        self.last_was_person = True
        return float(self.person(obs))


def asks_offline(score: np.ndarray, failed: np.ndarray, threshold: float, takeover_steps: int) -> tuple[int, int]:
    """(requests, disengagements avoided) had the robot asked above `threshold` on a logged drive
    without asking: score[t] for step t, failed[t] if step t's action ended in a disengagement. A
    request at t hands steps t .. t + takeover_steps - 1 to the person, whose driving is taken to
    avoid a failure in them. An upper bound: in the closed-loop study the person, handed the robot
    late (at the edge already), failed 1-21 times per drive (docs/beyond_the_paper.md)."""
    requests = avoided = 0
    t, n = 0, len(score)
    while t < n:
        if score[t] > threshold:
            requests += 1
            avoided += int(failed[t: t + takeover_steps].any())
            t += takeover_steps
        else:
            t += 1
    return requests, avoided


@torch.no_grad()
def window_predictions(models: list[DisengagementModel], frames: Frames, batch: int = 256):
    """Each model's P(disengaged within H) on every window of `frames`, and what happened:
    (probabilities (K, W), labels (W,)). Windows are train.py's: one that reaches past a disengagement
    has the rest of its actions drawn from the data's (its labels stay 1, land/windows.py)."""
    w = Windows.of(frames, models[0].config.horizon)
    idx, actions, labels = w.build(frames, w.starts, np.random.default_rng(123), frames.turn)
    actions = torch.from_numpy(actions)
    probs = [torch.cat([torch.sigmoid(m(torch.from_numpy(frames.image[idx[s:s + batch]]), actions[s:s + batch]))[:, -1]
                        for s in range(0, len(idx), batch)]).numpy() for m in models]
    return np.stack(probs), labels[:, -1].astype(float)


def reliability(prob: np.ndarray, label: np.ndarray, bins: int = 10) -> dict:
    """Equal-width bins of predicted probability: their mean prediction, observed frequency and count."""
    prob, label = np.asarray(prob, float).ravel(), np.asarray(label, float).ravel()
    which = np.minimum((prob * bins).astype(int), bins - 1)
    count = np.bincount(which, minlength=bins)
    mean_p = np.bincount(which, prob, bins) / np.maximum(count, 1)
    freq = np.bincount(which, label, bins) / np.maximum(count, 1)
    return {"mean_prediction": mean_p, "frequency": freq, "count": count}


def ece(prob: np.ndarray, label: np.ndarray, bins: int = 10) -> float:
    """Expected calibration error: the count-weighted mean |frequency - mean prediction| over the bins."""
    r = reliability(prob, label, bins)
    return float((r["count"] * np.abs(r["frequency"] - r["mean_prediction"])).sum() / max(r["count"].sum(), 1))
