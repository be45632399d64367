"""Stage 2 (paper III-B, eq. 1): fit the disengagement model f_theta(o_t, a_{t:t+H}) -> d_{t:t+H}.

    python train.py --data data/sim_scripted data/sim_random --out runs/land
    python train.py --data data/sim_land_round2 --init runs/land/model.safetensors --out runs/land_ft

Reads any number of datasets in our LeRobot format (Alg. 1 aggregates every round). Loss: the sum
over the horizon of the per-step binary cross-entropy (eq. 1), plus the original's L2 on kernels;
minibatches are half windows with a disengagement and half without; windows past a disengagement
are padded (land/windows.py). Holdout by stretch of engaged autonomy, with loss, accuracy and
AUROC. Writes runs/NAME/model.safetensors (weights + configs, land/model.py), log.jsonl, curves.png.
--method bc | kendall trains the paper's comparisons on the same data (land/baselines.py).

Scaling out: run as it is, or data-parallel over processes (GPUs, nodes) under `accelerate launch
--multi_gpu --num_processes N train.py ...` or torchrun: each process draws its own --batch-size
windows, gradients are averaged, rank 0 alone writes; land and bc. On a GPU the forward pass runs in
bf16 (--precision). --stream reads images from disk per batch (land/data/streaming.py) for datasets bigger
than memory; --pretrained starts MobileNetV2 from torchvision's ImageNet weights.
"""

import contextlib
import ctypes
import gc
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from land import baselines, config, flags
from land import model as M
from land.config import option
from land.data import DatasetError, load
from land.data.streaming import load_lazy
from land.metrics import auroc
from land.windows import Windows, eq1_loss, split_by_stretch


@dataclass
class TrainConfig:
    data: list[str] = option([], "dataset directories in the LaND LeRobot format (several: Alg. 1 aggregates every "
                                 "round)", required=True)
    out: str = option("runs/land", "run directory: model.safetensors, log.jsonl, curves.png")
    method: str = option("land", "land, or a baseline: bc (behavioural cloning) | kendall (VAE + offline DDPG; "
                                 "land/baselines.py)", choices=("land", "bc", "kendall"))
    encoder: str = option("patch_cnn", "patch_cnn (CPU default: SmallCNN with a patchify stem), small_cnn (1.4-1.7x "
                                       "its training cost) or mobilenet_v2 (the paper's, randomly initialised)",
                          choices=M.ENCODERS)
    imagenet_weights: str | None = option(None, "torchvision MobileNetV2 ImageNet weights file, if you have one "
                                                "(cannot be downloaded here)")
    horizon: int = option(4, "planning horizon H of the model (paper: 4)", rule=flags.at_least(1))
    action_features: str = option("path", "land: what the action embedding reads per step: path (the heading change "
                                          "with the heading and position it implies by the paper's path model, "
                                          "land/model.py; our default, docs/quick_experiments.md) or turn (the "
                                          "heading change alone, the paper's)", choices=tuple(M.ACTION_FEATURES))
    steps: int = option(100_000, "optimiser steps (paper: 100000, hours on a CPU: about 4 min per 4000 at batch 32 "
                                 "on a 2-core CPU); for kendall, the VAE's", rule=flags.at_least(1))
    rl_steps: int = option(20_000, "kendall only: offline DDPG steps on the latent states (batch 256)",
                           rule=flags.at_least(1))
    batch_size: int = option(32, "minibatch size (paper: 32), half with a disengagement", rule=flags.at_least(2))
    lr: float = option(1e-4, "Adam learning rate (paper: 1e-4)", rule=flags.POSITIVE)
    colour_jitter: float = option(0.0, "land only: scale each training image's colour channels and brightness by "
                                       "random factors in [1 - x, 1 + x] (0 = off, the paper's; against the test "
                                       "sidewalks' held-out colours)", rule=flags.between(0, 1, open_high=True))
    mirror: bool = option(False, "land only: mirror half the training windows (image flipped left-right, heading "
                                 "changes negated), so that which side is safe must be read from the image, not "
                                 "from the turns' statistics")
    newest_share: float = option(0.0, "land only: share of every minibatch drawn from the last --data dataset (the "
                                      "newest run, e.g. Table II's), half of it with a disengagement as the rest; "
                                      "that dataset is then not held out (0 = every window alike, the paper's "
                                      "aggregation)", rule=flags.between(0, 1))
    wise: float = option(1.0, "land, with --init: keep (1 - x) * the --init weights + x * the finetuned ones "
                              "(WiSE-FT, Wortsman et al. 2022: most of what finetuning fixed, less drift "
                              "elsewhere); 1 = the finetuned weights as they are, the paper's",
                         rule=flags.between(0, 1))
    l2: float = option(1e-2, "L2 weight on kernels, as the original: l2 * mean_k 0.5 * mean(W_k^2)",
                       rule=flags.NON_NEGATIVE)
    holdout: float = option(0.1, "fraction of stretches held out for evaluation",
                            rule=flags.between(0, 1, open_high=True))
    eval_every: int = option(1000, "steps between holdout evaluations", rule=flags.at_least(1))
    eval_windows: int = option(4096, "holdout windows scored at each evaluation", rule=flags.at_least(1))
    init: str | None = option(None, "checkpoint to start from (finetuning, Table II)")
    seed: int = option(0, "random seed (split, sampling, initialisation)", rule=flags.at_least(0))
    device: str = option("auto", "auto (cuda when there is one) | cpu | cuda (under accelerate launch or torchrun, "
                                 "each process takes cuda:LOCAL_RANK)")
    precision: str = option("auto", "auto (bf16 autocast on a GPU, fp32 on the CPU) | fp32 | bf16",
                            choices=("auto", "fp32", "bf16"))
    pretrained: bool = option(False, "mobilenet_v2: start from torchvision's ImageNet weights (downloaded once into "
                                     "torchvision's cache; offline, give the file with --imagenet-weights)")
    stream: bool = option(False, "read each batch's images from disk (the datasets' memory-mapped PNGs) instead of "
                                 "decoding every image into memory first (110 MB a km): for datasets bigger than "
                                 "memory")
    stream_cache: str | None = option(None, "--stream, decoding every image once into raw files in this folder "
                                            "(110 MB a km of disk, made again when a dataset changed) and reading "
                                            "those, with no decoding per batch")
    overwrite: bool = option(False, "replace the run already in --out (refused otherwise)")

    def validate(self) -> None:
        try:
            device_of(self.device)
        except RuntimeError:
            raise ValueError(f"--device must be auto, cpu, cuda or cuda:N, not {self.device}") from None
        if self.pretrained and (self.encoder != "mobilenet_v2" or self.imagenet_weights):
            raise ValueError("--pretrained needs --encoder mobilenet_v2, and no --imagenet-weights (which gives the "
                             "weights itself)")


