"""Stage 3 (paper III-C, eqs. 2-3): the real-time MPC controller that drives with LaND.

    python plan.py --sim --checkpoint runs/land/model.safetensors --km 0.5 --rrd plan.rrd
    python plan.py --robot /dev/ttyUSB0 --checkpoint runs/land/model.safetensors

Every control step encodes the camera image once, samples N = 8192 heading-change sequences with
the warm-started, filtered noise of the original optimiser, scores them with the disengagement
model (eq. 2), takes their reward-weighted mean and executes its first action (land/planner.py).
It reports the control rate. On the robot it records the run (Alg. 1's data collection) so the
finetuning experiment can be run exactly as in the sim.
"""

import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from land import config, drive, flags
from land.config import nested, option
from land.data import DatasetError
from land.data.recorder import Recorder
from land.jackal.driver import JackalConfig
from land.model import CheckpointError, load
from land.planner import Planner, PlannerConfig
from land.sim import SimConfig
from land.spec import SPEED_MPS, STEP_M
from land.viewer import ViewerConfig, open_viewer
from sim2d import TEST_SEED_BASE


@dataclass
class PlanConfig:
    sim: bool = option(False, "drive the 2D sidewalk simulator", exclusive="where", required=True)
    robot: str | None = option(None, "drive the Jackal through the serial shim on PORT", metavar="PORT",
                               exclusive="where", required=True)
    checkpoint: str = option("", "LaND model from train.py (model.safetensors)", required=True)
    km: float = option(0.5, "kilometres of engaged driving (about 2 min a km in the sim at the default N)",
                       rule=flags.POSITIVE)
    seed: int = option(TEST_SEED_BASE, f"first sim scene ({TEST_SEED_BASE} and up: test sidewalks)",
                       rule=flags.at_least(0))
    out: str | None = option(None, "record the run into this dataset (default on the robot: data/jackal_land_TIME)")
    realtime: bool = option(False, "sim: pace the loop to the robot's speed (1 m/s)")
    world: SimConfig = nested(SimConfig)
    viewer: ViewerConfig = nested(ViewerConfig, "the live view (rerun-sdk), with the candidate paths of Fig. 8")
    planner: PlannerConfig = nested(PlannerConfig)
    jackal: JackalConfig = nested(JackalConfig)


class Timed:
    """The planner, timed per control step, and paced to real time on request."""

    def __init__(self, planner: Planner, period_s: float | None = None):
        self.planner, self.period_s, self.times, self._next = planner, period_s, [], None
        self.reset, self.candidate_paths = planner.reset, planner.candidate_paths

    def __call__(self, obs) -> float:
        start = time.perf_counter()
        turn = self.planner(obs)
        self.times.append(time.perf_counter() - start)
        if self.period_s:
            self._next = (self._next or start) + self.period_s
            time.sleep(max(0.0, self._next - time.perf_counter()))
        return turn


def run(cfg: PlanConfig) -> int:
    out = cfg.out or (time.strftime("data/jackal_land_%Y%m%d-%H%M%S") if cfg.robot else None)
    try:
        model, _ = load(cfg.checkpoint, "land")
        policy = Planner(model, replace(cfg.planner, seed=cfg.seed))
        robot = drive.make_robot(cfg.sim, cfg.robot, seed=cfg.seed, scene_length=cfg.world.scene_length,
                                 **cfg.jackal.robot_options())
        recorder = Recorder(out, robot_type="sim2d" if cfg.sim else "jackal") if out else None
    except (CheckpointError, DatasetError, ValueError, ConnectionError) as e:
        return flags.fail(e)
    policy = Timed(policy, STEP_M / SPEED_MPS if cfg.sim and cfg.realtime else None)
    live = open_viewer(cfg.viewer, "land-plan", robot)
    log, status = drive.run(robot, policy, cfg.km * 1000, recorder, "LaND", live)
    if policy.times:
        ms = 1e3 * np.array(policy.times)
        print(f"control rate: {1e3 / np.median(ms):.1f} Hz (planning {np.median(ms):.1f} ms median, "
              f"{np.percentile(ms, 95):.1f} ms p95, N = {cfg.planner.num_samples})")
    if log is not None:
        print(drive.summary(log))
    return status


def main(argv=None) -> int:
    return run(config.parse(PlanConfig, argv, __doc__))


if __name__ == "__main__":
    sys.exit(main())
