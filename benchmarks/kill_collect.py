"""The loss bound of a killed collection: kill -9 a sim collection at random moments and count what
it lost against what land/data/recorder.py promises.

The promise (README, collect.py --help): a kill -9 loses at most the frames produced in the last
2 x --commit-every seconds. Each trial runs the real `collect.py --sim --policy random` (short
episodes: the most commits) in a child process whose Recorder.add also writes the time of every
frame into a shared memory-mapped file, which outlives the kill. After a random wait the parent
sends SIGKILL, loads the dataset as it was left (land.data.load: its episodes and the stretch in
progress at the last commit, land/data/recorder.py), and prints per kill

    lost = frames produced - frames in the dataset      bound = frames produced in [kill - 2T, kill]

--policy scripted drives 250 m stretches with no disengagement: each spans many commits, and the
commit that ends one writes its 500 frames through lerobot at once (the other hard case).

Target (printed, never asserted): lost <= bound in every trial.

    python benchmarks/kill_collect.py                        (20 kills, --commit-every 5: about 8 min)
    python benchmarks/kill_collect.py --kills 5 --commit-every 2
    python benchmarks/kill_collect.py --kills 5 --policy scripted
"""

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
from _machine import describe  # noqa: E402

CAPACITY = 1 << 20  # frame times the shared file holds (slot 0 counts them)


def child(times_path: str, argv: list[str]) -> int:
    """collect.main with every produced frame's time written to the shared file."""
    import collect
    from land.data.recorder import Recorder

    times = np.memmap(times_path, dtype=np.float64, mode="r+", shape=(CAPACITY + 1,))
    add = Recorder.add

    def timed_add(self, frame):
        n = int(times[0])
        times[1 + n] = time.monotonic()  # CLOCK_MONOTONIC: the same clock in the parent
        times[0] = n + 1
        add(self, frame)

    Recorder.add = timed_add
    return collect.main(argv)


def trial(tmp: Path, k: int, policy: str, commit_every: float, kill_after: float) -> dict:
    from land.data import DatasetError, load

    out, times_path = tmp / f"kill{k}", tmp / f"times{k}.f64"
    np.memmap(times_path, dtype=np.float64, mode="w+", shape=(CAPACITY + 1,)).flush()
    argv = ["--sim", "--policy", policy, "--km", "1000", "--seed", str(k), "--commit-every", str(commit_every),
            "--out", str(out)]
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    proc = subprocess.Popen([sys.executable, __file__, "--child", str(times_path), "--", *argv], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    times = np.memmap(times_path, dtype=np.float64, mode="r", shape=(CAPACITY + 1,))
    while times[0] == 0:  # the clock starts at the first frame, not at the imports
        if proc.poll() is not None:
            raise RuntimeError(f"the collection exited with {proc.returncode} before its first frame")
        time.sleep(0.01)
    time.sleep(kill_after)
    killed_at = time.monotonic()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    produced = int(times[0])
    stamps = np.array(times[1:1 + produced])
    try:
        saved = len(load([out], images=False))
    except DatasetError:  # no commit yet: the dataset does not exist
        saved = 0
    bound = int((stamps >= killed_at - 2 * commit_every).sum())
    shutil.rmtree(out, ignore_errors=True)
    return dict(after=kill_after, produced=produced, saved=saved, lost=produced - saved, bound=bound)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--kills", type=int, default=20, help="trials, each killed at a random moment")
    p.add_argument("--policy", default="random", choices=("random", "scripted"),
                   help="collect.py --policy: random (stretches of a few metres) or scripted (250 m ones)")
    p.add_argument("--commit-every", type=float, default=5.0, help="collect.py --commit-every (seconds)")
    p.add_argument("--longest", type=float, default=30.0, help="kill at most this many seconds after the first frame")
    p.add_argument("--seed", type=int, default=0, help="seed of the kill moments")
    p.add_argument("--child", metavar="TIMES", help=argparse.SUPPRESS)
    args, rest = p.parse_known_args()
    if args.child:
        return child(args.child, [a for a in rest if a != "--"])
    print(describe("lerobot", "pyarrow", "numpy"), flush=True)
    print(f"collect.py --sim --policy {args.policy} --commit-every {args.commit_every:g}: {args.kills} kills -9 at "
          f"uniform moments in [1, {args.longest:g}] s after the first frame; bound = frames of the last "
          f"{2 * args.commit_every:g} s", flush=True)
    moments = random.Random(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="land_kill_"))
    rows = []
    try:
        for k in range(args.kills):
            row = trial(tmp, k, args.policy, args.commit_every, moments.uniform(1.0, args.longest))
            rows.append(row)
            verdict = "ok" if row["lost"] <= row["bound"] else "OVER THE BOUND"
            print(f"kill {k + 1:2d} at {row['after']:5.1f} s: produced {row['produced']:6d}, saved {row['saved']:6d}, "
                  f"lost {row['lost']:5d}, bound {row['bound']:5d}  {verdict}", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    worst = max(rows, key=lambda r: r["lost"] - r["bound"])
    within = sum(r["lost"] <= r["bound"] for r in rows)
    print(f"most lost: {max(r['lost'] for r in rows)} frames; worst margin: lost {worst['lost']} against bound "
          f"{worst['bound']}; {within}/{len(rows)} kills within the bound "
          f"(target {len(rows)}/{len(rows)}: {'met' if within == len(rows) else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
