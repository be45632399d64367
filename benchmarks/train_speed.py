"""Training throughput of train.py's own LaND loop with the CPU encoder, and its data pipeline alone.

Targets checked (printed, never asserted):
  (a) at least 1,500 training samples per second at batch 32 (issue 12), measured on train.fit_land
      itself: balanced windows, padding, image gather, forward, eq. 1 + L2, backward, Adam, the
      progress bar; no holdout evaluation;
  (b) the data pipeline alone (balanced window sampling, padding, image gather, tensors) at least 5x
      faster than the whole training step, so it is never the bottleneck.

It records a small real dataset with collect.py (or takes --data) and loads it as train.py does.
Training runs --rounds times after one warm-up run; the median is reported.

    python benchmarks/train_speed.py [--batch-size 32] [--steps 200] [--rounds 3] [--data DIR ...]
"""

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _machine import describe

import collect
import train
from land.data import load
from land.windows import Windows, split_by_stretch


def training_rate(frames, batch: int, steps: int, seed: int = 0, encoder: str = "patch_cnn",
                  colour_jitter: float = 0.0) -> float:
    """Samples/s of one run of train.py's fit_land (no holdout evaluation), its batches drawn with seed."""
    train_mask, _ = split_by_stretch(frames, 0.1, 0)
    cfg = train.TrainConfig(batch_size=batch, steps=steps, device="cpu", encoder=encoder, colour_jitter=colour_jitter)
    torch.manual_seed(0)
    model, _ = train.build_model(cfg, "cpu")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):  # tqdm
        metrics = train.fit_land(cfg, model, frames, train_mask, np.zeros(len(frames), bool), "cpu",
                                 np.random.default_rng(seed), [])
    return metrics["samples_per_s"]


def training_rates(frames, batches: list[int], rounds: int, steps: int, encoder: str = "patch_cnn",
                   colour_jitter: float = 0.0) -> dict:
    """Samples/s of training_rate at each batch size: {batch: [rate per round]}, the batch sizes in turn
    each round (a load spike then hits them alike), after one warm-up round."""
    rates = {b: [] for b in batches}
    for r in range(rounds + 1):
        for b in batches:
            rate = training_rate(frames, b, steps, r, encoder, colour_jitter)
            if r:  # round 0 warms up
                rates[b].append(rate)
    return rates


def pipeline_rate(frames, batch: int, steps: int, seed: int = 0) -> float:
    """Samples/s of fit_land's batch preparation alone (windows, padding, image gather, tensors)."""
    rng = np.random.default_rng(seed)
    windows = Windows.of(frames, 4)
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        idx, acts, labels = windows.build(frames, windows.balanced(batch, rng), rng, frames.turn)
        train.batch_tensors(frames, idx, acts, labels, "cpu")
        times.append(time.perf_counter() - t)
    return batch / statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batch-size", type=int, default=32, help="minibatch (paper: 32)")
    p.add_argument("--steps", type=int, default=200, help="training steps per timed run")
    p.add_argument("--rounds", type=int, default=3, help="timed training runs (after one warm-up run)")
    p.add_argument("--data", nargs="+", help="datasets to use (default: record 1 km of random driving)")
    p.add_argument("--encoders", nargs="+", default=["patch_cnn"], choices=("patch_cnn", "small_cnn"),
                   help="encoders to time, in turn each round (the ratio is the figure to quote)")
    p.add_argument("--colour-jitter", type=float, default=0.0,
                   help="train.py --colour-jitter (0: train.py's default; 0.2: reproduce.py's paper scale)")
    args = p.parse_args()
    print(describe("torch", "numpy"), f"; torch threads {torch.get_num_threads()}")
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if not data:
            data = [str(Path(tmp) / "random")]
            collect.main(["--sim", "--policy", "random", "--km", "1", "--out", data[0]])
        frames = load(data)
    rates = {e: [] for e in args.encoders}
    for _ in range(args.rounds):  # the encoders interleaved, so that the machine's drift hits them alike
        for e in args.encoders:
            rates[e] += training_rates(frames, [args.batch_size], 1, args.steps, e,
                                       args.colour_jitter)[args.batch_size]
    print(f"{len(frames)} frames in memory, batch {args.batch_size}, {args.steps} steps a run, "
          f"colour jitter {args.colour_jitter:g}")
    for e, runs in rates.items():
        rate = statistics.median(runs)
        shown = ", ".join(f"{x:.0f}" for x in runs)
        verdict = "MET" if rate >= 1500 else "NOT MET"
        print(f"training {e} (train.fit_land): median {rate:.0f} samples/s (runs: {shown}; "
              f"{1e3 * args.batch_size / rate:.1f} ms a step) -- target >= 1500: {verdict}")
    if len(rates) > 1:
        first = statistics.median(rates[args.encoders[0]])
        print("  / " + args.encoders[0] + ": " + ", ".join(f"{e} {statistics.median(r) / first:.2f}x"
                                                          for e, r in list(rates.items())[1:]))
    rate = statistics.median(rates[args.encoders[0]])
    data_rate = pipeline_rate(frames, args.batch_size, args.steps)
    print(f"data pipeline alone: {data_rate:.0f} samples/s, {data_rate / rate:.0f}x the whole step -- "
          f"target >= 5x: {'MET' if data_rate >= 5 * rate else 'NOT MET'}")


if __name__ == "__main__":
    main()
