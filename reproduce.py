"""Section IV of the paper in the simulator: Table I, Fig. 7 and Table II, with both baselines.

    python reproduce.py            # the paper's scale, 3 training seeds (2 cores: 41-47 min, Zen 5; ~2 h, Zen 3)
    python reproduce.py --quick    # the same, small: checks the pipeline (2-11 min; too small for LaND to learn)

1. Data, shared by every method (about 17.4 km, as the paper's): a uniformly random policy
   bootstraps; LaND, behavioural cloning and Kendall et al. trained on it then collect more, as in
   the paper, where "we used both LaND and the imitation learning and reinforcement learning
   comparison methods to gather data".
2. Each method is trained on all of it, once per training seed. At the paper's scale Alg. 1 goes one
   round further first (--next-round-km 2; 0: none): each seed's LaND drives 2 km of new training
   sidewalk while it is recorded and is finetuned on everything plus that; each seed's baselines are
   then trained on the same data. --next-rounds N loops so N times, each round driving the latest model.
3. Table I and Fig. 7: each on 4.6 km of never-before-seen sidewalks (test scenes), twice the
   paper's 2.3 km, so that the 95% intervals printed beside them can separate the methods.
4. Table II: LaND drives 10.4 km of new sidewalk (the paper: 1.3) while its data is recorded, is
   finetuned on everything plus that data, and drives the same 10.4 km again (on 2.6 km the models
   fail 6-8 times each: too few for the gain's interval to mean anything). At the paper's scale the
   finetuning draws half of each batch from the new run at lr 3e-5 and keeps its weights 0.7 of the
   way from the start (WiSE-FT; --paper-finetuning: the paper's, every window alike at lr 1e-4).

Writes results/NAME/: results.json, table1.md, table2.md, fig7.png, and the times. Every stage is
one of the project's scripts, run in-process (its command line is printed); a stage whose output
exists is skipped, so an interrupted run resumes. --jobs N runs the stages in N worker processes,
each with cores / N of torch's threads, every stage as soon as the stages it needs have finished
(a seed's Table II drives while the next seed trains); the times saved are each part's stages'
minutes, summed over the workers, and the wall clock's.
"""

import json
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

import collect
import evaluate
import train
from land import config, flags, report
from land import model as M
from land.config import option
from land.metrics import bootstrap_average, interval
from land.planner import PlannerConfig
from land.stages import Task, run_graph
from sim2d import TEST_SEED_BASE
from sim2d.scene import SCENE_LENGTH

PAPER_TABLE1 = {"bc": 13.4, "kendall": 2.0, "land": 87.5}  # m, real robot, 2.3 km
PAPER_TABLE2 = (101.2, 218.3)  # m, LaND before and after finetuning, 1.3 km
TABLE2_SEED = 200_000  # "new sidewalk": test scenes not used by Table I
NEXT_ROUND_SEED = 60_000  # Alg. 1's next round: training sidewalks no other stage drives (1000, 30000-50000 do)
SCENES_PER_ROUND = 100  # seed K's round r starts at scene 60000 + 1000 K + 100 r: at most 25 km of 250 m scenes


def next_round_scene(seed: int, r: int) -> int:
    return NEXT_ROUND_SEED + 1000 * seed + SCENES_PER_ROUND * r


NAMES = {"land": "LaND (ours)", "bc": "Behavioural cloning", "kendall": "Kendall et al."}


@dataclass
class Scale:
    random_km: float  # the bootstrap data
    collect_km: dict  # then each method collects this much with a model trained on the bootstrap
    steps: dict  # training steps per method (kendall: the VAE's)
    rl_steps: int  # kendall's offline DDPG steps
    finetune_steps: int  # Table II
    batch_size: int
    seeds: int
    table1_km: float
    table2_km: float
    num_samples: int  # planner samples N
    encoder: str = "patch_cnn"  # train.py --encoder of every method's image encoder (Kendall et al.'s VAE's too)
    next_round_km: float = 0.0  # Alg. 1's next round: km each seed's LaND drives, then finetune (0: none)
    next_rounds: int = 1  # how many such rounds, each driving the latest model
    gamma: float = 50.0  # the planner's reward-weighting temperature in every drive (paper: 50)
    land_steps: int | None = None  # each seed's LaND's first training (None: steps["land"], as the bootstrap's)
    colour_jitter: float = 0.0  # train.py --colour-jitter of each seed's LaND trainings (0: the paper's)
    table2_share: float = 0.0  # Table II's finetuning: train.py --newest-share (0: the paper's plain aggregation)
    table2_lr: float = 1e-4  # its --lr (the paper's 1e-4)
    table2_wise: float = 1.0  # its --wise (1: the finetuned weights as they are, the paper's)


