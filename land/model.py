"""The disengagement model f_theta(o_t, a_{t:t+H}) -> d_hat_{t:t+H} of paper III-B (Fig. 5).

image -> encoder -> Dense 256-128-128 -> split into the LSTM's initial (h, c); the H actions go
through a small embedding into a 64-unit LSTM; a per-step head gives the logit of being disengaged.

Checkpoints are one safetensors file: the weights, plus JSON metadata with the schema version, the
method, the model config and the training config (see `save` / `load`).
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import nn

from .spec import TURN_LIMIT

SCHEMA = "land-checkpoint/1"


@dataclass
class ModelConfig:
    encoder: str = "small_cnn"  # small_cnn (CPU default) | mobilenet_v2 (the paper's)
    horizon: int = 4  # H (paper: 4)
    lstm: int = 64
    action_embedding: int = 16
    head: int = 32
    imagenet_weights: str | None = None  # local .pth of torchvision's MobileNetV2 ImageNet weights
    latent: int = 32  # the Kendall et al. baseline's VAE latent size


class SmallCNN(nn.Module):
    """A light encoder for CPUs: five 3x3 stride-2 convolutions, 96x192 -> 64 x 3 x 6
    (MobileNetV2 gives 1280 x 3 x 6 at about 30x the cost)."""

    out_features = 64 * 3 * 6

    def __init__(self):
        super().__init__()
        layers, channels = [], [3, 16, 32, 48, 64, 64]
        for c_in, c_out in zip(channels[:-1], channels[1:]):
            layers += [nn.Conv2d(c_in, c_out, 3, 2, 1), nn.ReLU(inplace=True)]
        self.net = nn.Sequential(*layers)

    def forward(self, x):
        return self.net(x).flatten(1)


class MobileNetV2Encoder(nn.Module):
    """torchvision's MobileNetV2 features, 96x192 -> 1280 x 3 x 6, flattened (paper Fig. 5)."""

    out_features = 1280 * 3 * 6

    def __init__(self, weights: str | None = None):
        super().__init__()
        from torchvision.models import mobilenet_v2

        net = mobilenet_v2(weights=None)  # ImageNet weights cannot be downloaded here ...
        if weights:  # ... but load them from a local file where a user has one
            state = torch.load(weights, map_location="cpu", weights_only=True)
            net.load_state_dict(state)
        self.features = net.features

    def forward(self, x):
        return self.features(x).flatten(1)


def make_encoder(config: ModelConfig) -> nn.Module:
    if config.encoder == "small_cnn":
        return SmallCNN()
    if config.encoder == "mobilenet_v2":
        return MobileNetV2Encoder(config.imagenet_weights)
    raise ValueError(f"unknown encoder '{config.encoder}' (small_cnn | mobilenet_v2)")


def to_input(images: torch.Tensor) -> torch.Tensor:
    """uint8 (B, 96, 192, 3) -> float (B, 3, 96, 192) in [-0.5, 0.5] (the original x/255 - 0.5)."""
    return images.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)


class DisengagementModel(nn.Module):
    def __init__(self, config: ModelConfig = ModelConfig()):
        super().__init__()
        self.config = config
        self.encoder = make_encoder(config)
        self.image_head = nn.Sequential(  # Dense 256 ReLU -> 128 ReLU -> 128 linear
            nn.Linear(self.encoder.out_features, 256), nn.ReLU(inplace=True),
            nn.Linear(256, 128), nn.ReLU(inplace=True),
            nn.Linear(128, 2 * config.lstm),
        )
        e = config.action_embedding
        self.action_embedding = nn.Sequential(nn.Linear(1, e), nn.ReLU(inplace=True), nn.Linear(e, e),
                                              nn.ReLU(inplace=True))
        self.lstm = nn.LSTM(e, config.lstm, batch_first=True)
        self.output_head = nn.Sequential(nn.Linear(config.lstm, config.head), nn.ReLU(inplace=True),
                                         nn.Linear(config.head, 1))

    def initial_state(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """uint8 images (B, 96, 192, 3) -> the LSTM's (h0, c0), each (B, lstm)."""
        z = self.image_head(self.encoder(to_input(images)))
        h0, c0 = z.chunk(2, dim=1)
        return h0.contiguous(), c0.contiguous()

    def rollout(self, h0: torch.Tensor, c0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """(h0, c0) of shape (B or 1, lstm) and actions (B, H) -> disengagement logits (B, H).

        A state of batch 1 is broadcast over the B action sequences (the planner's N samples).
        """
        b = actions.shape[0]
        x = self.action_embedding((actions / TURN_LIMIT).unsqueeze(-1))  # a / 0.5, as the original
        h0, c0 = h0.expand(b, -1).contiguous(), c0.expand(b, -1).contiguous()
        out, _ = self.lstm(x, (h0.unsqueeze(0), c0.unsqueeze(0)))
        return self.output_head(out).squeeze(-1)

    def forward(self, images: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.rollout(*self.initial_state(images), actions)


# --- checkpoints ---------------------------------------------------------------------------------
class CheckpointError(Exception):
    """A missing, unreadable or foreign checkpoint: the message says which, in one line."""


def save(path, model: nn.Module, method: str, model_config, train_config: dict, metrics: dict | None = None):
    """One safetensors file; the metadata 'land' holds {schema, method, model_config, train_config, metrics}."""
    from safetensors.torch import save_file

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    meta = {"schema": SCHEMA, "method": method, "model_config": asdict(model_config),
            "train_config": train_config, "metrics": metrics or {}}
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(path), metadata={"land": json.dumps(meta)})


def read_metadata(path) -> dict:
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = (f.metadata() or {}).get("land")
    except Exception as e:
        raise CheckpointError(f"{path} is not a safetensors checkpoint ({type(e).__name__})") from e
    if meta is None or json.loads(meta).get("schema") != SCHEMA:
        raise CheckpointError(f"{path} is not a LaND checkpoint (expected schema {SCHEMA})")
    return json.loads(meta)


def load_state(path) -> tuple[dict, dict]:
    """(metadata, state_dict) of a checkpoint."""
    from safetensors.torch import load_file

    meta = read_metadata(path)
    return meta, load_file(str(path))


def load(path, method: str = "land", device: str = "cpu") -> tuple[DisengagementModel, dict]:
    """The disengagement model of a checkpoint, in eval mode, and its metadata."""
    meta, state = load_state(path)
    if meta["method"] != method:
        raise CheckpointError(f"{path} holds a '{meta['method']}' model, not '{method}'")
    model = DisengagementModel(ModelConfig(**meta["model_config"]))
    model.load_state_dict(state)
    return model.to(device).eval(), meta
