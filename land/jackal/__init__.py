"""The Jackal wing: the laptop's driver (driver.py: Jackal, JackalConfig), the serial shim's wire format
(protocol.py) and its robot side (robot_side.py, which also runs on the robot under ROS, Python 3.8,
standard library only), and the camera (camera.py: capture, fisheye rectification, preprocessing).
Nothing is imported here, so the robot side loads nothing it cannot."""
