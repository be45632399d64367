"""The paper's two comparisons (IV), trained on the same datasets as LaND and driven as policies.

Behavioural cloning: the same image encoder, classifying the recorded heading change into 5 deg
bins (the original code's choice; here centred at -25, -20, ..., +25 deg, the action limits being
+-28.6 deg), on every frame except those within 2 m of a disengagement. It drives with the centre
of the most likely bin.

Kendall et al. 2019: a convolutional VAE compresses the images, then DDPG learns a policy offline on
the latent states with reward -1 on a disengagement and 0 otherwise, the disengagement frame being
terminal. DDPG is written here in the style of CleanRL's ddpg_continuous_action.py: d3rlpy, the
well-kept offline implementation, pins gymnasium 1.0 (older than lerobot's) and brings gym, h5py and
scikit-learn, for what is 40 lines of PyTorch.
"""

import copy
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from .data import Frames
from .model import ModelConfig, make_encoder, to_input
from .spec import STEP_M, TURN_LIMIT

BC_BINS = torch.tensor(np.radians(np.arange(-25.0, 26.0, 5.0)), dtype=torch.float32)  # bin centres (rad)
BC_MARGIN_M = 2.0  # frames this close to a disengagement are left out of behavioural cloning


# --- behavioural cloning -----------------------------------------------------------------------
def bc_keep(frames: Frames) -> np.ndarray:
    """Frames far enough from a disengagement to imitate: not within 2 m (before it, same stretch)."""
    bounds = frames.stretch_bounds()
    keep = np.ones(len(frames), bool)
    for a, b in zip(bounds[:-1], bounds[1:]):
        if frames.disengaged[b - 1]:
            metres_before = (b - 1 - np.arange(a, b)) * STEP_M
            keep[a:b] = metres_before > BC_MARGIN_M
    return keep


def bc_labels(turn: np.ndarray) -> np.ndarray:
    """The index of the 5 deg bin nearest to each heading change."""
    return np.abs(turn[:, None] - BC_BINS.numpy()[None, :]).argmin(1)


class BCModel(nn.Module):
    def __init__(self, config: ModelConfig = ModelConfig()):
        super().__init__()
        self.config = config
        self.encoder = make_encoder(config)
        self.head = nn.Sequential(nn.Linear(self.encoder.out_features, 256), nn.ReLU(inplace=True),
                                  nn.Linear(256, 128), nn.ReLU(inplace=True), nn.Linear(128, len(BC_BINS)))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(to_input(images)))


class BCPolicy:
    def __init__(self, model: BCModel):
        self.model = model.eval()

    @torch.inference_mode()
    def __call__(self, obs) -> float:
        logits = self.model(torch.from_numpy(np.ascontiguousarray(obs.image))[None])
        return float(BC_BINS[int(logits.argmax())])


# --- Kendall et al.: VAE + offline DDPG --------------------------------------------------------
class VAE(nn.Module):
    """Convolutional VAE: 96x192 image <-> latent state z."""

    def __init__(self, config: ModelConfig = ModelConfig(), latent: int = 32):
        super().__init__()
        self.encoder = make_encoder(config)
        self.to_stats = nn.Linear(self.encoder.out_features, 2 * latent)
        self.from_latent = nn.Linear(latent, 64 * 3 * 6)
        layers, channels = [], [64, 64, 48, 32, 16, 3]
        for k, (c_in, c_out) in enumerate(zip(channels[:-1], channels[1:])):
            layers += [nn.ConvTranspose2d(c_in, c_out, 4, 2, 1)] + ([nn.ReLU(inplace=True)] if k < 4 else [])
        self.decoder = nn.Sequential(*layers)

    def encode(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, log_var = self.to_stats(self.encoder(to_input(images))).chunk(2, dim=1)
        return mu, log_var.clamp(-10, 10)

    def loss(self, images: torch.Tensor, beta: float = 1.0) -> torch.Tensor:
        """Negative ELBO per image: squared reconstruction error of x/255 - 0.5, plus beta * KL."""
        mu, log_var = self.encode(images)
        z = mu + torch.randn_like(mu) * (0.5 * log_var).exp()
        recon = self.decoder(self.from_latent(z).view(-1, 64, 3, 6))
        rec = ((recon - to_input(images)) ** 2).sum((1, 2, 3))
        kl = -0.5 * (1 + log_var - mu**2 - log_var.exp()).sum(1)
        return (rec + beta * kl).mean()


def mlp(n_in: int, n_out: int, hidden: int = 256) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, n_out))


