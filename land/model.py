"""The disengagement model f_theta(o_t, a_{t:t+H}) -> d_hat_{t:t+H} of paper III-B (Fig. 5).

image -> encoder -> Dense 256-128-128 -> split into the LSTM's initial (h, c); the H actions go
through a small embedding into a 64-unit LSTM; a per-step head gives the logit of being disengaged.

Checkpoints are one safetensors file: the weights, plus JSON metadata with the schema version, the
method, the model config, the training config and a sha256 of the weights (see `save` / `load`). What
loads is intact, finite and fits its metadata's model; anything else is a CheckpointError.
"""

import hashlib
import json
import os
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch
from torch import nn

from .spec import STEP_M, TURN_LIMIT

SCHEMA = "land-checkpoint/1"


@dataclass
class ModelConfig:
    encoder: str = "patch_cnn"  # patch_cnn (CPU default) | small_cnn (1.4-1.7x the cost) | mobilenet_v2 (the paper's)
    horizon: int = 4  # H (paper: 4)
    lstm: int = 64
    action_embedding: int = 16
    head: int = 32
    imagenet_weights: str | None = None  # local .pth of torchvision's MobileNetV2 ImageNet weights
    latent: int = 32  # the Kendall et al. baseline's VAE latent size
    action_features: str = "turn"  # turn (the paper's: a / 0.5) | path (also the path it implies: path_features)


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


class PatchCNN(nn.Module):
    """SmallCNN with a patchify stem: one 4x4 stride-4 convolution (3 -> 32) in place of its first two
    layers, then its last three, 96x192 -> 64 x 3 x 6 as SmallCNN. The same width from the third layer
    on at about half the training cost on a CPU (benchmarks/train_speed.py --encoder)."""

    out_features = 64 * 3 * 6

    def __init__(self):
        super().__init__()
        layers = [nn.Conv2d(3, 32, 4, 4), nn.ReLU(inplace=True)]
        for c_in, c_out in zip([32, 48, 64], [48, 64, 64]):
            layers += [nn.Conv2d(c_in, c_out, 3, 2, 1), nn.ReLU(inplace=True)]
        self.net = nn.Sequential(*layers)

    def forward(self, x):
        return self.net(x).flatten(1)


ENCODERS = ("small_cnn", "patch_cnn", "mobilenet_v2")


class MobileNetV2Encoder(nn.Module):
    """torchvision's MobileNetV2 features, 96x192 -> 1280 x 3 x 6, flattened (paper Fig. 5)."""

    out_features = 1280 * 3 * 6

    def __init__(self, weights: str | None = None):
        super().__init__()
        from torchvision.models import mobilenet_v2

        net = mobilenet_v2(weights=None)
        if weights:  # a local file of ImageNet weights (train.py --pretrained: imagenet_weights_file())
            state = torch.load(weights, map_location="cpu", weights_only=True)
            net.load_state_dict(state)
        self.features = net.features

    def forward(self, x):
        return self.features(x).flatten(1)


