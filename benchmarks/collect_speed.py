"""Wall time of the real collection command at the paper's scale (17.4 km = 34,800 frames).

Target checked (printed, never asserted): the scripted-policy sim collection of 17.4 km finishes in
under 3 minutes. Runs, from the repository root and in a subprocess,

    python collect.py --sim --policy scripted --km 17.4 --out <tmpdir>/bench_scripted

with all the machine's cores (collection encodes PNGs on background threads), reads the dataset back
to count its frames, and deletes it.

    python benchmarks/collect_speed.py            (about 2 minutes)
    python benchmarks/collect_speed.py --km 1     (a quick check; the target scales to 3 min x km / 17.4)
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER_KM, TARGET_S = 17.4, 180.0
from _machine import describe  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--km", type=float, default=PAPER_KM, help="kilometres to collect (paper: 17.4)")
    p.add_argument("--policy", default="scripted", help="collect.py --policy")
    p.add_argument("--keep", action="store_true", help="keep the dataset and print its path")
    args = p.parse_args()
    print(describe("numpy", "pymunk", "opencv-python-headless", "lerobot"), flush=True)
    target = TARGET_S * args.km / PAPER_KM

    tmp = tempfile.mkdtemp(prefix="land_bench_")
    out = Path(tmp) / f"bench_{args.policy}"
    cmd = [sys.executable, "collect.py", "--sim", "--policy", args.policy, "--km", str(args.km), "--out", str(out)]
    print("running:", " ".join(cmd), flush=True)
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    try:
        t0 = time.perf_counter()
        run = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        print(run.stdout.strip())
        if run.returncode != 0:
            print(run.stderr[-3000:], f"collect.py exited with {run.returncode}", sep="\n")
            return run.returncode
        os.environ["HF_HUB_OFFLINE"] = "1"
        from land.data import load

        frames = len(load([out], images=False))
    finally:
        if args.keep:
            print(f"kept {out}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    print(f"\n{args.km:g} km: {frames} frames written in {wall:.1f} s wall = {frames / wall:.0f} frames/s "
          f"-- target < {target:.0f} s ({TARGET_S / 60:.0f} min at {PAPER_KM} km): "
          f"{'MET' if wall < target else 'NOT MET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
