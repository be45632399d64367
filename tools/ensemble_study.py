"""Study 2 of docs/beyond_the_paper.md: knowing when it does not know (land/ensemble.py).

Per seed, three LaND models on the same data: the exact-monitor model of study 1
(runs/beyond/monitor/exact_sK, train.py --seed K) and two more from train.py with other seeds.
The ensemble then drives the seed's test sidewalks (those of study 1) with the exact monitor:

  single         member 0 alone (the paper's planner), no asking
  plain          the ensemble planner, no penalty, no asking; recorded (collect.py's dataset) for
                 the calibration and logged for the offline ask curve
  lambda=L       PlannerConfig.disagreement = L: the cost adds L x the members' spread
  ask@qQ         stop and ask when the chosen plan's uncertainty is above the Q-th percentile of
                 the plain drive's: the person (the map-reading scripted policy) drives 2 m

From the plain drive, offline: requests per 100 m against the share of disengagements a request
would have come in time for (the next 2 m handed to the person), for the ensemble's spread, for the
ensemble's own P of the chosen plan, and for asking at random. Calibration on the recorded test
drive, on train.py's windows (land.ensemble.window_predictions): P(disengaged within H) of member 0
and of the ensemble mean against what happened: reliability diagram and ECE.

    python tools/ensemble_study.py --seeds 0 1 2
    python tools/ensemble_study.py --plot          # the figures and table from what exists

Writes runs/beyond/ensemble/, data/beyond/ensemble/, results/beyond/ensemble/ and
docs/img/ensemble_asks.png, docs/img/ensemble_calibration.png.
"""

import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

import train
from land import config, flags, stages
from land import ensemble as E
from land.config import nested, option
from land.data import load
from land.data.recorder import Recorder
from land.drive import run
from land.metrics import auroc
from land.planner import PlannerConfig
from land.sim import SimRobot
from land.windows import Windows
from sim2d import TEST_SEED_BASE, ScriptedPolicy
from tools.monitor_study import FIRST_SCENES

TAKEOVER_M = 2.0  # the person drives this far after a request
LAMBDAS = (1.0, 3.0)
ASK_QUANTILES = (90, 97)
SCORES = {"uncertainty": "ensemble spread of P(within H)", "plan_prob": "ensemble mean P(within H)"}


@dataclass
class EnsembleStudyConfig:
    seeds: list[int] = option([0, 1, 2], "seeds of study 1's exact-monitor runs")
    members: int = option(3, "K, models in the ensemble", rule=flags.at_least(1))
    steps: int = option(1500, "training steps of the added members (as study 1)", rule=flags.at_least(1))
    lr: float = option(1e-4, "train.py --lr of the added members (as study 1)", rule=flags.POSITIVE)
    km: float = option(0.6, "km of test sidewalks per drive (study 1: 0.6; more for more disengagements to count)",
                       rule=flags.POSITIVE)
    threads: int = option(1, "torch threads", rule=flags.at_least(1))
    monitor_root: str = option("beyond/monitor", "study 1's data/ROOT and runs/ROOT")
    root: str = option("beyond/ensemble", "data/ROOT, runs/ROOT, results/ROOT")
    plot: bool = option(False, "only summarise what exists")
    planner: PlannerConfig = nested(PlannerConfig, default=PlannerConfig(num_samples=1024))


def parse_args(argv=None) -> EnsembleStudyConfig:
    return config.parse(EnsembleStudyConfig, argv, __doc__)


