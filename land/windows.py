"""Training windows for eq. 1 (paper III-B): (o_t, a_{t:t+H}, d_{t:t+H}) with the original's two changes.

Padding: a window that runs past the end of a stretch that ended in a disengagement is filled with
actions drawn from the dataset and labels that stay disengaged (the "disengagement extension").
A stretch that ended without one (the drive or the scene ended) has no labels past its end, so
its last H-1 frames start no window.

Balancing: half of every minibatch starts where the window holds a disengagement, half elsewhere.
"""

from dataclasses import dataclass

import numpy as np
import torch

from .data import Frames


def eq1_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Eq. 1 on windows (B, H): each step's binary cross-entropy between the predicted and the recorded
    disengagement, summed over the horizon, averaged over the windows."""
    return torch.nn.functional.binary_cross_entropy_with_logits(logits, labels, reduction="none").sum(1).mean()


@dataclass
class Windows:
    """Valid window starts and what is needed to build any window without copying images."""

    starts: np.ndarray  # frame indices t that start a window
    positive: np.ndarray  # (len(starts),) the window holds a disengagement
    stretch_end: np.ndarray  # per frame: index one past the end of its stretch
    ended: np.ndarray  # per frame: its stretch ended in a disengagement
    horizon: int

    @classmethod
    def of(cls, frames: Frames, horizon: int, subset: np.ndarray | None = None) -> "Windows":
        n = len(frames)
        bounds = frames.stretch_bounds()
        lengths = np.diff(bounds)
        stretch_end = np.repeat(bounds[1:], lengths)
        ended = np.repeat(frames.disengaged[bounds[1:] - 1], lengths)
        t = np.arange(n)
        valid = ended | (t + horizon <= stretch_end)
        if subset is not None:
            valid &= subset
        starts = t[valid]
        return cls(starts, ended[starts] & (starts + horizon >= stretch_end[starts]), stretch_end, ended, horizon)

    def build(self, frames: Frames, starts: np.ndarray, rng: np.random.Generator, pad_actions: np.ndarray):
        """(frame indices, actions (B, H), labels (B, H)) of the windows starting at `starts`."""
        h = np.arange(self.horizon)
        idx = starts[:, None] + h[None, :]
        end = self.stretch_end[starts][:, None]
        inside = idx < end
        actions = np.where(inside, frames.turn[np.minimum(idx, len(frames) - 1)],
                           rng.choice(pad_actions, size=idx.shape))
        labels = self.ended[starts][:, None] & (idx >= end - 1)  # d = 1 from the disengagement on
        return starts, actions.astype(np.float32), labels.astype(np.float32)

    def balanced(self, batch_size: int, rng: np.random.Generator, focus: np.ndarray | None = None,
                 share: float = 0.0) -> np.ndarray:
        """Window starts, half with a disengagement and half without (eq. 1's minibatches); with a focus
        mask over the starts, a share of each half comes from the focus windows (where it has some)."""
        k = batch_size // 2
        if focus is None or not share:
            pos, neg = self.starts[self.positive], self.starts[~self.positive]
            return np.concatenate([rng.choice(pos, k), rng.choice(neg, batch_size - k)])
        parts = []
        for kind, n in ((self.positive, k), (~self.positive, batch_size - k)):
            inside, rest = self.starts[kind & focus], self.starts[kind & ~focus]
            m = round(n * share) if len(inside) and len(rest) else (n if len(inside) else 0)
            parts += [rng.choice(inside, m), rng.choice(rest, n - m)]
        return np.concatenate(parts)


def split_by_stretch(frames: Frames, holdout: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks (train, holdout) over frames; whole stretches go to one side."""
    ids = np.unique(frames.stretch)
    rng = np.random.default_rng(seed)
    held = rng.random(len(ids)) < holdout
    if holdout > 0 and not held.any():
        held[rng.integers(len(ids))] = True
    mask = np.isin(frames.stretch, ids[held])
    return ~mask, mask
