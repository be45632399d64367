"""The one dataset format of the project: LeRobot v3.0 (lerobot 0.4.4), written through its API: the
schema, the card, the checks of a dataset's files, and the stretch in progress (`unfinished/`).

Every episode, from the simulator or the Jackal, uses FEATURES (schema SCHEMA_VERSION, explained
feature by feature in FEATURE_DOCS, the dataset card and docs/dataset.md). One episode is one
stretch of engaged autonomy (in the sim, within one scene), frames STEP_M apart. It ends with the
frame on which the monitor disengaged (next.done), or where engagement, the scene or the
collection ended.

Writing is land/data/recorder.py (crash-safe, one writer at a time). It commits the stretch in
progress, before it ends, into `unfinished/` inside the dataset (UNFINISHED, raw arrays outside
LeRobot's files) and writes it as one LeRobot episode when it ends. Reading is load() (land/data/loader.py): it changes
nothing on disk, reads the last commit whole even while a recording goes on (the unfinished
stretch last, as a stretch cut short), and refuses a damaged dataset (a missing, empty or truncated
file) or one of an older schema (naming tools/upgrade_dataset.py) with one line.
"""

import contextlib
import fcntl
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..spec import IMAGE_HEIGHT, IMAGE_WIDTH, REASON_NAMES, REASON_NONE, SPEED_MPS

os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")


def quiet_datasets() -> None:
    """lerobot's writer maps every episode through `datasets`, which draws a bar each time."""
    import datasets

    datasets.disable_progress_bars()


TASK = "Drive along the sidewalk without being disengaged."
# 1 (until 2026-12-16): pose as observation.state, `disengaged`, and long stretches cut into episodes
# linked by `continued`. 2: one episode a stretch, LeRobot's next.reward / next.done / intervention
# names, the pose outside observation.*. info.json holds it as SCHEMA_KEY.
SCHEMA_VERSION = 2
SCHEMA_KEY = "land_schema_version"
UPGRADE = "python tools/upgrade_dataset.py"
UNFINISHED = "unfinished"  # DIR/unfinished/NNNNNN.npz: the stretch in progress at the last commit

FEATURES = {
    # LaND's observation o_t is the image alone (paper III-A). There is no observation.state: our
    # pose is where on the map the robot is (the sim's ground truth, or odometry that drifts), which
    # a policy must not learn from, and what else the robot knows is its own past commands.
    "observation.image": {"dtype": "image", "shape": (IMAGE_HEIGHT, IMAGE_WIDTH, 3),
                          "names": ["height", "width", "channels"]},
    # Two columns, the command the Jackal executes: the heading change, and the forward speed (1 m/s in
    # the sim, --speed on the robot, 0.5 m / dt per step in the authors' data). The env's action is the
    # first alone. A one-column action cannot be shown by lerobot-dataset-viz 0.4.4 (lerobot issue
    # #3415: "iteration over a 0-d tensor"); lerobot 0.6.0 fixed it, and every lerobot since 0.5.0
    # needs Python >= 3.12 (this project: 3.11, with torch and the rest pinned to it).
    "action": {"dtype": "float32", "shape": (2,), "names": ["heading_change", "speed"]},
    # LeRobot's RL names (lerobot.utils.constants REWARD, DONE; the HIL-SERL replay buffer and
    # lerobot-dataset-viz read them): the paper's label d_t is next.done.
    "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
    "next.done": {"dtype": "bool", "shape": (1,), "names": None},
    # The person took over at the end of this frame: lerobot-rollout's DAgger flag and HIL-SERL's
    # (lerobot.rl.buffer reads complementary_info.*). True on the disengagement frame only: nothing is
    # recorded while the person drives, so no frame's action is a human's.
    "intervention": {"dtype": "bool", "shape": (1,), "names": None},
    "complementary_info.is_intervention": {"dtype": "bool", "shape": (1,), "names": ["is_intervention"]},
    # An index into names (land.spec.REASON_*).
    "reason": {"dtype": "int64", "shape": (1,), "names": list(REASON_NAMES)},
    "scene_seed": {"dtype": "int64", "shape": (1,), "names": None},
    # Not observation.*: LeRobot feeds every observation.* feature to a policy (dataset_to_policy_features).
    "pose": {"dtype": "float32", "shape": (3,), "names": ["x", "y", "yaw"]},
}
FEATURE_DOCS = {
    "observation.image": "the 96x192 RGB camera image (PNG in the parquet files), the only observation",
    "action": "heading change over the next 0.5 m (rad, left positive), and the forward speed (m/s)",
    "next.reward": "-1 on the frame whose action ended in a disengagement, 0 otherwise",
    "next.done": "true on that frame (the paper's label d_t); an episode that ends without one was cut "
                 "short (engagement, the sim scene or the collection ended)",
    "intervention": "true where the person took over: the disengagement frame (lerobot-rollout's DAgger flag)",
    "complementary_info.is_intervention": "the same flag under HIL-SERL's name",
    "reason": "why the monitor disengaged, an index into the feature's names: "
              + ", ".join(f"{k} {n}" for k, n in enumerate(REASON_NAMES)),
    "scene_seed": "the sim scene the frame is in, -1 on the robot",
    "pose": "x, y (m), yaw (rad): the sim's map pose or the robot's odometry; for diagnostics, not an observation",
}


