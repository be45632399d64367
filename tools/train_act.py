"""ACT (LeRobot's Action Chunking Transformer) trained on our datasets by imitation, as behavioural
cloning is (land/baselines.py): the extra row beside behavioural cloning in Table I.

It imitates the frames that behavioural cloning imitates, each with its next CHUNK heading changes
(LeRobot's delta_timestamps), with lerobot 0.4.4's own ACTPolicy and processors. lerobot-train itself
cannot train ACT on our datasets: its ACT reads batch["observation.state"] for a device, and they
have no state (README, "A LeRobot policy").

    python tools/train_act.py --data data/repro/{random,by_land,by_bc,by_kendall} --out runs/act
    python evaluate.py --sim --policy lerobot=runs/act --km 4.6

Writes OUT/ (config.json, model.safetensors and the processors: a LeRobot saved policy) and
OUT/train_log.json (the loss every --log-every steps, samples/s).
"""

import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from land import baselines, config, flags
from land.config import option
from land.data import DatasetError, load
from land.data.schema import repo_id_for
from land.spec import FPS

CHUNK = 4  # heading changes per prediction: 2 m, the 2 s of ACT's default chunk (100 steps at 50 Hz)


@dataclass
class TrainACTConfig:
    data: list[str] = option([], "datasets to imitate (collect.py's)", metavar="DIR")
    out: str = option("runs/act", "where the saved policy goes")
    steps: int = option(3000, "optimiser steps", rule=flags.at_least(1))
    batch_size: int = option(8, "frames a step (ACT's default)", rule=flags.at_least(1))
    lr: float = option(1e-4, "AdamW learning rate of the whole policy (ACT's default 1e-5 is for 100k steps "
                             "from ImageNet weights; these are few, from scratch)", rule=flags.POSITIVE)
    dim_model: int = option(512, "ACT's transformer width (its default)", rule=flags.at_least(1))
    layers: int = option(4, "ACT's transformer encoder layers (its default; one decoder layer, as lerobot 0.4.4's)",
                         rule=flags.at_least(1))
    use_vae: bool = option(True, "leave out ACT's CVAE objective (on by default, as in ACT)", flag="--no-vae")
    seed: int = option(0, "torch's seed: the initial weights and the batches")
    log_every: int = option(100, "steps between loss records", rule=flags.at_least(1))
    save_every: int = option(500, "steps between saves of the policy so far (OUT is always the latest)",
                             rule=flags.at_least(1))
    overwrite: bool = option(False, "replace an existing OUT")

    def validate(self) -> None:
        if not self.data:
            raise ValueError("give at least one --data DIR")
        if (Path(self.out) / "config.json").exists() and not self.overwrite:
            raise ValueError(f"{self.out} already holds a policy: pass --overwrite to replace it")


class Imitation(torch.utils.data.Dataset):
    """The frames behavioural cloning imitates (not within 2 m of a disengagement: land/baselines.py),
    each with its next CHUNK actions; an action within those 2 m is marked padding, as one past the
    stretch's end already is, so that ACT's loss leaves both out."""

    def __init__(self, data: list[str]):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        delta = {"action": [i / FPS for i in range(CHUNK)]}
        self.datasets = [LeRobotDataset(repo_id_for(Path(d)), root=d, delta_timestamps=delta) for d in data]
        self.all = torch.utils.data.ConcatDataset(self.datasets)
        self.keep = np.r_[baselines.bc_keep(load(data, images=False)), np.ones(CHUNK, bool)]
        if len(self.keep) - CHUNK != len(self.all):  # an unfinished recording: LeRobot does not see its last stretch
            raise DatasetError(f"{', '.join(data)}: LeRobot reads {len(self.all)} frames, our loader "
                               f"{len(self.keep) - CHUNK}: finish the recording (collect.py) first")
        self.frames = np.flatnonzero(self.keep[:-CHUNK])

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, i: int) -> dict:
        j = int(self.frames[i])
        item = self.all[j]
        item["action_is_pad"] = item["action_is_pad"] | torch.from_numpy(~self.keep[j:j + CHUNK])
        return item


def make_policy(datasets, cfg: TrainACTConfig):
    from lerobot.configs.types import FeatureType
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.utils import dataset_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    features = dataset_to_policy_features(datasets[0].meta.features)
    act = ACTConfig(
        input_features={k: f for k, f in features.items() if f.type is FeatureType.VISUAL},
        output_features={k: f for k, f in features.items() if f.type is FeatureType.ACTION},
        chunk_size=CHUNK, n_action_steps=CHUNK, use_vae=cfg.use_vae, n_encoder_layers=cfg.layers,
        # ACT's defaults at 512 (8 heads, feed-forward 3200), in proportion below it
        dim_model=cfg.dim_model, n_heads=max(cfg.dim_model // 64, 1), dim_feedforward=cfg.dim_model * 25 // 4,
        pretrained_backbone_weights=None,  # offline: no ImageNet weights (README, Deviations)
        device="cpu")
    torch.manual_seed(cfg.seed)
    policy = ACTPolicy(act)
    stats = aggregate_stats([d.meta.stats for d in datasets])
    preprocessor, postprocessor = make_pre_post_processors(act, dataset_stats=stats)
    return policy, preprocessor, postprocessor


def train(cfg: TrainACTConfig) -> Path:
    frames = Imitation(cfg.data)
    policy, preprocessor, postprocessor = make_policy(frames.datasets, cfg)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=1e-4)  # ACT's weight decay
    sampler = torch.utils.data.RandomSampler(frames, replacement=True, num_samples=cfg.steps * cfg.batch_size,
                                             generator=torch.Generator().manual_seed(cfg.seed))
    loader = torch.utils.data.DataLoader(frames, batch_size=cfg.batch_size, sampler=sampler)
    log, start, running = [], time.monotonic(), []
    policy.train()
    bar = tqdm(loader, total=cfg.steps, desc="train act", unit="step")
    for step, batch in enumerate(bar, 1):
        # lerobot 0.4.4's ACT takes a device from batch["observation.state"] even when it reads no state,
        # and our datasets have none (land/data/schema.py): a placeholder, never read
        batch.setdefault("observation.state", torch.zeros(len(batch["action"]), 0))
        loss, _ = policy.forward(preprocessor(batch))
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 10.0)  # ACT's grad_clip_norm
        optimizer.step()
        running.append(loss.item())
        if step % cfg.log_every == 0 or step == cfg.steps:
            log.append({"step": step, "loss": float(np.mean(running)),
                        "samples_per_s": step * cfg.batch_size / (time.monotonic() - start)})
            bar.set_postfix(loss=f"{log[-1]['loss']:.3f}")
            running = []
        if step % cfg.save_every == 0 or step == cfg.steps:
            save(cfg, (policy, preprocessor, postprocessor), {"frames": len(frames), "steps_done": step, "log": log})
    print(f"wrote {cfg.out}: {cfg.steps} steps on {len(frames)} frames, final loss {log[-1]['loss']:.3f}, "
          f"{log[-1]['samples_per_s']:.0f} samples/s")
    return Path(cfg.out)


def save(cfg: TrainACTConfig, parts, record: dict) -> None:
    if not all(np.isfinite(r["loss"]) for r in record["log"]):
        raise RuntimeError(f"ACT's loss diverged: {record['log'][-1]}")
    out = Path(cfg.out)
    for part in parts:
        part.save_pretrained(out)
    (out / "train_log.json").write_text(json.dumps({"config": asdict(cfg), **record}, indent=1))


def main(argv=None) -> int:
    cfg = config.parse(TrainACTConfig, argv, description=__doc__)
    try:
        train(cfg)
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
