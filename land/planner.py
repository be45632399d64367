"""Planning and control (paper III-C, eqs. 2-3): the zeroth-order optimiser of Nagabandi et al. 2019
(PDDM), as in the original code (reference.md), with one iteration per control step.

    shift     m_shift[h] = m[min(h + 1, H - 1)]                          (warm start)
    noise     eps ~ N(0, (sigma * (upper - lower) / 2)^2)
    filter    a_0 = beta * (m[0] + eps_0) + (1 - beta) * m[0]
              a_h = beta * (m_shift[h] + eps_h) + (1 - beta) * a_{h-1},   clipped to the limits
    cost      C = sum_h d_hat_{t+h} + alpha * ||a_{t+h} - g||^2              (eq. 2)
    update    p_i = exp(gamma * (-C_i - max(-C))) / Z,   m_new = sum_i p_i a_i
    execute   m_new[0] (MPC), keep m_new as the next warm start

The image is encoded once per step and the LSTM state is broadcast over the N samples; the rollout
(land/rollout.py) runs in chunks that fit the CPU's cache, its action embedding, cell and head in fused
C kernels where a compiler can build them and they are faster on this machine, or all of it, gate
matmuls included, in one kernel call (the same weights and, to float rounding, the same numbers as
model.rollout). Which stages the kernels take is measured once per CPU, build and size (`choose`) and
kept beside the build, so that later runs only read it.
"""

from dataclasses import dataclass

import numpy as np
import torch

from . import flags
from .config import option
from .model import DisengagementModel
from .rollout import FastRollout, choose
from .spec import STEP_M, TURN_LIMIT


@dataclass
class PlannerConfig:
    """the LaND planner (land/planner.py)"""
    num_samples: int = option(8192, "N, sampled action sequences", rule=flags.at_least(1))
    sigma: float = option(1.0, "noise scale, in half action ranges", rule=flags.NON_NEGATIVE)
    beta: float = option(0.5, "noise filter coefficient", rule=flags.between(0, 1))
    gamma: float = option(50.0, "reward-weighting temperature", rule=flags.NON_NEGATIVE)
    alpha: float = option(0.0, "weight of the goal-heading term of eq. 2 (0: no junctions to choose at)",
                          rule=flags.NON_NEGATIVE)
    goal: float = option(0.0, "goal heading change g (rad)", rule=flags.FINITE)
    code_cost: bool = option(False, "the original code's cost: 0.5^h weights (sum H), + 0.05 a^2, mean over the "
                                    "horizon")
    disagreement: float = 0.0  # weight of an ensemble's spread in the cost (land/ensemble.py; 0: the paper's)
    chunk: int = 2048  # samples per rollout chunk (cache-sized)
    fused: bool = option(True, "run the rollout in PyTorch ops only, not the fused C kernels of land/kernels.py "
                               "(by default they take the stages where they measure faster here)",
                         flag="--no-fused-kernels")
    seed: int = 0  # the sampling noise's; each script gives its own --seed