def card_description() -> str:
    """The dataset card's description: what the data is, and every feature (LeRobot adds info.json)."""
    rows = "\n".join(f"| `{name}` | {f['dtype']} {tuple(f['shape'])} | {FEATURE_DOCS[name]} |"
                      for name, f in FEATURES.items())
    return (
        "Disengagement data in the format of LaND: Learning to Navigate from Disengagements (Kahn, Abbeel, "
        "Levine, 2020). Each episode is one stretch of engaged autonomy, frames 0.5 m apart (2 fps at 1 m/s): "
        "the camera image, the commanded heading change, and whether the safety monitor disengaged. "
        "A policy that learns from it predicts next.done from the image and the actions to come.\n\n"
        f"Schema version {SCHEMA_VERSION} of the LaND reproduction (`{SCHEMA_KEY}` in meta/info.json).\n\n"
        "| feature | dtype (shape) | what |\n|---|---|---|\n" + rows + "\n"
    )


CARD = dict(
    dataset_description=card_description(),
    paper="https://arxiv.org/abs/2010.04689",
    url="https://sites.google.com/view/sidewalk-learning",
    citation_bibtex=(
        "@article{kahn2020land,\n  title={LaND: Learning to Navigate from Disengagements},\n"
        "  author={Kahn, Gregory and Abbeel, Pieter and Levine, Sergey},\n"
        "  journal={arXiv preprint arXiv:2010.04689},\n  year={2020}\n}"
    ),
    license="apache-2.0",
)
TAGS = ["LaND", "disengagement", "navigation"]


def card_text(info: dict) -> str:
    """The card LeRobot's push_to_hub writes (README.md), also kept beside the data by the recorder."""
    from lerobot.datasets.utils import create_lerobot_dataset_card

    return str(create_lerobot_dataset_card(tags=TAGS, dataset_info=info, **CARD))


class DatasetError(Exception):
    """A dataset that cannot be used as asked: the message says why, in one line."""


def repo_id_for(root: Path) -> str:
    return f"local/{Path(root).name}"


def schema_version(info: dict) -> int | None:
    """The LaND schema of a dataset: info.json's SCHEMA_KEY, 1 for the features of schema 1 (which
    recorded no version), None where neither says."""
    if SCHEMA_KEY in info:
        return info[SCHEMA_KEY]
    return 1 if {"disengaged", "continued"} <= set(info.get("features", {})) else None


def check_schema(info: dict, root: Path) -> None:
    """Refuse a dataset of an older schema (naming the command that converts it) or another one."""
    version = schema_version(info)
    if version is not None and version < SCHEMA_VERSION:
        raise DatasetError(f"{root} is in LaND dataset schema {version}, this code reads schema {SCHEMA_VERSION} "
                           f"(docs/dataset.md): convert it with `{UPGRADE} {root} NEW_DIR`")
    if version is not None and version > SCHEMA_VERSION:
        raise DatasetError(f"{root} is in LaND dataset schema {version}, newer than this code's {SCHEMA_VERSION}")
    for name, want in FEATURES.items():
        have = info["features"].get(name)
        if have is None:
            raise DatasetError(f"{root} is not a LaND dataset: it has no feature '{name}'")
        if have["dtype"] != want["dtype"] or tuple(have["shape"]) != tuple(want["shape"]):
            raise DatasetError(
                f"{root} has another schema: '{name}' is {have['dtype']}{list(have['shape'])}, "
                f"expected {want['dtype']}{list(want['shape'])}"
            )


def read_info(root: Path) -> dict:
    try:
        return json.loads((root / "meta" / "info.json").read_text())
    except (OSError, ValueError) as e:
        raise DatasetError(f"{root} is not a LeRobot dataset (no readable meta/info.json)") from e


def sibling(root: Path, what: str) -> Path:
    """`.NAME.what` beside the dataset: the recorder's staging copy and the locks live outside it."""
    return root.parent / f".{root.name}.{what}"


