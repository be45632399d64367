"""Study 1 of docs/beyond_the_paper.md: how good must the person be? LaND trained on data recorded
under an imperfect simulated monitor (sim2d/monitor.py), tested with the exact one.

For every setting and seed: collect.py records bootstrap data (a random and a straight-ahead
policy, as Alg. 1's first round) under that monitor, train.py fits LaND on it, and evaluate.py drives
it on the test sidewalks with the exact monitor. A seed moves the training scenes, the test
sidewalks and the training seed alike (as algorithm1.py --seed); within a seed every setting drives
the same scenes, so settings differ only in their person. Each stage is the project's own script,
its command printed, skipped where it finished before (algorithm1.step).

    python tools/monitor_study.py --seeds 0 1 2              # every setting: data, models, results
    python tools/monitor_study.py --seeds 0 --only exact     # one setting
    python tools/monitor_study.py --plot                     # the table and figure from what exists

Writes data/beyond/monitor/, runs/beyond/monitor/, results/beyond/monitor/ (SETTING_sK/ per run,
summary.json, table.md) and docs/img/monitor_study.png.
"""

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import torch  # noqa: E402

import algorithm1  # noqa: E402
import collect  # noqa: E402
import evaluate  # noqa: E402
import train  # noqa: E402
from land.dataset import load  # noqa: E402
from land.model import read_metadata  # noqa: E402
from land.spec import REASON_NAMES  # noqa: E402

# One habit at a time, around the exact monitor: {name: (habit, value)}.
SETTINGS = {"exact": ("exact", 0.0),
            "delay=1": ("delay", 1.0), "delay=2": ("delay", 2.0),
            "miss=0.3": ("miss", 0.3), "miss=0.6": ("miss", 0.6),
            "false_alarms=2": ("false_alarms", 2.0), "false_alarms=5": ("false_alarms", 5.0),
            "margin=0.2": ("margin", 0.2), "margin=-0.1": ("margin", -0.1)}
HABITS = {"delay": "reaction delay (m)", "miss": "probability of missing a failure",
          "false_alarms": "false alarms per 100 m", "margin": "margin (m): < 0 lenient, > 0 cautious"}
FIRST_SCENES = {"random": 1_000, "straight": 20_000}  # algorithm1's bootstrap scenes


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds (0-9, as algorithm1.py --seed)")
    p.add_argument("--only", nargs="+", choices=list(SETTINGS), help="only these settings (default: all)")
    p.add_argument("--random-km", type=float, default=2.0, help="km of random-policy data per run")
    p.add_argument("--straight-km", type=float, default=1.0, help="km of straight-ahead data per run")
    p.add_argument("--steps", type=int, default=3000, help="training steps (batch 32)")
    p.add_argument("--eval-km", type=float, default=1.0, help="km of test sidewalks per model")
    p.add_argument("--num-samples", type=int, default=1024, help="planner samples N at evaluation")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 on a shared 2-core machine)")
    p.add_argument("--root", default="beyond/monitor", help="data/ROOT, runs/ROOT, results/ROOT")
    p.add_argument("--plot", action="store_true", help="only summarise what the runs wrote")
    p.add_argument("--figure", default="docs/img/monitor_study.png", help="the figure")
    return p.parse_args(argv)


def monitor_flags(setting: str) -> list[str]:
    habit, value = SETTINGS[setting]
    return [] if habit == "exact" else [f"--monitor-{habit.replace('_', '-')}", str(value)]


