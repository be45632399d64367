"""Stage 1 (paper III-A, Alg. 1 lines 4-12): drive and record a disengagement dataset.

    python collect.py --sim --policy scripted --km 2 --out data/sim_scripted
    python collect.py --sim --policy land --checkpoint runs/land/model.safetensors --km 1 --out data/sim_land
    python collect.py --robot /dev/ttyUSB0 --policy land --checkpoint CKPT --out data/jackal_day1

Writes a LeRobot v3.0 dataset (land/dataset.py: one episode per engaged stretch, a frame every
0.5 m). Nothing recorded is lost: Ctrl-C, a signal, a lost robot or a failed write keeps every
committed episode and says so in one line, and a kill -9 loses at most the last 2 x `--commit-every`
seconds (land/recorder.py). One program records into a dataset at a time; --resume goes on at the
scene after the last one recorded, with fresh randomness.
"""

import argparse
import math
import sys

import numpy as np

from land import flags, jackal, planner, sim, viewer
from land.dataset import DatasetError, push_to_hub, scene_seeds
from land.drive import make_robot, run, summary
from land.model import CheckpointError
from land.policies import make_policy
from land.recorder import Recorder
from sim2d import TEST_SEED_BASE, monitor


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--sim", action="store_true", help="drive the 2D sidewalk simulator (sim2d/)")
    where.add_argument("--robot", metavar="PORT", help="drive the Jackal through the serial shim on PORT")
    p.add_argument("--policy", default="scripted",
                   help="straight | random | scripted (sim only, reads the map) | noisy (scripted plus "
                        "correlated noise, sim only) | land | bc | kendall | lerobot (a LeRobot policy)")
    p.add_argument("--checkpoint", help="model checkpoint for the learned policies (land, bc, kendall; hub:REPO_ID "
                                        "downloads one), or a LeRobot policy's directory or Hub id (lerobot)")
    amount = p.add_mutually_exclusive_group()
    amount.add_argument("--km", type=float, help="kilometres of engaged driving to record (paper: 17.4)")
    amount.add_argument("--episodes", type=int, help="number of episodes (engaged stretches) to record")
    p.add_argument("--out", required=True, help="dataset directory, e.g. data/sim_scripted")
    p.add_argument("--resume", action="store_true", help="append to an existing dataset at --out")
    p.add_argument("--seed", type=int, default=0,
                   help=f"first sim scene (training scenes are < {TEST_SEED_BASE}; evaluate.py uses {TEST_SEED_BASE} "
                        "and up)")
    sim.add_arguments(p)
    monitor.add_arguments(p)
    p.add_argument("--commit-every", type=float, default=20.0,
                   help="seconds between crash-safe commits: a kill -9 loses at most the last 2x this much "
                        "(at least 1)")
    p.add_argument("--push-to-hub", metavar="USER/NAME", help="upload the finished dataset to the Hugging Face Hub")
    viewer.add_arguments(p)
    planner.add_arguments(p)
    jackal.add_arguments(p)
    args = p.parse_args(argv)
    if args.km is None and args.episodes is None:
        args.km = 1.0
    # Below 1 s between commits a commit's fixed cost (finalize, sync, swap) dominates.
    flags.check(p, args, {"km": flags.POSITIVE, "episodes": flags.at_least(1), "seed": flags.at_least(0),
                          "commit_every": (lambda v: 1 <= v < math.inf, "at least 1 second and finite"),
                          **flags.PLANNER, "speed": flags.SPEED,
                          **{k: flags.between(*r) for k, r in monitor.RANGES.items()}})
    if args.robot and not monitor.config_of(args).exact:
        p.error("--monitor-* set the simulated monitor: on the robot the person is the monitor")
    return args


def continue_after(root, seed: int, recorder: Recorder) -> tuple[int, int]:
    """(first scene, random seed) for --resume: the scenes after the last one recorded, and fresh
    randomness, so a resumed collection never records the same driving twice."""
    recorded = scene_seeds(recorder.root)
    first = max(seed, int(recorded.max()) + 1)
    if seed < TEST_SEED_BASE <= first:
        raise DatasetError(f"{root} already holds training scenes up to {first - 1}: resuming would record "
                           f"the test sidewalks (scenes {TEST_SEED_BASE} and up)")
    return first, int(np.random.SeedSequence([seed, recorder.committed_frames]).generate_state(1)[0])


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        recorder = Recorder(args.out, resume=args.resume, commit_every_s=args.commit_every,
                            robot_type="sim2d" if args.sim else "jackal")
    except DatasetError as e:
        return flags.fail(e)
    try:
        first_scene, seed = args.seed, args.seed
        if args.resume and args.sim:
            first_scene, seed = continue_after(args.out, args.seed, recorder)
            print(f"resuming {args.out}: {recorder.committed_frames} frames recorded, going on at scene {first_scene}",
                  file=sys.stderr)
        robot = make_robot(args.sim, args.robot, seed=first_scene, scene_length=args.scene_length,
                           **jackal.options(args))
        if args.sim and not monitor.config_of(args).exact:  # the labels are this monitor's decisions
            monitor.install(robot, monitor.config_of(args, seed))
        policy = make_policy(args.policy, robot, args.checkpoint, seed=seed, planner=planner.config_of(args, seed=seed))
    except (DatasetError, CheckpointError, ValueError, ConnectionError) as e:
        recorder.close()  # records nothing: the dataset stays as it was
        return flags.fail(e)
    live = viewer.from_args(args, "land-collect", robot)
    metres = args.km * 1000 if args.km is not None else float("inf")
    log, status = run(robot, policy, metres, recorder, f"collect {args.policy}", live, args.episodes)
    if log is not None:
        print(f"this run: {summary(log)}")
    if args.push_to_hub and status == 0:
        try:
            push_to_hub(args.out, args.push_to_hub)
            print(f"pushed to https://huggingface.co/datasets/{args.push_to_hub}")
        except DatasetError as e:
            return flags.fail(e, 3)
    return status


if __name__ == "__main__":
    sys.exit(main())