class Planner:
    """The LaND policy: plan(image) -> heading change for the next 0.5 m."""

    def __init__(self, model: DisengagementModel, config: PlannerConfig = PlannerConfig()):
        self.model, self.config = model.eval(), config
        self.horizon = model.config.horizon
        # The kernels' stages where they measured faster here (`choose`); --no-fused-kernels: none.
        self.choice = choose(model, config.num_samples, config.chunk) if config.fused else None
        self.rollout = FastRollout(model, self.choice["fused"] if config.fused else ())
        self.generator = torch.Generator().manual_seed(config.seed)
        h = np.arange(self.horizon)
        weights = 0.5**h * self.horizon / (0.5**h).sum() if config.code_cost else np.ones(self.horizon)
        self.weights = torch.tensor(weights, dtype=torch.float32)
        self.reset()

    def reset(self) -> None:
        """A fresh stretch: forget the warm start."""
        self.mean = torch.zeros(self.horizon)
        self.last = None  # (actions, probabilities, best index) of the last step, for the viewers

    def noise(self) -> torch.Tensor:
        """eps ~ N(0, (sigma * (upper - lower) / 2)^2), shape (N, H)."""
        std = self.config.sigma * TURN_LIMIT  # (upper - lower) / 2 = TURN_LIMIT
        return torch.randn(self.config.num_samples, self.horizon, generator=self.generator) * std

    def sample(self, mean: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Filtered action sequences around the warm-started mean (N, H), as the original code."""
        beta = self.config.beta
        shifted = torch.cat([mean[1:], mean[-1:]])
        actions = torch.empty_like(eps)
        actions[:, 0] = beta * (mean[0] + eps[:, 0]) + (1 - beta) * mean[0]
        for h in range(1, eps.shape[1]):
            actions[:, h] = beta * (shifted[h] + eps[:, h]) + (1 - beta) * actions[:, h - 1]
        return actions.clamp_(-TURN_LIMIT, TURN_LIMIT)

    def cost(self, prob: torch.Tensor, actions: torch.Tensor, spread: torch.Tensor | None = None) -> torch.Tensor:
        cfg = self.config
        per_step = self.weights * prob + cfg.alpha * (actions - cfg.goal) ** 2  # eq. 2
        if spread is not None and cfg.disagreement:  # an ensemble's std of d_hat per step: avoid what it doubts
            per_step = per_step + cfg.disagreement * spread
        if cfg.code_cost:
            return (per_step + 0.05 * actions**2).mean(1)
        return per_step.sum(1)

    def update(self, actions: torch.Tensor, cost: torch.Tensor) -> torch.Tensor:
        """The reward-weighted mean of the samples (softmax of -gamma * cost)."""
        score = -cost
        p = torch.exp(self.config.gamma * (score - score.max()))
        p /= p.sum()
        return (p[:, None] * actions).sum(0)

    @torch.inference_mode()
    def __call__(self, obs) -> float:
        image = torch.from_numpy(np.ascontiguousarray(obs.image))[None]
        h0, c0 = self.model.initial_state(image)  # the image is encoded once per step
        actions = self.sample(self.mean, self.noise())
        prob = torch.sigmoid(self.rollout(h0, c0, actions, self.config.chunk))
        cost = self.cost(prob, actions)
        self.mean = self.update(actions, cost)
        self.last = (h0, c0, actions, prob)
        return float(self.mean[0])

    @torch.inference_mode()
    def candidate_paths(self, count: int = 64) -> tuple[np.ndarray, np.ndarray] | None:
        """Fig. 8: a subsample of the last step's candidates as robot-frame paths (K, H+1, 2) with
        their mean predicted probability of disengagement; row 0 is the executed plan (the new mean).
        Watching must not change the drive: the subsample is every k-th candidate (they are i.i.d., so
        that is as fair as a random pick), and nothing here draws from the planner's generator."""
        if self.last is None:
            return None
        h0, c0, actions, prob = self.last
        pick = torch.linspace(0, len(actions) - 1, min(count - 1, len(actions))).long()
        executed = torch.sigmoid(self.rollout(h0, c0, self.mean[None], 1)).mean(1)
        seqs = torch.cat([self.mean[None], actions[pick]]).numpy()
        probs = torch.cat([executed, prob[pick].mean(1)]).numpy()
        return paths_of(seqs), probs


def paths_of(actions: np.ndarray) -> np.ndarray:
    """Heading-change sequences (K, H) -> robot-frame positions (K, H+1, 2) with the original path
    model: yaw += turn; pos += 0.5 * (cos yaw, sin yaw)."""
    yaw = np.cumsum(actions, axis=1)
    steps = STEP_M * np.stack([np.cos(yaw), np.sin(yaw)], -1)
    return np.concatenate([np.zeros((len(actions), 1, 2)), np.cumsum(steps, axis=1)], 1)
