"""The Jackal behind the serial shim (docs/protocol.md): the laptop side of `--robot PORT`.

It offers the robot interface of land/robot.py (lerobot's connect / get_observation / send_action /
disconnect), so collect.py, plan.py and evaluate.py run unchanged on the robot. A reader thread
parses the robot's State stream and sends the heartbeat; get_observation() waits for the next
state. A heading change a (rad over the next 0.5 m) is driven as yaw rate a * v / 0.5 at speed v.

Every failure of the link is a ConnectionError with a one-line message: a wrong port, no
handshake, a protocol mismatch, a stalled link, a vanished port. A robot that reports something
impossible (a non-finite or implausible State) or that is not hearing the laptop (held still by its
watchdog while commands go out, or rejecting many of the laptop's frames) is a RobotFault, also a
ConnectionError. disconnect() sends the robot a stop; the scripts call it in `finally` (Ctrl-C, any
error), and it also runs at interpreter exit.
"""

import atexit
import errno
import itertools
import math
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import serial

from .. import flags
from ..config import option
from ..robot import Observation
from ..spec import MAX_SPEED_MPS, REASON_HUMAN, REASON_NONE, SPEED_MPS, STEP_M, TURN_LIMIT
from . import protocol as P
from .camera import Fisheye, open_camera

# A State may move the robot at most MAX_SPEED_MPS * (time since the reference State + JUMP_SLACK_S):
# the bridge's odometry may lag by up to 0.5 s before it says ODOMETRY_STALE, and states queue up.
JUMP_SLACK_S = 1.0
WATCHDOG_GRACE_S = 1.0  # WATCHDOG this long after a Command went out: the robot is not hearing us
RX_ERRORS_MAX, RX_ERRORS_WINDOW_S = 10, 1.0  # more frames rejected than this within the window: a broken line
WARN_STATUS = P.STATUS_ESTOP | P.STATUS_ODOMETRY_STALE  # worth telling the person about
READ_TIMEOUT_S = 0.02  # the reader thread wakes at least this often to keep the heartbeat going
OPEN_HINTS = {
    errno.ENOENT: "no such port (is the robot's serial cable plugged in?)",
    errno.EACCES: "permission denied (join the dialout group: sudo usermod -aG dialout $USER, then log in again)",
}


class RobotFault(ConnectionError):
    """The robot reported something impossible, or is not hearing the laptop: the run ends."""


