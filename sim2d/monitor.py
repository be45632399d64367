"""The safety monitor as a person: a reaction delay, missed failures, false alarms and a margin.

The exact monitor of sim2d/env.py disengages on the 0.25 m substep where the robot fails. A person
does not. MonitorConfig gives the simulated monitor four habits, and MonitoredEnv drives with them:

  delay         metres the robot drives on between the failure's onset and the disengagement (a
                reaction time at 1 m/s). The person has seen it: the disengagement comes even if the
                robot is back on the sidewalk by then.
  miss          the probability that a failure goes unnoticed. The robot drives on through it; one
                that ends before NOTICED_AFTER_M is never labelled.
  false_alarms  disengagements per 100 m of safe driving, with no failure at all (reason `human`).
  margin        > 0, cautious: disengages when the robot comes within `margin` metres of a failure
                (the footprint grown by it touches an obstacle, or a point that far beside or ahead
                of the centre leaves the sidewalk); < 0, lenient: only once it is |margin| into one
                (the footprint shrunk by it collides, or the centre and the points |margin| on
                either side of it are all off the sidewalk).

Whatever the settings, a true failure that lasts NOTICED_AFTER_M metres is noticed (no one misses a
robot driving down the street for long), so no setting lets the robot drive off for good.

The dataset's labels are the monitor's decisions (collect.py --monitor-*); what really happened is
in info["true_reason"]. With every setting at 0 (the default) this is the exact monitor, step for
step the same world (tests/test_monitor.py). The monitor's randomness has its own generator, so it
never moves the person's resets.
"""

from dataclasses import dataclass, field, fields

import numpy as np
import pymunk

from land.spec import REASON_COLLISION, REASON_HUMAN, REASON_NONE, STEP_M

from . import scene as S
from .env import _REASON_OF_MATERIAL, SUBSTEPS, SidewalkEnv

SUBSTEP_M = STEP_M / SUBSTEPS  # the monitor looks once per substep
NOTICED_AFTER_M = 3.0  # a missed failure that lasts this long is noticed after all


@dataclass(frozen=True)
class MonitorConfig:
    """the simulated safety monitor as a person (sim2d/monitor.py; default: exact)"""
    # the command line's help and ranges in the metadata (land/config.py reads them; sim2d imports no land)
    delay: float = field(default=0.0, metadata=dict(
        help=f"metres driven between a failure and the disengagement (0-{NOTICED_AFTER_M:g})", metavar="M",
        rule=(lambda v: 0 <= v <= NOTICED_AFTER_M, f"in [0, {NOTICED_AFTER_M:g}]")))
    miss: float = field(default=0.0, metadata=dict(
        help=f"probability that a failure goes unnoticed (one lasting {NOTICED_AFTER_M:g} m is noticed all the "
             "same), in [0, 1)", metavar="P", rule=(lambda v: 0 <= v < 1, "in [0, 1)")))
    false_alarms: float = field(default=0.0, metadata=dict(
        help="disengagements per 100 m of safe driving, with no failure (reason human; 0-50)", metavar="R",
        rule=(lambda v: 0 <= v <= 50, "in [0, 50]")))
    margin: float = field(default=0.0, metadata=dict(
        help="> 0 cautious: disengage within M metres of a failure; < 0 lenient: only |M| metres into one "
             "(-0.2 to 0.5)", metavar="M", rule=(lambda v: -0.2 <= v <= 0.5, "in [-0.2, 0.5]")))
    seed: int = 0  # the monitor's own randomness (misses, false alarms)

    @property
    def exact(self) -> bool:
        return (self.delay, self.miss, self.false_alarms, self.margin) == (0.0, 0.0, 0.0, 0.0)

    def name(self) -> str:
        """A short label: 'exact', or the settings that differ from it, e.g. 'delay=1 miss=0.3'."""
        changed = [f"{f.name}={getattr(self, f.name):g}" for f in fields(self)
                   if f.name != "seed" and getattr(self, f.name) != f.default]
        return " ".join(changed) or "exact"


