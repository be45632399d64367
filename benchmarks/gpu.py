"""The paper's model on a GPU: MobileNetV2 training samples/s at batch 32, the planning step at N = 8192,
and the paper's 100,000 training steps extrapolated from them.

  (a) training: train.py's own loop (train.fit_land: balanced windows, padding, the image gather, the
      host-to-GPU copy, forward in train.py's --precision, eq. 1 + L2, backward, fused Adam), bf16 (the
      default on a GPU) and fp32, on synthetic frames in memory (random images, a disengagement every
      20 frames: the step's cost does not depend on what the pixels show);
  (b) planning: one step of land/planner.py's eqs. 2-3 with the whole sample on the GPU: the image
      encoded once, N filtered action sequences (Planner.sample), the model's LSTM rollout, the cost
      (Planner.cost) and the reward-weighted mean (Planner.update), synchronised, in fp32;
  (c) 100,000 steps at batch 32 (paper III-B) at the median rate of (a).

With no CUDA device it refuses in one line. --device cpu --tiny runs the same code small on the CPU
(the tests run it): its figures say nothing about a GPU.

    python benchmarks/gpu.py [--steps 200] [--rounds 3] [--samples 8192] [--encoder mobilenet_v2]
    python benchmarks/gpu.py --device cpu --tiny
"""

import argparse
import contextlib
import io
import statistics
import sys
import time

import numpy as np
import torch
from _machine import describe

import train
from land.data import Frames
from land.planner import Planner, PlannerConfig
from land.spec import TURN_LIMIT

PAPER_STEPS, PAPER_BATCH = 100_000, 32


def synthetic_frames(n: int, seed: int = 0) -> Frames:
    """n frames in stretches of 20, each ending in a disengagement."""
    rng = np.random.default_rng(seed)
    stretch = np.arange(n) // 20
    return Frames(image=rng.integers(0, 256, (n, 96, 192, 3), dtype=np.uint8),
                  turn=rng.uniform(-TURN_LIMIT, TURN_LIMIT, n).astype(np.float32),
                  disengaged=np.r_[stretch[1:] != stretch[:-1], True], reason=np.zeros(n, np.int64),
                  pose=np.zeros((n, 3), np.float32), scene_seed=np.zeros(n, np.int64), episode=stretch,
                  stretch=stretch, source=np.zeros(n, np.int64))


def training_rate(frames, encoder: str, precision: str, device, steps: int, batch: int, seed: int) -> float:
    cfg = train.TrainConfig(encoder=encoder, batch_size=batch, steps=steps, precision=precision, device=str(device))
    torch.manual_seed(seed)
    model, _ = train.build_model(cfg, device)
    everything, nothing = np.ones(len(frames), bool), np.zeros(len(frames), bool)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):  # tqdm
        metrics = train.fit_land(cfg, model, frames, everything, nothing, device, np.random.default_rng(seed), [])
    return metrics["samples_per_s"]


def planning_ms(model, n: int, device, repeats: int) -> float:
    """Median ms of one planning step (eqs. 2-3) with every tensor on `device`."""
    planner = Planner(model.cpu(), PlannerConfig(num_samples=n, fused=False))  # its eqs. 2-3, not its CPU rollout
    model.to(device)
    planner.weights, planner.mean = planner.weights.to(device), planner.mean.to(device)
    image = torch.randint(0, 256, (1, 96, 192, 3), dtype=torch.uint8, device=device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)

    @torch.inference_mode()
    def step():
        h0, c0 = model.initial_state(image)
        eps = torch.randn(n, model.config.horizon, device=device) * planner.config.sigma * TURN_LIMIT
        actions = planner.sample(planner.mean, eps)
        prob = torch.sigmoid(model.rollout(h0, c0, actions))
        planner.mean = planner.update(actions, planner.cost(prob, actions))
        float(planner.mean[0])  # the heading change goes to the robot: the step ends on the host

    times = []
    for r in range(repeats + 5):  # 5 warm-ups
        sync()
        t = time.perf_counter()
        step()
        if r >= 5:
            times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda", help="cuda (default), cuda:N, or cpu (with --tiny, for the tests)")
    p.add_argument("--tiny", action="store_true", help="a few steps, N = 256, small_cnn: checks the code, not a GPU")
    p.add_argument("--encoder", default="mobilenet_v2", help="mobilenet_v2 (the paper's) or small_cnn")
    p.add_argument("--steps", type=int, default=200, help="training steps per timed run")
    p.add_argument("--rounds", type=int, default=3, help="timed runs per precision, after a warm-up run")
    p.add_argument("--samples", type=int, default=8192, help="planner samples N (paper: 8192)")
    args = p.parse_args(argv)
    if args.tiny:
        args.encoder, args.steps, args.rounds, args.samples = "small_cnn", 4, 1, 256
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print("error: no CUDA device here: this benchmark measures a GPU (--device cpu --tiny checks its code on the "
              "CPU)", file=sys.stderr)
        return 1
    if device.type == "cpu" and not args.tiny:
        print("error: --device cpu runs only with --tiny (the CPU's figures are benchmarks/train_speed.py's)",
              file=sys.stderr)
        return 1
    gpu = torch.cuda.get_device_name(device) if device.type == "cuda" else "none (CPU)"
    print(describe("torch", "torchvision"), f"; GPU: {gpu}")
    frames = synthetic_frames(400 if args.tiny else 4000)
    rates = {precision: [] for precision in ("bf16", "fp32")}
    for r in range(args.rounds + 1):  # in turns; round 0 warms up
        for precision in rates:
            rate = training_rate(frames, args.encoder, precision, device, args.steps, PAPER_BATCH, r)
            if r:
                rates[precision].append(rate)
    med = {precision: statistics.median(v) for precision, v in rates.items()}
    for precision, v in rates.items():
        hours = PAPER_STEPS * PAPER_BATCH / med[precision] / 3600
        print(f"training {args.encoder}, batch {PAPER_BATCH}, {precision}: median {med[precision]:.0f} samples/s "
              f"(runs: {', '.join(f'{x:.0f}' for x in v)}; {1e3 * PAPER_BATCH / med[precision]:.1f} ms a step); "
              f"{PAPER_STEPS:,} steps: {hours:.2f} h")
    model, _ = train.build_model(train.TrainConfig(encoder=args.encoder), "cpu")
    ms = planning_ms(model.eval(), args.samples, device, 10 if args.tiny else 100)
    print(f"planning step ({args.encoder}, N = {args.samples}, H = {model.config.horizon}, fp32): median {ms:.2f} ms "
          f"({1e3 / ms:.0f} Hz)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