RUN_FILES = ("model.safetensors", "log.jsonl", "curves.png")  # what a run writes into --out


def parse_args(argv=None) -> TrainConfig:
    return config.parse(TrainConfig, argv, __doc__)


def device_of(name: str) -> torch.device:
    return torch.device("cuda" if name == "auto" and torch.cuda.is_available() else "cpu" if name == "auto" else name)


def rank() -> int:
    return torch.distributed.get_rank() if torch.distributed.is_initialized() else 0


def world() -> int:
    return torch.distributed.get_world_size() if torch.distributed.is_initialized() else 1


def start_processes(device: torch.device) -> torch.device:
    """Join the other processes where a launcher (accelerate launch, torchrun) started several: it sets
    WORLD_SIZE, RANK, LOCAL_RANK, MASTER_ADDR and MASTER_PORT. The device this process trains on."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return device
    if device.type == "cuda":
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        torch.cuda.set_device(device)
    torch.distributed.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return device


def data_parallel(model: torch.nn.Module) -> torch.nn.Module:
    """The module that training calls: DDP averages the gradients over the processes (one process:
    the model itself, so nothing changes)."""
    return torch.nn.parallel.DistributedDataParallel(model) if world() > 1 else model


def autocast(cfg, device):
    """bf16 autocast where --precision asks for it (auto: on a GPU); fp32 otherwise."""
    bf16 = cfg.precision == "bf16" or (cfg.precision == "auto" and torch.device(device).type == "cuda")
    return torch.autocast(torch.device(device).type, torch.bfloat16) if bf16 else contextlib.nullcontext()


@torch.no_grad()
def replicas_differ(model: torch.nn.Module) -> float:
    """The largest difference of any weight between a process's replica and rank 0's (0: they agree)."""
    mine = torch.cat([p.detach().reshape(-1).float() for p in model.parameters()])
    theirs = mine.clone()
    torch.distributed.broadcast(theirs, 0)
    most = (mine - theirs).abs().max()
    torch.distributed.all_reduce(most, torch.distributed.ReduceOp.MAX)
    return float(most)


def l2_penalty(model: torch.nn.Module, weight: float) -> torch.Tensor:
    """The original's L2 on kernels (weight matrices and convolutions, not biases):
    weight * mean over kernels of 0.5 * mean(W^2)."""
    kernels = [p for p in model.parameters() if p.dim() > 1]
    return weight * torch.stack([0.5 * (k * k).mean() for k in kernels]).mean()


def batch_tensors(frames, starts, actions, labels, device):
    images = torch.from_numpy(frames.image[starts]).to(device, non_blocking=True)
    return images, torch.from_numpy(actions).to(device), torch.from_numpy(labels).to(device)


def jitter_colours(images: torch.Tensor, strength: float, generator: torch.Generator) -> torch.Tensor:
    """uint8 (B, H, W, 3) with each image's channels scaled by gains in [1 - s, 1 + s] and its
    brightness by another: the same scene under other paint and light, as the held-out palettes are."""
    b, _, w, c = images.shape
    gains = 1 + strength * (2 * torch.rand(b, 1, 1, c, generator=generator) - 1)
    gains = gains * (1 + strength * (2 * torch.rand(b, 1, 1, 1, generator=generator) - 1))
    # the gains laid out along a whole row (b, 1, w, c): broadcast over rows only, the product runs in long
    # vector loops, not in loops of 3 channels (the same product to the bit; jittered training 1.22x on a Zen 3,
    # benchmarks/README.md)
    row = gains.expand(b, 1, w, c).contiguous().to(images.device)
    return images.float().mul_(row).clamp_(0, 255).to(torch.uint8)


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
    loss = eq1_loss(logits, labels)
    prob = torch.sigmoid(logits).numpy()
    return {"holdout_loss": float(loss), "holdout_accuracy": float(((prob > 0.5) == (labels.numpy() > 0.5)).mean()),
            "holdout_auroc": auroc(prob, labels.numpy()), "holdout_windows": int(len(starts))}


def build_model(cfg: TrainConfig, device):
    """The method's model: fresh, or the weights of --init (finetuning keeps its model config)."""
    model_class = M.DisengagementModel if cfg.method == "land" else baselines.MODELS[cfg.method]
    if cfg.init:  # verified: intact, finite, and fitting its metadata (land/model.py)
        model, meta = M.load(cfg.init, cfg.method, model_class=model_class)
        return model.train().to(device), M.ModelConfig(**meta["model_config"])
    mcfg = M.ModelConfig(encoder=cfg.encoder, horizon=cfg.horizon, imagenet_weights=cfg.imagenet_weights,
                         action_features=cfg.action_features)
    return model_class(mcfg).to(device), mcfg


