"""The Jackal driver against the emulated robot over a real pseudo-terminal (tools/jackal_emulator.py).

Real serial, real protocol, the robot side's own watchdog; camera frames from an image file. At the
end, the simulator behind the same interface: its scene changes within one stretch.
"""

import os
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

import cv2
import numpy as np
import pytest
import serial

from land.data import load
from land.data.recorder import Recorder
from land.drive import drive
from land.jackal import protocol as P
from land.jackal.driver import Jackal, RobotFault
from land.policies import Straight
from land.spec import REASON_HUMAN, STEP_M
from tools.jackal_emulator import JackalEmulator

from .conftest import ROOT, interruptible

SPEED = 2.0  # m/s: short drives, and a frame still lands every 0.5 m (the state comes every 4 cm)
TICK_M = SPEED / P.STATE_HZ


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    """A 640x480 camera frame on disk, for the driver's camera."""
    path = tmp_path_factory.mktemp("camera") / "frame.png"
    y, x = np.mgrid[0:480, 0:640]
    cv2.imwrite(str(path), np.dstack([x % 256, y % 256, (x + y) % 256]).astype(np.uint8))
    return str(path)


@contextmanager
def jackal_on(emulator: JackalEmulator, camera: str, **kwargs):
    robot = Jackal(emulator.port, camera=camera, speed=SPEED, stall_timeout_s=0.5, **kwargs)
    with emulator:
        robot.connect()
        try:
            yield robot
        finally:
            robot.disconnect()


