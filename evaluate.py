"""Stage 4 (paper IV): distance until disengagement on never-before-seen sidewalks.

    python evaluate.py --sim --policy straight random scripted land=runs/land/model.safetensors --km 2.3
    python evaluate.py --dataset data/jackal_land_20261213-101500     # from a recording

Drives every policy over the same test sidewalks (scenes 100000 and up, with held-out colours and
layouts) for a fixed engaged distance with the simulated safety monitor, records every trajectory
(a stretch of engaged autonomy) with its length and the reason it ended, and writes:
results.json, table.md (like Table I) and fig7.png (the fraction of trajectories longer than x, for
each distance x). A trajectory ends at a disengagement or at the end of the drive, not where the
sim chains one 250 m scene on to the next. With --dataset it computes the same statistics from
recorded datasets, whose frames are 0.5 m apart.
"""

import argparse
import json
import sys
from pathlib import Path

from land import flags, planner, sim
from land.dataset import DatasetError
from land.drive import run
from land.model import CheckpointError
from land.policies import make_policy
from land.report import from_datasets, markdown_table, plot_fig7, summarise
from sim2d import TEST_SEED_BASE


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--sim", action="store_true", help="drive the policies in the simulator")
    source.add_argument("--dataset", nargs="+", metavar="DIR", help="statistics of recorded datasets instead")
    p.add_argument("--policy", nargs="+", default=["straight", "random", "scripted"],
                   help="policies, NAME or NAME=CHECKPOINT: straight, random, scripted (reads the map), noisy "
                        "(scripted plus correlated noise), land, bc, kendall (these three need a checkpoint, which "
                        "may be hub:REPO_ID), lerobot=DIR or a Hub id (a LeRobot policy)")
    p.add_argument("--km", type=float, default=2.3, help="engaged kilometres per policy (Table I: 2.3)")
    p.add_argument("--seed", type=int, default=TEST_SEED_BASE, help="first test scene")
    sim.add_arguments(p)
    p.add_argument("--out", default="results/eval", help="directory for results.json, table.md, fig7.png")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    planner.add_arguments(p)
    args = p.parse_args(argv)
    flags.check(p, args, {"km": flags.POSITIVE, "seed": flags.at_least(0), **flags.PLANNER})
    return args


def prepare(spec: str, args) -> tuple:
    """(name, checkpoint, robot, policy) of a --policy NAME[=CHECKPOINT]: its checkpoint loaded and checked."""
    name, _, checkpoint = spec.partition("=")
    robot = sim.SimRobot(seed=args.seed, scene_length=args.scene_length)
    policy = make_policy(name, robot, checkpoint or None, seed=args.seed, planner=planner.config_of(args))
    return name, checkpoint, robot, policy


def evaluate_policy(name: str, checkpoint: str, robot, policy, args) -> dict:
    """Drive one policy over the test sidewalks; its statistics and trajectories."""
    log, status = run(robot, policy, args.km * 1000, None, f"evaluate {name}")
    if status:
        raise KeyboardInterrupt if status == 130 else RuntimeError(f"evaluation of {name} stopped")
    # A trajectory carries on through the sim's scene changes (land/drive.py): scene is where it
    # started, last_scene where it ended.
    trajectories = [{"metres": s.metres, "disengaged": s.disengaged, "reason": s.reason, "scene": s.scene_seed,
                     "last_scene": s.last_scene_seed} for s in log.stretches]
    label = f"{name} ({Path(checkpoint).parent.name})" if checkpoint else name
    return summarise(label, trajectories, checkpoint or None)


def write(results: list[dict], out: Path, title: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    (out / "table.md").write_text(markdown_table(results))
    plot_fig7(results, out / "fig7.png", title)


OUTPUTS = ("results.json", "table.md", "fig7.png")  # what write() puts into --out


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        existing = [n for n in OUTPUTS if (Path(args.out) / n).exists()]
        if existing and not args.overwrite:  # refused before the drive, not after it
            raise ValueError(f"{args.out} holds results already ({', '.join(existing)}): pass --overwrite to "
                             "replace them, or choose another --out")
        if args.dataset:
            results, title = from_datasets(args.dataset), "recorded datasets"
        else:
            prepared = [prepare(spec, args) for spec in args.policy]  # every checkpoint checked before any drive
            results = [evaluate_policy(*policy, args) for policy in prepared]
            title = f"{args.km:g} km of test sidewalks (scenes from {args.seed})"
    except (DatasetError, CheckpointError, ValueError) as e:
        return flags.fail(e)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    write(results, Path(args.out), title)
    print(markdown_table(results))
    print(f"wrote {args.out}/results.json, table.md, fig7.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