def keep_freed_memory() -> None:
    """Have glibc keep the memory a training step frees for the next step, instead of handing it back
    to the kernel: a step allocates and frees tens of megabytes of activations and gradients, and every
    fresh page is a page fault (about 6,000 a step at batch 32, a tenth of the step on one core).
    Allocations up to 32 MB (the most glibc allows) come from the heap, which is trimmed only beyond
    1 GB free. Where there is no glibc, nothing changes."""
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(-3, 32 << 20)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 1 << 30)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError, TypeError):
        pass


def loop(steps: int, batch_size: int, update, evaluate_fn, eval_every: int, desc: str, log: list) -> dict:
    """The optimisation loop every method shares: progress bar, log, periodic holdout evaluation."""
    keep_freed_memory()
    t0, metrics, recent = time.perf_counter(), {}, []
    with tqdm(range(1, steps + 1), desc=desc, unit="step", disable=rank() > 0) as bar:
        for step in bar:
            recent.append(update())
            if not math.isfinite(recent[-1]):  # diverged: stop now, nothing of it is worth saving
                raise ValueError(f"{desc}: the training loss is {recent[-1]} at step {step}: the model diverged "
                                 f"(lower --lr?); nothing saved")
            if step % 50 == 0 or step == steps:
                rate = step * batch_size * world() / (time.perf_counter() - t0)
                loss, recent = float(np.mean(recent)), []  # the mean since the last entry: one batch is noisy
                log.append({"stage": desc, "step": step, "loss": loss, "samples_per_s": rate})
                shown = {k.replace("holdout_", "hold_"): f"{v:.3f}" for k, v in metrics.items()
                         if isinstance(v, float)}
                bar.set_postfix(loss=f"{loss:.3f}", samples_s=f"{rate:.0f}", **shown, refresh=False)
            if evaluate_fn is not None and (step % eval_every == 0 or step == steps):
                metrics = evaluate_fn()
                log.append({"stage": desc, "step": step, **metrics})
    return {**metrics, "samples_per_s": steps * batch_size * world() / (time.perf_counter() - t0)}