class MonitoredEnv(SidewalkEnv):
    """SidewalkEnv with a person's monitor (MonitorConfig): the same world, other disengagements."""

    def __init__(self, monitor: MonitorConfig = MonitorConfig(), **kwargs):
        super().__init__(**kwargs)
        self.monitor = monitor
        self.rng = np.random.default_rng([monitor.seed, 0x6D6F6E])  # 'mon': never the env's np_random
        self._clear_state()

    def _clear_state(self) -> None:
        self._pending = None  # [reason, metres left] of a failure seen, disengagement to come
        self._missed = False  # a failure not seen, still going on
        self._failing_m = 0.0  # metres the robot has truly been failing, without a disengagement
        self._truth = REASON_NONE  # the first true failure within the current step

    def load_scene(self, scene: S.Scene) -> None:
        super().load_scene(scene)
        m = self.monitor.margin
        grown = (S.ROBOT_LENGTH, S.ROBOT_WIDTH) if m >= 0 else (max(S.ROBOT_LENGTH + 2 * m, 0.05),
                                                               max(S.ROBOT_WIDTH + 2 * m, 0.05))
        # Not added to the space: queried only (pymunk then reports the robot's own shape too).
        self._footprint = pymunk.Poly.create_box(self.body, grown, radius=max(m, 0.0))

    def _start(self, seed, options=None):
        self._clear_state()  # a new scene: nothing seen carries over
        return super()._start(seed, options)

    def _human_reset(self) -> None:
        self._clear_state()
        super()._human_reset()

    def step(self, action):
        self._truth = REASON_NONE
        return super().step(action)

    def _info(self, reason: int, disengaged: bool) -> dict:
        return {**super()._info(reason, disengaged), "true_reason": self._truth}

    def _sensed(self, truth: int) -> int:
        """The failure the person perceives at this pose, with the margin."""
        m = self.monitor.margin
        if m == 0:
            return truth
        self._footprint.cache_bb()
        if any(hit.shape.body is not self.body for hit in self.space.shape_query(self._footprint)):
            return REASON_COLLISION
        x, y, yaw = self.pose
        c, s = np.cos(yaw), np.sin(yaw)
        centre = _REASON_OF_MATERIAL[self.ground.material_at((x, y))]
        d = abs(m)
        sides = [_REASON_OF_MATERIAL[self.ground.material_at((x + k * d * -s, y + k * d * c))] for k in (1, -1)]
        if m > 0:  # cautious: the centre, either side, or ahead
            ahead = _REASON_OF_MATERIAL[self.ground.material_at((x + d * c, y + d * s))]
            return next((r for r in (centre, *sides, ahead) if r != REASON_NONE), REASON_NONE)
        return centre if REASON_NONE not in (centre, *sides) else REASON_NONE  # lenient: deep in it

    def _verdict(self) -> int:
        truth = self._check(load_ground=False)
        if self._truth == REASON_NONE:
            self._truth = truth
        cfg = self.monitor
        if cfg.exact:
            return truth
        self._failing_m = self._failing_m + SUBSTEP_M if truth != REASON_NONE else 0.0
        sensed = self._sensed(truth)
        if self._pending is not None:  # seen: the person reacts after the delay
            self._pending[1] -= SUBSTEP_M
        elif self._missed:  # not seen, for as long as it lasts
            self._missed = sensed != REASON_NONE
        elif sensed != REASON_NONE:  # the onset of a failure
            if cfg.miss > 0 and self.rng.random() < cfg.miss:
                self._missed = True
            else:
                self._pending = [sensed, cfg.delay]
        elif cfg.false_alarms > 0 and self.rng.random() < cfg.false_alarms * SUBSTEP_M / 100:
            return REASON_HUMAN
        if self._pending is not None and self._pending[1] <= 1e-9:
            return self._pending[0]
        if self._failing_m >= NOTICED_AFTER_M - 1e-9:  # missed or too shallow for a lenient eye, it lasted
            return truth
        return REASON_NONE


def install(robot, config: MonitorConfig) -> None:
    """Give a SimRobot (land/sim.py) this monitor, before it connects."""
    env = robot.env
    robot.env = MonitoredEnv(config, scene_length=env.scene_length, heading_noise=env.heading_noise)
