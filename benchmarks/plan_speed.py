"""One LaND planning step (land/planner.py) at N = 8192, H = 4, image encoding included.

Targets checked (printed, never asserted), with the CPU encoder (patch_cnn):
  (a) the median planning step takes at most 10 ms on an Intel CPU, 15 ms on an AMD one (issue 12's
      targets, for the 2-core Sapphire Rapids and EPYC it names), 20 ms (50 Hz) on any other;
  (b) the LSTM rollout achieves at least half the machine's float32 matmul GFLOP/s, measured in the
      same run (a 2048 x 2048 x 2048 matmul).

The rollout's FLOPs are counted the conventional way for an LSTM over N sequences of length H,
2 * N * H * (input + hidden) * 4 * hidden for the gates (the work land/planner.py does), plus the
action embedding and the output head, divided by the measured time of that part of the step; the
bias additions and the gates' nonlinearities are not counted.

It prints which rollout the planner chose on this machine (land/rollout.py: choose) and the medians
that chose it, when they were measured; LAND_KERNEL_MARCH=haswell times an AVX2-only build of the kernels.

    python benchmarks/plan_speed.py [--encoder patch_cnn|small_cnn|mobilenet_v2] [--num-samples 8192]
"""

import argparse
import statistics
import time

import numpy as np
import torch
from _machine import describe

from land.model import DisengagementModel, ModelConfig
from land.planner import Planner, PlannerConfig
from land.robot import Observation
from land.rollout import NAMES, FastRollout


def median_ms(fn, repeats: int, warmup: int = 5) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def interleaved_ms(fns: dict, repeats: int, warmup: int = 5) -> dict:
    """Median ms of each function, called in turn (a load spike on a shared machine hits them alike)."""
    times = {name: [] for name in fns}
    for r in range(warmup + repeats):
        for name, fn in fns.items():
            t = time.perf_counter()
            fn()
            if r >= warmup:
                times[name].append(time.perf_counter() - t)
    return {name: 1e3 * statistics.median(t) for name, t in times.items()}


def step_target_ms() -> float:
    """Target (a) for this CPU's vendor."""
    try:
        with open("/proc/cpuinfo") as f:
            vendor = next((line.split(":", 1)[1].strip() for line in f if line.startswith("vendor_id")), "")
    except OSError:
        vendor = ""
    return {"GenuineIntel": 10.0, "AuthenticAMD": 15.0}.get(vendor, 20.0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--encoder", default="patch_cnn", help="patch_cnn (the CPU default), small_cnn or mobilenet_v2")
    p.add_argument("--num-samples", "--samples", dest="samples", type=int, default=PlannerConfig.num_samples,
                   help="N, sampled action sequences (land/planner.py)")
    p.add_argument("--action-features", default="path", choices=["path", "turn"],
                   help="the action embedding's input: path (train.py's default) or turn (the paper's)")
    p.add_argument("--repeats", type=int, default=50, help="timed planning steps")
    p.add_argument("--chunk", type=int, default=PlannerConfig.chunk, help="samples per rollout chunk")
    p.add_argument("--no-fused-kernels", dest="fused", action="store_false",
                   help="time the PyTorch-only rollout as the planner (both rollouts are printed anyway)")
    args = p.parse_args()
    print(describe("torch", "numpy"), f"; torch threads {torch.get_num_threads()}")
    torch.manual_seed(0)
    model = DisengagementModel(ModelConfig(encoder=args.encoder, action_features=args.action_features)).eval()
    planner = Planner(model, PlannerConfig(num_samples=args.samples, chunk=args.chunk, fused=args.fused))
    # the other rollout: PyTorch ops if the planner's uses the kernels, else every stage fused
    other = FastRollout(model, not planner.rollout.fused)
    choice = planner.choice
    if choice is None:
        print("planner's rollout: PyTorch ops (--no-fused-kernels)")
    else:
        why = "; ".join(f"{name} {ms:.2f} ms" for name, ms in choice["medians_ms"].items()) or "no kernels built"
        when = "measured now" if choice["measured"] else "as measured before, read from the cache"
        if "spread" in choice:
            when += f"; spread {choice['spread']:.0%}, other work {choice['other_cores']:.1f} cores"
        print(f"planner's rollout: {NAMES[planner.rollout.fused]}, the fastest here ({when}, medians: {why})")
    rng = np.random.default_rng(0)
    obs = Observation(rng.integers(0, 255, (96, 192, 3), dtype=np.uint8), True, False, 0, np.zeros(3), 0.0)

    step_ms = median_ms(lambda: planner(obs), args.repeats)
    h0, c0, actions, _ = planner.last  # the last planning step's encoded image and candidates
    with torch.inference_mode():
        chunk = planner.config.chunk
        rollout_ms, other_ms = interleaved_ms({"planner": lambda: planner.rollout(h0, c0, actions, chunk),
                                               "other": lambda: other(h0, c0, actions, chunk)}, args.repeats).values()
        encode_ms = median_ms(lambda: model.initial_state(torch.from_numpy(obs.image)[None]), args.repeats)
    n, h, hid, emb = args.samples, model.config.horizon, model.config.lstm, model.config.action_embedding
    flops = 2 * n * h * ((emb + hid) * 4 * hid + (1 * emb + emb * emb) + (hid * model.config.head + model.config.head))
    a, b = torch.randn(2048, 2048), torch.randn(2048, 2048)
    matmul_ms = median_ms(lambda: a @ b, 20)
    matmul_gflops = 2 * 2048**3 / (matmul_ms / 1e3) / 1e9
    rollout_gflops = flops / (rollout_ms / 1e3) / 1e9

    target = step_target_ms()
    print(f"planning step (N = {n}, H = {h}, {args.encoder}, image encoding included): median {step_ms:.1f} ms "
          f"= {1e3 / step_ms:.0f} Hz -- target <= {target:.0f} ms: {'MET' if step_ms <= target else 'NOT MET'}")
    print(f"  of which: image encoding {encode_ms:.2f} ms, rollout {rollout_ms:.1f} ms "
          f"({NAMES[planner.rollout.fused]}; {NAMES[other.fused]}: {other_ms:.1f} ms)")
    print(f"LSTM rollout: {flops / 1e9:.2f} GFLOP in {rollout_ms:.1f} ms = {rollout_gflops:.0f} GFLOP/s; "
          f"float32 matmul 2048^3: {matmul_gflops:.0f} GFLOP/s; ratio {rollout_gflops / matmul_gflops:.2f} -- "
          f"target >= 0.5: {'MET' if rollout_gflops >= matmul_gflops / 2 else 'NOT MET'}")


if __name__ == "__main__":
    main()