def fit_land(cfg, model, frames, train_mask, hold_mask, device, rng, log) -> dict:
    """Eq. 1 on padded, balanced windows (land/windows.py), plus the original's L2 on kernels."""
    cfg.horizon = model.config.horizon  # a finetuned model keeps its own
    if cfg.newest_share:  # the newest run's few disengagements are the point of finetuning on it: all train
        newest = frames.source == frames.source.max()
        train_mask, hold_mask = train_mask | newest, hold_mask & ~newest
    train_w = Windows.of(frames, cfg.horizon, train_mask)
    hold_w = Windows.of(frames, cfg.horizon, hold_mask)
    focus = (frames.source[train_w.starts] == frames.source.max()) if cfg.newest_share else None
    if not train_w.positive.any():
        raise DatasetError("every disengagement landed in the holdout split: record more data")
    pad = frames.turn[train_mask]  # padding actions are drawn from the (training) dataset's actions
    # fused: Adam's update in one kernel, not ten small ops per tensor (the same update to float rounding)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, fused=True)
    print(f"{len(train_w.starts)} training and {len(hold_w.starts)} holdout windows")

    jitter = torch.Generator().manual_seed(cfg.seed + rank())
    start = {k: v.detach().clone() for k, v in model.state_dict().items()} if cfg.wise < 1 else None
    net = data_parallel(model)

    def update() -> float:
        starts = train_w.balanced(cfg.batch_size, rng, focus, cfg.newest_share)
        idx, acts, labels = train_w.build(frames, starts, rng, pad)
        images, acts, labels = batch_tensors(frames, idx, acts, labels, device)
        if cfg.colour_jitter:
            images = jitter_colours(images, cfg.colour_jitter, jitter)
        if cfg.mirror:  # the camera is centred and symmetric: a mirrored window is a real one of a mirrored world
            flip = torch.rand(len(images), generator=jitter) < 0.5
            images = torch.where(flip[:, None, None, None], images.flip(2), images)
            acts = torch.where(flip[:, None], -acts, acts)
        with autocast(cfg, device):
            logits = net(images, acts).float()
        ce = eq1_loss(logits, labels)
        loss = ce + l2_penalty(model, cfg.l2)  # eq. 1 + L2
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return ce.item()

    hold = (lambda: evaluate(model, frames, hold_w, pad, device, cfg.eval_windows)) if len(hold_w.starts) else None
    hold = hold if rank() == 0 else None  # one process evaluates
    metrics = loop(cfg.steps, cfg.batch_size, update, hold, cfg.eval_every, "train land", log)
    if start is None:
        return metrics
    interpolate(model, start, cfg.wise)
    return {**metrics, **(hold() if hold else {}), "wise": cfg.wise}  # the holdout figures of the model kept


@torch.no_grad()
def interpolate(model: torch.nn.Module, start: dict, share: float) -> None:
    """WiSE-FT: model <- (1 - share) * start + share * model, weight by weight (a finetuned model and its
    start lie in one basin, so the mean of the two is a model too); BatchNorm's counters stay."""
    for name, value in model.state_dict().items():
        if value.is_floating_point():
            value.copy_(torch.lerp(start[name].to(value.device), value, share))


