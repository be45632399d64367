"""The robot's front camera, giving the model the same 96x192 RGB image the simulator renders.

Real frames go through the original preprocessing (reference.md): fisheye undistortion with the
camera's intrinsics (balance 0.5), resize to 144x192 (Lanczos), crop 24 rows top and bottom.
open_camera() takes what --camera names: a device index ("0"), a device path (/dev/video2), a
video file (looped, at its frame rate), an image file (one still frame), or "sim": the simulator's
camera rendered at the robot's odometry pose (land/sim.py), for dry runs with the emulator.
"""

import json
import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..spec import IMAGE_HEIGHT, IMAGE_WIDTH

RESIZED_HEIGHT = 144  # then IMAGE_HEIGHT rows are kept: 24 cropped at the top and at the bottom
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp"}


class CameraError(ConnectionError):
    """The camera cannot be opened or read: the message says which and why, in one line."""


@dataclass(frozen=True)
class Fisheye:
    """Fisheye intrinsics (OpenCV's model) at the calibration resolution; defaults from reference.md."""

    fx: float = 272.547
    fy: float = 266.358
    cx: float = 320.0
    cy: float = 240.0
    d: tuple = (-0.038483, -0.010456, 0.003930, -0.001007)
    width: int = 640
    height: int = 480
    balance: float = 0.5

    @classmethod
    def from_json(cls, path) -> "Fisheye":
        """A calibration file: a JSON object with any of the fields above, e.g. {"fx": 270.1, "d": [...]}."""
        try:
            fields = json.loads(Path(path).read_text())
            return cls(**{k: tuple(v) if k == "d" else v for k, v in fields.items()})
        except (OSError, ValueError, TypeError) as e:
            raise CameraError(f"bad camera calibration {path}: {e}") from e


class Preprocess:
    """Camera frame (BGR, any size) -> model image (96x192 RGB); the undistortion maps are cached."""

    def __init__(self, fisheye: Fisheye | None = None):
        self.fisheye = fisheye or Fisheye()
        self._maps = {}

    def __call__(self, bgr: np.ndarray) -> np.ndarray:
        h, w = bgr.shape[:2]
        if (w, h) not in self._maps:
            self._maps[(w, h)] = self._undistort_maps(w, h)
        undistorted = cv2.remap(bgr, *self._maps[(w, h)], interpolation=cv2.INTER_LINEAR)
        small = cv2.resize(undistorted, (IMAGE_WIDTH, RESIZED_HEIGHT), interpolation=cv2.INTER_LANCZOS4)
        top = (RESIZED_HEIGHT - IMAGE_HEIGHT) // 2
        return cv2.cvtColor(small[top:top + IMAGE_HEIGHT], cv2.COLOR_BGR2RGB)

    def _undistort_maps(self, w: int, h: int):
        f = self.fisheye
        sx, sy = w / f.width, h / f.height  # intrinsics scale with the resolution
        k = np.array([[f.fx * sx, 0, f.cx * sx], [0, f.fy * sy, f.cy * sy], [0, 0, 1]])
        d = np.array(f.d, float).reshape(4, 1)
        new_k = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(k, d, (w, h), np.eye(3), balance=f.balance)
        return cv2.fisheye.initUndistortRectifyMap(k, d, np.eye(3), new_k, (w, h), cv2.CV_16SC2)


class StillCamera:
    """One image file, preprocessed once: the same frame every time."""

    def __init__(self, path, preprocess: Preprocess):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise CameraError(f"cannot read the image {path}")
        self.image = preprocess(bgr)

    def read(self, pose) -> np.ndarray:
        return self.image

    def close(self) -> None:
        pass


class CaptureCamera:
    """A camera device or a video file through cv2.VideoCapture.

    A thread reads frames as they come and keeps the newest, so the control loop never waits for
    the camera and never sees the stale frames a capture queue holds. A video file plays at its
    own frame rate and loops.
    """

    def __init__(self, source, preprocess: Preprocess, open_timeout_s: float = 5.0):
        self.source, self.preprocess = source, preprocess
        self.is_file = isinstance(source, str) and Path(source).is_file()
        previous = cv2.getLogLevel()
        cv2.setLogLevel(0)  # silent: OpenCV's own warnings would bury our one line
        try:
            self.capture = cv2.VideoCapture(source)
        finally:
            cv2.setLogLevel(previous)
        if not self.capture.isOpened():
            raise CameraError(f"cannot open the camera {source}")
        if not self.is_file:  # ask for the calibrated resolution: another aspect ratio breaks the intrinsics
            self.capture.set(cv2.CAP_PROP_FRAME_WIDTH, preprocess.fisheye.width)
            self.capture.set(cv2.CAP_PROP_FRAME_HEIGHT, preprocess.fisheye.height)
        fps = self.capture.get(cv2.CAP_PROP_FPS)
        self.period = 1.0 / fps if self.is_file and 0 < fps < 1000 else 0.0
        self._frame, self._error = None, None
        self._arrived = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._grab, name="camera", daemon=True)
        self._thread.start()
        with self._arrived:
            if not self._arrived.wait_for(lambda: self._frame is not None or self._error, open_timeout_s):
                self._error = f"no frame from the camera {source} in {open_timeout_s:.0f} s"
        if self._error:
            self.close()
            raise CameraError(self._error)

    def _grab(self) -> None:
        while not self._stop.is_set():
            ok, frame = self.capture.read()
            if not ok and self.is_file and self._frame is not None:
                self.capture.set(cv2.CAP_PROP_POS_FRAMES, 0)  # the video ended: loop it
                continue
            with self._arrived:
                if ok:
                    self._frame = frame
                else:
                    self._error = f"the camera {self.source} stopped giving frames"
                self._arrived.notify_all()
            if not ok:
                return
            if self.period:
                time.sleep(self.period)

    def read(self, pose) -> np.ndarray:
        with self._arrived:
            if self._error:
                raise CameraError(self._error)
            frame = self._frame
        return self.preprocess(frame)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self.capture.release()


def open_camera(spec: str, fisheye: Fisheye | None = None, seed: int = 0):
    """The camera --camera names (see the module docstring); raises CameraError in one line."""
    preprocess = Preprocess(fisheye)
    if spec == "sim":
        from ..sim import SimCamera  # the one module of land that imports sim2d

        return SimCamera(seed)
    if spec.isdigit():
        if sys.platform.startswith("linux") and not os.path.exists(f"/dev/video{spec}"):
            raise CameraError(f"no camera {spec}: /dev/video{spec} does not exist")
        return CaptureCamera(int(spec), preprocess)
    if not os.path.exists(spec):
        raise CameraError(f"no camera {spec}: no such device or file")
    if Path(spec).suffix.lower() in IMAGE_SUFFIXES:
        return StillCamera(spec, preprocess)
    return CaptureCamera(spec, preprocess)