PAPER = Scale(random_km=8.0, collect_km={"land": 4.0, "bc": 2.7, "kendall": 2.7},
              steps={"land": 8000, "bc": 3000, "kendall": 1500}, rl_steps=10000, finetune_steps=1000,
              batch_size=64, seeds=3, table1_km=4.6, table2_km=10.4, num_samples=8192,  # test km: 2x, 8x the paper's
              next_round_km=2.0,  # docs/results.md: one round, not two (a second helped neither Table I nor II)
              land_steps=16000, colour_jitter=0.2,  # docs/results.md: together ahead on validation sidewalks
              table2_share=0.5, table2_lr=3e-5, table2_wise=0.7)  # docs/results.md: chosen on validation sidewalks
PAPER_FINETUNING = {"table2_share": 0.0, "table2_lr": 1e-4, "table2_wise": 1.0}
QUICK = Scale(random_km=1.0, collect_km={"land": 0.3, "bc": 0.2, "kendall": 0.2},
              steps={"land": 800, "bc": 300, "kendall": 300}, rl_steps=2000, finetune_steps=150,
              batch_size=32, seeds=3, table1_km=0.3, table2_km=0.2, num_samples=1024)
TINY = Scale(random_km=0.3, collect_km={"land": 0.05, "bc": 0.05, "kendall": 0.05},
             steps={"land": 60, "bc": 30, "kendall": 30}, rl_steps=100, finetune_steps=20,
             batch_size=16, seeds=2, table1_km=0.05, table2_km=0.05, num_samples=128)
SCALES = {"paper": PAPER, "quick": QUICK, "tiny": TINY}


