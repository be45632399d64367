"""The on-demand loader (land/data/streaming.py, train.py --stream) against the model step, and its memory.

Targets checked (printed, never asserted):
  (a) the loader alone (eq. 1's balanced windows, padding, the batch's images read from disk,
      tensors) delivers at least 5x the samples/s of training (train.fit_land with the CPU encoder,
      images in memory), measured in the same run, in turns: the PNGs decoded on demand (--stream)
      and the raw copy (--stream-cache DIR);
  (b) the memory it needs per km of data, against land.data.load's: the growth of the process's
      anonymous resident memory (RssAnon: what cannot be paged out; the pages of memory-mapped files
      are the page cache's, dropped under pressure) while loading the data once and three times over
      (the same datasets listed thrice), in a fresh process each: the difference over the 2x more km
      is the memory per km, the rest is fixed.

It records 1 km of random driving with collect.py (or takes --data). Training at batch 32 with
patch_cnn; training with --stream is shown beside it. --threads sets torch's threads and the loader's
(default: every core); with 1, both are per-core figures.

    python benchmarks/loader_speed.py [--batch-size 32] [--steps 100] [--rounds 3] [--threads N] [--data DIR ...]
"""

import argparse
import contextlib
import io
import multiprocessing
import statistics
import tempfile
from pathlib import Path

import numpy as np
import torch
from _machine import describe
from train_speed import pipeline_rate, training_rate

import collect
from land.data import load
from land.data.streaming import load_lazy
from land.spec import STEP_M


def rss_anon_kb() -> int:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("RssAnon:"))


def resident_growth(lazy: bool, data: list[str], queue) -> None:
    """In a fresh process: RssAnon growth (bytes) from loading the datasets, images included."""
    import lerobot.datasets.lerobot_dataset  # noqa: F401

    import land.data  # noqa: F401  (imports first: they are not the data's)

    before = rss_anon_kb()
    frames = load_lazy(data) if lazy else load(data)
    frames.image[np.arange(64)]  # a lazy loader has served a batch too
    queue.put((rss_anon_kb() - before) * 1024)


def growth(lazy: bool, data: list[str]) -> int:
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    p = ctx.Process(target=resident_growth, args=(lazy, data, queue))
    p.start()
    value = queue.get()
    p.join()
    return value


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batch-size", type=int, default=32, help="minibatch (paper: 32)")
    p.add_argument("--steps", type=int, default=100, help="steps per timed run, training and loader alike")
    p.add_argument("--rounds", type=int, default=3, help="timed rounds (after one warm-up round)")
    p.add_argument("--threads", type=int, help="torch's and the loader's threads (default: every core)")
    p.add_argument("--data", nargs="+", help="datasets to use (default: record 1 km of random driving)")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(describe("torch", "numpy", "opencv-python-headless", "pyarrow"), f"; torch threads {torch.get_num_threads()}")
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if not data:
            data = [str(Path(tmp) / "random")]
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                collect.main(["--sim", "--policy", "random", "--km", "1", "--seed", "21", "--out", data[0]])
        memory, lazy = load(data), load_lazy(data, args.threads)
        raw = load_lazy(data, args.threads, cache=Path(tmp) / "cache")
        km = len(memory) * STEP_M / 1000
        rates = {"loader --stream": [], "loader --stream-cache": [], "loader, in memory": [], "training": [],
                 "training --stream": []}
        for r in range(args.rounds + 1):  # in turns, so a load spike hits them alike; round 0 warms up
            got = {"loader --stream": pipeline_rate(lazy, args.batch_size, args.steps, r),
                   "loader --stream-cache": pipeline_rate(raw, args.batch_size, args.steps, r),
                   "loader, in memory": pipeline_rate(memory, args.batch_size, args.steps, r),
                   "training": training_rate(memory, args.batch_size, args.steps, r),
                   "training --stream": training_rate(lazy, args.batch_size, args.steps, r)}
            for name, rate in got.items():
                if r:
                    rates[name].append(rate)
        grown = {(name, k): growth(name == "load_lazy()", data * k) for name in ("load()", "load_lazy()")
                 for k in (1, 3)}
    print(f"{len(memory)} frames ({km:.2f} km), batch {args.batch_size}, patch_cnn, {args.steps} steps a run, "
          f"{args.rounds} rounds; loader threads {lazy.image.pool._max_workers}, "
          f"torch threads {torch.get_num_threads()}")
    med = {name: statistics.median(v) for name, v in rates.items()}
    for name, v in rates.items():
        print(f"  {name:20s} median {med[name]:7.0f} samples/s (runs: {', '.join(f'{x:.0f}' for x in v)})")
    for name in ("loader --stream", "loader --stream-cache"):
        ratio = med[name] / med["training"]
        print(f"(a) {name} alone: {ratio:.1f}x training's samples/s -- target >= 5x: "
              f"{'MET' if ratio >= 5 else 'NOT MET'}")
    print(f"    training --stream runs at {med['training --stream'] / med['training']:.2f}x training from memory")
    per_km = {}
    for name in ("load()", "load_lazy()"):
        once, thrice = grown[(name, 1)], grown[(name, 3)]
        per_km[name] = (thrice - once) / (2 * km)
        print(f"(b) {name:12s} resident growth {once / 2**20:7.1f} MB for {km:.2f} km, {thrice / 2**20:7.1f} MB "
              f"for {3 * km:.2f} km: {per_km[name] / 2**20:7.2f} MB per km, "
              f"{(once - per_km[name] * km) / 2**20:6.1f} MB fixed")
    if per_km["load_lazy()"] < 2**20:  # below a MB per km the difference is the measurement's own noise
        print(f"    per km, land.data.load needs {per_km['load()'] / 2**20:.0f} MB and load_lazy none that this "
              "measures (under 1 MB: the raw copy is memory-mapped, the page cache's)")
    else:
        print(f"    per km, land.data.load needs {per_km['load()'] / per_km['load_lazy()']:.0f}x the memory "
              "of load_lazy (which adds no resident memory for the raw copy: it is memory-mapped)")


if __name__ == "__main__":
    main()