def run_one(setting: str, seed: int, args) -> None:
    name = f"{setting}_s{seed}"
    data, runs, results = (Path(d) / args.root / name for d in ("data", "runs", "results"))
    sets = []
    for policy, km in (("random", args.random_km), ("straight", args.straight_km)):
        out = data / policy
        first = FIRST_SCENES[policy] + algorithm1.SEED_STRIDE * seed
        algorithm1.step("collect", collect.main, ["--sim", "--policy", policy, "--km", str(km), "--seed", str(first),
                                                  *monitor_flags(setting), "--out", str(out)], out, False)
        sets.append(str(out))
    model = runs / "model.safetensors"
    algorithm1.step("train", train.main, ["--data", *sets, "--steps", str(args.steps), "--batch-size", "32",
                                          "--eval-every", str(max(args.steps // 3, 1)), "--seed", str(seed),
                                          "--out", str(runs), "--overwrite"], model, False)
    test = str(evaluate.TEST_SEED_BASE + algorithm1.SEED_STRIDE * seed)
    policies = [f"land={model}"] + (["straight"] if setting == "exact" else [])  # straight: once per seed
    algorithm1.step("evaluate", evaluate.main, ["--sim", "--policy", *policies, "--km", str(args.eval_km),
                                                "--num-samples", str(args.num_samples), "--seed", test,
                                                "--out", str(results), "--overwrite"], results / "results.json", False)


def labels_of(datasets: list[Path]) -> dict:
    """What the monitor labelled in a run's data: disengagements per km and by reason."""
    frames = load([str(d) for d in datasets], images=False)
    km = len(frames) * 0.5 / 1000
    reasons = {REASON_NAMES[r]: int((frames.reason[frames.disengaged] == r).sum())
               for r in sorted(set(frames.reason[frames.disengaged].tolist()))}
    return {"km": km, "disengagements": int(frames.disengaged.sum()), "reasons": reasons}


def summarise(args) -> list[dict]:
    rows = []
    for setting, (habit, value) in SETTINGS.items():
        for seed in args.seeds:
            name = f"{setting}_s{seed}"
            res = Path("results") / args.root / name / "results.json"
            if not res.exists():
                continue
            results = json.loads(res.read_text())
            land = results[0]
            straight = next((r for r in results if r["policy"] == "straight"), None)
            metrics = read_metadata(Path("runs") / args.root / name / "model.safetensors")["metrics"]
            rows.append({"setting": setting, "habit": habit, "value": value, "seed": seed,
                         "land_m": land["average_m"], "land_disengagements": land["disengagements"],
                         "land_km": land["distance_m"] / 1000, "land_reasons": land["reasons"],
                         "straight_m": straight["average_m"] if straight else None,
                         "holdout_auroc": metrics.get("holdout_auroc"),
                         "labels": labels_of([Path("data") / args.root / name / p for p in FIRST_SCENES])})
    return rows


def table(rows: list[dict]) -> str:
    out = ["| setting | LaND m per disengagement, per seed (exact monitor at test) | mean | labels in the data "
           "(per km) | holdout AUROC |", "|---|---|---:|---:|---:|"]
    for setting in SETTINGS:
        mine = [r for r in rows if r["setting"] == setting]
        if not mine:
            continue
        metres = [r["land_m"] for r in mine if r["land_m"] is not None]
        per_km = statistics.mean(r["labels"]["disengagements"] / r["labels"]["km"] for r in mine)
        auc = statistics.mean(r["holdout_auroc"] for r in mine if r["holdout_auroc"] is not None)
        out.append(f"| {setting} | {', '.join(f'{m:.1f}' for m in metres)} | {statistics.mean(metres):.1f} | "
                   f"{per_km:.0f} | {auc:.3f} |")
    straight = [r["straight_m"] for r in rows if r["straight_m"] is not None]
    if straight:
        out.append(f"| straight ahead (no learning) | {', '.join(f'{m:.1f}' for m in straight)} | "
                   f"{statistics.mean(straight):.1f} | | |")
    return "\n".join(out) + "\n"


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(14, 3.6), sharey=True, layout="constrained")
    exact = [r for r in rows if r["habit"] == "exact"]
    straight = [r["straight_m"] for r in rows if r["straight_m"] is not None]
    for ax, (habit, label) in zip(axes, HABITS.items()):
        mine = exact + [r for r in rows if r["habit"] == habit]
        for r in mine:
            ax.plot(0.0 if r["habit"] == "exact" else r["value"], r["land_m"], "o", color="C0", alpha=0.5, ms=4)
        values = sorted({0.0 if r["habit"] == "exact" else r["value"] for r in mine})
        means = [statistics.mean(r["land_m"] for r in mine if (0.0 if r["habit"] == "exact" else r["value"]) == v)
                 for v in values]
        ax.plot(values, means, "-", color="C0", label="LaND (mean of seeds)")
        if straight:
            ax.axhline(statistics.mean(straight), color="grey", ls=":", label="straight ahead")
        ax.set(xlabel=label, title=habit)
    axes[0].set_ylabel("m per disengagement, exact monitor at test")
    axes[0].legend(fontsize=8)
    fig.suptitle("LaND trained on data labelled by an imperfect monitor (dots: seeds)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    if not args.plot:
        for seed in args.seeds:
            for setting in args.only or SETTINGS:
                run_one(setting, seed, args)
    rows = summarise(args)
    if not rows:
        print("error: no finished run to summarise", file=sys.stderr)
        return 1
    out = Path("results") / args.root
    (out / "summary.json").write_text(json.dumps(rows, indent=1))
    (out / "table.md").write_text(table(rows))
    plot(rows, Path(args.figure))
    print(table(rows))
    print(f"wrote {out}/summary.json, table.md, {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
