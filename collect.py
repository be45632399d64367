"""Stage 1 (paper III-A, Alg. 1 lines 4-12): drive and record a disengagement dataset.

    python collect.py --sim --policy scripted --km 2 --out data/sim_scripted
    python collect.py --sim --policy land --checkpoint runs/land/model.safetensors --km 1 --out data/sim_land
    python collect.py --robot /dev/ttyUSB0 --policy land --checkpoint CKPT --out data/jackal_day1

Writes a LeRobot v3.0 dataset (land/data/schema.py: one episode per engaged stretch, a frame every
0.5 m). Nothing recorded is lost: Ctrl-C, a signal, a lost robot or a failed write keeps every
committed episode and says so in one line, and a kill -9 loses at most the last 2 x `--commit-every`
seconds (land/data/recorder.py). One program records into a dataset at a time; --resume goes on at the
scene after the last one recorded, with fresh randomness.
"""

import math
import sys
from dataclasses import dataclass, replace

import numpy as np

from land import config, drive, flags
from land.config import nested, option
from land.data import DatasetError, push_to_hub, scene_seeds
from land.data.recorder import Recorder
from land.jackal.driver import JackalConfig
from land.model import CheckpointError
from land.planner import PlannerConfig
from land.policies import make_policy
from land.sim import SimConfig
from land.viewer import ViewerConfig, open_viewer
from sim2d import TEST_SEED_BASE, monitor
from sim2d.monitor import MonitorConfig


@dataclass
class CollectConfig:
    sim: bool = option(False, "drive the 2D sidewalk simulator (sim2d/)", exclusive="where", required=True)
    robot: str | None = option(None, "drive the Jackal through the serial shim on PORT", metavar="PORT",
                               exclusive="where", required=True)
    policy: str = option("scripted", "straight | random | scripted (sim only, reads the map) | noisy (scripted plus "
                                     "correlated noise, sim only) | land | bc | kendall | lerobot (a LeRobot policy); "
                                     "a learned one as NAME=CHECKPOINT (as evaluate.py) or with --checkpoint")
    checkpoint: str | None = option(None, "model checkpoint for the learned policies (land, bc, kendall; hub:REPO_ID "
                                          "downloads one), or a LeRobot policy's directory or Hub id (lerobot)")
    km: float | None = option(None, "kilometres of engaged driving to record (1 unless --episodes is given; the "
                                    "paper's dataset: 17.4)", rule=flags.POSITIVE, exclusive="amount")
    episodes: int | None = option(None, "number of episodes (engaged stretches) to record", rule=flags.at_least(1),
                                  exclusive="amount")
    out: str = option("", "dataset directory, e.g. data/sim_scripted", required=True)
    resume: bool = option(False, "append to an existing dataset at --out")
    seed: int = option(0, f"first sim scene (training scenes are < {TEST_SEED_BASE}; evaluate.py uses "
                          f"{TEST_SEED_BASE} and up)", rule=flags.at_least(0))
    # Below 1 s between commits a commit's fixed cost (finalize, sync, swap) dominates.
    commit_every: float = option(20.0, "seconds between crash-safe commits: a kill -9 loses at most the last 2x this "
                                       "much (at least 1)",
                                 rule=(lambda v: 1 <= v < math.inf, "at least 1 second and finite"))
    push_to_hub: str | None = option(None, "upload the finished dataset to the Hugging Face Hub", metavar="USER/NAME")
    world: SimConfig = nested(SimConfig)
    monitor: MonitorConfig = nested(MonitorConfig, prefix="monitor_")
    viewer: ViewerConfig = nested(ViewerConfig)
    planner: PlannerConfig = nested(PlannerConfig)
    jackal: JackalConfig = nested(JackalConfig)

    def validate(self) -> None:
        if self.robot and not self.monitor.exact:
            raise ValueError("--monitor-* set the simulated monitor: on the robot the person is the monitor")


def continue_after(root, seed: int, recorder: Recorder) -> tuple[int, int]:
    """(first scene, random seed) for --resume: the scenes after the last one recorded, and fresh
    randomness, so a resumed collection never records the same driving twice."""
    recorded = scene_seeds(recorder.root)
    first = max(seed, int(recorded.max()) + 1)
    if seed < TEST_SEED_BASE <= first:
        raise DatasetError(f"{root} already holds training scenes up to {first - 1}: resuming would record "
                           f"the test sidewalks (scenes {TEST_SEED_BASE} and up)")
    return first, int(np.random.SeedSequence([seed, recorder.committed_frames]).generate_state(1)[0])


def run(cfg: CollectConfig) -> int:
    policy_name, _, checkpoint = cfg.policy.partition("=")
    try:
        recorder = Recorder(cfg.out, resume=cfg.resume, commit_every_s=cfg.commit_every,
                            robot_type="sim2d" if cfg.sim else "jackal")
    except DatasetError as e:
        return flags.fail(e)
    try:
        first_scene, seed = cfg.seed, cfg.seed
        if cfg.resume and cfg.sim:
            first_scene, seed = continue_after(cfg.out, cfg.seed, recorder)
            print(f"resuming {cfg.out}: {recorder.committed_frames} frames recorded, going on at scene {first_scene}",
                  file=sys.stderr)
        robot = drive.make_robot(cfg.sim, cfg.robot, seed=first_scene, scene_length=cfg.world.scene_length,
                                 **cfg.jackal.robot_options())
        if cfg.sim and not cfg.monitor.exact:  # the labels are this monitor's decisions
            monitor.install(robot, replace(cfg.monitor, seed=seed))
        policy = make_policy(policy_name, robot, checkpoint or cfg.checkpoint, seed=seed, planner=cfg.planner)
    except (DatasetError, CheckpointError, ValueError, ConnectionError) as e:
        recorder.close()  # records nothing: the dataset stays as it was
        return flags.fail(e)
    live = open_viewer(cfg.viewer, "land-collect", robot)
    metres = 1000 * (cfg.km if cfg.km is not None else 1.0 if cfg.episodes is None else math.inf)
    log, status = drive.run(robot, policy, metres, recorder, f"collect {policy_name}", live, cfg.episodes)
    if log is not None:
        print(f"this run: {drive.summary(log)}")
    if cfg.push_to_hub and status == 0:
        try:
            push_to_hub(cfg.out, cfg.push_to_hub)
            print(f"pushed to https://huggingface.co/datasets/{cfg.push_to_hub}")
        except DatasetError as e:
            return flags.fail(e, 3)
    return status


def main(argv=None) -> int:
    return run(config.parse(CollectConfig, argv, __doc__))


if __name__ == "__main__":
    sys.exit(main())
