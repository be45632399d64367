"""The robot's half of the serial shim, without I/O: handshake, command watchdog and session.

The Jackal's ROS bridge (bridge/jackal_bridge.py) and the emulator (tools/jackal_emulator.py) both
run this, so the safety logic the bridge relies on is the logic the tests exercise. The caller owns
the clock and the port: it feeds received bytes to `receive`, drives at `velocity`, and sends
`state_frame` STATE_HZ times a second. Standard library only, Python 3.8 (ROS Noetic).
"""

from __future__ import annotations

from typing import Optional, Tuple

from . import protocol as P


class RobotSide:
    def __init__(self, version: int = P.VERSION, state_hz: int = P.STATE_HZ, watchdog_s: float = P.WATCHDOG_S,
                 link_timeout_s: float = P.LINK_TIMEOUT_S, max_speed: float = 2.0, max_yaw_rate: float = 2.0):
        self.version, self.state_hz = version, state_hz
        self.watchdog_s, self.link_timeout_s = watchdog_s, link_timeout_s
        self.max_speed, self.max_yaw_rate = max_speed, max_yaw_rate  # the Jackal's limits
        self.parser = P.Parser()
        self.command: Optional[P.Command] = None
        self.command_time = self.heard_time = float("-inf")
        self.in_session = False
        self.commands = 0  # valid commands received
        self.watchdog_stops = 0  # times motion stopped because commands stopped coming
        self._moving = False
        self._seq = 0

    def receive(self, data: bytes, now: float) -> bytes:
        """Take bytes from the laptop; returns the bytes to send back (a HelloAck, or nothing)."""
        reply = b""
        for message in self.parser.feed(data):
            if isinstance(message, P.Hello):
                # Answer any version, with ours, so the laptop can say what does not match.
                self.in_session = message.version == self.version
                self.command = None
                reply += P.encode(P.HelloAck(self.version, self.state_hz, round(self.watchdog_s * 1000)))
            elif not self.in_session:
                continue  # no commands before a handshake
            elif isinstance(message, P.Command):
                self.command, self.command_time = message, now
                self.commands += 1
            if self.in_session:
                self.heard_time = now
        return reply

    def session(self, now: float) -> bool:
        """A laptop is connected: it shook hands and was heard from within the link timeout."""
        if self.in_session and now - self.heard_time > self.link_timeout_s:
            self.in_session, self.command = False, None
        return self.in_session

    def velocity(self, now: float, engaged: bool) -> Tuple[float, float]:
        """(speed m/s, yaw rate rad/s) to drive now: the last command while it is fresh, else a stop."""
        fresh = self.session(now) and self.command is not None and now - self.command_time <= self.watchdog_s
        if not (engaged and fresh):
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
        stale = self.command is None or now - self.command_time > self.watchdog_s
        return P.STATUS_WATCHDOG if engaged and stale else 0

    def state_frame(self, now: float, engaged: bool, odometry: float, pose, status: int = 0) -> Optional[bytes]:
        """The next State frame, or None outside a session (nobody is listening)."""
        if not self.session(now):
            return None
        self._seq = (self._seq + 1) & 0xFFFF
        state = P.State(self._seq, int(now * 1000) & 0xFFFFFFFF, engaged, odometry, pose[0], pose[1], pose[2],
                        status | self.status(now, engaged), self.parser.bad_frames & 0xFFFF)
        return P.encode(state)
