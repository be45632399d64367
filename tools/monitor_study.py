"""Study 1 of docs/beyond_the_paper.md: how good must the person be? LaND trained on data recorded
under an imperfect simulated monitor (sim2d/monitor.py), tested with the exact one.

For every setting and seed: collect.py records bootstrap data (a random and a straight-ahead
policy, as Alg. 1's first round) under that monitor, train.py fits LaND on it, and evaluate.py drives
it on the test sidewalks with the exact monitor. A seed moves the training scenes, the test
sidewalks and the training seed alike (as algorithm1.py --seed); within a seed every setting drives
the same scenes, so settings differ only in their person. Each stage is the project's own script,
its command printed, skipped where it finished before (land/stages.step).

    python tools/monitor_study.py --seeds 0 1 2              # every setting: data, models, results
    python tools/monitor_study.py --seeds 0 --only exact     # one setting
    python tools/monitor_study.py --plot                     # the table and figure from what exists

Writes data/beyond/monitor/, runs/beyond/monitor/, results/beyond/monitor/ (SETTING_sK/ per run,
summary.json, table.md) and docs/img/monitor_study.png.
"""

import json
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

import collect
import evaluate
import train
from land import config, flags, stages
from land.config import nested, option
from land.data import load
from land.ensemble import ece, window_predictions
from land.metrics import auroc, bootstrap_average, interval
from land.model import load as load_model
from land.model import read_metadata
from land.planner import PlannerConfig
from land.spec import REASON_NAMES
from sim2d import TEST_SEED_BASE
from sim2d.monitor import MonitorConfig
from tools import ranking

# One habit at a time around the exact monitor: one clear level each (both directions for the margin),
# and for the delay also half the horizon (H = 4 steps of 0.5 m).
SETTINGS = {"exact": ("exact", 0.0), "delay=1": ("delay", 1.0), "delay=2": ("delay", 2.0), "miss=0.5": ("miss", 0.5),
            "false_alarms=5": ("false_alarms", 5.0), "margin=0.2": ("margin", 0.2), "margin=-0.1": ("margin", -0.1)}
HABITS = {"delay": "reaction delay (m)", "miss": "probability of missing a failure",
          "false_alarms": "false alarms per 100 m", "margin": "margin (m): < 0 lenient, > 0 cautious"}
FIRST_SCENES = {"random": 1_000, "straight": 20_000}  # algorithm1's bootstrap scenes


@dataclass
class MonitorStudyConfig:
    seeds: list[int] = option([0, 1, 2], "seeds (0-9, as algorithm1.py --seed)")
    only: list[str] = option([], "only these settings (default: all)", choices=tuple(SETTINGS))
    random_km: float = option(1.0, "km of random-policy data per run", rule=flags.POSITIVE)
    straight_km: float = option(0.5, "km of straight-ahead data per run", rule=flags.POSITIVE)
    steps: int = option(1500, "training steps (batch 32)", rule=flags.at_least(1))
    lr: float = option(1e-4, "train.py --lr (the paper's 1e-4; the quick run's first model: 3e-4)",
                       rule=flags.POSITIVE)
    eval_km: float = option(0.6, "km of test sidewalks per model", rule=flags.POSITIVE)
    threads: int = option(1, "torch threads (1 on a shared 2-core machine)", rule=flags.at_least(1))
    truth_km: float = option(0.5, "km of random driving on test sidewalks, exact monitor: the truth the models are "
                                  "scored on", rule=flags.POSITIVE)
    probe: str = option("runs/beyond/ranking_probe.npz", "tools/ranking.py's probe of candidates and their truth "
                                                          "(built there if missing)")
    root: str = option("beyond/monitor", "data/ROOT, runs/ROOT, results/ROOT")
    plot: bool = option(False, "only summarise what the runs wrote")
    figure: str = option("docs/img/monitor_study.png", "the figure")
    planner: PlannerConfig = nested(PlannerConfig, "the planner at evaluation", default=PlannerConfig(num_samples=1024))


