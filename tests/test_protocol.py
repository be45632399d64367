"""The serial shim's wire format and the robot side's safety logic (land/jackal/protocol.py, land/jackal/robot_side.py).

Pure logic with an explicit clock; the same code runs in the emulator and the Jackal's ROS bridge.
"""

import numpy as np

from land.jackal import protocol as P
from land.jackal.robot_side import RobotSide

STATE = P.State(7, 123456, True, 12.5, 3.0, -1.0, 0.25, P.STATUS_ESTOP, 2)
EVERY_MESSAGE = [P.Hello(P.VERSION), P.HelloAck(P.VERSION, 50, 300), P.Command(9, 1.0, -0.5), P.Heartbeat(10), STATE]


def test_crc_is_ccitt_false_for_microcontroller_ports():
    assert P.crc16(b"123456789") == 0x29B1  # the standard check value of CRC-16/CCITT-FALSE


def test_every_message_survives_a_round_trip_even_fed_one_byte_at_a_time():
    stream = b"".join(P.encode(m) for m in EVERY_MESSAGE)
    parser = P.Parser()
    got = [m for i in range(len(stream)) for m in parser.feed(stream[i:i + 1])]
    assert [type(m) for m in got] == [type(m) for m in EVERY_MESSAGE]
    assert got[2].seq == 9 and np.isclose(got[2].yaw_rate, -0.5)
    assert got[4].engaged and np.isclose(got[4].odometry, 12.5) and got[4].status == P.STATUS_ESTOP
    assert parser.bad_frames == parser.junk_bytes == 0


def test_garbage_bad_checksums_and_truncated_frames_are_counted_and_skipped():
    good = P.encode(STATE)
    bad_crc = good[:-1] + bytes([good[-1] ^ 1])
    truncated = good[:10]  # its declared length swallows the start of the next frame
    garbage = np.random.default_rng(0).integers(0, 256, 300, dtype=np.uint8).tobytes() + P.SYNC
    parser = P.Parser()
    got = parser.feed(garbage + good + bad_crc + good + truncated + good + P.SYNC + b"\xff\xff" + good)
    assert got == [STATE] * 4  # every good frame, nothing else
    assert parser.bad_frames >= 3  # the bad checksum, the truncated frame, the impossible length
    assert parser.junk_bytes >= 300


def test_well_framed_but_meaningless_messages_are_rejected():
    def framed(kind, payload):
        body = bytes([kind, len(payload)]) + payload
        return P.SYNC + body + P.CRC.pack(P.crc16(body))

    parser = P.Parser()
    got = parser.feed(framed(0x7F, b"\x00\x00")  # unknown type
                      + framed(P.State.TYPE, b"\x00" * 5)  # wrong payload size
                      + P.encode(P.Command(1, float("nan"), 0.0)))  # not a number
    assert got == [] and parser.bad_frames == 3


def _session(side, now=0.0):
    assert P.Parser().feed(side.receive(P.encode(P.Hello(P.VERSION)), now)) == [P.HelloAck(P.VERSION, 50, 300)]


def test_no_motion_without_a_handshake_and_none_for_another_protocol_version():
    side = RobotSide()
    side.receive(P.encode(P.Command(1, 1.0, 0.0)), 0.0)
    assert side.velocity(0.0, engaged=True) == (0.0, 0.0) and side.state_frame(0.0, True, 0.0, (0, 0, 0)) is None
    ack = P.Parser().feed(side.receive(P.encode(P.Hello(P.VERSION + 1)), 0.0))
    assert ack[0].version == P.VERSION  # it answers with its own version, so the laptop can say what differs
    side.receive(P.encode(P.Command(2, 1.0, 0.0)), 0.0)
    assert side.velocity(0.0, engaged=True) == (0.0, 0.0)


def test_the_watchdog_stops_the_robot_and_heartbeats_do_not_restart_it():
    side = RobotSide(watchdog_s=0.3)
    _session(side)
    side.receive(P.encode(P.Command(1, 1.0, 0.4)), 0.0)
    assert side.velocity(0.0, engaged=True) == (1.0, np.float32(0.4))
    side.receive(P.encode(P.Heartbeat(2)), 0.25)
    assert side.velocity(0.31, engaged=True) == (0.0, 0.0) and side.watchdog_stops == 1
    assert P.Parser().feed(side.state_frame(0.31, True, 1.0, (0, 0, 0)))[0].status & P.STATUS_WATCHDOG


