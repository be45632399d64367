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

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from land import config, flags
from land.config import nested, option
from land.data import DatasetError
from land.drive import run as drive
from land.model import CheckpointError
from land.planner import PlannerConfig
from land.policies import make_policy
from land.report import from_datasets, markdown_table, plot_fig7, summarise
from land.sim import SimConfig, SimRobot
from sim2d import TEST_SEED_BASE


@dataclass
class EvaluateConfig:
    sim: bool = option(False, "drive the policies in the simulator", exclusive="source", required=True)
    dataset: list[str] = option([], "statistics of recorded datasets instead", metavar="DIR", exclusive="source",
                                required=True)
    policy: list[str] = option(["straight", "random", "scripted"],
                               "policies, NAME or NAME=CHECKPOINT: straight, random, scripted (reads the map), noisy "
                               "(scripted plus correlated noise), land, bc, kendall (these three need a checkpoint, "
                               "which may be hub:REPO_ID), lerobot=DIR or a Hub id (a LeRobot policy)")
    km: float = option(2.3, "engaged kilometres per policy (Table I: 2.3; LaND at the default N drives about a km "
                            "in 2 min)", rule=flags.POSITIVE)
    seed: int = option(TEST_SEED_BASE, "first test scene", rule=flags.at_least(0))
    out: str = option("results/eval", "directory for results.json, table.md, fig7.png")
    overwrite: bool = option(False, "replace the results already in --out (refused otherwise)")
    world: SimConfig = nested(SimConfig)
    planner: PlannerConfig = nested(PlannerConfig)


def prepare(spec: str, cfg: EvaluateConfig) -> tuple:
    """(name, checkpoint, robot, policy) of a --policy NAME[=CHECKPOINT]: its checkpoint loaded and checked."""
    name, _, checkpoint = spec.partition("=")
    robot = SimRobot(seed=cfg.seed, scene_length=cfg.world.scene_length)
    policy = make_policy(name, robot, checkpoint or None, seed=cfg.seed, planner=cfg.planner)
    return name, checkpoint, robot, policy


def evaluate_policy(name: str, checkpoint: str, robot, policy, km: float) -> dict:
    """Drive one policy over the test sidewalks; its statistics and trajectories."""
    log, status = drive(robot, policy, km * 1000, None, f"evaluate {name}")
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


def run(cfg: EvaluateConfig) -> int:
    try:
        existing = [n for n in OUTPUTS if (Path(cfg.out) / n).exists()]
        if existing and not cfg.overwrite:  # refused before the drive, not after it
            raise ValueError(f"{cfg.out} holds results already ({', '.join(existing)}): pass --overwrite to "
                             "replace them, or choose another --out")
        if cfg.dataset:
            results, title = from_datasets(cfg.dataset), "recorded datasets"
        else:
            prepared = [prepare(spec, cfg) for spec in cfg.policy]  # every checkpoint checked before any drive
            results = [evaluate_policy(*policy, cfg.km) for policy in prepared]
            title = f"{cfg.km:g} km of test sidewalks (scenes from {cfg.seed})"
    except (DatasetError, CheckpointError, ValueError) as e:
        return flags.fail(e)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    write(results, Path(cfg.out), title)
    print(markdown_table(results))
    print(f"wrote {cfg.out}/results.json, table.md, fig7.png")
    return 0


def main(argv=None) -> int:
    return run(config.parse(EvaluateConfig, argv, __doc__))


if __name__ == "__main__":
    sys.exit(main())