def fit_bc(cfg, model, frames, train_mask, hold_mask, device, rng, log) -> dict:
    """Behavioural cloning: classify the recorded heading change, leaving out 2 m before failures."""
    keep = baselines.bc_keep(frames)
    train_idx, hold_idx = np.flatnonzero(keep & train_mask), np.flatnonzero(keep & hold_mask)
    labels = torch.from_numpy(baselines.bc_labels(frames.turn))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    print(f"behavioural cloning on {len(train_idx)} frames ({(~keep).sum()} within 2 m of a disengagement left out)")
    net = data_parallel(model)

    def update() -> float:
        idx = rng.choice(train_idx, cfg.batch_size)
        with autocast(cfg, device):
            logits = net(torch.from_numpy(frames.image[idx]).to(device)).float()
        loss = torch.nn.functional.cross_entropy(logits, labels[idx].to(device))
        opt.zero_grad(set_to_none=True)
        (loss + l2_penalty(model, cfg.l2)).backward()
        opt.step()
        return loss.item()

    @torch.no_grad()
    def hold() -> dict:
        model.eval()
        idx = hold_idx[:cfg.eval_windows]
        logits = torch.cat([model(torch.from_numpy(frames.image[idx[s:s + 512]]).to(device)).cpu()
                            for s in range(0, len(idx), 512)])
        model.train()
        return {"holdout_loss": float(torch.nn.functional.cross_entropy(logits, labels[idx])),
                "holdout_accuracy": float((logits.argmax(1) == labels[idx]).float().mean())}

    return loop(cfg.steps, cfg.batch_size, update, hold if len(hold_idx) and rank() == 0 else None, cfg.eval_every,
                "train bc", log)


def fit_kendall(cfg, model, frames, train_mask, hold_mask, device, rng, log) -> dict:
    """Kendall et al.: the VAE on the images, then DDPG offline on its latent states."""
    train_idx, hold_idx = np.flatnonzero(train_mask), np.flatnonzero(hold_mask)
    vae_opt = torch.optim.Adam(model.vae.parameters(), lr=cfg.lr)

    def vae_update() -> float:
        loss = model.vae.loss(torch.from_numpy(frames.image[rng.choice(train_idx, cfg.batch_size)]).to(device))
        vae_opt.zero_grad(set_to_none=True)
        loss.backward()
        vae_opt.step()
        return loss.item()

    @torch.no_grad()
    def vae_hold() -> dict:
        idx = hold_idx[:512]
        return {"holdout_loss": float(model.vae.loss(torch.from_numpy(frames.image[idx]).to(device)))}

    vae_metrics = loop(cfg.steps, cfg.batch_size, vae_update, vae_hold if len(hold_idx) else None,
                       cfg.eval_every, "train kendall VAE", log)
    with torch.no_grad():  # every frame's latent state, once
        latents = torch.cat([model.vae.encode(torch.from_numpy(frames.image[s:s + 512]).to(device))[0].cpu()
                             for s in range(0, len(frames), 512)])
    data = baselines.transitions(frames, latents, train_mask).to(device)
    target = baselines.target_copy(model)
    actor_opt = torch.optim.Adam(model.actor.parameters(), lr=3e-4)
    critic_opt = torch.optim.Adam(model.critic.parameters(), lr=3e-4)
    batch = 256
    print(f"DDPG on {len(data)} transitions ({int(data.done.sum())} terminal, reward -1)")

    def rl_update() -> float:
        idx = torch.from_numpy(rng.integers(0, len(data), batch)).to(device)
        critic_loss, _ = baselines.ddpg_update(model, target, data[idx], actor_opt, critic_opt)
        return critic_loss

    rl = loop(cfg.rl_steps, batch, rl_update, None, cfg.eval_every, "train kendall DDPG", log)
    return {**vae_metrics, "ddpg_critic_loss": log[-1]["loss"], "ddpg_samples_per_s": rl["samples_per_s"]}


