"""The data-collection loop of Algorithm 1 (lines 4-12), shared by collect.py, plan.py and evaluate.py.

get o_t, pick a_t with the policy, execute it, get d_t, record (o_t, a_t, d_t) every 0.5 m; after a
disengagement the person (or the simulated monitor) resets the robot and re-engages.
"""

import math
import signal
import sys
import time
from dataclasses import dataclass, field

from . import metrics
from .data import DatasetError, Frame
from .data.recorder import Recorder
from .robot import Robot
from .spec import REASON_NONE, SPEED_MPS, STEP_M


class PolicyError(RuntimeError):
    """The policy gave an action no robot may be sent."""


@dataclass
class Stretch:
    """One trajectory: a continuous stretch of engaged autonomy."""

    metres: float
    disengaged: bool  # False: cut short by the end of the drive (or, on the robot, of engagement)
    reason: int = REASON_NONE
    scene_seed: int = -1  # the sim scene it started in (-1 on the robot)
    last_scene_seed: int = -1  # the one it ended in: a stretch carries on through the sim's scene changes


@dataclass
class DriveLog:
    stretches: list[Stretch] = field(default_factory=list)
    metres: float = 0.0
    frames: int = 0
    episodes: int = 0  # dataset episodes ended: every stretch's end, and every sim scene change

    @property
    def disengagements(self) -> int:
        return sum(s.disengaged for s in self.stretches)


def summary(log: DriveLog) -> str:
    """One line of what a drive did: '0.065 km, 14 disengagements (4.6 m each), {reason: count}'."""
    n = log.disengagements
    each = f"{log.metres / n:.1f} m each" if n else "none"
    counts = metrics.reason_counts(s.reason for s in log.stretches if s.disengaged)
    return f"{log.metres / 1000:g} km, {n} disengagements ({each}), {counts}"


def make_robot(sim: bool, port: str | None = None, seed: int = 0, scene_length: float | None = None,
               **jackal_kwargs) -> Robot:
    """The simulator (`--sim`, land/sim.py) or the Jackal behind the serial shim (`--robot PORT`,
    land/jackal/driver.py); the Jackal's options (camera, speed, calibration) are ignored in the sim."""
    if sim:
        from .sim import SimRobot

        return SimRobot(seed=seed, scene_length=scene_length)
    from .jackal.driver import Jackal  # the serial shim (docs/protocol.md)

    return Jackal(port, **jackal_kwargs)


def drive(robot: Robot, policy, metres: float, recorder: Recorder | None = None, progress=None,
          viewer=None, max_episodes: int | None = None) -> DriveLog:
    """Drive `metres` of engaged autonomy (or until `max_episodes` dataset episodes have ended) and
    log every stretch.

    policy(observation) -> heading change; policy.reset() (if it has one) at every new stretch and
    every scene change.

    A stretch (the paper's trajectory, Fig. 7) ends only where engagement ends: a disengagement, or a
    re-engagement (`new_stretch`), or the end of the drive. When the sim chains on into the next scene
    (the scene seed changes), the robot is still engaged and the stretch carries on; the dataset
    episode ends there all the same, because the world jumps: the robot is put at the start of a new
    sidewalk, so the image and pose jump, and no training window a_{t:t+H} (land/windows.py) may
    reach across from one scene's image into the next scene's outcomes.
    """
    log = DriveLog()
    speed = getattr(robot, "speed", SPEED_MPS)
    obs = robot.get_observation()
    stretch_m, last_frame_odometry, first_scene = 0.0, None, obs.scene_seed
    reset = getattr(policy, "reset", None)
    if reset:
        reset()
    while log.metres < metres and (max_episodes is None or log.episodes < max_episodes):
        if not obs.engaged:  # the person is driving: record nothing, send nothing
            obs = robot.get_observation()
            last_frame_odometry = None
            continue
        turn = float(policy(obs))
        if not math.isfinite(turn):  # a diverged model: nothing non-finite ever reaches a robot
            raise PolicyError(f"the policy chose a non-finite heading change ({turn}): its model is broken")
        robot.send_action(turn)
        nxt = robot.get_observation()
        moved = nxt.odometry - obs.odometry
        stretch_m += moved
        log.metres += moved
        due = last_frame_odometry is None or nxt.odometry - last_frame_odometry >= STEP_M - 1e-6
        if nxt.disengaged or due:  # a frame every 0.5 m, and always the one that failed
            if recorder is not None:
                recorder.add(Frame(obs.image, turn, nxt.disengaged, nxt.reason, obs.pose, obs.scene_seed, speed))
            last_frame_odometry = nxt.odometry
            log.frames += 1
        if viewer is not None:
            viewer.log_step(obs, turn, nxt, policy)
        ended = nxt.disengaged or nxt.new_stretch  # engagement ended, and with it the stretch
        if ended:
            log.stretches.append(Stretch(stretch_m, nxt.disengaged, nxt.reason, first_scene, obs.scene_seed))
            stretch_m, first_scene = 0.0, nxt.scene_seed
        if ended or nxt.scene_seed != obs.scene_seed:  # the episode ends with either (docstring)
            log.episodes += 1
            if recorder is not None and not nxt.disengaged:  # recorder.add ended a disengaged one
                recorder.end_episode()
            if reset:
                reset()  # a warm start planned before means nothing in a new stretch or a new scene
        if progress is not None:
            n = log.disengagements
            room = progress.total - progress.n if progress.total else float("inf")
            progress.update(min(moved / 1000.0, room))
            elapsed = max(progress.format_dict["elapsed"], 1e-6)
            progress.set_postfix(disengagements=n, m_each=f"{log.metres / max(n, 1):.1f}",
                                 fps=f"{log.frames / elapsed:.0f}", refresh=False)
        obs = nxt
    if stretch_m > 0:
        log.stretches.append(Stretch(stretch_m, False, REASON_NONE, first_scene, obs.scene_seed))
    return log


