"""Stage 2 (paper III-B, eq. 1): fit the disengagement model f_theta(o_t, a_{t:t+H}) -> d_{t:t+H}.

    python train.py --data data/sim_scripted data/sim_random --out runs/land
    python train.py --data data/sim_land_round2 --init runs/land/model.safetensors --out runs/land_ft

Reads any number of datasets in our LeRobot format (Alg. 1 aggregates every round). Loss: the sum
over the horizon of the per-step binary cross-entropy (eq. 1), plus the original's L2 on kernels;
minibatches are half windows with a disengagement and half without; windows past a disengagement
are padded (land/windows.py). Holdout by stretch of engaged autonomy, with loss, accuracy and
AUROC. Writes runs/NAME/model.safetensors (weights + configs, land/model.py), log.jsonl, curves.png.
"""

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from land import model as M
from land.dataset import DatasetError, load
from land.metrics import auroc
from land.windows import Windows, split_by_stretch


@dataclass
class TrainConfig:
    data: list[str] = field(default_factory=list)  # dataset directories
    out: str = "runs/land"  # run directory
    method: str = "land"  # land (the baselines, bc and kendall, have their own trainers)
    encoder: str = "small_cnn"  # small_cnn (CPU) | mobilenet_v2 (the paper's, for GPUs)
    imagenet_weights: str | None = None  # local MobileNetV2 ImageNet .pth (cannot be downloaded here)
    horizon: int = 4  # H
    steps: int = 100_000  # paper: 100k
    batch_size: int = 32  # paper: 32
    lr: float = 1e-4  # Adam, paper: 1e-4
    l2: float = 1e-2  # L2 on kernels, as the original: l2 * mean_k 0.5 * mean(W_k^2)
    holdout: float = 0.1  # fraction of stretches held out
    eval_every: int = 1000
    eval_windows: int = 4096  # holdout windows scored at each evaluation
    init: str | None = None  # finetune from this checkpoint (Table II)
    seed: int = 0
    device: str = "auto"  # auto: cuda when there is one


HELP = {
    "data": "dataset directories in the LaND LeRobot format (several: Alg. 1 aggregates every round)",
    "out": "run directory: model.safetensors, log.jsonl, curves.png",
    "method": "what to train: land (see baselines for bc and kendall)",
    "encoder": "small_cnn (CPU default) or mobilenet_v2 (the paper's, randomly initialised)",
    "imagenet_weights": "torchvision MobileNetV2 ImageNet weights file, if you have one",
    "horizon": "planning horizon H of the model (paper: 4)",
    "steps": "optimiser steps (paper: 100000)",
    "batch_size": "minibatch size (paper: 32), half with a disengagement",
    "lr": "Adam learning rate (paper: 1e-4)",
    "l2": "L2 weight on kernels (original code: 1e-2)",
    "holdout": "fraction of stretches held out for evaluation",
    "eval_every": "steps between holdout evaluations",
    "eval_windows": "holdout windows per evaluation",
    "init": "checkpoint to start from (finetuning)",
    "seed": "random seed (split, sampling, initialisation)",
    "device": "auto | cpu | cuda",
}


def parse_args(argv=None) -> TrainConfig:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for name, f in TrainConfig.__dataclass_fields__.items():
        default = f.default_factory() if callable(f.default_factory) else f.default
        flag = "--" + name.replace("_", "-")
        if name == "data":
            p.add_argument(flag, nargs="+", required=True, help=HELP[name])
        elif f.type in ("int", int):
            p.add_argument(flag, type=int, default=default, help=HELP[name])
        elif f.type in ("float", float):
            p.add_argument(flag, type=float, default=default, help=HELP[name])
        else:
            p.add_argument(flag, default=default, help=HELP[name])
    cfg = TrainConfig(**vars(p.parse_args(argv)))
    if cfg.steps < 1 or cfg.batch_size < 2 or not 0 <= cfg.holdout < 1:
        p.error("--steps must be >= 1, --batch-size >= 2, and 0 <= --holdout < 1")
    return cfg


def device_of(name: str) -> torch.device:
    return torch.device("cuda" if name == "auto" and torch.cuda.is_available() else "cpu" if name == "auto" else name)


def l2_penalty(model: M.DisengagementModel, weight: float) -> torch.Tensor:
    kernels = model.kernels()
    return weight * torch.stack([0.5 * (k * k).mean() for k in kernels]).mean()


def batch_tensors(frames, starts, actions, labels, device):
    images = torch.from_numpy(frames.image[starts]).to(device, non_blocking=True)
    return images, torch.from_numpy(actions).to(device), torch.from_numpy(labels).to(device)


@torch.no_grad()
def evaluate(model, frames, windows: Windows, pad, device, cap: int, batch: int = 512) -> dict:
    """Holdout loss (eq. 1), per-step accuracy and AUROC on a fixed set of (at most `cap`) windows."""
    model.eval()
    rng = np.random.default_rng(123)  # the same windows and padding every time
    starts = windows.starts if len(windows.starts) <= cap else rng.choice(windows.starts, cap, replace=False)
    logits, labels = [], []
    for s in range(0, len(starts), batch):
        idx, acts, lab = windows.build(frames, starts[s:s + batch], rng, pad)
        images, acts, lab_t = batch_tensors(frames, idx, acts, lab, device)
        logits.append(model(images, acts).float().cpu())
        labels.append(lab_t.cpu())
    model.train()
    logits, labels = torch.cat(logits), torch.cat(labels)
    loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels, reduction="none").sum(1).mean()
    prob = torch.sigmoid(logits).numpy()
    return {"holdout_loss": float(loss), "holdout_accuracy": float(((prob > 0.5) == (labels.numpy() > 0.5)).mean()),
            "holdout_auroc": auroc(prob, labels.numpy()), "holdout_windows": int(len(starts))}


