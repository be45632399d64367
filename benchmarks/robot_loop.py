"""Rate of the laptop's control loop on the robot: camera read, preprocessing, planning, command sent.

Target checked (printed, never asserted): 10 Hz or faster with the LaND planner at N = 8192.
The loop is the one drive() runs while engaged, against the emulated Jackal over a real
pseudo-terminal (tools/jackal_emulator.py, in a thread of this process: it costs well under 1% of
a core). Each step takes the newest State and camera frame (Jackal.get_observation: the frame
is undistorted, resized and cropped), plans, and sends the Command. The camera plays a 640x480
video: the one given, or a synthetic one written to a temporary directory.

    python benchmarks/robot_loop.py --checkpoint runs/land/model.safetensors     # the full loop, N = 8192
    python benchmarks/robot_loop.py                                     # without planning (labelled)

Without --checkpoint, the "policy" is a constant and the loop only waits for the robot's 50 Hz State
stream. That run measures the driver and the camera alone.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from _machine import describe  # noqa: E402

from land.jackal.camera import Preprocess  # noqa: E402
from land.jackal.driver import Jackal  # noqa: E402
from land.model import CheckpointError  # noqa: E402
from land.planner import PlannerConfig  # noqa: E402
from land.policies import Straight, make_policy  # noqa: E402
from tools.jackal_emulator import JackalEmulator  # noqa: E402

TARGET_HZ = 10.0


def synthetic_video(path: Path, seconds: float = 4.0, fps: int = 30) -> str:
    """A 640x480 MJPG video of a textured scene sliding past, like a camera on a moving robot."""
    rng = np.random.default_rng(0)
    texture = cv2.resize(rng.integers(0, 256, (60, 200, 3), dtype=np.uint8), (2000, 480), interpolation=cv2.INTER_CUBIC)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    for k in range(int(seconds * fps)):
        writer.write(np.ascontiguousarray(texture[:, 4 * k: 4 * k + 640]))
    writer.release()
    return str(path)


def median_ms(seconds) -> str:
    return f"{1000 * statistics.median(seconds):.1f} ms"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="a LaND model checkpoint: plan with it (without it: no planning)")
    p.add_argument("--num-samples", type=int, default=8192, help="planner samples N")
    p.add_argument("--camera", help="a 640x480 video file to play as the camera (default: a synthetic one)")
    p.add_argument("--steps", type=int, default=200, help="timed control steps, after 10 untimed ones")
    args = p.parse_args(argv)
    print(describe("numpy", "opencv-python-headless", "torch", "pyserial"))
    with tempfile.TemporaryDirectory() as tmp, JackalEmulator() as emulator:
        camera = args.camera or synthetic_video(Path(tmp) / "camera.avi")
        frame = cv2.VideoCapture(camera).read()[1]
        if frame is None:
            print(f"error: cannot read a frame from {camera}", file=sys.stderr)
            return 2
        preprocess = Preprocess()
        preprocess(frame)  # builds the undistortion maps
        alone = []
        for _ in range(50):
            t = time.perf_counter()
            preprocess(frame)
            alone.append(time.perf_counter() - t)
        robot = Jackal(emulator.port, camera=camera)
        try:
            robot.connect()
            if args.checkpoint:
                policy = make_policy("land", robot, checkpoint=args.checkpoint,
                                     planner=PlannerConfig(num_samples=args.num_samples))
                label = f"LaND planner, N = {args.num_samples}, {args.checkpoint}"
            else:
                policy, label = Straight(), "NO PLANNING (a constant policy; pass --checkpoint for the full loop)"
            steps = []  # (observation, policy, command, whole step) seconds
            sent_before = emulator.side.commands
            for step in range(10 + args.steps):
                t0 = time.perf_counter()
                obs = robot.get_observation()
                t1 = time.perf_counter()
                turn = policy(obs)
                t2 = time.perf_counter()
                robot.send_action(turn)
                t3 = time.perf_counter()
                if step >= 10:
                    steps.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0))
        except (ConnectionError, CheckpointError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        finally:
            robot.disconnect()
        time.sleep(0.05)
        received = emulator.side.commands - sent_before - 1  # less the stop disconnect() sent
    observe, plan, send, period = zip(*steps, strict=True)
    hz = 1.0 / statistics.median(period)
    print(f"policy: {label}")
    print(f"camera: {'synthetic 640x480 MJPG video' if not args.camera else camera}; preprocessing alone "
          f"(undistort, resize, crop) median {median_ms(alone)}")
    print(f"per step, medians: observation (newest state, camera frame, preprocessing) {median_ms(observe)}, "
          f"policy {median_ms(plan)}, command {median_ms(send)}; the robot received {received} of "
          f"{10 + args.steps} commands")
    slowest = sorted(period)[int(0.9 * len(period))]
    verdict = ("MET" if hz >= TARGET_HZ else "NOT MET") if args.checkpoint else "NOT CHECKED (no planning)"
    print(f"control loop: median {hz:.1f} Hz ({median_ms(period)} per step, 90th percentile "
          f"{1000 * slowest:.1f} ms) over {args.steps} steps -- target >= {TARGET_HZ:.0f} Hz: {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