def wait_until(condition, timeout_s=2.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_a_drive_with_disengagements_records_one_episode_per_engaged_stretch(still, tmp_path):
    emulator = JackalEmulator(disengage_every=2.0, pause_s=0.3)
    recorder = Recorder(tmp_path / "jackal", robot_type="jackal")
    with jackal_on(emulator, still) as robot:
        log = drive(robot, Straight(), metres=5.0, recorder=recorder)
    recorder.close()
    frames = load([tmp_path / "jackal"])
    assert np.allclose([s.metres for s in log.stretches], [2.0, 2.0, 1.0], atol=TICK_M + 1e-3)
    assert [s.disengaged for s in log.stretches] == [True, True, False]
    ends = np.flatnonzero(np.r_[frames.episode[1:] != frames.episode[:-1], True])
    assert len(ends) == 3 and list(frames.disengaged.nonzero()[0]) == list(ends[:2])
    assert (frames.reason[frames.disengaged] == REASON_HUMAN).all()
    assert frames.image.shape[1:] == (96, 192, 3) and frames.image.std() > 10
    for episode in range(3):  # a frame every 0.5 m of odometry, plus the one on which the person took over
        x = frames.pose[frames.episode == episode, 0]
        gaps = np.diff(x)[:-1] if episode < 2 else np.diff(x)
        assert ((gaps > STEP_M - 1e-3) & (gaps < STEP_M + TICK_M + 1e-3)).all(), gaps
    assert emulator.disengagements == 2
    assert emulator.commands_while_disengaged <= emulator.disengagements  # at most the one in flight


def test_garbage_and_bad_checksums_are_counted_and_never_acted_on(still):
    emulator = JackalEmulator()
    with jackal_on(emulator, still) as robot:
        emulator.inject(np.random.default_rng(1).integers(0, 256, 2000, dtype=np.uint8).tobytes())
        emulator.inject(P.encode(P.State(0, 0, False, 1e6, 0, 0, 0, 0, 0))[:12])  # truncated
        emulator.corrupt(10)  # states saying "disengaged, 1000 km" with a wrong checksum
        log = drive(robot, Straight(), metres=3.0)
    assert robot.parser.bad_frames >= 11 and robot.parser.junk_bytes >= 1000
    assert log.disengagements == 0 and len(log.stretches) == 1
    assert 3.0 <= log.metres < 3.0 + 2 * TICK_M  # not one bogus metre


def test_a_stalled_link_stops_the_run_with_a_clear_message(still):
    emulator = JackalEmulator()

    def stall_after_a_metre(obs):
        if obs.odometry > 1.0:
            emulator.stall()
        return 0.0

    with jackal_on(emulator, still) as robot:
        started = time.monotonic()
        with pytest.raises(ConnectionError, match="no state from the robot .* the link stalled") as error:
            drive(robot, stall_after_a_metre, metres=10.0)
        assert time.monotonic() - started < 0.5 + 0.5 + 1.0  # the metre at 2 m/s, the stall timeout, slack
        assert "\n" not in str(error.value)
        robot.disconnect()
        assert emulator.side.command.speed == 0.0  # the stop still reaches a robot whose stream hung
        wait_until(lambda: emulator.speed == 0.0, 0.5)


def test_a_vanished_port_stops_cleanly_and_keeps_every_recorded_frame(still, tmp_path):
    emulator = JackalEmulator()

    def pull_the_cable_after_two_metres(obs):
        if obs.odometry > 2.0:
            emulator.vanish()
        return 0.0

    recorder = Recorder(tmp_path / "jackal", robot_type="jackal")
    with jackal_on(emulator, still) as robot:
        with pytest.raises(ConnectionError, match=f"lost the robot on {emulator.port}") as error:
            drive(robot, pull_the_cable_after_two_metres, metres=10.0, recorder=recorder)
        assert "\n" not in str(error.value)
        robot.disconnect()  # what collect.py does in `finally`: no error for the missing port
        assert not os.path.exists(emulator.port)
    recorded = recorder.buffered
    recorder.close()
    assert recorded >= 4 and len(load([tmp_path / "jackal"]).episode) == recorded


def test_the_watchdog_stops_the_robot_when_commands_stop(still):
    emulator = JackalEmulator(watchdog_s=0.3)
    with jackal_on(emulator, still) as robot:
        for _ in range(10):
            robot.get_observation()
            robot.send_action(0.25)
        assert emulator.speed == SPEED and np.isclose(emulator.yaw_rate, 0.25 * SPEED / STEP_M)
        stopped_sending = time.monotonic()
        while emulator.speed != 0.0:  # the laptop still reads states and sends heartbeats
            robot.get_observation()
        assert 0.25 < time.monotonic() - stopped_sending < 0.3 + 0.2
        assert emulator.side.watchdog_stops == 1 and emulator.side.in_session
        assert robot.get_observation().engaged and robot.status & P.STATUS_WATCHDOG
        robot.send_action(0.0)
        wait_until(lambda: emulator.speed == SPEED, 0.5)


def test_a_disconnected_jackal_connects_again(still):
    emulator = JackalEmulator()
    with jackal_on(emulator, still) as robot:
        first = robot.get_observation()
        robot.disconnect()
        assert not robot.is_connected and emulator.side.command.speed == 0.0
        robot.connect()
        again = robot.get_observation()
        assert again.engaged and again.new_stretch and again.odometry >= first.odometry


def test_a_laptop_that_dies_mid_command_leaves_the_robot_stopped():
    with JackalEmulator(watchdog_s=0.3, link_timeout_s=0.6) as emulator:
        link = serial.Serial(emulator.port, timeout=0.5)
        link.write(P.encode(P.Hello(P.VERSION)) + P.encode(P.Command(1, 1.0, 0.0)))
        wait_until(lambda: emulator.speed == 1.0, 0.5)
        wait_until(lambda: emulator.speed == 0.0, 0.3 + 0.2)  # no stop, no heartbeat: the watchdog
        wait_until(lambda: not emulator.side.in_session, 0.6)
        link.reset_input_buffer()
        time.sleep(0.1)
        assert link.in_waiting == 0  # outside a session the robot sends nothing
        link.close()


def impossible(kind: str, emulator: JackalEmulator) -> P.State:
    """A State with a valid checksum that cannot be true, made from where the emulated robot is now."""
    odometry, x, y, yaw = emulator.odometry, emulator.x, emulator.y, emulator.yaw
    odometry, x, yaw = {"odometry jumps 1000 km": (odometry + 1e6, x, yaw),
                        "odometry goes backwards": (odometry - 0.5, x, yaw),
                        "pose jumps 100 m": (odometry, x + 100.0, yaw),
                        "yaw is infinite": (odometry, x, float("inf")),
                        "yaw is 10 rad": (odometry, x, 10.0)}[kind]
    return P.State(0, 0, True, odometry, x, y, yaw, 0, 0)


def in_time(policy, timeout_s=10.0):
    """`policy`, failing the test instead of driving on for ever (the code before the fix did)."""
    started = time.monotonic()

    def guarded(obs):
        assert time.monotonic() - started < timeout_s, "the laptop drove on"
        return policy(obs)
    return guarded


@pytest.mark.parametrize("kind", ["odometry jumps 1000 km", "odometry goes backwards", "pose jumps 100 m",
                                  "yaw is infinite", "yaw is 10 rad"])
def test_an_impossible_state_ends_the_drive_with_a_robot_fault(still, kind):
    emulator = JackalEmulator()
    expected = {"odometry jumps 1000 km": "odometry jumped 1000000.0 m", "odometry goes backwards": "went backwards",
                "pose jumps 100 m": "pose jumped 100.0 m", "yaw is infinite": "non-finite state .yaw inf",
                "yaw is 10 rad": "yaw 10.000 rad, outside"}[kind]
    lied = []

    def lie_after_a_metre(obs):
        if obs.odometry > 1.0 and not lied:
            lied.append(kind)
            emulator.inject(P.encode(impossible(kind, emulator)))
        return 0.0

    with jackal_on(emulator, still) as robot:
        with pytest.raises(RobotFault, match=f"{emulator.port}: the robot.*{expected}") as error:
            drive(robot, in_time(lie_after_a_metre), metres=10.0)
        assert "\n" not in str(error.value) and isinstance(error.value, ConnectionError)
        with pytest.raises(RobotFault):  # nothing more goes out ...
            robot.send_action(0.0)
        robot.disconnect()  # ... but the stop
        assert emulator.side.command.speed == 0.0
        wait_until(lambda: emulator.speed == 0.0, 0.5)


def test_collect_ends_on_a_non_finite_state_in_one_line_stops_the_robot_and_keeps_the_data(still, tmp_path):
    with JackalEmulator(link_timeout_s=600.0) as emulator:  # the session (and its last command) outlives collect.py
        command = [sys.executable, "collect.py", "--robot", emulator.port, "--camera", still, "--speed", "2.0",
                   "--policy", "straight", "--km", "1", "--out", str(tmp_path / "out")]
        child = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_until(lambda: emulator.odometry > 2.0, 60.0)  # started, and a few frames recorded
            emulator.inject(P.encode(P.State(0, 0, True, float("nan"), emulator.x, emulator.y, emulator.yaw, 0, 0)))
            out, err = child.communicate(timeout=60)
        finally:
            child.kill()
        assert child.returncode == 1 and "Traceback" not in err, err
        errors = [line for line in err.splitlines() if "error" in line]
        assert len(errors) == 1 and f"{emulator.port}: the robot sent a non-finite state (odometry nan)" in errors[0]
        assert emulator.side.command.speed == 0.0  # the laptop's last word was a stop ...
        assert emulator.speed == 0.0 and emulator.side.watchdog_stops == 0  # ... not left to the watchdog
    assert "this run" not in out and len(load([tmp_path / "out"]).episode) >= 3  # what was recorded is kept


def test_a_robot_that_stops_hearing_the_commands_ends_the_run(still):
    emulator = JackalEmulator()

    def go_deaf_after_a_metre(obs):
        if obs.odometry > 1.0:
            emulator.drop_commands()  # heartbeats still arrive: the session lives on, the robot stands
        return 0.0

    with jackal_on(emulator, still) as robot:
        with pytest.raises(RobotFault, match=f"{emulator.port}: the robot stayed held still by its watchdog "
                                             "for 1.[0-9] s while this laptop sent commands") as error:
            drive(robot, in_time(go_deaf_after_a_metre), metres=100.0)
        assert "\n" not in str(error.value) and emulator.side.in_session


def test_slow_planning_holds_the_robot_still_between_steps_without_a_fault(still):
    emulator = JackalEmulator(watchdog_s=0.3)

    def slow(obs):
        time.sleep(0.5)  # a planner slower than the watchdog: the robot stops after each command
        return 0.0

    with jackal_on(emulator, still) as robot:
        log = drive(robot, slow, metres=2.0)
    assert log.metres >= 2.0 and emulator.side.watchdog_stops >= 2


def test_frames_the_robot_rejects_are_reported_in_a_line(still, capsys):
    emulator = JackalEmulator()
    with jackal_on(emulator, still) as robot:
        robot.get_observation()
        emulator.garble(3)  # three of the laptop's frames arrive with a bad checksum
        log = drive(robot, Straight(), metres=4.0)  # about 2 s: time for the warning's second line too
    assert log.metres >= 4.0 and emulator.side.parser.bad_frames == 3
    warnings = [line for line in capsys.readouterr().err.splitlines() if "rejected" in line]
    assert 1 <= len(warnings) <= 2 and all(f"robot on {emulator.port}: rejected" in w for w in warnings), warnings
    assert warnings[-1].endswith("(rx_errors 3)")


def test_a_line_that_corrupts_the_commands_ends_the_run(still):
    emulator = JackalEmulator()
    with jackal_on(emulator, still) as robot:
        robot.get_observation()
        emulator.garble(10_000)  # every frame from the laptop
        with pytest.raises(RobotFault, match=f"{emulator.port}: the robot rejected [0-9]+ frames from this laptop "
                                             "within 1.0 s") as error:
            drive(robot, in_time(Straight()), metres=100.0)
        assert "\n" not in str(error.value)


def test_a_non_finite_heading_change_is_never_sent(still):
    emulator = JackalEmulator()
    with jackal_on(emulator, still) as robot:
        robot.get_observation()
        for heading_change in (float("nan"), float("inf"), -float("inf")):
            with pytest.raises(ValueError, match=f"refusing to send {emulator.port} a non-finite heading change"):
                robot.send_action(heading_change)
        time.sleep(0.1)
        assert emulator.side.commands == 0 and emulator.side.parser.bad_frames == 0  # nothing went out


def test_a_replayed_command_keeps_neither_the_motion_nor_the_session_going():
    with JackalEmulator(watchdog_s=0.3, link_timeout_s=0.6) as emulator:
        link = serial.Serial(emulator.port, timeout=0.5)
        command = P.encode(P.Command(7, 1.0, 0.0))
        link.write(P.encode(P.Hello(P.VERSION)) + command)
        wait_until(lambda: emulator.speed == 1.0, 0.5)
        for _ in range(20):  # a line that echoes the laptop's last command, 1 s long
            link.write(command)
            time.sleep(0.05)
        assert emulator.speed == 0.0 and emulator.side.watchdog_stops == 1
        assert not emulator.side.in_session and emulator.side.stale_commands >= 10
        link.close()


CHILD = """
import sys
from land.drive import drive
from land.jackal.driver import Jackal

def policy(obs):
    if sys.argv[3] == "exception" and obs.odometry > 0.5:
        raise RuntimeError("the policy failed")
    return 0.0

robot = Jackal(sys.argv[1], camera=sys.argv[2], speed=1.0)
robot.connect()
drive(robot, policy, float("inf"))  # no try/finally here: the driver itself stops the robot at exit
"""


@pytest.mark.parametrize("ending", ["ctrl-c", "exception"])
def test_the_laptop_sends_a_stop_on_ctrl_c_and_on_an_exception(still, ending):
    with JackalEmulator(watchdog_s=0.3) as emulator:
        child = subprocess.Popen([sys.executable, "-c", CHILD, emulator.port, still, ending],
                                 stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
        wait_until(lambda: emulator.odometry > 0.3, 10.0)  # driving
        if ending == "ctrl-c":
            child.send_signal(2)
        assert child.wait(5.0) != 0
        error = child.stderr.read()
        assert ("KeyboardInterrupt" if ending == "ctrl-c" else "the policy failed") in error
        assert emulator.side.command.speed == 0.0  # the laptop's last word was a stop
        assert emulator.speed == 0.0 and emulator.side.watchdog_stops == 0  # not left to the watchdog


def _other_device(stop: threading.Event):
    """A pseudo-terminal where a GPS receiver talks NMEA instead of the shim."""
    master, slave = os.openpty()
    os.set_blocking(master, False)

    def talk():
        while not stop.wait(0.05):
            try:
                os.write(master, b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n")
            except BlockingIOError:
                pass
        os.close(master)
        os.close(slave)

    threading.Thread(target=talk, daemon=True).start()
    return os.ttyname(slave)


def test_wrong_port_no_handshake_and_a_version_mismatch_fail_in_one_line(still):
    stop = threading.Event()
    silent_master, silent_slave = os.openpty()
    with JackalEmulator(version=P.VERSION + 1) as newer:
        cases = {
            "/dev/no-such-port": "cannot open /dev/no-such-port: no such port",
            os.ttyname(silent_slave): "did not answer in 0.3 s: is it the robot side",
            _other_device(stop): "sent [0-9]+ bytes but no handshake",
            newer.port: f"speaks protocol v{P.VERSION + 1}, this laptop v{P.VERSION}",
        }
        for port, message in cases.items():
            robot = Jackal(port, camera=still, handshake_timeout_s=0.3)
            with pytest.raises(ConnectionError, match=message) as error:
                robot.connect()
            assert "\n" not in str(error.value) and not robot.is_connected
    stop.set()
    os.close(silent_master)
    os.close(silent_slave)


def test_collect_says_what_is_wrong_with_the_port_in_one_line_without_a_traceback(tmp_path):
    result = subprocess.run([sys.executable, "collect.py", "--robot", "/dev/no-such-port", "--policy", "straight",
                             "--out", str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "cannot open /dev/no-such-port: no such port" in errors[0]


# the simulator behind the same interface ------------------------------------------------------------

def test_a_stretch_carries_on_across_sim_scenes_while_each_scene_is_its_own_episode(tmp_path):
    from land.sim import SimRobot
    from sim2d import ScriptedPolicy

    robot = SimRobot(seed=7, scene_length=50)  # about 52 m a scene: 130 m cross two scene changes
    robot.connect()
    recorder = Recorder(tmp_path / "sim")
    log = drive(robot, ScriptedPolicy(robot.env), metres=130.0, recorder=recorder)
    recorder.close()
    [stretch] = log.stretches  # the map-reading policy is never disengaged: one trajectory
    assert stretch.metres == pytest.approx(130.0) and not stretch.disengaged
    assert (stretch.scene_seed, stretch.last_scene_seed) == (7, 9)
    frames = load([tmp_path / "sim"], images=False)
    assert len(frames) == 260 and log.episodes == 2  # two ended at a scene change, the last at the drive's end
    episodes = np.unique(frames.episode)
    assert [np.unique(frames.scene_seed[frames.episode == e]).tolist() for e in episodes] == [[7], [8], [9]]
    assert len(np.unique(frames.stretch)) == 3  # not linked: no training window reaches across a scene change
    assert not frames.disengaged.any()


def test_collect_episodes_still_counts_the_episodes_a_scene_change_ends(tmp_path):
    import collect

    out = tmp_path / "two"
    assert collect.main(["--sim", "--policy", "scripted", "--episodes", "2", "--scene-length", "50",
                         "--seed", "7", "--out", str(out)]) == 0
    frames = load([out], images=False)
    assert len(np.unique(frames.episode)) == 2 and frames.scene_seed.tolist() == sorted(frames.scene_seed)
