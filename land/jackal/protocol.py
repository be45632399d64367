"""The wire format of the serial shim between the laptop and the Jackal (docs/protocol.md), no I/O.

A frame is SYNC (A5 5A) | type u8 | length u8 | payload | CRC-16/CCITT-FALSE u16, little-endian,
the CRC over type, length and payload. `Parser` turns a byte stream into messages and counts, then
skips, whatever is not a valid frame: garbage, truncated frames, bad checksums, unknown types.

Shared by the laptop driver (land/jackal/driver.py), the emulator and the robot's ROS bridge, which runs
ROS Noetic's Python 3.8: so standard library only, and nothing newer than 3.8.
"""

from __future__ import annotations

import binascii
import math
import struct
from dataclasses import astuple, dataclass
from typing import ClassVar, List

VERSION = 1
SYNC = b"\xa5\x5a"
HEADER = struct.Struct("<2sBB")  # sync, type, payload length
CRC = struct.Struct("<H")
MAX_PAYLOAD = 64  # a longer declared length is corruption, not a frame to wait for

# Timing (seconds, Hz), the defaults both sides use; HelloAck tells the laptop the robot's values.
STATE_HZ = 50
HEARTBEAT_S = 0.1  # the laptop says it is alive at least this often
WATCHDOG_S = 0.3  # the robot holds still when no valid Command is younger than this
LINK_TIMEOUT_S = 1.0  # the robot ends the session when nothing valid came for this long
STALL_TIMEOUT_S = 1.0  # the laptop gives up when no valid State came for this long

# State.status bits.
STATUS_WATCHDOG = 1 << 0  # engaged, but no fresh command: the robot is held still
STATUS_ESTOP = 1 << 1  # the emergency stop is asserted or the motor drivers are off
STATUS_ODOMETRY_STALE = 1 << 2  # no odometry update for 0.5 s: odometry and pose are old
STATUS_NAMES = {STATUS_WATCHDOG: "watchdog stop", STATUS_ESTOP: "e-stop: motors off",
                STATUS_ODOMETRY_STALE: "odometry stale"}


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); binascii's crc_hqx is that CRC in C."""
    return binascii.crc_hqx(data, 0xFFFF)


# --- messages ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hello:
    """laptop -> robot: open a session speaking protocol `version`."""

    TYPE: ClassVar[int] = 0x01
    FORMAT: ClassVar[str] = "<H"
    version: int


@dataclass(frozen=True)
class Command:
    """laptop -> robot: drive at `speed` m/s forward turning at `yaw_rate` rad/s (left positive)."""

    TYPE: ClassVar[int] = 0x02
    FORMAT: ClassVar[str] = "<Hff"
    seq: int
    speed: float
    yaw_rate: float


@dataclass(frozen=True)
class Heartbeat:
    """laptop -> robot: the laptop is alive (keeps the session, never the motion, going)."""

    TYPE: ClassVar[int] = 0x03
    FORMAT: ClassVar[str] = "<H"
    seq: int


@dataclass(frozen=True)
class HelloAck:
    """robot -> laptop: the robot's protocol version, state rate and watchdog."""

    TYPE: ClassVar[int] = 0x81
    FORMAT: ClassVar[str] = "<HHH"
    version: int
    state_hz: int
    watchdog_ms: int


@dataclass(frozen=True)
class State:
    """robot -> laptop, STATE_HZ times a second during a session."""

    TYPE: ClassVar[int] = 0x82
    FORMAT: ClassVar[str] = "<HI?ffffHH"
    seq: int
    time_ms: int  # robot clock, wraps after 49 days
    engaged: bool  # the remote control's autonomy switch
    odometry: float  # metres travelled in total (path length)
    x: float  # odometry pose, m, rad
    y: float
    yaw: float
    status: int  # STATUS_* bits
    rx_errors: int  # bad frames the robot has received, wraps at 65536


MESSAGES = {m.TYPE: m for m in (Hello, Command, Heartbeat, HelloAck, State)}


def encode(message) -> bytes:
    """One frame holding `message`."""
    payload = struct.pack(message.FORMAT, *astuple(message))
    body = bytes([message.TYPE, len(payload)]) + payload
    return SYNC + body + CRC.pack(crc16(body))


def _decode(kind: int, payload: bytes):
    """The message in a frame whose CRC checked out, or None if it is not one we know."""
    cls = MESSAGES.get(kind)
    if cls is None or len(payload) != struct.calcsize(cls.FORMAT):
        return None
    message = cls(*struct.unpack(cls.FORMAT, payload))
    if isinstance(message, Command) and not (math.isfinite(message.speed) and math.isfinite(message.yaw_rate)):
        return None
    return message


class Parser:
    """Bytes in, messages out. Never raises on bad input: it counts it and resynchronises."""

    def __init__(self):
        self.buffer = bytearray()
        self.bad_frames = 0  # bad checksum, impossible length, unknown type or wrong payload size
        self.junk_bytes = 0  # bytes outside any frame (line noise, another device's output)

    def feed(self, data: bytes) -> List[object]:
        self.buffer += data
        messages = []
        while True:
            start = self.buffer.find(SYNC)
            if start < 0:  # keep a last byte that may be the first half of SYNC
                keep = 1 if self.buffer[-1:] == SYNC[:1] else 0
                self.junk_bytes += len(self.buffer) - keep
                del self.buffer[:len(self.buffer) - keep]
                return messages
            self.junk_bytes += start
            del self.buffer[:start]
            if len(self.buffer) < HEADER.size:
                return messages
            _, kind, length = HEADER.unpack_from(self.buffer)
            if length > MAX_PAYLOAD:
                self._reject()
                continue
            end = HEADER.size + length + CRC.size
            if len(self.buffer) < end:
                return messages  # wait for the rest
            body = bytes(self.buffer[2:HEADER.size + length])
            if CRC.unpack_from(self.buffer, end - CRC.size)[0] != crc16(body):
                self._reject()  # a truncated frame swallowed the next one's bytes: rescan them
                continue
            message = _decode(kind, body[2:])
            del self.buffer[:end]
            if message is None:
                self.bad_frames += 1
            else:
                messages.append(message)

    def _reject(self) -> None:
        """Count a bad frame and drop only its first sync byte, so a good frame inside it is found."""
        self.bad_frames += 1
        del self.buffer[:1]
