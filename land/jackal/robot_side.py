"""The robot's half of the serial shim, without I/O: handshake, command watchdog and session.

The Jackal's ROS bridge (bridge/jackal_bridge.py) and the emulator (tools/jackal_emulator.py) both
run this, so the safety logic the bridge relies on is the logic the tests exercise. The caller owns
the clock and the port: it feeds received bytes to `receive`, and once every `loop_s` (its loop
period, 1 / STATE_HZ by default) it drives at `velocity` and sends `state_frame`. Standard library
only, Python 3.8 (ROS Noetic).
"""

from __future__ import annotations

from typing import Optional, Tuple

from ..spec import MAX_SPEED_MPS  # constants only: still standard library, Python 3.8
from . import protocol as P


def newer(seq: int, last: Optional[int]) -> bool:
    """Serial-number arithmetic on 16 bits (RFC 1982): `seq` is newer than `last` across the wrap."""
    return last is None or 0 < (seq - last) % 65536 < 32768


class RobotSide:
    def __init__(self, version: int = P.VERSION, state_hz: int = P.STATE_HZ, watchdog_s: float = P.WATCHDOG_S,
                 link_timeout_s: float = P.LINK_TIMEOUT_S, max_speed: float = MAX_SPEED_MPS, max_yaw_rate: float = 2.0,
                 loop_s: Optional[float] = None):
        self.version, self.state_hz = version, state_hz
        self.watchdog_s, self.link_timeout_s = watchdog_s, link_timeout_s
        self.loop_s = 1.0 / state_hz if loop_s is None else loop_s
        if not 0 < self.loop_s < watchdog_s:
            raise ValueError(f"the loop period ({self.loop_s} s) must be shorter than the watchdog ({watchdog_s} s)")
        self.max_speed, self.max_yaw_rate = max_speed, max_yaw_rate  # the Jackal's limits
        self.parser = P.Parser()
        self.command: Optional[P.Command] = None
        self.command_time = self.heard_time = float("-inf")
        self.command_seq: Optional[int] = None  # the newest Command accepted in this session
        self.in_session = False
        self.commands = 0  # valid commands accepted
        self.stale_commands = 0  # Commands dropped because their seq was not newer (replayed or reordered)
        self.watchdog_stops = 0  # times motion stopped because commands stopped coming
        self._moving = False
        self._engaged: Optional[bool] = None  # the switch at the last velocity() call
        self._seq = 0

    def receive(self, data: bytes, now: float) -> bytes:
        """Take bytes from the laptop; returns the bytes to send back (a HelloAck, or nothing)."""
        reply = b""
        for message in self.parser.feed(data):
            if isinstance(message, P.Hello):
                # Answer any version, with ours, so the laptop can say what does not match.
                self.in_session = message.version == self.version
                self.command, self.command_seq = None, None
                reply += P.encode(P.HelloAck(self.version, self.state_hz, round(self.watchdog_s * 1000)))
            elif not self.in_session:
                continue  # no commands before a handshake
            elif isinstance(message, P.Command):
                if not newer(message.seq, self.command_seq):
                    self.stale_commands += 1
                    continue  # a replay proves nothing: it feeds neither the watchdog nor the session
                self.command, self.command_time, self.command_seq = message, now, message.seq
                self.commands += 1
            if self.in_session:
                self.heard_time = now
        return reply

    def session(self, now: float) -> bool:
        """A laptop is connected: it shook hands and was heard from within the link timeout."""
        if self.in_session and now - self.heard_time > self.link_timeout_s:
            self.in_session, self.command = False, None
        return self.in_session

    def _fresh(self, now: float) -> bool:
        # Fresh until the next loop iteration too: this call decides the motion until then, so the
        # robot stops no later than watchdog_s after the command (if the loop runs on time).
        return self.command is not None and now + self.loop_s - self.command_time <= self.watchdog_s

    def velocity(self, now: float, engaged: bool) -> Tuple[float, float]:
        """(speed m/s, yaw rate rad/s) to drive now: the last command while it is fresh, else a stop."""
        if not (engaged and self._engaged in (True, None)):
            # Disengaged, or the first call after re-engaging: a Command that came while the person
            # had the robot is never driven; only one received after this call is.
            self.command = None
        self._engaged = engaged
        if not (engaged and self.session(now) and self._fresh(now)):
            if engaged and self._moving:
                self.watchdog_stops += 1
            self._moving = False
            return 0.0, 0.0
        speed = min(max(self.command.speed, -self.max_speed), self.max_speed)
        yaw_rate = min(max(self.command.yaw_rate, -self.max_yaw_rate), self.max_yaw_rate)
        self._moving = speed != 0.0 or yaw_rate != 0.0
        return speed, yaw_rate

    def status(self, now: float, engaged: bool) -> int:
        """The STATUS_* bits this side knows; the caller adds what its robot knows (e-stop ...)."""
        return P.STATUS_WATCHDOG if engaged and not self._fresh(now) else 0

    @property
    def rx_errors(self) -> int:
        """Frames from the laptop that were rejected: corrupt or meaningless, or a stale Command."""
        return (self.parser.bad_frames + self.stale_commands) & 0xFFFF

    def state_frame(self, now: float, engaged: bool, odometry: float, pose, status: int = 0) -> Optional[bytes]:
        """The next State frame, or None outside a session (nobody is listening)."""
        if not self.session(now):
            return None
        self._seq = (self._seq + 1) & 0xFFFF
        state = P.State(self._seq, int(now * 1000) & 0xFFFFFFFF, engaged, odometry, pose[0], pose[1], pose[2],
                        status | self.status(now, engaged), self.rx_errors)
        return P.encode(state)