def test_a_replayed_or_reordered_command_is_dropped_and_does_not_feed_the_watchdog():
    side = RobotSide(watchdog_s=0.3)
    _session(side)
    command = P.encode(P.Command(5, 1.0, 0.0))
    side.receive(command, 0.0)
    assert side.velocity(0.0, engaged=True) == (1.0, 0.0)
    side.receive(command + P.encode(P.Command(4, 1.0, 0.0)), 0.2)  # the same one again, and an older one
    assert side.stale_commands == 2 and side.commands == 1
    assert side.velocity(0.31, engaged=True) == (0.0, 0.0)  # stopped 0.3 s after the only real command
    assert P.Parser().feed(side.state_frame(0.31, True, 0.0, (0, 0, 0)))[0].rx_errors == 2  # reported
    # Newer means less than half the 16-bit circle ahead, across the wrap too.
    for seq, accepted in [(30000, True), (62000, True), (65535, True), (2, True), (40000, False), (3, True)]:
        side.receive(P.encode(P.Command(seq, 0.5, 0.0)), 1.0)
        assert (side.command_seq == seq) == accepted, seq
    _session(side, 1.1)  # a new session starts counting afresh
    side.receive(P.encode(P.Command(1, 0.7, 0.0)), 1.1)
    assert side.velocity(1.1, engaged=True) == (np.float32(0.7), 0.0)


def test_a_command_that_came_while_disengaged_is_never_driven():
    side = RobotSide(watchdog_s=0.3)
    _session(side)
    side.receive(P.encode(P.Command(1, 1.0, 0.0)), 0.0)
    assert side.velocity(0.0, engaged=True) == (1.0, 0.0)
    assert side.velocity(0.02, engaged=False) == (0.0, 0.0)  # the person takes over ...
    assert side.velocity(0.04, engaged=True) == (0.0, 0.0)  # ... and re-engages within the watchdog
    side.receive(P.encode(P.Command(2, 1.0, 0.0)), 0.05)
    assert side.velocity(0.06, engaged=False) == (0.0, 0.0)
    side.receive(P.encode(P.Command(3, 1.0, 0.0)), 0.07)  # sent while the person drives
    assert side.velocity(0.08, engaged=True) == (0.0, 0.0)  # not driven after re-engaging
    side.receive(P.encode(P.Command(4, 1.0, 0.1)), 0.09)  # only a command after re-engagement is
    assert side.velocity(0.10, engaged=True) == (1.0, np.float32(0.1))
    assert side.watchdog_stops == 0  # the person stopped it, not the watchdog


def test_the_watchdog_stops_the_motion_within_its_time_at_any_phase_of_the_loop():
    period = 1.0 / P.STATE_HZ
    for received in np.linspace(0.0, period, 9):  # the command's arrival, relative to the loop's ticks
        side = RobotSide(watchdog_s=0.3)
        _session(side)
        side.receive(P.encode(P.Command(1, 1.0, 0.0)), received)
        ticks = np.arange(np.ceil(received / period), 40) * period
        driving = [t for t in ticks if side.velocity(t, engaged=True) != (0.0, 0.0)]
        motion_ends = driving[-1] + period  # a tick's decision holds until the next tick
        assert received + 0.3 - period - 1e-9 <= motion_ends <= received + 0.3 + 1e-9, (received, motion_ends)
        assert side.watchdog_stops == 1


def test_commands_are_clamped_to_the_robots_limits():
    side = RobotSide(max_speed=2.0, max_yaw_rate=2.0)
    _session(side)
    side.receive(P.encode(P.Command(1, 9.0, -9.0)), 0.0)
    assert side.velocity(0.0, engaged=True) == (2.0, -2.0)


def test_a_silent_laptop_ends_the_session_and_the_state_stream():
    side = RobotSide(link_timeout_s=1.0)
    _session(side)
    side.receive(P.encode(P.Heartbeat(1)), 0.9)
    assert side.state_frame(1.8, True, 0.0, (0, 0, 0)) is not None
    assert side.state_frame(2.0, True, 0.0, (0, 0, 0)) is None and not side.in_session
