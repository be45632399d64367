#!/usr/bin/env python3
"""The Jackal's end of the serial shim (docs/protocol.md): a ROS Noetic node on the robot's computer.

    python3 bridge/jackal_bridge.py _port:=/dev/ttyUSB0

It drives the laptop's Commands as geometry_msgs/Twist on /cmd_vel, the lowest-priority input of
the Jackal's twist_mux, so the person's remote control always wins. It reads the autonomy switch
from the remote control (/joy: a button flips it; the deadman button, i.e. taking the sticks,
disengages), odometry from /odometry/filtered and the motor stop from /status, and streams State at
50 Hz. The handshake, the command watchdog and the session are land/jackal/robot_side.py, the code the
emulator runs in the tests. See bridge/README.md.
"""

import math
import sys
import time
from pathlib import Path

import rospy
import serial
from geometry_msgs.msg import Twist
from jackal_msgs.msg import Status
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Joy

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from land.jackal import protocol as P  # noqa: E402
from land.jackal.robot_side import RobotSide  # noqa: E402
from land.spec import MAX_SPEED_MPS  # noqa: E402

ODOMETRY_STALE_S = 0.5


class Bridge:
    def __init__(self):
        self.link = serial.Serial(rospy.get_param("~port", "/dev/ttyUSB0"), rospy.get_param("~baud", 115200),
                                  timeout=0, write_timeout=0.1)
        self.side = RobotSide(watchdog_s=rospy.get_param("~watchdog", P.WATCHDOG_S),
                              max_speed=rospy.get_param("~max_speed", MAX_SPEED_MPS))
        self.engage_button = rospy.get_param("~engage_button", 3)  # triangle on the Jackal's PS4 controller
        self.deadman_button = rospy.get_param("~deadman_button", 4)  # L1: the teleop's enable button
        self.engaged, self.engage_held, self.estop = False, False, False
        self.odometry, self.pose = 0.0, (0.0, 0.0, 0.0)
        self.odometry_stamp, self.odometry_time = None, float("-inf")
        self.cmd_vel = rospy.Publisher("/cmd_vel", Twist, queue_size=1)
        rospy.Subscriber("/joy", Joy, self.on_joy, queue_size=10)
        rospy.Subscriber("/odometry/filtered", Odometry, self.on_odometry, queue_size=10)
        rospy.Subscriber("/status", Status, self.on_status, queue_size=1)

    def on_joy(self, joy: Joy) -> None:
        def held(button):
            return len(joy.buttons) > button and joy.buttons[button] == 1

        if held(self.engage_button) and not self.engage_held:
            self.engaged = not self.engaged
            rospy.loginfo("autonomy %s", "engaged" if self.engaged else "disengaged")
        self.engage_held = held(self.engage_button)
        if self.engaged and held(self.deadman_button):
            self.engaged = False  # the person took the sticks: that is a disengagement
            rospy.loginfo("autonomy disengaged (deadman)")

    def on_odometry(self, odometry: Odometry) -> None:
        stamp = odometry.header.stamp.to_sec()
        if self.odometry_stamp is not None:  # path length from the measured speed: no drift when still
            self.odometry += abs(odometry.twist.twist.linear.x) * max(0.0, stamp - self.odometry_stamp)
        self.odometry_stamp, self.odometry_time = stamp, time.monotonic()
        p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
        self.pose = (p.x, p.y, math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))

    def on_status(self, status: Status) -> None:  # 1 Hz from the Jackal's MCU
        self.estop = status.driver_external_stop_stopped or not status.drivers_active

    def spin(self) -> None:
        rate, moving = rospy.Rate(1.0 / self.side.loop_s), False  # the period the watchdog counts on
        read_at = time.monotonic()
        try:
            while not rospy.is_shutdown():
                now, engaged = time.monotonic(), self.engaged  # one reading: /joy's callback may flip it
                # What this read gets arrived after the previous read: stamped with that time, a
                # Command's watchdog counts from no later than its arrival.
                self.link.write(self.side.receive(self.link.read(self.link.in_waiting), read_at))
                read_at = now
                speed, yaw_rate = self.side.velocity(now, engaged)
                if speed or yaw_rate or moving:  # while moving, and once more at zero: the stop
                    self.drive(speed, yaw_rate)
                moving = bool(speed or yaw_rate)
                status = (P.STATUS_ESTOP if self.estop else 0) | (
                    P.STATUS_ODOMETRY_STALE if now - self.odometry_time > ODOMETRY_STALE_S else 0)
                frame = self.side.state_frame(now, engaged, self.odometry, self.pose, status)
                if frame:
                    self.link.write(frame)
                rate.sleep()
        finally:
            self.drive(0.0, 0.0)  # a pulled cable or Ctrl-C: stop before the node dies

    def drive(self, speed: float, yaw_rate: float) -> None:
        twist = Twist()
        twist.linear.x, twist.angular.z = speed, yaw_rate
        self.cmd_vel.publish(twist)


if __name__ == "__main__":
    rospy.init_node("land_jackal_bridge")
    try:
        Bridge().spin()
    except serial.SerialException as e:
        rospy.logfatal("LaND bridge: serial link failed: %s", e)
        sys.exit(1)
    except rospy.ROSInterruptException:
        pass
