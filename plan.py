"""Stage 3 (paper III-C, eqs. 2-3): the real-time MPC controller that drives with LaND.

    python plan.py --sim --checkpoint runs/land/model.safetensors --km 0.5 --rrd plan.rrd
    python plan.py --robot /dev/ttyUSB0 --checkpoint runs/land/model.safetensors

Every control step encodes the camera image once, samples N = 8192 heading-change sequences with
the warm-started, filtered noise of the original optimiser, scores them with the disengagement
model (eq. 2), takes their reward-weighted mean and executes its first action (land/planner.py).
It reports the control rate. On the robot it records the run (Alg. 1's data collection) so the
finetuning experiment can be run exactly as in the sim.
"""

import argparse
import sys
import time

import numpy as np

from land import flags, jackal, planner, sim, viewer
from land.dataset import DatasetError
from land.drive import make_robot, run, summary
from land.model import CheckpointError, load
from land.planner import Planner
from land.recorder import Recorder
from land.spec import SPEED_MPS, STEP_M
from sim2d import TEST_SEED_BASE


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--sim", action="store_true", help="drive the 2D sidewalk simulator")
    where.add_argument("--robot", metavar="PORT", help="drive the Jackal through the serial shim on PORT")
    p.add_argument("--checkpoint", required=True, help="LaND model from train.py (model.safetensors)")
    p.add_argument("--km", type=float, default=0.5, help="kilometres of engaged driving")
    p.add_argument("--seed", type=int, default=TEST_SEED_BASE,
                   help=f"first sim scene ({TEST_SEED_BASE} and up: test sidewalks)")
    sim.add_arguments(p)
    p.add_argument("--out", help="record the run into this dataset (default on the robot: data/jackal_land_TIME)")
    p.add_argument("--realtime", action="store_true", help="sim: pace the loop to the robot's speed (1 m/s)")
    viewer.add_arguments(p)  # with the candidate paths of Fig. 8
    planner.add_arguments(p)
    jackal.add_arguments(p)
    args = p.parse_args(argv)
    flags.check(p, args, {"km": flags.POSITIVE, "seed": flags.at_least(0), **flags.PLANNER, "speed": flags.SPEED})
    if args.robot and not args.out:
        args.out = time.strftime("data/jackal_land_%Y%m%d-%H%M%S")
    return args


class Timed:
    """The planner, timed per control step, and paced to real time on request."""

    def __init__(self, planner: Planner, period_s: float | None = None):
        self.planner, self.period_s, self.times, self._next = planner, period_s, [], None
        self.reset, self.candidate_paths = planner.reset, planner.candidate_paths

    def __call__(self, obs) -> float:
        start = time.perf_counter()
        turn = self.planner(obs)
        self.times.append(time.perf_counter() - start)
        if self.period_s:
            self._next = (self._next or start) + self.period_s
            time.sleep(max(0.0, self._next - time.perf_counter()))
        return turn


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        model, _ = load(args.checkpoint, "land")
        policy = Planner(model, planner.config_of(args))
        robot = make_robot(args.sim, args.robot, seed=args.seed, scene_length=args.scene_length,
                           **jackal.options(args))
        recorder = Recorder(args.out, robot_type="sim2d" if args.sim else "jackal") if args.out else None
    except (CheckpointError, DatasetError, ValueError, ConnectionError) as e:
        return flags.fail(e)
    policy = Timed(policy, STEP_M / SPEED_MPS if args.sim and args.realtime else None)
    live = viewer.from_args(args, "land-plan", robot)
    log, status = run(robot, policy, args.km * 1000, recorder, "LaND", live)
    if policy.times:
        ms = 1e3 * np.array(policy.times)
        print(f"control rate: {1e3 / np.median(ms):.1f} Hz (planning {np.median(ms):.1f} ms median, "
              f"{np.percentile(ms, 95):.1f} ms p95, N = {args.num_samples})")
    if log is not None:
        print(summary(log))
    return status


if __name__ == "__main__":
    sys.exit(main())