def build_model(cfg: TrainConfig, device) -> tuple[M.DisengagementModel, M.ModelConfig]:
    if cfg.init:
        meta, state = M.load_state(cfg.init)
        if meta["method"] != cfg.method:
            raise M.CheckpointError(f"{cfg.init} holds a '{meta['method']}' model, not '{cfg.method}'")
        mcfg = M.ModelConfig(**meta["model_config"])
        model = M.DisengagementModel(mcfg)
        model.load_state_dict(state)
    else:
        mcfg = M.ModelConfig(encoder=cfg.encoder, horizon=cfg.horizon, imagenet_weights=cfg.imagenet_weights)
        model = M.DisengagementModel(mcfg)
    return model.to(device), mcfg


def plot_curves(log: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    evals = [r for r in log if "holdout_loss" in r]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    axes[0].plot([r["step"] for r in log if "loss" in r], [r["loss"] for r in log if "loss" in r], lw=0.8,
                 label="train (balanced)")
    axes[0].plot([r["step"] for r in evals], [r["holdout_loss"] for r in evals], "o-", label="holdout")
    axes[0].set(xlabel="step", ylabel="eq. 1 loss", yscale="log")
    axes[0].legend()
    axes[1].plot([r["step"] for r in evals], [r["holdout_auroc"] for r in evals], "o-")
    axes[1].set(xlabel="step", ylabel="holdout AUROC", ylim=(0.5, 1.0))
    axes[2].plot([r["step"] for r in evals], [r["holdout_accuracy"] for r in evals], "o-")
    axes[2].set(xlabel="step", ylabel="holdout accuracy")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train(cfg: TrainConfig) -> dict:
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    device = device_of(cfg.device)
    out = Path(cfg.out)

    frames = load(cfg.data)
    if not frames.disengaged.any():
        raise DatasetError(f"no disengagement in {', '.join(cfg.data)}: LaND learns from disengagements, so "
                           "record with a policy that fails sometimes")
    model, mcfg = build_model(cfg, device)
    cfg.horizon = mcfg.horizon  # a finetuned model keeps its own
    train_mask, hold_mask = split_by_stretch(frames, cfg.holdout, cfg.seed)
    train_w = Windows.of(frames, cfg.horizon, train_mask)
    hold_w = Windows.of(frames, cfg.horizon, hold_mask)
    if not train_w.positive.any():
        raise DatasetError("every disengagement landed in the holdout split: record more data")
    pad = frames.turn[train_mask]  # padding actions are drawn from the (training) dataset's actions
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    print(f"{len(frames)} frames ({frames.disengaged.sum()} disengagements), {len(train_w.starts)} training and "
          f"{len(hold_w.starts)} holdout windows; {sum(p.numel() for p in model.parameters()) / 1e6:.2f} M "
          f"parameters ({mcfg.encoder}) on {device}")

    log, t0, seen, metrics = [], time.perf_counter(), 0, {}
    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(range(1, cfg.steps + 1), desc="train", unit="step")
    for step in bar:
        idx, acts, labels = train_w.build(frames, train_w.balanced(cfg.batch_size, rng), rng, pad)
        images, acts, labels = batch_tensors(frames, idx, acts, labels, device)
        logits = model(images, acts)
        ce = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels, reduction="none").sum(1).mean()
        loss = ce + l2_penalty(model, cfg.l2)  # eq. 1 + L2
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        seen += cfg.batch_size
        if step % 50 == 0 or step == cfg.steps:
            rate = seen / (time.perf_counter() - t0)
            log.append({"step": step, "loss": ce.item(), "samples_per_s": rate})
            bar.set_postfix(loss=f"{ce.item():.3f}", samples_s=f"{rate:.0f}", **(
                {"auroc": f"{metrics['holdout_auroc']:.3f}"} if metrics else {}), refresh=False)
        if len(hold_w.starts) and (step % cfg.eval_every == 0 or step == cfg.steps):
            metrics = evaluate(model, frames, hold_w, pad, device, cfg.eval_windows)
            log.append({"step": step, **metrics})
    bar.close()
    metrics = {**metrics, "samples_per_s": seen / (time.perf_counter() - t0), "steps": cfg.steps,
               "frames": len(frames), "disengagements": int(frames.disengaged.sum())}
    M.save(out / "model.safetensors", model.cpu(), cfg.method, mcfg, asdict(cfg), metrics)
    with open(out / "log.jsonl", "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in log)
    plot_curves(log, out / "curves.png")
    print(f"saved {out / 'model.safetensors'}: " + ", ".join(
        f"{k} {v:.3f}" for k, v in metrics.items() if k.startswith("holdout") and isinstance(v, float)))
    return metrics


def main(argv=None) -> int:
    cfg = parse_args(argv)
    try:
        train(cfg)
    except (DatasetError, M.CheckpointError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
