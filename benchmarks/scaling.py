"""How the planning step and training scale: one PNG (results/scaling/scaling.png) and a table.

  (a) the median LaND planning step (land/planner.py, image encoding included, patch_cnn) against
      N = 1024, 2048, ..., 65536 at H = 4, and (b) against H = 4, 8, 12, 16 at N = 8192: the rollout
      the planner chose on this machine (land/rollout.py: choose) and the PyTorch-ops one, timed in
      turn step by step (a load spike on a shared machine then hits both alike);
  (c) training throughput, samples/s of train.py's own LaND step (fit_land: balanced windows, forward,
      eq. 1 + L2, backward, Adam) with the default small encoder, against batch size 8, ..., 128, on
      1 km of random driving recorded with collect.py; the batch sizes in turn, the median of --rounds.

    python benchmarks/scaling.py [--threads 1] [--repeats 15] [--rounds 3] [--steps 30]   # about 2.5 minutes
"""

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.ticker import ScalarFormatter

ROOT = Path(__file__).resolve().parents[1]
from _machine import describe  # noqa: E402
from train_speed import training_rates  # noqa: E402

import collect  # noqa: E402
from land.data import load  # noqa: E402
from land.model import DisengagementModel, ModelConfig  # noqa: E402
from land.planner import Planner, PlannerConfig  # noqa: E402
from land.robot import Observation  # noqa: E402
from land.rollout import NAMES  # noqa: E402

SAMPLES = [1024 * 2**i for i in range(7)]  # 1024 ... 65536
HORIZONS = [4, 8, 12, 16]
BATCHES = [8, 16, 32, 64, 128]


def step_ms(n: int, horizon: int, repeats: int) -> dict:
    """Median planning step (ms) of the chosen rollout and of the PyTorch-ops one, and the choice."""
    torch.manual_seed(0)
    model = DisengagementModel(ModelConfig(horizon=horizon)).eval()
    chosen = Planner(model, PlannerConfig(num_samples=n))
    pytorch = Planner(model, PlannerConfig(num_samples=n, fused=False))
    rng = np.random.default_rng(0)
    obs = Observation(rng.integers(0, 255, (96, 192, 3), dtype=np.uint8), True, False, 0, np.zeros(3), 0.0)
    times = {"chosen": [], "pytorch": []}
    for r in range(3 + repeats):
        for name, planner in (("chosen", chosen), ("pytorch", pytorch)):
            t = time.perf_counter()
            planner(obs)
            if r >= 3:  # after warm-up
                times[name].append(1e3 * (time.perf_counter() - t))
    return {"N": n, "H": horizon, "choice": NAMES[chosen.rollout.fused],
            **{name: statistics.median(t) for name, t in times.items()}}


def plot(by_n: list[dict], by_h: list[dict], rates: dict, machine: str, path: Path) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    ax = axes[0]
    ns = [r["N"] for r in by_n]
    ax.loglog(ns, [r["chosen"] for r in by_n], "o-", label="planner's choice (fused kernels where faster)")
    ax.loglog(ns, [r["pytorch"] for r in by_n], "s--", label="PyTorch ops only (--no-fused-kernels)")
    ax.loglog(ns, [by_n[3]["chosen"] * n / ns[3] for n in ns], ":", color="grey", label="proportional to N")
    ax.axhline(20, color="red", lw=0.8, label="20 ms (50 Hz)")
    ax.set_xscale("log", base=2)
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.set(xlabel="N, sampled action sequences (log)", ylabel="median planning step, ms (log)",
           title="(a) planning step against N (H = 4)")
    ax = axes[1]
    hs = [r["H"] for r in by_h]
    ax.plot(hs, [r["chosen"] for r in by_h], "o-", label="planner's choice")
    ax.plot(hs, [r["pytorch"] for r in by_h], "s--", label="PyTorch ops only")
    ax.set_xticks(hs)
    ax.set_ylim(bottom=0)
    ax.set(xlabel="H, planning horizon (steps of 0.5 m)", ylabel="median planning step, ms",
           title="(b) planning step against H (N = 8192)")
    ax = axes[2]
    ax.semilogx(list(rates), list(rates.values()), "o-", label="train.py LaND step, patch_cnn")
    ax.set_xscale("log", base=2)
    ax.set_xticks(list(rates), [str(b) for b in rates])
    ax.set_ylim(bottom=0)
    ax.set(xlabel="batch size (log)", ylabel="training samples/s", title="(c) training throughput")
    axes[0].yaxis.set_major_formatter(ScalarFormatter())
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    load = machine.split("; load average ")[1].split(" ")[0]
    fig.suptitle(machine.split(", python")[0].removeprefix("machine: ") + f", torch threads {torch.get_num_threads()}"
                 f"; load average {load} at the start (a shared machine)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=15, help="timed planning steps per size and rollout")
    p.add_argument("--rounds", type=int, default=3, help="timed training runs per batch size")
    p.add_argument("--steps", type=int, default=30, help="training steps per run")
    p.add_argument("--threads", type=int, help="torch threads (default: torch's); a busy machine's timings "
                   "are steadier with 1: threads that wait on each other wait on the other jobs too")
    p.add_argument("--out", default=str(ROOT / "results/scaling/scaling.png"))
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    machine = describe("torch", "numpy")
    print(machine, f"; torch threads {torch.get_num_threads()}", flush=True)
    by_n = [step_ms(n, 4, args.repeats) for n in SAMPLES]
    by_h = [by_n[SAMPLES.index(8192)]] + [step_ms(8192, h, args.repeats) for h in HORIZONS[1:]]
    with tempfile.TemporaryDirectory() as tmp:
        data = [str(Path(tmp) / "random")]
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            collect.main(["--sim", "--policy", "random", "--km", "1", "--out", data[0]])
        rates = {b: statistics.median(r) for b, r in training_rates(load(data), BATCHES, args.rounds,
                                                                      args.steps).items()}
    plot(by_n, by_h, rates, machine, Path(args.out))

    print("\n| N | H | planning step, chosen | PyTorch ops only | ratio | rollout chosen |")
    print("|---:|---:|---:|---:|---:|---|")
    for r in by_n + by_h:
        print(f"| {r['N']} | {r['H']} | {r['chosen']:.1f} ms | {r['pytorch']:.1f} ms | "
              f"{r['pytorch'] / r['chosen']:.2f}x | {r['choice']} |")
    print("\n| batch | training samples/s |\n|---:|---:|")
    for b, rate in rates.items():
        print(f"| {b} | {rate:.0f} |")
    print(f"\nsaved {args.out}")


if __name__ == "__main__":
    main()
