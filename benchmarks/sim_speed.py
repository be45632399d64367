"""Simulator speed on one core: sim2d.SidewalkEnv against gym-pusht's pixel observations.

Targets checked (printed, never asserted):
  (a) SidewalkEnv, rendering its 96x192x3 camera image in every step, runs >= 2,000 steps/s on one core;
  (b) it is >= 5x as fast as gym-pusht (obs_type="pixels", 96x192) measured side by side in this run.

Both run pinned to the same core with one thread, a fixed action sequence drawn up front (so the
policy costs nothing), and the same repeats over fresh seeds; resets inside a repeat (our scene
chaining, PushT's 300-step time limit) are timed, the reset before a repeat is not. Repeats
alternate ours / PushT so that drift in a shared machine's load hits both alike; medians are quoted.

gym-pusht needs pymunk 6 (this project uses 7), so it runs as a subprocess in its own venv:
    bash benchmarks/setup_pusht_venv.sh
    python benchmarks/sim_speed.py
"""

import argparse
import os
import sys

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"  # before numpy / cv2 load
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PUSHT_PYTHON = ROOT / "benchmarks" / ".pusht-venv" / "bin" / "python"
from _machine import describe  # noqa: E402

from sim2d.scene import TEST_SEED_BASE  # noqa: E402

# Runs in the pusht venv: argv = core, seed, steps, warmup; prints one JSON line.
PUSHT_CHILD = r"""
import os, sys, json, time
core, seed, steps, warmup = map(int, sys.argv[1:])
os.sched_setaffinity(0, {core})
import cv2
cv2.setNumThreads(1)
import gymnasium, gym_pusht, numpy, pymunk
from importlib.metadata import version
env = gymnasium.make("gym_pusht/PushT-v0", obs_type="pixels", observation_width=192, observation_height=96)
env.action_space.seed(seed)
actions = [env.action_space.sample() for _ in range(warmup + steps)]
obs, _ = env.reset(seed=seed)
assert obs.shape == (96, 192, 3), obs.shape
for k, a in enumerate(actions):
    if k == warmup:
        obs, _ = env.reset(seed=seed)  # fresh episode for the timed part
        t0 = time.perf_counter()
    obs, reward, terminated, truncated, info = env.step(a)
    if terminated or truncated:
        env.reset()
dt = time.perf_counter() - t0
print(json.dumps({"steps_per_s": steps / dt, "versions": {p: version(p) for p in
      ("gym-pusht", "gymnasium", "pymunk", "pygame", "numpy", "opencv-python")}}))
"""


def ours(seed: int, steps: int, warmup: int, numpy_render: bool = False) -> float:
    """Steps/s of SidewalkEnv over `steps` steps of scene `seed` (after an untimed warm-up), with the
    camera's C render (sim2d/render_kernel.c) where it was built, or its numpy path."""
    import numpy as np

    from sim2d import SidewalkEnv, render

    built = render.kernel
    render.kernel = (lambda: None) if numpy_render else built  # every Camera (one a scene) asks it
    rng = np.random.default_rng(seed)
    turns = rng.uniform(-0.5, 0.5, warmup + steps)
    turns[::2] = 0.0  # alternate straight / random turns
    actions = [np.array([t], np.float32) for t in turns]
    env = SidewalkEnv()
    env.reset(seed=seed)
    for a in actions[:warmup]:
        env.step(a)
    env.reset(seed=seed)  # regenerates the scene: empty tile cache, as on a fresh seed
    t0 = time.perf_counter()
    for a in actions[warmup:]:
        image, reward, terminated, truncated, info = env.step(a)
    dt = time.perf_counter() - t0
    render.kernel = built
    assert image.shape == (96, 192, 3), image.shape
    return steps / dt