def members_of(seed: int, args) -> list[Path]:
    """Member 0 is study 1's exact-monitor model; the others train on its data with other seeds."""
    name = f"exact_s{seed}"
    data = [str(Path("data") / args.monitor_root / name / policy) for policy in FIRST_SCENES]
    paths = [Path("runs") / args.monitor_root / name / "model.safetensors"]
    for j in range(1, args.members):
        out = Path("runs") / args.root / f"s{seed}_m{j}"
        member = train.TrainConfig(data=data, steps=args.steps, lr=args.lr, batch_size=32, seed=seed + 100 * j,
                                   eval_every=max(args.steps // 3, 1), out=str(out), overwrite=True)
        stages.step(member, out / "model.safetensors", False)
        paths.append(out / "model.safetensors")
    return paths


def drive(members, seed: int, args, disagreement=0.0, threshold=float("inf"), record: Path | None = None,
          score: str = "uncertainty") -> dict:
    """One drive of the seed's test sidewalks: distance per disengagement, requests, the step log."""
    test = TEST_SEED_BASE + stages.SEED_STRIDE * seed
    robot = SimRobot(seed=test)
    planner = E.EnsemblePlanner(members, replace(args.planner, disagreement=disagreement,
                                                     seed=test))
    policy = E.StopAndAsk(planner, ScriptedPolicy(robot.env), threshold, TAKEOVER_M, score)
    recorder = Recorder(record) if record is not None else None
    log, status = run(robot, policy, args.km * 1000, recorder, f"ensemble s{seed} lambda={disagreement:g} "
                                                                f"ask>{threshold:.3g}")
    if status:
        raise SystemExit(f"the drive stopped (status {status})")
    autonomous = log.metres - policy.person_m
    return {"disagreement": disagreement, "threshold": threshold, "score": score, "metres": log.metres,
            "autonomous_m": autonomous,
            "disengagements": log.disengagements, "person_failures": policy.person_failures,
            "requests": policy.requests, "m_per_disengagement": per_disengagement(autonomous, log.disengagements),
            "log": {k: np.asarray(v).tolist() for k, v in policy.log.items()}}


def per_disengagement(autonomous_m: float, disengagements: int) -> float:
    """Autonomous metres per disengagement, counting every disengagement: one while the person drives
    followed a request that came too late, and is no less a failure for that."""
    return autonomous_m / max(disengagements, 1)


def prior_of(seed: int, members, args) -> float:
    """The share of training windows that hold a disengagement: balanced batches train on half."""
    frames = load([str(Path("data") / args.monitor_root / f"exact_s{seed}" / p) for p in FIRST_SCENES], images=False)
    return float(Windows.of(frames, members[0].config.horizon).positive.mean())


def corrected(p: np.ndarray, prior: float) -> np.ndarray:
    """P from a model trained on balanced batches (half positive), moved to the data's prior: the odds
    times prior / (1 - prior) (Bayes' rule with the class prior swapped)."""
    odds = p / np.maximum(1 - p, 1e-9) * prior / (1 - prior)
    return odds / (1 + odds)


def calibration(members, dataset: Path, prior: float) -> dict:
    """P(disengaged within H) on every window of the recorded test drive (land.ensemble.window_predictions)."""
    probs, label = E.window_predictions(members, load([str(dataset)]))
    result = {"windows": len(label), "base_rate": float(label.mean()), "training_prior": prior}
    for name, p in (("member0", probs[0]), ("ensemble", probs.mean(0)),
                    ("ensemble_prior", corrected(probs.mean(0), prior))):
        r = E.reliability(p, label)
        result[name] = {"ece": E.ece(p, label), "auroc": auroc(p, label), "mean_p": float(p.mean()),
                        **{k: v.tolist() for k, v in r.items()}}
    result["spread_auroc"] = auroc(probs.std(0), label)  # does disagreement alone flag the failures?
    return result


def offline_curve(plain: dict, takeover_steps: int) -> dict:
    """Requests per 100 m and the share of disengagements avoided, over thresholds, per score."""
    failed = np.asarray(plain["log"]["failed"], bool)
    steps, out = len(failed), {}
    for score in ("uncertainty", "plan_prob"):
        s = np.asarray(plain["log"][score])
        rows = []
        for q in (50, 70, 80, 85, 90, 93, 95, 97, 98, 99, 99.5):
            req, avoided = E.asks_offline(s, failed, float(np.percentile(s, q)), takeover_steps)
            rows.append((req / (steps * 0.005), avoided / max(failed.sum(), 1)))  # 200 steps per 100 m
        out[score] = rows
    # Asking at random covers takeover_steps steps a request: that share of the failures, on average.
    out["random"] = [(r, min(1.0, r * takeover_steps / 200)) for r in np.linspace(0, out["uncertainty"][0][0], 20)]
    return out


def plot(summary: dict, asks: Path, calib: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.8), layout="constrained")
    colours = {"uncertainty": "C0", "plan_prob": "C1"}
    for k, (seed, s) in enumerate(sorted(summary.items())):
        for score, label in SCORES.items():
            x, y = np.array(s["offline"][score]).T
            ax.plot(x, y, "-", color=colours[score], alpha=0.7, label=f"{label} (offline)" if k == 0 else None)
        x, y = np.array(s["offline"]["random"]).T
        ax.plot(x, y, ":", color="grey", label="asking at random (offline)" if k == 0 else None)
        f_plain = s["plain"]["disengagements"] / (s["plain"]["metres"] / 100)
        for d in s["asks"]:
            f_ask = d["disengagements"] / (d["autonomous_m"] / 100)  # every disengagement, the person's too
            first = k == 0 and d is next(a for a in s["asks"] if a["score"] == d["score"])
            ax.plot(d["requests"] / (d["metres"] / 100), 1 - f_ask / f_plain, "s", color=colours[d["score"]],
                    mec="black", label=f"{SCORES[d['score']]}, closed loop" if first else None)
    ax.set(xlabel="requests per 100 m", ylabel="share of disengagements avoided", ylim=(-0.4, 1.02),
           title="stop and ask on the test sidewalks (lines: one per seed)")
    ax.axhline(0, color="black", lw=0.5)
    ax.legend(fontsize=7)
    fig.savefig(asks, dpi=110)
    plt.close(fig)

    names = {"member0": "single model (member 0)", "ensemble": "ensemble mean",
             "ensemble_prior": "ensemble mean, moved to the training prior"}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), layout="constrained", sharey=True)
    for ax, (name, title) in zip(axes, names.items()):
        ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls=":")
        for seed, s in sorted(summary.items()):
            c = s["calibration"][name]
            used = np.asarray(c["count"]) > 0
            ax.plot(np.asarray(c["mean_prediction"])[used], np.asarray(c["frequency"])[used], "o-", ms=4,
                    label=f"seed {seed}: ECE {c['ece']:.3f}, AUROC {c['auroc']:.3f}")
        ax.set(xlabel="predicted P(disengaged within H = 2 m)", title=title, xlim=(0, 1), ylim=(0, 1))
        ax.legend(fontsize=8)
    axes[0].set_ylabel("observed frequency")
    fig.suptitle("reliability on the test sidewalks (train.py's windows of the ensemble's own drive)")
    fig.savefig(calib, dpi=110)
    plt.close(fig)


