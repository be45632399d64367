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

from land import flags, planner
from land.dataset import DatasetError, load, stretches
from land.drive import run
from land.metrics import distance_stats, survival_curve
from land.model import CheckpointError
from land.policies import make_policy
from land.robot import add_sim_arguments, make_robot
from sim2d import TEST_SEED_BASE


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--sim", action="store_true", help="drive the policies in the simulator")
    source.add_argument("--dataset", nargs="+", metavar="DIR", help="statistics of recorded datasets instead")
    p.add_argument("--policy", nargs="+", default=["straight", "random", "scripted"],
                   help="policies, NAME or NAME=CHECKPOINT (land, bc, kendall need one; lerobot=DIR or a Hub id is a "
                        "LeRobot policy; a checkpoint may be hub:REPO_ID)")
    p.add_argument("--km", type=float, default=2.3, help="engaged kilometres per policy (Table I: 2.3)")
    p.add_argument("--seed", type=int, default=TEST_SEED_BASE, help="first test scene")
    add_sim_arguments(p)
    p.add_argument("--out", default="results/eval", help="directory for results.json, table.md, fig7.png")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    planner.add_arguments(p)
    args = p.parse_args(argv)
    flags.check(p, args, {"km": flags.POSITIVE, "seed": flags.at_least(0), **flags.PLANNER})
    return args


def prepare(spec: str, args) -> tuple:
    """(name, checkpoint, robot, policy) of a --policy NAME[=CHECKPOINT]: its checkpoint loaded and checked."""
    name, _, checkpoint = spec.partition("=")
    robot = make_robot(True, seed=args.seed, scene_length=args.scene_length)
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


def summarise(name: str, trajectories: list[dict], checkpoint=None) -> dict:
    stats = distance_stats([t["metres"] for t in trajectories], [t["disengaged"] for t in trajectories],
                           [t["reason"] for t in trajectories])
    return {"policy": name, "checkpoint": checkpoint, **stats, "trajectories_list": trajectories}


def from_datasets(paths: list[str]) -> list[dict]:
    """Statistics of recorded datasets. Their episodes end at sim scene changes (land/drive.py) and
    nothing in the schema links the next one across it, so from a sim recording a trajectory is cut at
    every scene change: the average is the same as the drive's, the median, longest and > 50 m not."""
    results = []
    for path in paths:
        frames = load([path], images=False)
        trajectories = [{"metres": m, "disengaged": d, "reason": r} for m, d, r in stretches(frames)]
        results.append(summarise(Path(path).name, trajectories))
    return results


def markdown_table(results: list[dict]) -> str:
    rows = ["| Method | Avg. distance until disengagement (m) | Median (m) | Longest (m) | > 50 m | "
            "Disengagements | Reasons |", "|---|---:|---:|---:|---:|---:|---|"]
    for r in results:
        reasons = ", ".join(f"{k} {v}" for k, v in r["reasons"].items())
        rows.append(f"| {r['policy']} | {average(r)} | {r['median_m']:.1f} | {r['longest_m']:.1f} | "
                    f"{100 * r['fraction_over_50m']:.0f}% | {r['disengagements']} | {reasons} |")
    return "\n".join(rows) + "\n"


def average(r: dict) -> str:
    return f"{r['average_m']:.1f}" if r["average_m"] is not None else f"> {r['distance_m']:.0f} (none)"


def legend_label(r: dict) -> str:
    """One run's Fig. 7 legend entry: the statistic of Table I, named."""
    if r["average_m"] is None:
        return f"{r['policy']}: no disengagement in {r['distance_m']:.0f} m"
    return f"{r['policy']}: {r['average_m']:.1f} m per disengagement"


def plot_fig7(results: list[dict], path: Path, title: str, labels: list[str] | None = None):
    """Fig. 7: for each x, the fraction of trajectories longer than x. A linear x axis from 0, so the
    50 m line and the longest trajectory read off directly. labels: the legend entries
    (default legend_label(r), which is right for one run; pooled curves need their own). Returns the
    (closed) figure, for a reader of its axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    longest = max([r["longest_m"] for r in results] + [55.0])  # room for the 50 m line's label
    for r, label in zip(results, labels or [legend_label(r) for r in results]):
        x, frac = survival_curve([t["metres"] for t in r["trajectories_list"]])
        ax.step(x, frac, where="post", label=label)
    ax.axvline(50, color="grey", lw=0.8, ls=":")
    ax.annotate("50 m", (50, 1.0), xytext=(3, -3), textcoords="offset points", va="top", color="grey", fontsize=8)
    ax.set(xlabel="x: distance travelled (m)", ylabel="fraction of trajectories longer than x",
           xlim=(0, 1.05 * longest), ylim=(0, 1.02), title=title)
    fig.legend(loc="outside lower center", fontsize=8)  # below the axes: never over a curve
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return fig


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
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    write(results, Path(args.out), title)
    print(markdown_table(results))
    print(f"wrote {args.out}/results.json, table.md, fig7.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
