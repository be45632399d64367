"""An ablation table from evaluate.py results: one row a recipe, one results directory a seed.

    python tools/compare_runs.py --row "defaults=results/quick_v5_s{K}" "retrain at 1e-4=results/quick_p2500_s{K}" \
        --seeds 0 1 2 --policy "land (land_round1)"

Each row's {K} is filled with every seed, and so is the policy's (several seeds' models driven in one
evaluation: --policy "land (land_seed{K}_next_round)"); DIR1+DIR2 pools the trajectories of two drives
(e.g. two stretches of validation sidewalk); NAME=DIR::POLICY gives that row its own policy. For each
row it prints the policy's metres per disengagement per seed (disengagements in brackets), the mean
over seeds with its 95% interval, its ratio to straight ahead on the same sidewalks (worst seed, and
the mean's interval; --baseline '' leaves it out), to the first row, and with --reasons the failures.
The intervals are land.metrics' bootstrap over seeds and trajectories, paired: every row draws the
same seeds in each replicate.
"""

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from land import config
from land.config import option
from land.metrics import bootstrap_average, interval, reason_counts


@dataclass
class CompareConfig:
    row: list[str] = option([], "NAME=DIR, DIR holding {K} for the seed (its results.json); the first row is "
                                "the reference", metavar="NAME=DIR")
    seeds: list[int] = option([0, 1, 2], "the seeds K")
    policy: str = option("land (land_round1)", "the row of results.json to compare (its 'policy' field)")
    reasons: bool = option(False, "add a column: every seed's disengagements by reason, pooled")
    baseline: str = option("straight", "the policy each row is divided by, from the same results.json ('': none)")

    def validate(self) -> None:
        if not self.row or any("=" not in r for r in self.row):
            raise ValueError("give at least one --row NAME=DIR")


def trajectories(dirs: str, policy: str) -> list[dict]:
    """The policy's trajectories in DIR, or in each of DIR1+DIR2+... pooled."""
    pooled = []
    for path in map(Path, dirs.split("+")):
        rows = {r["policy"]: r for r in json.loads((path / "results.json").read_text())}
        if policy not in rows:
            raise ValueError(f"{path}/results.json has no policy '{policy}' (it has: {', '.join(rows)})")
        pooled += rows[policy]["trajectories_list"]
    return pooled


def average(runs: list[dict]) -> float:
    return sum(t["metres"] for t in runs) / max(sum(t["disengaged"] for t in runs), 1)


def failures(runs: list[dict]) -> str:
    counts = reason_counts(t["reason"] for t in runs if t["disengaged"])
    return ", ".join(f"{name} {n}" for name, n in counts.items()) or "-"  # only the reasons that occur


def main(argv=None) -> int:
    args = config.parse(CompareConfig, argv, __doc__)
    rows = [r.split("=", 1) for r in args.row]
    try:
        rows = [(name, *(d.split("::", 1) if "::" in d else (d, args.policy))) for name, d in rows]
        runs = {name: [trajectories(d.format(K=k), policy.format(K=k)) for k in args.seeds] for name, d, policy in rows}
        base = {name: [trajectories(d.format(K=k), args.baseline) for k in args.seeds] for name, d, _ in rows
                if args.baseline}
    except (OSError, ValueError) as e:
        print(f"compare_runs.py: error: {e}", file=sys.stderr)
        return 2
    reps = {name: bootstrap_average(r) for name, r in runs.items()}  # paired: the same seeds drawn
    reference = rows[0][0]
    against = f" / {args.baseline}: worst seed, mean (95%) |" if base else ""
    why = " failures, all seeds |" if args.reasons else ""
    print(f"| row | {' | '.join(f'seed {k}' for k in args.seeds)} | mean (95%) |{against} / {reference} (95%) |{why}")
    print("|---|" + "---:|" * (len(args.seeds) + 2 + bool(base)) + "---|" * args.reasons)
    for name, r in runs.items():
        per_seed = [average(t) for t in r]
        lo, hi = interval(reps[name])
        ref = "" if name == reference else "%.2f-%.2fx" % interval(reps[name] / reps[reference])
        ratio = ""
        if base:
            ratios = [a / average(b) for a, b in zip(per_seed, base[name])]
            rlo, rhi = interval(reps[name] / bootstrap_average(base[name]))
            ratio = (f" {min(ratios):.2f}x, {sum(per_seed) / sum(average(b) for b in base[name]):.2f}x "
                     f"({rlo:.2f}-{rhi:.2f}x) |")
        print(f"| {name} | " + " | ".join(f"{a:.1f} ({sum(x['disengaged'] for x in t)})" for a, t in zip(per_seed, r))
              + f" | {sum(per_seed) / len(per_seed):.1f} ({lo:.1f}-{hi:.1f}) |{ratio} {ref} |"
              + (f" {failures([t for seed in r for t in seed])} |" if args.reasons else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