def table(summary: dict) -> str:
    asks = [(s, q) for s in SCORES for q in ASK_QUANTILES]
    rows = ["| seed | single model (member 0) | ensemble | " + " | ".join(f"lambda={x:g}" for x in LAMBDAS) + " | "
            + " | ".join(f"ask, {'spread' if s == 'uncertainty' else 'mean P'} > q{q}" for s, q in asks)
            + " | ECE single / ensemble / prior-moved |", "|---|" + "---:|" * (3 + len(LAMBDAS) + len(asks))]
    for seed, s in sorted(summary.items()):
        def m(d):
            return per_disengagement(d["autonomous_m"], d["disengagements"])

        cells = [f"{s['single_m']:.1f}" if s["single_m"] else "-", f"{m(s['plain']):.1f}"]
        cells += [f"{m(d):.1f}" for d in s["lambdas"]]
        cells += [f"{m(d):.1f} ({d['requests'] / (d['metres'] / 100):.1f}/100 m, {d['person_failures']} the person's)"
                  for d in s["asks"]]
        c = s["calibration"]
        cells.append(" / ".join(f"{c[n]['ece']:.3f}" for n in ("member0", "ensemble", "ensemble_prior")))
        rows.append(f"| {seed} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    out = Path("results") / args.root
    out.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        path = out / f"s{seed}.json"
        if args.plot or path.exists():
            continue
        members = E.load_members(members_of(seed, args))
        recorded = Path("data") / args.root / f"s{seed}_test"
        if recorded.exists():
            raise SystemExit(f"{recorded} exists from an unfinished run: remove it to drive again")
        plain = drive(members, seed, args, record=recorded)
        asks = [drive(members, seed, args, threshold=float(np.percentile(plain["log"][s], q)), score=s)
                for s in SCORES for q in ASK_QUANTILES]
        result = {"plain": plain, "lambdas": [drive(members, seed, args, disagreement=x) for x in LAMBDAS],
                  "asks": asks, "calibration": calibration(members, recorded, prior_of(seed, members, args))}
        result["offline"] = offline_curve(plain, round(TAKEOVER_M / 0.5))
        # member 0 alone, the paper's planner, on the ensemble's drive: study 1's figure is for its own 0.6 km
        result["single"] = drive(members[:1], seed, args)
        result["single_m"] = per_disengagement(result["single"]["autonomous_m"], result["single"]["disengagements"])
        path.write_text(json.dumps(result))
    summary = {int(p.stem[1:]): json.loads(p.read_text()) for p in sorted(out.glob("s*.json"))}
    if not summary:
        print("error: no finished seed to summarise", file=sys.stderr)
        return 1
    plot(summary, Path("docs/img/ensemble_asks.png"), Path("docs/img/ensemble_calibration.png"))
    (out / "table.md").write_text(table(summary))
    print(table(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