class Jackal:
    def __init__(self, port: str, camera: str = "0", speed: float = SPEED_MPS, fisheye: Fisheye | None = None,
                 baudrate: int = 115200, handshake_timeout_s: float = 1.0,
                 stall_timeout_s: float = P.STALL_TIMEOUT_S):
        if not 0 < speed <= MAX_SPEED_MPS:
            raise ValueError(f"--speed must be in (0, {MAX_SPEED_MPS:g}] m/s, got {speed}")
        self.port, self.camera_spec, self.speed, self.fisheye = port, camera, speed, fisheye
        self.baudrate = baudrate
        self.handshake_timeout_s, self.stall_timeout_s = handshake_timeout_s, stall_timeout_s
        self.serial = self.camera = self.handshake = None
        self._seqs = itertools.count(1)  # shared with the heartbeat thread; taken under _write_lock
        self._arrived = threading.Condition()
        self._write_lock = threading.RLock()  # _send holds it around _write, which takes it too
        self._closing = threading.Event()
        self._reader: threading.Thread | None = None
        self._new_session()

    def _new_session(self) -> None:
        self.parser = P.Parser()  # its bad_frames and junk_bytes count what the link got wrong
        self.status = 0
        self._state: P.State | None = None
        self._state_time = 0.0
        self._fresh = False  # a state arrived that no observation has used yet
        self._disengagements = self._disengagements_seen = 0  # switch flips counted by the reader
        self._engaged = False  # as the last observation reported it
        self._error: ConnectionError | None = None  # raised by the next get_observation / send_action
        self._reference: tuple | None = None  # (time, odometry, x, y) of the last State with fresh odometry
        self._unanswered_since: float | None = None  # first Command sent since the last State without WATCHDOG
        self._rx_errors: int | None = None  # the robot's last rx_errors
        self._rx_total = self._rx_warned = 0  # rejected frames this session, and up to the last warning
        self._rx_warned_at = float("-inf")
        self._rx_recent: deque = deque()  # (time, _rx_total) over the last RX_ERRORS_WINDOW_S

    @property
    def is_connected(self) -> bool:
        return self.serial is not None

    # --- connect / disconnect -----------------------------------------------------------------
    def connect(self) -> None:
        if self.is_connected:
            return
        self._new_session()
        self._closing.clear()
        self.serial = self._open()
        try:
            self.handshake = self._shake_hands()
            self._state_time = time.monotonic()
            self._reader = threading.Thread(target=self._read_loop, name="jackal-reader", daemon=True)
            self._reader.start()  # the heartbeat must flow while the camera opens
            self.camera = open_camera(self.camera_spec, self.fisheye)
        except BaseException:
            self.disconnect()
            raise
        atexit.register(self.disconnect)

    def _open(self) -> serial.Serial:
        try:
            return serial.Serial(self.port, self.baudrate, timeout=READ_TIMEOUT_S, write_timeout=0.5, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as e:
            reason = OPEN_HINTS.get(getattr(e, "errno", None), str(e))
            raise ConnectionError(f"cannot open {self.port}: {reason}") from None

    def _shake_hands(self) -> P.HelloAck:
        deadline, heard = time.monotonic() + self.handshake_timeout_s, 0
        hello = P.encode(P.Hello(P.VERSION))
        while time.monotonic() < deadline:
            self._write(hello)
            resend = min(time.monotonic() + 0.25, deadline)
            while time.monotonic() < resend:
                data = self._read_serial()
                heard += len(data)
                for message in self.parser.feed(data):
                    if isinstance(message, P.HelloAck):
                        if message.version != P.VERSION:
                            raise ConnectionError(
                                f"{self.port}: the robot side speaks protocol v{message.version}, this laptop "
                                f"v{P.VERSION}: run the same commit of this repository on both")
                        return message
        what = f"sent {heard} bytes but no handshake" if heard else "did not answer"
        raise ConnectionError(f"{self.port} {what} in {self.handshake_timeout_s:.1f} s: "
                              "is it the robot side of the LaND serial shim (docs/protocol.md)?")

    def disconnect(self) -> None:
        """Stop the robot and close everything; safe to call twice, and after the port vanished."""
        if self.serial is None:
            return
        atexit.unregister(self.disconnect)
        if self.handshake is not None:  # only a robot in a session is sent anything
            try:
                self._send(P.Command, 0.0, 0.0)  # stop now rather than at the robot's watchdog
            except ConnectionError:
                pass  # the port is gone: the robot's watchdog stops it
        self._closing.set()
        if self._reader is not None:
            self._reader.join()
        self.serial.close()
        self.serial = self.handshake = self._reader = None
        if self.camera is not None:
            self.camera.close()

    # --- the link -----------------------------------------------------------------------------
    def _read_serial(self) -> bytes:
        try:
            return self.serial.read(max(1, self.serial.in_waiting))
        except (serial.SerialException, OSError) as e:
            raise ConnectionError(f"lost the robot on {self.port}: {e}") from None

    def _write(self, frame: bytes) -> None:
        try:
            with self._write_lock:
                self.serial.write(frame)
        except (serial.SerialException, OSError) as e:
            raise ConnectionError(f"lost the robot on {self.port}: {e}") from None

    def _send(self, kind, *fields) -> None:
        with self._write_lock:  # seq taken under the lock: frames leave in seq order (the robot drops older ones)
            self._write(P.encode(kind(next(self._seqs) & 0xFFFF, *fields)))

    def _read_loop(self) -> None:
        next_heartbeat = 0.0
        try:
            while not self._closing.is_set():
                if time.monotonic() >= next_heartbeat:
                    self._send(P.Heartbeat)
                    next_heartbeat = time.monotonic() + P.HEARTBEAT_S
                for message in self.parser.feed(self._read_serial()):
                    if isinstance(message, P.State) and self._error is None:  # after a fault, believe nothing
                        self._on_state(message, time.monotonic())
        except ConnectionError as e:
            if not self._closing.is_set():
                self._fail(e)

    def _fail(self, error: ConnectionError) -> None:
        with self._arrived:
            self._error = error
            self._arrived.notify_all()

    def _on_state(self, state: P.State, now: float) -> None:
        why = self._implausible(state, now) or self._not_hearing(state, now)
        if why:
            self._fail(RobotFault(f"{self.port}: {why}"))
            return
        if self._reference is None or not state.status & P.STATUS_ODOMETRY_STALE:
            self._reference = (now, state.odometry, state.x, state.y)  # stale odometry may catch up later
        risen = state.status & ~self.status & WARN_STATUS
        for bit, name in P.STATUS_NAMES.items():
            if risen & bit:
                print(f"robot: {name}", file=sys.stderr)
        self.status = state.status
        with self._arrived:
            if self._state is not None and self._state.engaged and not state.engaged:
                self._disengagements += 1  # counted here: an observation may come several states later
            self._state, self._state_time, self._fresh = state, now, True
            self._arrived.notify_all()

    def _implausible(self, state: P.State, now: float) -> str | None:
        """Why `state` cannot be true, or None: finite fields, no more motion than the robot can drive."""
        fields = {"odometry": state.odometry, "x": state.x, "y": state.y, "yaw": state.yaw}
        bad = [f"{name} {value}" for name, value in fields.items() if not math.isfinite(value)]
        if bad:
            return f"the robot sent a non-finite state ({', '.join(bad)})"
        if abs(state.yaw) > math.pi + 1e-3:
            return f"the robot sent yaw {state.yaw:.3f} rad, outside [-pi, pi]"
        if self._state is not None and state.odometry < self._state.odometry:
            return f"the robot's odometry went backwards, {self._state.odometry:.3f} -> {state.odometry:.3f} m"
        if self._reference is None:
            return None
        then, odometry, x, y = self._reference
        limit = MAX_SPEED_MPS * (now - then + JUMP_SLACK_S)
        for what, jump in (("odometry", state.odometry - odometry), ("pose", math.hypot(state.x - x, state.y - y))):
            if jump > limit:
                return (f"the robot's {what} jumped {jump:.1f} m in {now - then:.2f} s, more than {limit:.1f} m "
                        f"(its top speed {MAX_SPEED_MPS:g} m/s for that time plus {JUMP_SLACK_S} s)")
        return None

    def _not_hearing(self, state: P.State, now: float) -> str | None:
        """Why the robot is evidently not getting the laptop's frames, or None; warns of rejected frames."""
        with self._arrived:
            if not (state.engaged and state.status & P.STATUS_WATCHDOG):
                self._unanswered_since = None  # it drives our commands, or the person has it
            elif self._unanswered_since is not None and now - self._unanswered_since > WATCHDOG_GRACE_S:
                return (f"the robot stayed held still by its watchdog for {now - self._unanswered_since:.1f} s "
                        f"while this laptop sent commands: it is not receiving them (rx_errors {state.rx_errors})")
        if self._rx_errors is not None:
            self._rx_total += (state.rx_errors - self._rx_errors) & 0xFFFF  # the counter wraps at 65536
        self._rx_errors = state.rx_errors
        self._rx_recent.append((now, self._rx_total))
        while now - self._rx_recent[0][0] > RX_ERRORS_WINDOW_S:
            self._rx_recent.popleft()
        recent = self._rx_total - self._rx_recent[0][1]
        if recent > RX_ERRORS_MAX:
            return (f"the robot rejected {recent} frames from this laptop within {RX_ERRORS_WINDOW_S:.1f} s: "
                    "the line corrupts what the laptop sends (check the cable, the baud rate, the ground)")
        if self._rx_total > self._rx_warned and now - self._rx_warned_at >= 1.0:  # at most a line a second
            n = self._rx_total - self._rx_warned
            print(f"robot on {self.port}: rejected {n} frame{'s' if n > 1 else ''} from this laptop "
                  f"(rx_errors {state.rx_errors})", file=sys.stderr)
            self._rx_warned, self._rx_warned_at = self._rx_total, now
        return None

    # --- the robot interface ------------------------------------------------------------------
    def get_observation(self) -> Observation:
        """The newest state and camera image; waits for a state newer than the last observation's."""
        if not self.is_connected:
            raise ConnectionError("the Jackal is not connected: call connect() first")
        with self._arrived:
            while not (self._fresh or self._error):
                remaining = self._state_time + self.stall_timeout_s - time.monotonic()
                if remaining <= 0:
                    self._error = ConnectionError(f"no state from the robot on {self.port} for "
                                                  f"{self.stall_timeout_s:.1f} s: the link stalled")
                    break
                self._arrived.wait(remaining)
            if self._error:
                raise self._error
            state, self._fresh = self._state, False
            flipped = self._disengagements > self._disengagements_seen
            self._disengagements_seen = self._disengagements
        disengaged = flipped and self._engaged  # the person took over from autonomy
        engaged = state.engaged and not disengaged
        new_stretch = engaged and not self._engaged
        self._engaged = engaged
        pose = np.array([state.x, state.y, state.yaw])
        return Observation(image=self.camera.read(pose), engaged=engaged, disengaged=disengaged,
                           reason=REASON_HUMAN if disengaged else REASON_NONE, pose=pose,
                           odometry=state.odometry, new_stretch=new_stretch)

    def send_action(self, heading_change: float) -> None:
        """Drive on at `speed`, turning `heading_change` rad over the next 0.5 m."""
        heading_change = float(heading_change)
        if not math.isfinite(heading_change):  # clamping would turn inf into a full turn, and nan stays nan
            raise ValueError(f"refusing to send {self.port} a non-finite heading change ({heading_change})")
        turn = min(max(heading_change, -TURN_LIMIT), TURN_LIMIT)
        with self._arrived:
            if self._error:
                raise self._error  # after a fault nothing but disconnect()'s stop goes out
            if not (self._engaged and self._state.engaged):
                return  # the person is driving: nothing autonomous goes out
            if self._unanswered_since is None:
                self._unanswered_since = time.monotonic()
        self._send(P.Command, self.speed, turn * self.speed / STEP_M)


@dataclass
class JackalConfig:
    """the Jackal (with --robot PORT)"""
    camera: str = option("0", "front camera: a device index or path, a video file, an image file, or 'sim' (the "
                              "simulator's view at the odometry pose, for dry runs with tools/jackal_emulator.py)")
    calibration: str | None = option(None, "fisheye intrinsics of the camera (land/jackal/camera.py Fisheye fields); "
                                           "default: the original's", metavar="JSON")
    speed: float = option(SPEED_MPS, "forward speed in m/s", rule=flags.SPEED)

    def robot_options(self) -> dict:
        """make_robot() keyword arguments; raises CameraError for a bad calibration file."""
        fisheye = Fisheye.from_json(self.calibration) if self.calibration else None
        return dict(camera=self.camera, speed=self.speed, fisheye=fisheye)
