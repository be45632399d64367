"""Algorithm 1 of the paper in the simulator: collect with a bootstrap policy, train, collect with
LaND, retrain on everything, evaluate on never-before-seen sidewalks.

    python algorithm1.py --quick     # a few minutes on a laptop CPU (the README's main command)
    python algorithm1.py             # the paper's data scale, 17.4 km in all

Each stage is one of the project's scripts, run in-process; the equivalent command line is printed
before it runs, so this file is also the documented sequence of commands. A stage whose output
already exists is skipped (delete it, or pass --fresh, to redo it).
"""

import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import collect
import evaluate
import train
from land import config, flags
from land.config import option
from land.planner import PlannerConfig
from land.stages import SEED_STRIDE, run_chains, step
from sim2d import TEST_SEED_BASE

TRAIN_SEEDS = {"random": 1_000, "straight": 20_000, "noisy": 30_000, "land": 40_000}  # first scenes, < TEST_SEED_BASE
PART_STRIDE = 500  # scenes between the parts of a bootstrap collection (a part of 10 km drives 40)


@dataclass
class Scale:
    random_km: float  # bootstrap data: a uniformly random policy ...
    straight_km: float  # ... the straight-ahead one ...
    noisy_km: float  # ... and an imperfect autonomy stack (the scripted policy plus correlated noise)
    land_km: float  # Alg. 1's second round: LaND collects with the first model
    steps: int  # training steps of the first model
    retrain_steps: int  # steps of the retrained model (continuing from the first) on all the data
    batch_size: int
    eval_km: float  # engaged km per policy on the test sidewalks (Table I: 2.3)
    num_samples: int  # planner samples N
    colour_jitter: float = 0.0  # train.py --colour-jitter
    rounds: int = 1  # Alg. 1's rounds of driving with LaND, recording and retraining, land_km each
    lr: float = 1e-4  # train.py --lr of the first model (paper: 1e-4)
    retrain_lr: float = 1e-4  # and of each retraining
    random_parts: int = 1  # the random data as this many datasets, on scenes PART_STRIDE apart, collected side by side
    encoder: str = "patch_cnn"  # train.py --encoder


PAPER = Scale(random_km=6.0, straight_km=3.0, noisy_km=0.0, land_km=8.4, steps=6000, retrain_steps=3000, batch_size=64,
              eval_km=2.3, num_samples=8192)  # 17.4 km of data, as the paper's dataset
QUICK = Scale(random_km=10.0, straight_km=1.0, noisy_km=0.0, land_km=0.3, steps=2500, retrain_steps=500,
              batch_size=32, eval_km=0.6, num_samples=1024, lr=5e-4, retrain_lr=3e-5, random_parts=2,
              encoder="patch_cnn")  # docs/quick_experiments.md: under 5 minutes on 2 cores


def bootstrap_chains(s: Scale, data: Path, seed: int) -> list[list[tuple]]:
    """Alg. 1's first data, one collection a chain: the random policy's in random_parts parts (the
    writer is single-threaded), then the straight and noisy policies'."""
    parts = [("random", s.random_km / s.random_parts, TRAIN_SEEDS["random"] + PART_STRIDE * i,
              f"round0_random_part{i}" if s.random_parts > 1 else "round0_random") for i in range(s.random_parts)]
    chains = []
    for policy, km, first, name in [*parts, ("straight", s.straight_km, TRAIN_SEEDS["straight"], "round0_straight"),
                                    ("noisy", s.noisy_km, TRAIN_SEEDS["noisy"], "round0_noisy")]:
        if km > 0:
            out = data / name
            chains.append([(collect.CollectConfig(sim=True, policy=policy, km=km, seed=first + SEED_STRIDE * seed,
                                                  out=str(out)), out)])
    return chains


