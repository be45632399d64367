"""An emulated Jackal on a pseudo-terminal: the robot side of the serial shim, for tests and dry runs.

    python tools/jackal_emulator.py --disengage-every 10        # prints its port, e.g. /dev/pts/5
    python collect.py --robot /dev/pts/5 --camera sim --policy straight --km 0.05 --out data/dry_run

It runs the bridge's own robot-side logic (land/jackal/robot_side.py: handshake, command watchdog,
session), integrates the commanded motion as a unicycle, and plays the remote control's autonomy
switch: from a schedule (disengage every so many engaged metres, re-engage after a pause, as a
person who repositions the robot would) or from the keyboard (Enter flips it). Tests also use its
faults: inject() bytes onto the line, corrupt() states, stall() the state stream, vanish() the port,
and on the way in, garble() the laptop's frames or drop_commands() altogether.
"""

import argparse
import math
import os
import select
import sys
import threading
import time
import tty

from land.jackal import protocol as P
from land.jackal.robot_side import RobotSide


class JackalEmulator:
    def __init__(self, disengage_every: float | None = None, pause_s: float = 2.0, engaged: bool = True,
                 version: int = P.VERSION, state_hz: int = P.STATE_HZ, watchdog_s: float = P.WATCHDOG_S,
                 link_timeout_s: float = P.LINK_TIMEOUT_S):
        self.side = RobotSide(version, state_hz, watchdog_s, link_timeout_s)
        self.disengage_every, self.pause_s = disengage_every, pause_s
        self.engaged = engaged
        self.x = self.y = self.yaw = self.odometry = 0.0
        self.speed = self.yaw_rate = 0.0  # what the wheels do now
        self.disengagements = 0
        self.commands_while_disengaged = 0  # commands that arrived (and were ignored) while the person drove
        self._next_disengage = disengage_every
        self._reengage_at: float | None = None
        self._flip = False
        self._to_inject: list[bytes] = []  # list.append and pop are atomic: no lock with the tests' thread
        self._to_corrupt = self._to_garble = 0
        self._stalled = self._vanish = self._drop_commands = False
        self._incoming = P.Parser()  # only for drop_commands(): splits what the laptop sent into messages
        self._stop = threading.Event()
        self._master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(self._master, False)  # a full line drops frames, like a UART, and never blocks
        self._slave = slave  # held open so the master reads no EIO between two laptop sessions
        self.port = os.ttyname(slave)
        self._thread = threading.Thread(target=self._serve, name="jackal-emulator", daemon=True)

    # --- running ------------------------------------------------------------------------------
    def start(self) -> "JackalEmulator":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    def _serve(self) -> None:
        period = 1.0 / self.side.state_hz
        next_tick = time.monotonic()
        try:
            while not (self._stop.is_set() or self._vanish):
                readable, _, _ = select.select([self._master], [], [], max(0.0, next_tick - time.monotonic()))
                now = time.monotonic()
                if readable:
                    commands = self.side.commands
                    self._write(self.side.receive(self._arriving(os.read(self._master, 4096)), now))
                    if not self.engaged:
                        self.commands_while_disengaged += self.side.commands - commands
                if now >= next_tick:
                    self._tick(now, period)
                    next_tick = max(next_tick + period, now - period)  # late ticks catch up by one at most
        finally:
            os.close(self._master)
            os.close(self._slave)  # with the laptop's end closed too, the port is gone

    def _arriving(self, data: bytes) -> bytes:
        """What reaches the robot side of the laptop's bytes, with the faults asked for."""
        if self._drop_commands:
            data = b"".join(P.encode(m) for m in self._incoming.feed(data) if not isinstance(m, P.Command))
        if self._to_garble and data:
            self._to_garble -= 1
            data = data[:-1] + bytes([data[-1] ^ 0xFF])  # the last frame's checksum no longer matches
        return data

    def _write(self, data: bytes) -> None:
        try:
            if data:
                os.write(self._master, data)
        except BlockingIOError:
            pass  # nobody reads the port: the frame is lost, as on a real line

    def _tick(self, now: float, dt: float) -> None:
        self._play_switch(now)
        self.speed, self.yaw_rate = self.side.velocity(now, self.engaged)
        yaw_mid = self.yaw + 0.5 * self.yaw_rate * dt  # unicycle at constant curvature over the tick
        self.x += self.speed * math.cos(yaw_mid) * dt
        self.y += self.speed * math.sin(yaw_mid) * dt
        self.yaw = math.remainder(self.yaw + self.yaw_rate * dt, math.tau)
        self.odometry += abs(self.speed) * dt
        frame = self.side.state_frame(now, self.engaged, self.odometry, (self.x, self.y, self.yaw))
        if frame is None or self._stalled:
            return
        if self._to_corrupt:  # a frame that would be dangerous if believed, with a checksum that is wrong
            self._to_corrupt -= 1
            bogus = P.encode(P.State(0, 0, False, 1e6, 1e6, 1e6, 0.0, 0, 0))
            frame = bogus[:-2] + bytes([bogus[-2] ^ 0xFF, bogus[-1]])
        injected = b""
        while self._to_inject:
            injected += self._to_inject.pop(0)
        self._write(injected + frame)

    def _play_switch(self, now: float) -> None:
        """The person at the remote control: the schedule, or a flip asked for from the keyboard."""
        if self._flip:
            self._flip = False
            self._set_engaged(not self.engaged, now, scheduled=False)
        elif self.engaged and self._next_disengage is not None and self.odometry >= self._next_disengage:
            self._set_engaged(False, now, scheduled=True)
        elif not self.engaged and self._reengage_at is not None and now >= self._reengage_at:
            self._set_engaged(True, now, scheduled=True)

    def _set_engaged(self, engaged: bool, now: float, scheduled: bool) -> None:
        self.engaged = engaged
        if engaged:
            self._reengage_at = None
            if self.disengage_every is not None:
                self._next_disengage = self.odometry + self.disengage_every
        else:
            self.disengagements += 1
            self._reengage_at = now + self.pause_s if scheduled else None

    # --- the switch and the faults, from any thread -------------------------------------------
    def flip(self) -> None:
        """Flip the autonomy switch, as the person's button press would."""
        self._flip = True

    def inject(self, data: bytes) -> None:
        """Put raw bytes on the line before the next state (garbage, a truncated frame ...)."""
        self._to_inject.append(data)

    def corrupt(self, states: int) -> None:
        """Replace the next `states` states with a bogus one (disengaged, 1000 km) whose CRC is wrong."""
        self._to_corrupt += states

    def stall(self, stalled: bool = True) -> None:
        """Stop (or resume) the state stream, as a hung robot computer would; commands still count."""
        self._stalled = stalled

    def garble(self, reads: int) -> None:
        """Corrupt the last frame of each of the next `reads` reads from the laptop (a noisy line)."""
        self._to_garble += reads

    def drop_commands(self, dropped: bool = True) -> None:
        """Lose (or stop losing) the laptop's Commands on the way in; Heartbeats still arrive."""
        self._drop_commands = dropped

    def vanish(self) -> None:
        """The port disappears, as when the USB serial cable is pulled."""
        self._vanish = True
        self._thread.join()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--disengage-every", type=float, metavar="M",
                   help="disengage after every M metres of engaged driving, then re-engage after --pause")
    p.add_argument("--pause", type=float, default=3.0, help="seconds the person takes to reposition the robot")
    p.add_argument("--keyboard", action="store_true", help="Enter flips the autonomy switch")
    p.add_argument("--start-disengaged", action="store_true", help="start with autonomy off (as on the real robot)")
    p.add_argument("--watchdog", type=float, default=P.WATCHDOG_S, help="seconds without a command before it stops")
    args = p.parse_args(argv)
    if args.disengage_every is not None and args.disengage_every <= 0:
        p.error("--disengage-every must be positive")
    emulator = JackalEmulator(args.disengage_every, args.pause, not args.start_disengaged, watchdog_s=args.watchdog)
    print(f"emulated Jackal on {emulator.port} (protocol v{P.VERSION}, state {emulator.side.state_hz} Hz, "
          f"watchdog {args.watchdog:.2f} s); Ctrl-C to stop", flush=True)
    shown = None
    with emulator:
        try:
            while True:
                if args.keyboard and select.select([sys.stdin], [], [], 0.2)[0]:
                    sys.stdin.readline()
                    emulator.flip()
                elif not args.keyboard:
                    time.sleep(0.2)
                now = (emulator.side.in_session, emulator.engaged, emulator.side.watchdog_stops)
                if now != shown:
                    shown = now
                    print(f"{'laptop connected' if now[0] else 'waiting for the laptop'}, "
                          f"{'engaged' if now[1] else 'disengaged'}, odometry {emulator.odometry:.1f} m, "
                          f"{now[2]} watchdog stops, {emulator.side.parser.bad_frames} bad frames", flush=True)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