class KendallModel(nn.Module):
    """The VAE, the DDPG actor (tanh, scaled to the turn limits) and critic Q(z, a)."""

    def __init__(self, config: ModelConfig = ModelConfig()):
        super().__init__()
        self.config = config
        latent = config.latent
        self.vae = VAE(config, latent)
        self.actor = mlp(latent, 1)
        self.critic = mlp(latent + 1, 1)

    def act(self, z: torch.Tensor) -> torch.Tensor:
        return TURN_LIMIT * torch.tanh(self.actor(z)).squeeze(-1)

    def q(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return self.critic(torch.cat([z, (a / TURN_LIMIT).unsqueeze(-1)], 1)).squeeze(-1)


@dataclass
class Transitions:
    """(z_t, a_t, r_t, z_t+1, done_t) of the dataset: reward -1 on the disengagement, terminal there."""

    z: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_z: torch.Tensor
    done: torch.Tensor

    def __len__(self) -> int:
        return len(self.z)

    def __getitem__(self, idx) -> "Transitions":
        return Transitions(self.z[idx], self.action[idx], self.reward[idx], self.next_z[idx], self.done[idx])

    def to(self, device) -> "Transitions":
        return Transitions(*(t.to(device) for t in (self.z, self.action, self.reward, self.next_z, self.done)))


def transitions(frames: Frames, latents: torch.Tensor, subset: np.ndarray | None = None) -> Transitions:
    """Every frame (of `subset`) with a known successor: inside a stretch, or the disengagement itself
    (terminal). The last frame of a stretch cut short (no disengagement) has neither: left out."""
    n = len(frames)
    same_next = np.r_[frames.stretch[1:] == frames.stretch[:-1], False]
    use = same_next | frames.disengaged
    if subset is not None:
        use &= subset
    idx = np.flatnonzero(use)
    nxt = np.where(frames.disengaged[idx], idx, np.minimum(idx + 1, n - 1))
    return Transitions(
        z=latents[idx],
        action=torch.from_numpy(frames.turn[idx]),
        reward=torch.from_numpy(-frames.disengaged[idx].astype(np.float32)),
        next_z=latents[nxt],
        done=torch.from_numpy(frames.disengaged[idx].astype(np.float32)),
    )


def ddpg_update(model: KendallModel, target: KendallModel, batch: Transitions, actor_opt, critic_opt,
                gamma: float = 0.99, tau: float = 0.005) -> tuple[float, float]:
    """One DDPG step on a minibatch of logged transitions (no exploration: the data is fixed)."""
    with torch.no_grad():
        next_q = target.q(batch.next_z, target.act(batch.next_z))
        target_q = batch.reward + gamma * (1 - batch.done) * next_q
    critic_loss = ((model.q(batch.z, batch.action) - target_q) ** 2).mean()
    critic_opt.zero_grad()
    critic_loss.backward()
    critic_opt.step()
    actor_loss = -model.q(batch.z, model.act(batch.z)).mean()
    actor_opt.zero_grad()
    actor_loss.backward()
    actor_opt.step()
    with torch.no_grad():
        for p, tp in zip(list(model.actor.parameters()) + list(model.critic.parameters()),
                         list(target.actor.parameters()) + list(target.critic.parameters())):
            tp.lerp_(p, tau)
    return critic_loss.item(), actor_loss.item()


def target_copy(model: KendallModel) -> KendallModel:
    target = copy.deepcopy(model)
    for p in target.parameters():
        p.requires_grad_(False)
    return target


class KendallPolicy:
    def __init__(self, model: KendallModel):
        self.model = model.eval()

    @torch.inference_mode()
    def __call__(self, obs) -> float:
        mu, _ = self.model.vae.encode(torch.from_numpy(np.ascontiguousarray(obs.image))[None])
        return float(self.model.act(mu))


MODELS = {"bc": BCModel, "kendall": KendallModel}
POLICIES = {"bc": BCPolicy, "kendall": KendallPolicy}


def load(path, method: str):
    """A baseline's model from its checkpoint (the format of land/model.py), in eval mode."""
    from . import model

    return model.load(path, method, model_class=MODELS[method])
