"""The authors' real-robot recordings (github.com/gkahn13/LaND, `experiments/hdf5s/`), read into our frames.

One HDF5 file per rollout, every key one value per step (docs/real_data.md):
    images/front    the rollout's raw 640x480 fisheye frames as ONE H.264 MP4 file, a uint8 byte array
    collision       the disengagement label
    commands/turn   the heading change, rad per step; the authors' positive is a right turn (below)
    commands/dt     the seconds the step took
The step is 0.5 m (the authors' METERS_PER_TIMESTEP; the paper's 17.4 km / 34,800 samples), the
same as ours, so a step is a frame. read_rollout() checks a file whole before anything is written:
a malformed one is a RolloutError, one line that names it.
"""

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..jackal.camera import Preprocess
from ..spec import STEP_M

KEYS = ("images/front", "collision", "commands/turn", "commands/dt")
PAPER = {"km": 17.4, "frames": 34_800, "disengagements": 1_926}  # paper IV
# The authors' visualizers negate commands/turn before integrating yaw += turn (counterclockwise),
# and draw their turn bars unnegated to the right: their positive turn is clockwise, a right turn.
# Ours (land/spec.py's path model, the Jackal's angular z) is counterclockwise.
AUTHORS_TURN_SIGN = -1.0


class RolloutError(Exception):
    """A file that is not a rollout in the authors' layout: the message names it and says why, in one line."""


@dataclass
class Rollout:
    images: np.ndarray  # (N, 96, 192, 3) uint8 RGB, the authors' rectification and resize
    collision: np.ndarray  # (N,) bool
    turn: np.ndarray  # (N,) float32, in the authors' sign
    dt: np.ndarray  # (N,) float32 seconds


def decode_video(buffer: np.ndarray):
    """The frames (BGR) of an MP4 file held in a byte array, one at a time."""
    import av

    with av.open(io.BytesIO(buffer.tobytes()), mode="r") as container:
        for frame in container.decode(video=0):
            yield frame.to_ndarray(format="bgr24")


def read_rollout(path, preprocess: Preprocess) -> Rollout:
    """One rollout file, checked (keys, lengths, finite values, a video with one frame per step) and its
    frames preprocessed as they decode (a raw rollout would not fit in memory; 96x192 ones do)."""
    import h5py

    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise RolloutError(f"{path}: not a readable HDF5 file ({e})") from None
    with f:
        if missing := [k for k in KEYS if k not in f]:
            raise RolloutError(f"{path}: no key {', '.join(repr(k) for k in missing)}")
        if not all(isinstance(f[k], h5py.Dataset) for k in KEYS):
            raise RolloutError(f"{path}: {', '.join(k for k in KEYS if not isinstance(f[k], h5py.Dataset))} "
                               "is a group, not an array")
        video = np.asarray(f["images/front"])
        columns = {k: np.asarray(f[k]) for k in KEYS[1:]}
    lengths = {k: len(v) if v.ndim else 0 for k, v in columns.items()}
    if len(set(lengths.values())) > 1:
        raise RolloutError(f"{path}: keys of different lengths ({', '.join(f'{k} {n}' for k, n in lengths.items())})")
    n = lengths["collision"]
    if n == 0:
        raise RolloutError(f"{path}: holds no steps")
    for k, v in columns.items():
        if v.size != n:  # (N,) or (N, 1), as the authors store them
            raise RolloutError(f"{path}: {k} has shape {v.shape}, not one value per step")
    collision, turn, dt = (columns[k].reshape(n).astype(np.float64) for k in KEYS[1:])
    for k, v in zip(KEYS[1:], (collision, turn, dt)):
        if not np.isfinite(v).all():
            raise RolloutError(f"{path}: {k} holds non-finite values")
    if (dt <= 0).any():
        raise RolloutError(f"{path}: commands/dt holds {int((dt <= 0).sum())} steps of no positive duration")
    if video.dtype != np.uint8 or video.ndim != 1:
        raise RolloutError(f"{path}: images/front is {video.dtype}{list(video.shape)}, not the bytes of a video")
    images = []
    try:
        for bgr in decode_video(video):
            if len(images) == n:
                raise RolloutError(f"{path}: images/front holds more frames than the {n} steps of the other keys")
            images.append(preprocess(bgr))
    except RolloutError:
        raise
    except Exception as e:  # PyAV's InvalidDataError and kin, a zero-byte buffer
        raise RolloutError(f"{path}: images/front does not decode as a video ({type(e).__name__}: {e})") from None
    if len(images) != n:
        raise RolloutError(f"{path}: images/front holds {len(images)} frames, the other keys {n} steps")
    return Rollout(np.stack(images), collision > 0.5, turn.astype(np.float32), dt.astype(np.float32))


def stretches(collision: np.ndarray) -> tuple[list[tuple[int, int, bool]], int]:
    """Stretches of engaged autonomy as (start, stop, ended in a disengagement), and the frames dropped.

    A rollout ends at its disengagement, so usually this is the whole file. Where collision is set
    earlier too, each disengagement ends a stretch and the next step starts another (the person
    re-engaged); a run of set steps is one disengagement: its first step ends the stretch, the rest are
    dropped (the robot was not engaged then)."""
    out, dropped, start, t, n = [], 0, 0, 0, len(collision)
    while t < n:
        if collision[t]:
            out.append((start, t + 1, True))
            t += 1
            while t < n and collision[t]:
                t, dropped = t + 1, dropped + 1
            start = t
        else:
            t += 1
    if start < n:
        out.append((start, n, False))
    return out, dropped


def poses(turn: np.ndarray, step_m: np.ndarray) -> np.ndarray:
    """(x, y, yaw) at each frame, from the start of the rollout: the authors' path model
    (turns_and_steps_to_positions): yaw += turn, then pos += step * (cos yaw, sin yaw).
    The pose of frame t is where it was taken, before its own turn."""
    yaw = np.concatenate([[0.0], np.cumsum(turn, dtype=np.float64)])[:-1]
    heading = yaw + turn
    x = np.concatenate([[0.0], np.cumsum(step_m * np.cos(heading))])[:-1]
    y = np.concatenate([[0.0], np.cumsum(step_m * np.sin(heading))])[:-1]
    return np.stack([x, y, np.angle(np.exp(1j * yaw))], 1).astype(np.float32)


def step_lengths(dt: np.ndarray, speed: float | None) -> np.ndarray:
    """Metres per step: the authors' 0.5 m (what their data implies), or --speed times each step's dt."""
    return np.full(len(dt), STEP_M) if speed is None else speed * dt.astype(np.float64)
