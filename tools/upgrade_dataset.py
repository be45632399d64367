"""Convert a dataset of an older LaND schema into today's (land/data/schema.py SCHEMA_VERSION, docs/dataset.md).

    python tools/upgrade_dataset.py data/random data/random_v2
    python tools/upgrade_dataset.py --finish data/killed

Schema 1 (until 2026-12-16) to 2: the parts of a stretch that the recorder had cut at its commits
(linked by `continued`) become the one episode they were; `disengaged` becomes next.done, with
next.reward = -1, intervention and complementary_info.is_intervention on the same frame;
observation.state (the map pose) moves to `pose`; images, actions, reasons and scene seeds are
copied as they are (PNG is lossless). IN is only read; OUT is written through land/data/recorder.py, as a
collection is. --finish writes the stretch that a stopped recording left in DIR/unfinished/ as DIR's
last episode, in place (collect.py --resume does the same before it records more).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from land import flags
from land.data import DatasetError, Frame, read_info
from land.data.recorder import Recorder
from land.data.schema import SCHEMA_VERSION, check_files, reading, schema_version, unfinished_segments

# Schema 1, as it was written (for reading it, and for tests that make one).
V1_FEATURES = {
    "observation.image": {"dtype": "image", "shape": (96, 192, 3), "names": ["height", "width", "channels"]},
    "observation.state": {"dtype": "float32", "shape": (3,), "names": ["x", "y", "yaw"]},
    "action": {"dtype": "float32", "shape": (2,), "names": ["heading_change", "speed"]},
    "disengaged": {"dtype": "int64", "shape": (1,), "names": None},
    "reason": {"dtype": "int64", "shape": (1,), "names": None},
    "continued": {"dtype": "int64", "shape": (1,), "names": None},
    "scene_seed": {"dtype": "int64", "shape": (1,), "names": None},
}
V1_COLUMNS = ["episode_index", "frame_index", *V1_FEATURES]


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", metavar="PATH", help="IN OUT (a dataset to convert, a new directory), "
                                                            "or with --finish the one dataset to finish")
    p.add_argument("--finish", action="store_true",
                   help="write the unfinished stretch a stopped recording left as the dataset's last episode")
    args = p.parse_args(argv)
    if len(args.paths) != (1 if args.finish else 2):
        p.error("give IN OUT, or --finish DIR")
    return args


def check_v1(root: Path) -> dict:
    """IN's info.json, once it is known to be a whole schema-1 dataset; a DatasetError otherwise."""
    if not root.exists():
        raise DatasetError(f"{root} does not exist")
    info = read_info(root)
    version = schema_version(info)
    if version == SCHEMA_VERSION:
        raise DatasetError(f"{root} is already in schema {SCHEMA_VERSION}: nothing to convert")
    if version != 1:
        raise DatasetError(f"{root} is not a LaND dataset of schema 1 (no 'disengaged' and 'continued' features)")
    for name, want in V1_FEATURES.items():
        have = info["features"].get(name, {})
        if have.get("dtype") != want["dtype"] or tuple(have.get("shape", ())) != want["shape"]:
            raise DatasetError(f"{root}: feature '{name}' is not schema 1's {want['dtype']}{list(want['shape'])}")
    with reading(root):
        check_files(root)
    return info


def v1_frames(root: Path):
    """(starts a new stretch, Frame) for every frame of a schema-1 dataset, in order, a data file at a
    time (the images of a large dataset do not fit in memory at once)."""
    import cv2
    import pyarrow.parquet as pq

    for path in sorted((root / "data").glob("*/*.parquet")):
        with reading(root):
            table = pq.read_table(path, columns=V1_COLUMNS)
        cols = {c: table.column(c).to_pylist() for c in V1_COLUMNS}
        for k in range(table.num_rows):
            bgr = cv2.imdecode(np.frombuffer(cols["observation.image"][k]["bytes"], np.uint8), cv2.IMREAD_COLOR)
            if bgr is None:
                raise DatasetError(f"{root} is damaged: the image of frame {cols['frame_index'][k]} of episode "
                                   f"{cols['episode_index'][k]} ({path.relative_to(root)}) does not decode")
            image = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            heading_change, speed = cols["action"][k]
            new_stretch = cols["frame_index"][k] == 0 and not cols["continued"][k]
            yield new_stretch, Frame(image, heading_change, bool(cols["disengaged"][k]), cols["reason"][k],
                                     cols["observation.state"][k], cols["scene_seed"][k], speed)


def upgrade(src: Path, dst: Path) -> str:
    info = check_v1(src)
    if dst.exists():
        raise DatasetError(f"{dst} already exists: choose a new directory")
    with Recorder(dst, robot_type=info["robot_type"], commit_every_s=60.0) as recorder:
        for new_stretch, frame in tqdm(v1_frames(src), total=info["total_frames"], desc="upgrade", unit="frame"):
            if new_stretch:
                recorder.end_episode()  # a no-op after a disengagement, which ended it already
            recorder.add(frame)
    return (f"{src} (schema 1): {info['total_episodes']} episodes, {info['total_frames']} frames -> {dst} "
            f"(schema {SCHEMA_VERSION}): {recorder.committed_episodes} episodes (one a stretch), "
            f"{recorder.committed_frames} frames")


def finish(root: Path) -> str:
    if not root.exists():
        raise DatasetError(f"{root} does not exist")
    if not unfinished_segments(root):
        return f"{root} has no unfinished stretch: nothing to do"
    with Recorder(root, resume=True) as recorder:  # opening it queues the stretch; closing writes it
        pass
    return f"{root}: its unfinished stretch is now its last episode ({recorder.committed_episodes} episodes, " \
           f"{recorder.committed_frames} frames)"


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        print(finish(Path(args.paths[0])) if args.finish else upgrade(Path(args.paths[0]), Path(args.paths[1])))
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: what was written keeps its last commit (an upgrade: delete OUT, run again)",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
