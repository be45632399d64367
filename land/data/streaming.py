"""Datasets bigger than memory: the frames' labels in memory, their images read from disk on demand.

land.data.load() decodes every image into memory: 110 MB a km (55 KB a frame, 2,000 frames a km),
2 GB for the paper's 17.4 km, 55 GB for a 500 km fleet. load_lazy() gives the same Frames, except that
`frames.image` is a DiskImages: indexing it (`frames.image[idx]`, as train.py does for each batch) reads
those frames' PNG bytes from LeRobot's memory-mapped Arrow copy of the parquet files (the one every
LeRobotDataset keeps; the operating system pages it in and drops it again) and decodes them, in a
thread pool. Nothing else changes: eq. 1's balanced, padded windows are built by land/windows.py from
the labels alone, as for frames in memory. What stays in memory is about 60 bytes a frame.

Decoding a PNG costs about as much as a training step's share of a sample on the CPU: with `cache`,
each dataset's images are decoded once into a raw uint8 file under that folder (110 MB a km of disk,
rebuilt when the dataset changed) and batches read them back from there, memory-mapped, with no
decoding at all.

A dataset on the Hub is first fetched whole to disk (`python tools/hub.py pull`); LeRobot's
StreamingLeRobotDataset reads it in order through a shuffle buffer, which cannot draw eq. 1's
balanced minibatches (half of them at the rare disengagements).
"""

import contextlib
import hashlib
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..spec import IMAGE_HEIGHT, IMAGE_WIDTH
from .loader import Frames, load
from .schema import DatasetError, read_info, read_segment, reading, repo_id_for, unfinished_segments


class DiskImages:
    """(N, 96, 192, 3) uint8 images of one or more datasets, decoded when indexed: `images[idx]` with
    an integer array, a slice or an int gives an array, as the in-memory `Frames.image` does.

    parts: in frame order, pyarrow arrays of LeRobot image structs (PNG bytes, memory-mapped), or
    ndarrays of decoded images (the unfinished stretch of a dataset still being recorded: small)."""

    def __init__(self, parts: list, threads: int | None = None):
        self.chunks = []  # (first frame, PNG bytes array or decoded images)
        n = 0
        for part in parts:
            for chunk in (part.chunks if hasattr(part, "chunks") else [part]):
                if len(chunk):
                    self.chunks.append((n, chunk.field("bytes") if hasattr(chunk, "field") else chunk))
                    n += len(chunk)
        self.first = np.array([first for first, _ in self.chunks], np.int64)
        self.shape, self.dtype = (n, IMAGE_HEIGHT, IMAGE_WIDTH, 3), np.dtype(np.uint8)
        self.pool = ThreadPoolExecutor(threads or os.cpu_count() or 1)  # cv2 decodes without the GIL

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, idx) -> np.ndarray:
        if isinstance(idx, (int, np.integer)):
            return self[np.array([idx])][0]
        idx = np.arange(len(self))[idx] if isinstance(idx, slice) else np.asarray(idx, np.int64)
        if len(idx) and (idx.min() < -len(self) or idx.max() >= len(self)):
            raise IndexError(f"frame index out of range for {len(self)} frames")
        idx = idx % max(len(self), 1)
        out = np.empty((len(idx), *self.shape[1:]), np.uint8)
        which = np.searchsorted(self.first, idx, side="right") - 1
        pngs = []
        for c in np.unique(which):
            first, chunk = self.chunks[c]
            at = np.flatnonzero(which == c)
            if isinstance(chunk, np.ndarray):  # decoded already (in memory, or a raw copy on disk)
                out[at] = chunk[idx[at] - first]
            else:  # zero-copy views of the PNGs in the memory-mapped file
                pngs += [(k, chunk[int(idx[k] - first)]) for k in at]

        def fetch(png) -> None:
            out[png[0]] = decode(png[1].as_buffer())

        list(self.pool.map(fetch, pngs))
        return out


def decode(png) -> np.ndarray:
    """PNG bytes -> (96, 192, 3) RGB, the pixels land.data.load decodes."""
    import cv2

    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR_RGB)


def image_parts(root: Path, cache: Path | None = None) -> list:
    """One dataset's images in load()'s frame order: LeRobot's episodes, then the unfinished stretch."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    parts = []
    if read_info(root)["total_episodes"]:
        table = LeRobotDataset(repo_id_for(root), root=root).hf_dataset.data  # memory-mapped Arrow
        column = table.column("observation.image")
        parts.append(column if cache is None else raw_copy(root, column, cache))
    return parts + [read_segment(p)["image"] for p in unfinished_segments(root)]


def raw_copy(root: Path, column, cache: Path) -> np.memmap:
    """The episodes' images decoded once into cache/NAME-<place>-<version>.npy, memory-mapped. The version
    hashes info.json and the data files' names, sizes and times: a dataset that changed is decoded anew
    (and its older copy removed)."""
    stamp = [read_info(root)] + [(p.relative_to(root).as_posix(), p.stat().st_size, p.stat().st_mtime_ns)
                                 for p in sorted((root / "data").glob("*/*.parquet"))]
    place = hashlib.sha256(str(root.resolve()).encode()).hexdigest()[:8]
    version = hashlib.sha256(repr(stamp).encode()).hexdigest()[:12]
    path = Path(cache) / f"{root.name}-{place}-{version}.npy"
    shape = (len(column), IMAGE_HEIGHT, IMAGE_WIDTH, 3)
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        for old in path.parent.glob(f"{root.name}-{place}-*.npy"):
            if old != path:  # another process (a launcher's other ranks) may have just made this one
                old.unlink(missing_ok=True)
        partial = path.with_name(f"{path.name}.{os.getpid()}.partial")  # each process its own
        out = np.lib.format.open_memmap(partial, "w+", np.uint8, shape)
        source = DiskImages([column])
        for s in range(0, len(column), 1024):  # a block at a time: memory stays flat
            out[s:s + 1024] = source[s:s + 1024]
        out.flush()
        del out
        os.replace(partial, path)  # complete, or not there at all
    return np.load(path, mmap_mode="r")


def load_lazy(roots, threads: int | None = None, cache=None) -> Frames:
    """load(roots) with the images left on disk (DiskImages), from the same commit of each dataset;
    with `cache` (a folder), read from raw copies there (raw_copy) instead of decoding PNGs."""
    roots = [Path(r) for r in roots]
    with contextlib.ExitStack() as held:
        for root in roots:  # a recorder swaps in no new commit between the labels and the images
            if root.exists():
                held.enter_context(reading(root))
        frames = load(roots, images=False)  # refuses a missing, damaged or foreign dataset in one line
        images = DiskImages([part for root in roots for part in image_parts(root, cache)], threads)
    if len(images) != len(frames):
        raise DatasetError(f"{', '.join(map(str, roots))}: {len(images)} images for {len(frames)} frames")
    return replace(frames, image=images)