def pusht(python: Path, core: int, seed: int, steps: int, warmup: int) -> dict:
    env = dict(os.environ, PYGAME_HIDE_SUPPORT_PROMPT="1", SDL_VIDEODRIVER="dummy")
    out = subprocess.run([str(python), "-c", PUSHT_CHILD, str(core), str(seed), str(steps), str(warmup)],
                         capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=3000, help="timed steps per repeat")
    p.add_argument("--repeats", type=int, default=5, help="repeats, each on a fresh seed (median reported)")
    p.add_argument("--warmup", type=int, default=100, help="untimed steps before each repeat")
    p.add_argument("--seed", type=int, default=TEST_SEED_BASE,
                   help=f"first seed (SidewalkEnv's test scenes start at {TEST_SEED_BASE})")
    p.add_argument("--core", type=int, default=0, help="CPU core to pin both simulators to")
    p.add_argument("--pusht-python", type=Path, default=PUSHT_PYTHON, help="python of the gym-pusht venv")
    p.add_argument("--no-pusht", action="store_true", help="measure SidewalkEnv only")
    p.add_argument("--numpy-render", action="store_true",
                   help="also time SidewalkEnv with its numpy render (the path without a C compiler) in each repeat")
    args = p.parse_args()

    os.sched_setaffinity(0, {args.core})
    import cv2

    cv2.setNumThreads(1)
    print(describe("numpy", "pymunk", "opencv-python-headless", "gymnasium", note=f"pinned to core {args.core}"))

    have_pusht = not args.no_pusht and args.pusht_python.exists()
    if not args.no_pusht and not have_pusht:
        print(f"gym-pusht venv not found at {args.pusht_python}; create it with\n"
              f"    bash benchmarks/setup_pusht_venv.sh\nmeasuring SidewalkEnv only.")
    from sim2d import render

    print(f"camera render: {'C (' + Path(render.kernel()._name).name + ')' if render.kernel() else 'numpy'}")
    rates, pusht_rates, pusht_versions, numpy_rates = [], [], None, []
    for r in range(args.repeats):
        seed = args.seed + r
        rates.append(ours(seed, args.steps, args.warmup))
        line = f"repeat {r + 1}/{args.repeats}  seed {seed}  SidewalkEnv {rates[-1]:7.0f} steps/s"
        if args.numpy_render:
            numpy_rates.append(ours(seed, args.steps, args.warmup, numpy_render=True))
            line += f" (numpy render {numpy_rates[-1]:5.0f})"
        if have_pusht:
            res = pusht(args.pusht_python, args.core, seed, args.steps, args.warmup)
            pusht_rates.append(res["steps_per_s"])
            pusht_versions = res["versions"]
            line += f"   PushT pixels {pusht_rates[-1]:6.0f} steps/s   ratio {rates[-1] / pusht_rates[-1]:5.2f}x"
        print(line, flush=True)

    med = statistics.median(rates)
    print(f"\nSidewalkEnv (96x192 camera rendered every step): median {med:.0f} steps/s on one core "
          f"(min {min(rates):.0f}, max {max(rates):.0f}) -- target >= 2000: {'MET' if med >= 2000 else 'NOT MET'}")
    if numpy_rates:
        gain = statistics.median(a / b for a, b in zip(rates, numpy_rates))
        print(f"SidewalkEnv with the numpy render: median {statistics.median(numpy_rates):.0f} steps/s; the render "
              f"in use is {gain:.2f}x its speed (median of per-repeat ratios)")
    if have_pusht:
        pmed = statistics.median(pusht_rates)
        ratio = statistics.median(a / b for a, b in zip(rates, pusht_rates))
        print("gym-pusht venv: " + ", ".join(f"{k} {v}" for k, v in pusht_versions.items()))
        print(f"gym-pusht PushT-v0 (pixels, 96x192): median {pmed:.0f} steps/s on the same core "
              f"(min {min(pusht_rates):.0f}, max {max(pusht_rates):.0f})")
        print(f"ratio SidewalkEnv / PushT: median of per-repeat ratios {ratio:.2f}x "
              f"(ratio of medians {med / pmed:.2f}x) -- target >= 5x: {'MET' if ratio >= 5 else 'NOT MET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