def train_config(method: str, data: list[str], out: Path, s: Scale, seed: int, init: Path | None = None,
                 steps: int | None = None, bootstrap: bool = False, **options) -> train.TrainConfig:
    """A training stage; each seed's LaND (not the bootstrap's, which only records the shared data) takes
    the scale's land_steps and colour_jitter; options: more of train.TrainConfig's fields."""
    seeds_land = method == "land" and not bootstrap
    steps = steps or (s.land_steps if seeds_land and s.land_steps else s.steps[method])
    return train.TrainConfig(method=method, data=data, steps=steps, batch_size=s.batch_size,
                             eval_every=max(steps // 4, 1), seed=seed, out=str(out),
                             encoder=s.encoder, colour_jitter=s.colour_jitter if seeds_land else 0.0,
                             overwrite=True,  # step() runs a stage only to redo it
                             **({"rl_steps": s.rl_steps} if method == "kendall" else {}),
                             init=str(init) if init is not None else None, **options)


def planner_config(s: Scale) -> PlannerConfig:
    return PlannerConfig(num_samples=s.num_samples, gamma=s.gamma)  # the same planner records and is tested


def evaluate_config(policies: list[str], km: float, seed: int, out: Path, s: Scale) -> evaluate.EvaluateConfig:
    return evaluate.EvaluateConfig(sim=True, policy=policies, km=km, seed=seed, planner=planner_config(s),
                                   out=str(out), overwrite=True)


def collect_config(policy: str, km: float, seed: int, out: Path, s: Scale) -> collect.CollectConfig:
    return collect.CollectConfig(sim=True, policy=policy, km=km, seed=seed, planner=planner_config(s), out=str(out))


def collect_data(s: Scale, data: Path, runs: Path) -> tuple[list[Task], list[str]]:
    """Step 1, the shared dataset: its stages and the datasets they write."""
    bootstrap = data / "random"
    tasks, datasets = [Task(collect_config("random", s.random_km, 1000, bootstrap, s), bootstrap)], [str(bootstrap)]
    for k, (method, km) in enumerate(s.collect_km.items()):  # each method: train on the bootstrap, collect
        model = runs / f"bootstrap_{method}" / "model.safetensors"
        out = data / f"by_{method}"
        tasks += [Task(train_config(method, [str(bootstrap)], model.parent, s, seed=0, bootstrap=True), model,
                       (bootstrap,)),
                  Task(collect_config(f"{method}={model}", km, 30_000 + 10_000 * k, out, s), out, (model,))]
        datasets.append(str(out))
    return tasks, datasets


def mean_std(values: list[float]) -> tuple[float, float]:
    v = np.array([x if x is not None else np.nan for x in values], float)
    return float(np.nanmean(v)), float(np.nanstd(v))


def trajectories(runs: list[dict]) -> list[list[dict]]:
    return [r["trajectories_list"] for r in runs]


def table1(results: dict, s: Scale) -> str:
    """Table I, with 95% bootstrap intervals (over seeds and trajectories, land.metrics) for each method
    and for LaND's ratio to each baseline: LaND is above a baseline with 95% confidence where that
    ratio's interval lies above 1."""
    rows = ["| Method | Avg. distance until disengagement (m), mean +- std over seeds | 95% interval | per seed | "
            "> 50 m | most disengagements in one scene, per seed | Paper (real robot) |",
            "|---|---:|---:|---|---:|---|---:|"]
    replicates = {m: bootstrap_average(trajectories(results["table1"][m]), seed=i)
                  for i, m in enumerate(("bc", "kendall", "land"))}
    for method in ("bc", "kendall", "land"):
        runs = results["table1"][method]
        mean, std = mean_std([r["average_m"] for r in runs])
        lo, hi = interval(replicates[method])
        over = np.mean([r["fraction_over_50m"] for r in runs])
        per_seed = ", ".join(report.average(r) for r in runs)
        worst = ", ".join(report.most_in_one_scene(r) for r in runs)
        rows.append(f"| {NAMES[method]} | {mean:.1f} +- {std:.1f} | {lo:.1f} - {hi:.1f} | {per_seed} | "
                    f"{100 * over:.0f}% | {worst} | {PAPER_TABLE1[method]} |")
    straight = results["straight"]
    rows.append(f"| Straight ahead (no learning) | {report.average(straight)} | | | "
                f"{100 * straight['fraction_over_50m']:.0f}% | {report.most_in_one_scene(straight)} | |")
    land = mean_std([r["average_m"] for r in results["table1"]["land"]])[0]
    best_other = max(mean_std([r["average_m"] for r in results["table1"][m]])[0] for m in ("bc", "kendall"))
    rows.append(f"\nLaND / next best: {land / best_other:.1f}x (paper: 6.5x); LaND / straight ahead: "
                f"{land / (straight['average_m'] or np.nan):.1f}x; on {s.table1_km:g} km of test sidewalks per "
                f"method and seed, {s.seeds} training seeds.")
    if s.seeds == 1:
        rows.append("One training seed: the intervals hold the test drive's luck, not training's spread.")
    for m in ("bc", "kendall"):
        lo, hi = interval(replicates["land"] / replicates[m])
        verdict = "above it with 95% confidence" if lo > 1 else "not above it with 95% confidence"
        rows.append(f"LaND / {NAMES[m]}: 95% interval {lo:.2f}x - {hi:.2f}x, {verdict}.")
    return "\n".join(rows) + "\n"


def table2(results: dict, s: Scale) -> str:
    """Table II, with 95% bootstrap intervals: before and after are drawn with the same seeds in each
    replicate (a seed's finetuned model is its own model, finetuned), the trajectories independently."""
    before = mean_std([r["before"]["average_m"] for r in results["table2"]])
    after = mean_std([r["after"]["average_m"] for r in results["table2"]])
    ratios = [r["after"]["average_m"] / r["before"]["average_m"] for r in results["table2"]
              if r["after"]["average_m"] and r["before"]["average_m"]]
    b = bootstrap_average([r["before"]["trajectories_list"] for r in results["table2"]], seed=10)
    a = bootstrap_average([r["after"]["trajectories_list"] for r in results["table2"]], seed=10)  # same seeds
    (b_lo, b_hi), (a_lo, a_hi), (r_lo, r_hi) = interval(b), interval(a), interval(a / b)
    return ("| Method | Avg. distance until disengagement (m), mean +- std over seeds | 95% interval | "
            "Paper (real robot) |\n|---|---:|---:|---:|\n"
            f"| LaND | {before[0]:.1f} +- {before[1]:.1f} | {b_lo:.1f} - {b_hi:.1f} | {PAPER_TABLE2[0]} |\n"
            f"| LaND with finetuning | {after[0]:.1f} +- {after[1]:.1f} | {a_lo:.1f} - {a_hi:.1f} | "
            f"{PAPER_TABLE2[1]} |\n\n"
            f"After / before: {np.mean(ratios):.2f}x mean over seeds (paper: 2.2x), 95% interval of the ratio of "
            f"the means {r_lo:.2f}x - {r_hi:.2f}x; {s.table2_km:g} km of new sidewalk, {s.seeds} training seeds"
            + (" (one: the intervals hold the test drive's luck, not training's spread).\n" if s.seeds == 1 else ".\n"))


def fig7(results: dict, s: Scale, path: Path):
    """Fig. 7's curves pool the seeds' trajectories; the legend gives Table I's figure (the mean of the
    seeds' averages) and names it, with the pooled one (all metres / all disengagements) beside it."""
    methods = ("land", "bc", "kendall")
    pooled = [report.summarise(NAMES[m], [t for r in results["table1"][m] for t in r["trajectories_list"]])
              for m in methods]
    labels = []
    for m, p in zip(methods, pooled):
        runs = results["table1"][m]
        mean = mean_std([r["average_m"] for r in runs])[0]
        labels.append(f"{NAMES[m]}: {mean:.1f} m per disengagement, mean of {len(runs)} seeds "
                      f"({report.average(p)} m pooled)")
    pooled.append(report.summarise("Straight ahead", results["straight"]["trajectories_list"]))
    labels.append(report.legend_label(pooled[-1]) + " (one run: nothing to train)")
    return report.plot_fig7(pooled, path, f"{s.table1_km:g} km of test sidewalks x {s.seeds} seeds, "
                              "trajectories pooled over seeds", labels)


@dataclass
class ReproduceConfig:
    quick: bool = option(False, "small scale, 2-11 minutes on 2 cores: checks the pipeline (LaND does not learn "
                                "at this size; algorithm1.py --quick does)", exclusive="scale")
    tiny: bool = option(False, "the tests' scale: every artefact, in about a minute", exclusive="scale")
    fresh: bool = option(False, "redo every stage, even where its output exists")
    seeds: int | None = option(None, "training seeds (default: the scale's, 3 at the paper's)",
                               rule=flags.at_least(1))
    encoder: str | None = option(None, "every method's image encoder (train.py --encoder; default patch_cnn); "
                                       "the default NAME gains its name", choices=M.ENCODERS)
    next_round_km: float | None = option(None, "Alg. 1's next round: each seed's LaND drives KM of new training "
                                               "sidewalk (recorded), is finetuned on everything plus it, and that "
                                               "seed's baselines train on the same data (default: 2 at the paper's "
                                               "scale, 0 at the others); another KM than the scale's gives the "
                                               "default NAME _nextKM", rule=flags.NON_NEGATIVE, metavar="KM")
    next_rounds: int | None = option(None, "how many next rounds (default: the scale's, 1), each driving the "
                                           "latest model; another N than the scale's gives the default NAME "
                                           "_roundsN",
                                     rule=flags.at_least(1), metavar="N")
    gamma: float | None = option(None, "the planner's gamma in every drive, recording and testing (default: the "
                                       "scale's); another than the scale's gives the default NAME _gammaG",
                                 rule=flags.NON_NEGATIVE, metavar="G")
    land_steps: int | None = option(None, "each seed's LaND's first training steps (default: the scale's, 16000 at "
                                          "the paper's, twice the bootstrap LaND's 8000); another N than the "
                                          "scale's gives the default NAME _stepsN",
                                    rule=flags.at_least(1), metavar="N")
    colour_jitter: float | None = option(None, "train.py --colour-jitter of each seed's LaND trainings (first, "
                                               "next rounds, Table II; default: the scale's, 0.2 at the paper's, 0 "
                                               "at the others and in the paper); another X than the scale's gives "
                                               "the default NAME _jitterX", rule=flags.between(0, 1, open_high=True),
                                         metavar="X")
    table2_km: float | None = option(None, "km of new sidewalk each seed's LaND drives in Table II, before and after "
                                           "finetuning (default: the scale's, 10.4 at the paper's, 8x the paper's "
                                           "1.3); another KM than the scale's gives the default NAME _table2KMkm",
                                     rule=flags.POSITIVE, metavar="KM")
    paper_finetuning: bool = option(False, "Table II's finetuning as the paper's: every window alike, lr 1e-4, the "
                                           "finetuned weights as they are (default at the paper's scale: half of "
                                           "every batch from the new run, lr 3e-5, the weights kept 0.7 of the way "
                                           "from the start, README); gives the default NAME _paperft")
    name: str | None = option(None, "output name: data/NAME, runs/NAME, results/NAME (default repro[_quick|_tiny])")
    root: str = option(".", "directory under which data/, runs/, results/ are written")
    jobs: int = option(1, "worker processes, each with cores / N torch threads, each taking the next stage whose "
                          "inputs are ready (1: every stage in turn in this process)", rule=flags.at_least(1))
    report: str | None = option(None, "only rebuild table1.md, table2.md and fig7.png from RESULTS_DIR/results.json "
                                      "(a finished run), e.g. after the tables gained a column",
                                metavar="RESULTS_DIR")


def main(argv=None) -> int:
    args = config.parse(ReproduceConfig, argv, __doc__)
    if args.report:
        where = Path(args.report)
        try:
            results = json.loads((where / "results.json").read_text())
        except (OSError, ValueError) as e:
            return flags.fail(f"--report needs a finished run's results.json in {where} ({e})")
        write_report(results, Scale(**results["settings"]), where)
        return 0
    which = "tiny" if args.tiny else "quick" if args.quick else "paper"
    s = SCALES[which]
    if args.seeds is not None:
        s = replace(s, seeds=args.seeds)
    if args.encoder is not None:
        s = replace(s, encoder=args.encoder)
    named = ""  # a flag that sets another value than the scale's names the run: its data and models are not these
    for field, label in (("next_round_km", "_next{:g}km"), ("next_rounds", "_rounds{}"), ("gamma", "_gamma{:g}"),
                         ("land_steps", "_steps{}"), ("colour_jitter", "_jitter{:g}"), ("table2_km", "_table2{:g}km")):
        value = getattr(args, field)
        if value is not None and value != getattr(s, field):
            named += label.format(value)
            s = replace(s, **{field: value})
    if args.paper_finetuning and any(getattr(s, k) != v for k, v in PAPER_FINETUNING.items()):
        named, s = named + "_paperft", replace(s, **PAPER_FINETUNING)
    if s.next_round_km > SCENES_PER_ROUND * SCENE_LENGTH / 1000:
        return flags.fail(f"--next-round-km {s.next_round_km:g}: a round has scenes for at most "
                          f"{SCENES_PER_ROUND * SCENE_LENGTH / 1000:g} km")
    name = args.name or {"paper": "repro", "quick": "repro_quick", "tiny": "repro_tiny"}[which] + (
        f"_{args.encoder}" if args.encoder else "") + named
    root = Path(args.root)
    data, runs, out = root / "data" / name, root / "runs" / name, root / "results" / name
    start = time.monotonic()

    # Every stage is a task that runs once the stages it needs have finished, in --jobs workers: a
    # seed's Table II drives while another seed trains. Listed long first (run_graph's order).
    phases = {}  # the stages' outputs, by the part of the run they belong to (for the times)
    phases["data"], datasets = collect_data(s, data, runs)
    lands = [runs / f"land_seed{seed}" / "model.safetensors" for seed in range(s.seeds)]  # each seed's final LaND
    data_of = [datasets] * s.seeds  # what each seed's models train on
    training = []
    if s.next_round_km:  # Alg. 1's next rounds, each seed: train LaND; then drive the latest model and record,
        for seed, first in enumerate(lands):  # finetune on everything so far; repeat
            training.append(Task(train_config("land", datasets, first.parent, s, seed), first,
                                 tuple(map(Path, datasets))))
            for r in range(s.next_rounds):
                suffix = str(r + 1) if r else ""  # the first round's names predate the loop
                recorded, tuned = data / f"next_round{suffix}_seed{seed}", runs / f"land_seed{seed}_next_round{suffix}"
                training += [Task(collect_config(f"land={lands[seed]}", s.next_round_km, next_round_scene(seed, r),
                                                 recorded, s), recorded, (lands[seed],)),
                             Task(train_config("land", data_of[seed] + [str(recorded)], tuned, s, seed,
                                               init=lands[seed], steps=s.finetune_steps),
                                  tuned / "model.safetensors", (recorded,))]
                lands[seed], data_of[seed] = tuned / "model.safetensors", data_of[seed] + [str(recorded)]
    methods = ("kendall", "bc") if s.next_round_km else ("land", "kendall", "bc")  # the longest first
    training += [Task(train_config(method, data_of[seed], runs / f"{method}_seed{seed}", s, seed),
                      runs / f"{method}_seed{seed}" / "model.safetensors", tuple(map(Path, data_of[seed])))
                 for method in methods for seed in range(s.seeds)]
    phases["training"] = training

    phases["table2"] = []  # Table II, each seed: drive and record, finetune, drive again
    for seed in range(s.seeds):
        recorded = data / f"table2_seed{seed}"
        tuned = runs / f"land_seed{seed}_finetuned" / "model.safetensors"
        where = out / f"table2_seed{seed}"
        # Alg. 1 aggregates: finetune on everything so far plus the new run. (On the new run alone, its
        # few disengagements fill half of every batch and the model overfits them: README, Table II.)
        phases["table2"] += [
            Task(collect_config(f"land={lands[seed]}", s.table2_km, TABLE2_SEED, recorded, s), recorded,
                 (lands[seed],)),
            Task(train_config("land", data_of[seed] + [str(recorded)], tuned.parent, s, seed, init=lands[seed],
                              steps=s.finetune_steps, newest_share=s.table2_share, lr=s.table2_lr,
                              wise=s.table2_wise), tuned, (recorded,)),
            Task(evaluate_config([f"land={tuned}"], s.table2_km, TABLE2_SEED, where, s), where / "results.json",
                 (tuned,))]

    phases["table1"] = []  # Table I, Fig. 7: each seed's three models; then straight ahead, issue 3's reference
    for seed in range(s.seeds):
        models = [lands[seed]] + [runs / f"{m}_seed{seed}" / "model.safetensors" for m in ("bc", "kendall")]
        policies = [f"{m}={path}" for m, path in zip(("land", "bc", "kendall"), models)]
        where = out / f"table1_seed{seed}"
        phases["table1"].append(Task(evaluate_config(policies, s.table1_km, TEST_SEED_BASE, where, s),
                                     where / "results.json", tuple(models)))
    straight = out / "table1_straight"  # one run: the policy has nothing to train; it fills a core at the start
    phases["table1"].append(Task(evaluate_config(["straight"], s.table1_km, TEST_SEED_BASE, straight, s),
                                 straight / "results.json"))

    seconds = run_graph([t for tasks in phases.values() for t in tasks], args.fresh, args.jobs)
    times = {f"{phase}_min": sum(seconds[t.output] for t in tasks) / 60 for phase, tasks in phases.items()}
    times["total_min"] = (time.monotonic() - start) / 60  # the wall clock; the phases' stages overlap in it

    results = {"scale": which, "settings": asdict(s), "datasets": datasets, "table1": {}, "table2": [],
               "jobs": args.jobs, "stage_seconds": {str(output): round(sec, 1) for output, sec in seconds.items()}}
    for seed in range(s.seeds):
        for method, r in zip(("land", "bc", "kendall"),
                             json.loads((out / f"table1_seed{seed}" / "results.json").read_text())):
            results["table1"].setdefault(method, []).append(r)
        [before] = report.from_datasets([str(data / f"table2_seed{seed}")])
        [after] = json.loads((out / f"table2_seed{seed}" / "results.json").read_text())
        results["table2"].append({"before": before, "after": after})
    [results["straight"]] = json.loads((straight / "results.json").read_text())

    results["times"] = times
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    write_report(results, s, out)
    print("stage times (min, summed over the workers): " + ", ".join(f"{k[:-4]} {v:.1f}" for k, v in times.items()
                                                                  if k != "total_min")
          + f"; {times['total_min']:.1f} min on the wall clock with --jobs {args.jobs}")
    return 0


def write_report(results: dict, s: Scale, out: Path) -> None:
    (out / "table1.md").write_text(table1(results, s))
    (out / "table2.md").write_text(table2(results, s))
    fig7(results, s, out / "fig7.png")
    print("\n" + table1(results, s) + "\n" + table2(results, s))
    print(f"wrote {out}/table1.md, table2.md, fig7.png")


if __name__ == "__main__":
    sys.exit(main())