def plot_curves(log: list[dict], path: Path) -> None:
    """The run's loss curves (a log axis labelled 0.1, 0.2, 0.5, 1, ...) and holdout metrics, titled
    with the run directory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator

    plain = FuncFormatter(lambda v, _: f"{v:g}")
    stages = list(dict.fromkeys(r["stage"] for r in log))
    keys = [k for k in ("holdout_auroc", "holdout_accuracy") if any(k in r for r in log)]
    fig, axes = plt.subplots(1, len(stages) + len(keys), figsize=(4 * (len(stages) + len(keys)), 3.2), squeeze=False)
    for ax, stage in zip(axes[0], stages):
        rows = [r for r in log if r["stage"] == stage]
        ax.plot([r["step"] for r in rows if "loss" in r], [r["loss"] for r in rows if "loss" in r], lw=0.8,
                label="train")
        held = [r for r in rows if "holdout_loss" in r]
        if held:
            ax.plot([r["step"] for r in held], [r["holdout_loss"] for r in held], "o-", label="holdout")
        losses = [r[k] for r in rows for k in ("loss", "holdout_loss") if k in r]
        ax.set(xlabel="step", ylabel="loss", title=stage, yscale="log" if min(losses) > 0 else "symlog")
        if min(losses) > 0:  # every loss here is >= 0; 1-2-5 ticks read at a glance
            ax.yaxis.set_major_locator(LogLocator(subs=(1, 2, 5)))
            ax.yaxis.set_major_formatter(plain)
            ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
        ax.legend()
    for ax, key in zip(axes[0][len(stages):], keys):
        rows = [r for r in log if key in r]
        ax.plot([r["step"] for r in rows], [r[key] for r in rows], "o-")
        ax.set(xlabel="step", ylabel=key.replace("_", " "))
    fig.suptitle(f"{path.parent}: {', '.join(stages)}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train(cfg: TrainConfig) -> dict:
    config.check(cfg)  # a config built in code, not parsed, gets the command line's checks here
    out = Path(cfg.out)
    if (existing := [n for n in RUN_FILES if (out / n).exists()]) and not cfg.overwrite:
        raise ValueError(f"{out} holds a run already ({', '.join(existing)}): pass --overwrite to replace it, "
                         "or choose another --out")
    if cfg.wise < 1 and not (cfg.init and cfg.method == "land"):
        raise ValueError("--wise interpolates a finetuning with its start: it needs --init and --method land")
    if cfg.method == "kendall" and int(os.environ.get("WORLD_SIZE", "1")) > 1:
        raise ValueError("--method kendall trains in one process (its VAE and DDPG are not data-parallel)")
    if cfg.pretrained:  # into torchvision's cache once; the file's path goes into the model config
        cfg.imagenet_weights = M.imagenet_weights_file()
    device = start_processes(device_of(cfg.device))
    try:
        metrics = train_here(cfg, out, device)
        if world() > 1:  # leave together: a process that left while rank 0 still wrote aborted at exit
            gc.collect()  # the DDP wrappers (reference cycles) go before their process group
            torch.distributed.barrier()
        return metrics
    finally:
        if torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()


def train_here(cfg: TrainConfig, out: Path, device) -> dict:
    """train() in this process (one of several under a launcher: the same model, its own batches)."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed if rank() == 0 else [cfg.seed, rank()])
    if rank() > 0:  # rank 0 speaks for all
        sys.stdout = open(os.devnull, "w")
    streamed = cfg.stream or cfg.stream_cache
    frames = load_lazy(cfg.data, cache=cfg.stream_cache) if streamed else load(cfg.data)
    if not frames.disengaged.any():
        raise DatasetError(f"no disengagement in {', '.join(cfg.data)}: LaND learns from disengagements, so "
                           "record with a policy that fails sometimes")
    model, mcfg = build_model(cfg, device)
    train_mask, hold_mask = split_by_stretch(frames, cfg.holdout, cfg.seed)
    print(f"{len(frames)} frames ({frames.disengaged.sum()} disengagements); {cfg.method}: "
          f"{sum(p.numel() for p in model.parameters()) / 1e6:.2f} M parameters ({mcfg.encoder}) on {device}")
    fit = {"land": fit_land, "bc": fit_bc, "kendall": fit_kendall}[cfg.method]
    log: list[dict] = []
    metrics = fit(cfg, model, frames, train_mask, hold_mask, device, rng, log)
    metrics = {**metrics, "frames": len(frames), "disengagements": int(frames.disengaged.sum())}
    if world() > 1:
        metrics = {**metrics, "processes": world(), "replicas_max_difference": replicas_differ(model)}
    if rank() > 0:  # only the main process writes
        return metrics
    M.save(out / "model.safetensors", model.cpu(), cfg.method, mcfg, asdict(cfg), metrics)
    with open(out / "log.jsonl", "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in log)
    plot_curves(log, out / "curves.png")
    print(f"saved {out / 'model.safetensors'}: " + ", ".join(
        f"{k} {v:.3f}" for k, v in metrics.items() if k.startswith("holdout") and isinstance(v, float)))
    return metrics


def run(cfg: TrainConfig) -> int:
    try:
        train(cfg)
    except (DatasetError, M.CheckpointError, ValueError) as e:
        return flags.fail(e)
    return 0


def main(argv=None) -> int:
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