def parse_args(argv=None) -> MonitorStudyConfig:
    return config.parse(MonitorStudyConfig, argv, __doc__)


def monitor_of(setting: str) -> MonitorConfig:
    habit, value = SETTINGS[setting]
    return MonitorConfig() if habit == "exact" else MonitorConfig(**{habit: value})


def run_one(setting: str, seed: int, args) -> None:
    name = f"{setting}_s{seed}"
    data, runs, results = (Path(d) / args.root / name for d in ("data", "runs", "results"))
    sets = []
    for policy, km in (("random", args.random_km), ("straight", args.straight_km)):
        out = data / policy
        first = FIRST_SCENES[policy] + stages.SEED_STRIDE * seed
        stages.step(collect.CollectConfig(sim=True, policy=policy, km=km, seed=first, monitor=monitor_of(setting),
                                          out=str(out)), out, False)
        sets.append(str(out))
    model = runs / "model.safetensors"
    stages.step(train.TrainConfig(data=sets, steps=args.steps, lr=args.lr, batch_size=32,
                                  eval_every=max(args.steps // 3, 1), seed=seed, out=str(runs), overwrite=True),
                model, False)
    test = TEST_SEED_BASE + stages.SEED_STRIDE * seed
    policies = [f"land={model}"] + (["straight"] if setting == "exact" else [])  # straight: once per seed
    stages.step(evaluate.EvaluateConfig(sim=True, policy=policies, km=args.eval_km,
                                        planner=args.planner, seed=test,
                                        out=str(results), overwrite=True), results / "results.json", False)


def truth_set(seed: int, args) -> Path:
    """Random driving on test sidewalks (not those evaluate.py drives) labelled by the exact monitor."""
    out = Path("data") / "beyond" / f"truth_test_s{seed}"
    first = TEST_SEED_BASE + stages.SEED_STRIDE * seed + 500
    stages.step(collect.CollectConfig(sim=True, policy="random", km=args.truth_km, seed=first, out=str(out)), out,
                False)
    return out


def score(model_path: Path, truth: Path, probe: dict) -> dict:
    """A model against the simulator's truth: on the truth set, AUROC and ECE of P(disengaged within H);
    on tools/ranking.py's probe, how it ranks the planner's candidates."""
    model = load_model(model_path, "land")[0]
    probs, label = window_predictions([model], load([str(truth)]))
    return {"truth_auroc": auroc(probs[0], label), "truth_ece": ece(probs[0], label),
            **ranking.score(model, probe)}


def probe_of(args) -> dict:
    path = Path(args.probe)
    if not path.exists():  # tools/ranking.py's defaults: 600 states, 64 candidates, scenes from 90000, H = 4
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **ranking.probe(600, 64, 4, 90_000))
    return dict(np.load(path))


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
            scored = res.parent / "truth.json"  # scored once, here, so that --plot scores what a run left unscored
            if not scored.exists():
                model = Path("runs") / args.root / name / "model.safetensors"
                scored.write_text(json.dumps(score(model, truth_set(seed, args), probe_of(args))))
            truth = json.loads(scored.read_text())
            rows.append({"setting": setting, "habit": habit, "value": value, "seed": seed, **truth,
                         "land_m": land["average_m"], "land_disengagements": land["disengagements"],
                         "land_trajectories": land["trajectories_list"],
                         "land_km": land["distance_m"] / 1000, "land_reasons": land["reasons"],
                         "straight_m": straight["average_m"] if straight else None,
                         "holdout_auroc": metrics.get("holdout_auroc"),
                         "labels": labels_of([Path("data") / args.root / name / p for p in FIRST_SCENES])})
    return rows


def mean(rows: list[dict], key: str) -> float:
    values = [r[key] for r in rows if r.get(key) is not None]
    return statistics.mean(values) if values else float("nan")


def against_exact(mine: list[dict], exact: list[dict]) -> str:
    """The setting's mean over seeds of metres per disengagement divided by the exact monitor's, with
    its 95% interval: reproduce.py's bootstrap over seeds and trajectories, paired (the same seeds drawn
    for both in each replicate), on the seeds both have."""
    seeds = sorted({r["seed"] for r in mine} & {r["seed"] for r in exact})
    if not seeds:
        return ""
    of = lambda rows: [next(r["land_trajectories"] for r in rows if r["seed"] == k) for k in seeds]
    ratio = bootstrap_average(of(mine), seed=1) / bootstrap_average(of(exact), seed=1)
    lo, hi = interval(ratio)
    shared = lambda rows: [r for r in rows if r["seed"] in seeds]
    return f"{mean(shared(mine), 'land_m') / mean(shared(exact), 'land_m'):.2f} ({lo:.2f}-{hi:.2f})"


def table(rows: list[dict]) -> str:
    out = ["| setting | LaND m per disengagement, per seed (exact monitor at test) | mean | mean / exact's (95%) "
           "| labels per km in the data | holdout AUROC (the monitor's labels) | AUROC against the truth "
           "| within-state AUROC | pick fails |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    exact = [r for r in rows if r["setting"] == "exact"]
    for setting in SETTINGS:
        mine = [r for r in rows if r["setting"] == setting]
        if not mine:
            continue
        per_km = statistics.mean(r["labels"]["disengagements"] / r["labels"]["km"] for r in mine)
        metres = ", ".join(f"{r['land_m']:.1f}" if r["land_m"] is not None else "none" for r in mine)
        ratio = against_exact(mine, exact) if setting != "exact" else ""
        out.append(f"| {setting} | {metres} | {mean(mine, 'land_m'):.1f} | {ratio} | "
                   f"{per_km:.0f} | {mean(mine, 'holdout_auroc'):.3f} | {mean(mine, 'truth_auroc'):.3f} | "
                   f"{mean(mine, 'within_state_auroc'):.3f} | {mean(mine, 'pick_fails'):.3f} |")
    straight = [r["straight_m"] for r in rows if r["straight_m"] is not None]
    if straight:
        out.append(f"| straight ahead (no learning) | {', '.join(f'{m:.1f}' for m in straight)} | "
                   f"{statistics.mean(straight):.1f} | | | | | | |")
    return "\n".join(out) + "\n"


PANELS = (("land_m", "m per disengagement\n(exact monitor at test)"), ("truth_auroc", "AUROC against the truth\n"
           "(test sidewalks)"), ("pick_fails", "pick fails (ranking probe):\ncheapest candidate fails"))


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(PANELS), len(HABITS), figsize=(14, 9), sharey="row", layout="constrained")
    straight = [r["straight_m"] for r in rows if r["straight_m"] is not None]

    def x_of(r):
        return 0.0 if r["habit"] == "exact" else r["value"]

    for col, (habit, label) in enumerate(HABITS.items()):
        mine = [r for r in rows if r["habit"] in ("exact", habit)]
        values = sorted({x_of(r) for r in mine})
        for row, (key, ylabel) in enumerate(PANELS):
            ax = axes[row, col]
            ax.plot([x_of(r) for r in mine], [r.get(key, np.nan) for r in mine], "o", color="C0", alpha=0.45, ms=4)
            ax.plot(values, [mean([r for r in mine if x_of(r) == v], key) for v in values], "-", color="C0",
                    label="LaND, mean of seeds")
            if key == "land_m" and straight:
                ax.axhline(statistics.mean(straight), color="grey", ls=":", label="straight ahead")
            if row == len(PANELS) - 1:
                ax.set_xlabel(label)
            if col == 0:
                ax.set_ylabel(ylabel)
        axes[0, col].set_title(habit)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("LaND trained on data labelled by an imperfect monitor (dots: seeds; 0 = the exact monitor)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    if not args.plot:
        probe_of(args)
        for seed in args.seeds:  # the shared pieces first, so that two processes may split the settings
            truth_set(seed, args)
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