def run(scale: Scale, data: Path, runs: Path, results: Path, fresh: bool, seed: int = 0, jobs: int = 1) -> None:
    s = scale
    chains = bootstrap_chains(s, data, seed)
    run_chains(chains, fresh, jobs)
    bootstrap = [stage.out for [(stage, _)] in chains]  # each chain is one collection
    first = runs / "land_round0"
    step(train.TrainConfig(data=bootstrap, encoder=s.encoder, colour_jitter=s.colour_jitter, lr=s.lr, steps=s.steps,
                           batch_size=s.batch_size, eval_every=max(s.steps // 6, 1), seed=seed, out=str(first),
                           overwrite=True), first / "model.safetensors", fresh)
    planner = PlannerConfig(num_samples=s.num_samples)
    datasets, model = bootstrap, first
    for r in range(1, s.rounds + 1):  # Alg. 1: drive with the latest model, record, retrain on everything
        land_data = data / f"round{r}_land"
        step(collect.CollectConfig(sim=True, policy=f"land={model / 'model.safetensors'}", km=s.land_km,
                                   seed=TRAIN_SEEDS["land"] + SEED_STRIDE * seed + 100 * (r - 1), planner=planner,
                                   out=str(land_data)), land_data, fresh)
        datasets = [*datasets, str(land_data)]
        retrained = runs / f"land_round{r}"
        step(train.TrainConfig(data=datasets, colour_jitter=s.colour_jitter, lr=s.retrain_lr,
                               init=str(model / "model.safetensors"), steps=s.retrain_steps, batch_size=s.batch_size,
                               eval_every=max(s.retrain_steps // 3, 1), seed=seed, out=str(retrained),
                               overwrite=True), retrained / "model.safetensors", fresh)
        model = retrained
    final = model
    policies = ["straight", "random", "scripted", f"land={first / 'model.safetensors'}",
                f"land={final / 'model.safetensors'}"]
    step(evaluate.EvaluateConfig(sim=True, policy=policies,
                                 km=s.eval_km, planner=planner, seed=TEST_SEED_BASE + SEED_STRIDE * seed,
                                 out=str(results), overwrite=True), results / "results.json", fresh)


@dataclass
class Algorithm1Config:
    quick: bool = option(False, "the CI-sized variant: minutes on a CPU")
    fresh: bool = option(False, "redo every stage, even where its output exists")
    name: str | None = option(None, "where to write: data/NAME, runs/NAME, results/NAME (default "
                                    "alg1[_quick][_seedK])")
    seed: int = option(0, f"0-9: moves every training and test scene by K x {SEED_STRIDE} and seeds the training",
                       rule=(lambda v: 0 <= v <= 9, "in 0-9"), metavar="K")
    jobs: int = option(min(2, os.cpu_count() or 1), "worker processes for the bootstrap collections, side by side "
                                                    "(the data do not depend on it)", rule=flags.at_least(1))
    set: list[str] = option([], "change fields of the scale for an experiment, e.g. --set rounds=4 eval_km=0.6 "
                                f"(fields: {', '.join(Scale.__dataclass_fields__)})", metavar="FIELD=VALUE")

    def scale(self) -> Scale:
        scale = QUICK if self.quick else PAPER
        try:
            return replace(scale, **{k: type(getattr(scale, k))(v) for k, v in (f.split("=", 1) for f in self.set)})
        except (ValueError, TypeError, AttributeError) as e:
            raise ValueError(f"--set takes FIELD=VALUE with a field of the scale ({e})") from None

    def validate(self) -> None:
        self.scale()


def main(argv=None) -> int:
    args = config.parse(Algorithm1Config, argv, __doc__)
    scale = args.scale()
    name = args.name or ("alg1_quick" if args.quick else "alg1") + (f"_seed{args.seed}" if args.seed else "")
    start = time.monotonic()
    run(scale, Path("data") / name, Path("runs") / name, Path("results") / name, args.fresh, args.seed, args.jobs)
    print(f"\nAlgorithm 1 done in {(time.monotonic() - start) / 60:.1f} min: results/{name}/table.md, fig7.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
