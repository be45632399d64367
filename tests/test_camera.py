"""The robot's camera (land/jackal/camera.py): the original preprocessing, and every source --camera takes."""

import time

import cv2
import numpy as np
import pytest

from land.jackal.camera import CameraError, Fisheye, Preprocess, open_camera
from sim2d import SidewalkEnv


def _frame(width=640, height=480):
    """Blue left half, red right half (BGR), a white dot on the optical centre."""
    bgr = np.zeros((height, width, 3), np.uint8)
    bgr[:, : width // 2] = (255, 0, 0)
    bgr[:, width // 2:] = (0, 0, 255)
    r = width // 80
    bgr[height // 2 - r: height // 2 + r, width // 2 - r: width // 2 + r] = 255
    return bgr


def test_preprocessing_gives_the_models_rgb_image_centred_on_the_optical_axis():
    image = Preprocess()(_frame())
    assert image.shape == (96, 192, 3) and image.dtype == np.uint8
    assert tuple(image[48, 30]) == (0, 0, 255) and tuple(image[48, 160]) == (255, 0, 0)  # RGB, left is left
    bright = np.argwhere(image.min(axis=2) > 200).mean(axis=0)
    assert np.allclose(bright, (47.5, 95.5), atol=1.0)  # the 24-row crops are symmetric about it


def test_the_intrinsics_scale_with_the_camera_resolution():
    small, large = Preprocess()(_frame(640, 480)), Preprocess()(_frame(1280, 960))
    assert np.mean(np.abs(small.astype(int) - large.astype(int))) < 3


def test_undistortion_uses_the_given_intrinsics():
    straight = Preprocess(Fisheye(d=(0.0, 0.0, 0.0, 0.0)))(_frame())
    assert not np.array_equal(straight, Preprocess()(_frame()))


def test_calibration_files_are_read_and_bad_ones_refused_in_one_line(tmp_path):
    good = tmp_path / "good.json"
    good.write_text('{"fx": 300.0, "d": [0.1, 0, 0, 0]}')
    assert Fisheye.from_json(good) == Fisheye(fx=300.0, d=(0.1, 0, 0, 0))
    bad = tmp_path / "bad.json"
    bad.write_text('{"focal": 300}')
    with pytest.raises(CameraError, match="bad camera calibration") as error:
        Fisheye.from_json(bad)
    assert "\n" not in str(error.value)


def test_a_video_file_plays_at_its_frame_rate_and_loops(tmp_path):
    path = str(tmp_path / "drive.avi")
    video = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 50, (640, 480))
    for k in range(10):
        video.write(np.full((480, 640, 3), 20 * k + 20, np.uint8))
    video.release()
    camera = open_camera(path)
    try:
        seen = set()
        deadline = time.monotonic() + 1.0  # two plays of the 0.2 s video, and then some
        while time.monotonic() < deadline:
            seen.add(int(camera.read(None).mean()) // 20)
            time.sleep(0.005)
    finally:
        camera.close()
    assert len(seen) >= 8


def test_the_sim_camera_shows_the_simulators_view_at_the_odometry_pose():
    env = SidewalkEnv()
    first, _ = env.reset(seed=0)
    camera = open_camera("sim")
    assert np.array_equal(camera.read((0.0, 0.0, 0.0)), first)
    env.step([0.0])
    assert np.array_equal(camera.read((0.5, 0.0, 0.0)), env._image())


@pytest.mark.parametrize("spec, message", [("7", "no camera 7: /dev/video7 does not exist"),
                                           ("/nowhere/drive.mp4", "no camera /nowhere/drive.mp4")])
def test_a_missing_camera_is_one_clear_line(spec, message):
    with pytest.raises(CameraError, match=message) as error:
        open_camera(spec)
    assert "\n" not in str(error.value)