def check_files(root: Path) -> None:
    """Refuse a damaged dataset before lerobot reads it: lerobot takes a missing file for one still
    to download and says "Cannot reach huggingface.co", or logs pages of errors for a truncated one."""
    import pyarrow.parquet as pq

    info = read_info(root)

    def rows(rel: str) -> int:
        path = root / rel
        if not path.is_file():
            raise DatasetError(f"{root} is damaged: {rel} is missing")
        try:
            return pq.read_metadata(path).num_rows
        except Exception as e:  # zero bytes, a truncated footer, not parquet at all
            raise DatasetError(f"{root} is damaged: {rel} is not a readable parquet file ({e})") from None

    for path in unfinished_segments(root):
        segment_length(path, root)
    if info["total_episodes"] == 0:  # a recording killed in its first stretch: info.json and unfinished/
        return
    listed = lambda sub: sorted(p.relative_to(root).as_posix() for p in (root / sub).glob("*/*.parquet"))
    rows("meta/tasks.parquet")
    episodes = listed("meta/episodes")
    if sum(rows(rel) for rel in episodes) != info["total_episodes"]:
        raise DatasetError(f"{root} is damaged: meta/episodes holds another number of episodes than "
                           f"info.json's {info['total_episodes']}")
    referenced = set()
    for rel in episodes:
        table = pq.read_table(root / rel, columns=["data/chunk_index", "data/file_index"])
        for chunk, file in zip(*(table.column(c).to_pylist() for c in table.column_names)):
            referenced.add(info["data_path"].format(chunk_index=chunk, file_index=file))
    data = set(listed("data"))
    for rel in sorted(referenced | data):
        rows(rel)
    if sum(rows(rel) for rel in data) != info["total_frames"]:
        raise DatasetError(f"{root} is damaged: its data files hold another number of frames than "
                           f"info.json's {info['total_frames']}")


@contextlib.contextmanager
def reading(root: Path):
    """Hold `.NAME.lock` shared while reading, so a recorder's commit cannot swap the dataset between
    its first and its last file. Where the lock cannot be made (a read-only disk), read without it:
    nobody can be recording there."""
    try:
        fd = os.open(sibling(root, "lock"), os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)


def scene_seeds(root: Path) -> np.ndarray:
    """The sim scenes a dataset holds (-1 for robot frames), read without the images."""
    import pyarrow.parquet as pq

    with reading(root):
        check_files(root)
        files = sorted((root / "data").glob("*/*.parquet"))
        seeds = [pq.read_table(f, columns=["scene_seed"]).column(0).to_numpy() for f in files]
        seeds += [np.load(p)["scene_seed"] for p in unfinished_segments(root)]
        return np.concatenate(seeds) if seeds else np.zeros(0, np.int64)


@dataclass
class Frame:
    image: np.ndarray  # (96, 192, 3) uint8
    heading_change: float
    disengaged: bool
    reason: int
    pose: Sequence[float]  # x, y, yaw
    scene_seed: int = -1
    speed: float = SPEED_MPS


# --- the stretch in progress (written by land/data/recorder.py, read by load()) ------------------------
SEGMENT_KEYS = ("image", "heading_change", "speed", "pose", "scene_seed")


def unfinished_segments(root: Path) -> list[Path]:
    """The files of the stretch in progress at the last commit, in order (none once it has ended)."""
    return sorted((Path(root) / UNFINISHED).glob("*.npz"))


def write_segment(root: Path, frames: Sequence[Frame]) -> None:
    """Append frames of the stretch in progress: raw arrays (no PNG to encode: a commit stays cheap).
    None of them is disengaged: a disengagement ends the stretch."""
    folder = Path(root) / UNFINISHED
    folder.mkdir(exist_ok=True)
    with open(folder / f"{len(unfinished_segments(root)):06d}.npz", "wb") as f:
        np.savez(f, image=np.stack([fr.image for fr in frames]),
                 heading_change=np.array([fr.heading_change for fr in frames], np.float32),
                 speed=np.array([fr.speed for fr in frames], np.float32),
                 pose=np.array([fr.pose for fr in frames], np.float32),
                 scene_seed=np.array([fr.scene_seed for fr in frames], np.int64))


def segment_length(path: Path, root: Path) -> int:
    try:
        with np.load(path) as z:
            if set(z.files) != set(SEGMENT_KEYS):
                raise ValueError(f"keys {sorted(z.files)}")
            return len(z["heading_change"])
    except Exception as e:
        rel = path.relative_to(root).as_posix()
        raise DatasetError(f"{root} is damaged: {rel} is not a readable segment ({type(e).__name__}: {e})") from None


def read_segment(path: Path, images: bool = True) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in SEGMENT_KEYS if images or k != "image"}


def segment_frames(path: Path) -> list[Frame]:
    s = read_segment(path)
    return [Frame(s["image"][k], float(s["heading_change"][k]), False, REASON_NONE, s["pose"][k],
                  int(s["scene_seed"][k]), float(s["speed"][k])) for k in range(len(s["heading_change"]))]


def push_to_hub(root, repo_id: str, private: bool = False) -> None:
    """Upload a finished dataset with its card (card_text). Raises DatasetError with the cause."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if unfinished_segments(root):  # LeRobot would not see those frames: write them as an episode first
        raise DatasetError(f"{root} ends in a stretch that a stopped recording left unfinished: write it as its "
                           f"last episode with `{UPGRADE} --finish {root}`, then push")
    try:
        ds = LeRobotDataset(repo_id_for(root), root=root)
        ds.repo_id = repo_id
        ds.push_to_hub(tags=TAGS, private=private, **CARD)
    except Exception as e:  # no token, no network, no permission: one line, the data stays local
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise DatasetError(f"push to {repo_id} failed ({type(e).__name__}: {msg}); the dataset is complete at {root}")