def run(robot: Robot, policy, metres: float, recorder: Recorder | None, desc: str, viewer=None,
        max_episodes: int | None = None) -> tuple[DriveLog | None, int]:
    """drive() with a progress bar, and the promise of collect.py and plan.py: Ctrl-C (or SIGTERM,
    SIGHUP), a lost link, a failed write or an error stops the robot and still keeps every episode
    committed, with one line saying what was kept. Returns (log, exit status)."""
    from tqdm import tqdm

    total = metres / 1000 if metres != float("inf") else None
    # the distance so far with as many decimals as the total needs (0.065 km: 3), at least 2
    digits = 2 if total is None else max(2, len(f"{total:g}".partition(".")[2]))
    of = "" if total is None else f"/{total:.{digits}f}"
    bar = tqdm(total=total, unit="km", desc=desc, bar_format=(
        f"{{desc}}: {{percentage:3.0f}}%|{{bar}}| {{n:.{digits}f}}{of} km [{{elapsed}}<{{remaining}}{{postfix}}]"))
    log, status = None, 0
    hangup = getattr(signal, "SIGHUP", None)  # a dropped SSH session to the laptop
    previous = {sig: signal.signal(sig, signal.default_int_handler) for sig in (signal.SIGTERM, hangup) if sig}
    try:
        robot.connect()
        log = drive(robot, policy, metres, recorder, progress=bar, viewer=viewer, max_episodes=max_episodes)
    except KeyboardInterrupt:
        print("\ninterrupted: stopping and saving every finished episode", file=sys.stderr)
        status = 130
    except (ConnectionError, OSError, PolicyError) as e:
        print(f"\nerror: {e}; stopping and saving every finished episode", file=sys.stderr)
        status = 1
    except DatasetError as e:  # the recorder could not write: it says what the dataset keeps
        print(f"\nerror: {e}", file=sys.stderr)
        status = 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bar.close()
        robot.disconnect()  # the robot stops before anything else
        if recorder is not None:  # also on an unexpected error, before its traceback
            status = _save(recorder, status)
    return log, status


def _save(recorder: Recorder, status: int) -> int:
    """The final save (a signal during it exits with one line: land/data/recorder.py)."""
    failed_before = recorder.failed is not None
    started = time.monotonic()
    try:
        recorder.close()  # commits and finalizes what was recorded, also after an error
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return status or 1
    if not failed_before:
        print(f"{recorder.root}: {recorder.committed_episodes} episodes, {recorder.committed_frames} frames "
              f"({recorder.committed_frames * STEP_M / 1000:.2f} km), saved in {time.monotonic() - started:.0f} s")
    return status