def imagenet_weights_file() -> str:
    """torchvision's MobileNetV2 ImageNet weights (IMAGENET1K_V1) through its own download and cache
    (torch.hub's checkpoints folder, $TORCH_HOME); the cached file's path. Offline (HF_HUB_OFFLINE=1,
    or no network) and not cached: a CheckpointError naming --imagenet-weights FILE."""
    from torchvision.models import MobileNet_V2_Weights

    url = MobileNet_V2_Weights.IMAGENET1K_V1.url
    path = Path(torch.hub.get_dir()) / "checkpoints" / Path(url).name
    offline = (f"--pretrained: torchvision's MobileNetV2 ImageNet weights are not in its cache ({path.parent}) "
               f"and cannot be downloaded {{why}}: fetch {url} where there is a network and pass "
               "--imagenet-weights FILE")
    if not path.exists() and os.environ.get("HF_HUB_OFFLINE", "0").lower() in ("1", "true", "yes"):
        raise CheckpointError(offline.format(why="offline (HF_HUB_OFFLINE is set)"))
    try:
        MobileNet_V2_Weights.IMAGENET1K_V1.get_state_dict(progress=False, check_hash=True)  # downloads once
    except Exception as e:  # no network, a proxy, a broken download (the hash)
        raise CheckpointError(offline.format(why=f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"))
    return str(path)


def make_encoder(config: ModelConfig) -> nn.Module:
    if config.encoder == "small_cnn":
        return SmallCNN()
    if config.encoder == "patch_cnn":
        return PatchCNN()
    if config.encoder == "mobilenet_v2":
        return MobileNetV2Encoder(config.imagenet_weights)
    raise ValueError(f"unknown encoder '{config.encoder}' ({' | '.join(ENCODERS)})")


def to_input(images: torch.Tensor) -> torch.Tensor:
    """uint8 (B, 96, 192, 3) -> float (B, 3, 96, 192) in [-0.5, 0.5] (the original x/255 - 0.5)."""
    return images.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)


ACTION_FEATURES = {"turn": 1, "path": 4}  # inputs per step of the action embedding


def path_features(actions: torch.Tensor) -> torch.Tensor:
    """Heading changes (B, H) -> per step (B, H, 4): the change a / 0.5 and the path it implies by the
    original code's path model (yaw += turn; pos += 0.5 (cos yaw, sin yaw), reference.md): the heading
    yaw_h, the lag behind straight ahead x_h - 0.5 (h + 1) and the lateral offset y_h, in metres.
    The same information as the turns alone, in the form a disengagement depends on: at the quick
    scale a model reads the actions only from these (docs/quick_experiments.md)."""
    yaw = torch.cumsum(actions, 1)
    ahead = STEP_M * torch.arange(1, actions.shape[1] + 1, dtype=actions.dtype, device=actions.device)
    x = STEP_M * torch.cumsum(torch.cos(yaw), 1) - ahead
    y = STEP_M * torch.cumsum(torch.sin(yaw), 1)
    return torch.stack([actions / TURN_LIMIT, yaw, x, y], -1)


def action_inputs(actions: torch.Tensor, features: str) -> torch.Tensor:
    """(B, H) heading changes -> (B, H, F), the action embedding's input."""
    return path_features(actions) if features == "path" else (actions / TURN_LIMIT).unsqueeze(-1)  # a / 0.5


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
        if config.action_features not in ACTION_FEATURES:
            raise ValueError(f"unknown action features '{config.action_features}' (turn | path)")
        self.action_embedding = nn.Sequential(nn.Linear(ACTION_FEATURES[config.action_features], e),
                                              nn.ReLU(inplace=True), nn.Linear(e, e),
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
        x = self.action_embedding(action_inputs(actions, self.config.action_features))
        h0, c0 = h0.expand(b, -1).contiguous(), c0.expand(b, -1).contiguous()
        out, _ = self.lstm(x, (h0.unsqueeze(0), c0.unsqueeze(0)))
        return self.output_head(out).squeeze(-1)

    def forward(self, images: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return self.rollout(*self.initial_state(images), actions)


# --- checkpoints ---------------------------------------------------------------------------------
class CheckpointError(Exception):
    """A missing, unreadable, corrupted, diverged or foreign checkpoint: the message says which, in one line."""


def weights_sha256(state: dict) -> str:
    """sha256 of every tensor's name, dtype, shape and bytes (safetensors itself has no checksum)."""
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(f"{name} {t.dtype} {tuple(t.shape)}\n".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy())
    return h.hexdigest()


def non_finite(state: dict) -> list[str]:
    """The names of the floating-point tensors holding a nan or an inf."""
    return [k for k, v in state.items() if v.is_floating_point() and not torch.isfinite(v).all()]


def _names(names: list[str], shown: int = 3) -> str:
    return ", ".join(names[:shown]) + (f" and {len(names) - shown} more" if len(names) > shown else "")


def save(path, model: nn.Module, method: str, model_config, train_config: dict, metrics: dict | None = None):
    """One safetensors file; the metadata 'land' holds {schema, method, model_config, train_config, metrics,
    weights_sha256}. A diverged model is refused, and the file is replaced only once fully written."""
    from safetensors.torch import save_file

    path = Path(path)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    if bad := non_finite(state):
        raise CheckpointError(f"{path} not written: the model has non-finite weights ({_names(bad)})")
    meta = {"schema": SCHEMA, "method": method, "model_config": asdict(model_config),
            "train_config": train_config, "metrics": metrics or {}, "weights_sha256": weights_sha256(state)}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    try:
        save_file(state, str(tmp), metadata={"land": json.dumps(meta)})
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_metadata(path) -> dict:
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = json.loads((f.metadata() or {}).get("land", "null"))
    except Exception as e:
        raise CheckpointError(f"{path} is not a safetensors checkpoint ({type(e).__name__})") from e
    if not isinstance(meta, dict) or meta.get("schema") != SCHEMA:
        raise CheckpointError(f"{path} is not a LaND checkpoint (expected schema {SCHEMA})")
    if not isinstance(meta.get("method"), str) or not isinstance(meta.get("model_config"), dict):
        raise CheckpointError(f"{path} is not a LaND checkpoint (its metadata lacks the method or model config)")
    return meta


def load_state(path) -> tuple[dict, dict]:
    """(metadata, state_dict) of a checkpoint whose weights are intact (the checksum) and finite.
    A checkpoint written before checksums were stored loads with a warning."""
    from safetensors.torch import load_file

    meta = read_metadata(path)
    try:
        state = load_file(str(path))
    except Exception as e:  # a truncated file, say
        raise CheckpointError(f"{path}: its weights do not load ({type(e).__name__}): the file is damaged") from e
    if "weights_sha256" not in meta:
        print(f"warning: {path} has no checksum (written before checksums were stored): its weights are "
              "not verified", file=sys.stderr)
    elif weights_sha256(state) != meta["weights_sha256"]:
        raise CheckpointError(f"{path} is corrupted: its weights do not match the checksum saved with them")
    if bad := non_finite(state):
        raise CheckpointError(f"{path} has non-finite weights ({_names(bad)}): its training diverged")
    return meta, state


def restore(path, meta: dict, state: dict, model_class=None) -> nn.Module:
    """model_class (default DisengagementModel) as the metadata's model config describes it, holding
    `state`; CheckpointError where the weights do not fit that model."""
    try:  # the weights replace ImageNet ones, so a file named in the metadata is not needed here
        config = replace(ModelConfig(**meta["model_config"]), imagenet_weights=None)
        model = (model_class or DisengagementModel)(config)
    except (TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{path}: its metadata describes no model this code builds ({e})") from e
    want = model.state_dict()
    wrong = sorted(k for k in want.keys() & state.keys() if want[k].shape != state[k].shape)
    missing, extra = sorted(want.keys() - state.keys()), sorted(state.keys() - want.keys())
    if wrong or missing or extra:
        example = (f"{wrong[0]} is {tuple(state[wrong[0]].shape)}, the model's {tuple(want[wrong[0]].shape)}"
                   if wrong else f"{(missing or extra)[0]} {'missing' if missing else 'unexpected'}")
        raise CheckpointError(f"{path}: its weights do not fit the {config.encoder} model its metadata describes "
                              f"({len(wrong)} of another shape, {len(missing)} missing, {len(extra)} unexpected; "
                              f"e.g. {example})")
    model.load_state_dict(state)
    return model


def load(path, method: str = "land", device: str = "cpu", model_class=None) -> tuple[nn.Module, dict]:
    """The model of a checkpoint (default the disengagement model), in eval mode, and its metadata."""
    meta, state = load_state(path)
    if meta["method"] != method:
        raise CheckpointError(f"{path} holds a '{meta['method']}' model, not '{method}'")
    return restore(path, meta, state, model_class).to(device).eval(), meta
