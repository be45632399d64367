"""Convert the authors' real-robot rollouts (HDF5, github.com/gkahn13/LaND) into our LeRobot format.

    python tools/convert_hdf5.py experiments/hdf5s/train --out data/berkeley_train
    python tools/convert_hdf5.py experiments/hdf5s/holdout --out data/berkeley_holdout

Each rollout file becomes one episode (more where it holds a disengagement before its end): the
frames fisheye-rectified and resized as the authors did (land/jackal/camera.py), `next.done` from
`collision`, the heading change from `commands/turn` (sign flipped to ours: --turn-sign), the pose
integrated from the turns at 0.5 m a step (or --speed x commands/dt). A malformed file is refused in
one line and the rest converted. Layout and checks: docs/real_data.md.
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from land import flags
from land.data import DatasetError, Frame, push_to_hub
from land.data import real_data as R
from land.data.recorder import Recorder
from land.jackal.camera import CameraError, Fisheye, Preprocess
from land.spec import REASON_HUMAN, REASON_NONE, STEP_M

SUFFIXES = (".hdf5", ".h5")  # the authors' reader takes *.hdf5


def parse_args(argv=None):
    p = flags.Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", help="folders of rollout files (searched recursively), or files")
    p.add_argument("--out", required=True, help="dataset directory to write (LeRobot v3.0, our schema)")
    p.add_argument("--resume", action="store_true", help="append to the dataset already at --out")
    p.add_argument("--speed", type=float,
                   help="m/s: integrate the pose at speed x commands/dt per step (default: 0.5 m a step, "
                        "the authors' METERS_PER_TIMESTEP, so the speed implied is 0.5 m / dt)")
    p.add_argument("--turn-sign", type=float, choices=(1.0, -1.0), default=R.AUTHORS_TURN_SIGN,
                   help="multiply commands/turn by this: -1 (default) turns the authors' right-positive "
                        "turns into our left-positive ones; 1 keeps them as stored")
    p.add_argument("--calibration", help="camera intrinsics JSON (land/jackal/camera.py Fisheye); default the authors'")
    p.add_argument("--push-to-hub", metavar="REPO_ID", help="upload the dataset to the Hugging Face Hub when done")
    p.add_argument("--private", action="store_true", help="with --push-to-hub: a private dataset repository")
    args = p.parse_args(argv)
    flags.check(p, args, {"speed": flags.POSITIVE})
    return args


def rollout_files(inputs) -> list[Path]:
    files = []
    for name in map(Path, inputs):
        if name.is_dir():
            files += sorted(f for f in name.rglob("*") if f.suffix in SUFFIXES and f.is_file())
        elif name.is_file():
            files.append(name)
        else:
            raise ValueError(f"{name} does not exist")
    return files


def convert(files, recorder: Recorder, preprocess: Preprocess, speed, turn_sign: float) -> dict:
    totals = dict(rollouts=0, refused=0, episodes=0, frames=0, metres=0.0, disengagements=0, dropped=0)
    implied = []  # m/s per step, for the summary
    with tqdm(files, desc="convert", unit="file") as bar:
        for path in bar:
            try:
                r = R.read_rollout(path, preprocess)  # checked whole before anything is written
            except R.RolloutError as e:
                tqdm.write(f"refused {e}", file=sys.stderr)
                totals["refused"] += 1
                continue
            turn = turn_sign * r.turn
            step = R.step_lengths(r.dt, speed)
            pose = R.poses(turn, step)
            parts, dropped = R.stretches(r.collision)
            for a, b, ended in parts:
                for t in range(a, b):
                    last = ended and t == b - 1
                    recorder.add(Frame(image=r.images[t], heading_change=float(turn[t]), disengaged=last,
                                       reason=REASON_HUMAN if last else REASON_NONE, pose=pose[t], scene_seed=-1,
                                       speed=float(step[t] / r.dt[t])))
                recorder.end_episode()
                totals["episodes"] += 1
                totals["frames"] += b - a
                totals["metres"] += float(step[a:b].sum())
                totals["disengagements"] += int(ended)
            totals["rollouts"] += 1
            totals["dropped"] += dropped
            implied.append(step / r.dt)
            bar.set_postfix(frames=totals["frames"], refused=totals["refused"], refresh=False)
    totals["median_speed_mps"] = float(np.median(np.concatenate(implied))) if implied else math.nan
    return totals


def report(t: dict, out: Path) -> str:
    p = R.PAPER
    lines = [f"{out}: {t['rollouts']} rollouts ({t['refused']} refused) -> {t['episodes']} episodes, "
             f"{t['frames']} frames, {t['metres'] / 1000:.3f} km, {t['disengagements']} disengagements",
             f"  the paper's dataset: {p['km']} km, {p['frames']} samples, {p['disengagements']} disengagements "
             f"(here {100 * t['frames'] / p['frames']:.1f}% of its samples, "
             f"{100 * t['disengagements'] / p['disengagements']:.1f}% of its disengagements)",
             f"  median speed {t['median_speed_mps']:.2f} m/s; {t['dropped']} frames dropped inside runs of "
             "collision steps"]
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    try:
        files = rollout_files(args.inputs)
        if not files:
            raise ValueError(f"no {' or '.join(SUFFIXES)} files in {', '.join(args.inputs)}")
        preprocess = Preprocess(Fisheye.from_json(args.calibration) if args.calibration else None)
        with Recorder(out, resume=args.resume, robot_type="jackal", commit_every_s=60.0) as recorder:
            totals = convert(files, recorder, preprocess, args.speed, args.turn_sign)
        if totals["frames"] == 0:
            raise ValueError(f"every one of the {len(files)} files was refused: nothing written to {out}")
        print(report(totals, out))
        if args.speed is not None and abs(totals["metres"] / totals["frames"] - STEP_M) > 0.1 * STEP_M:
            print(f"note: --speed {args.speed:g} gives {totals['metres'] / totals['frames']:.2f} m a frame, not "
                  f"{STEP_M} m; frames are still one a recorded step (the model plans a heading change per step)",
                  file=sys.stderr)
    except (DatasetError, CameraError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    if args.push_to_hub:
        try:
            push_to_hub(out, args.push_to_hub, private=args.private)
        except DatasetError as e:  # the dataset is whole on disk; only the upload failed
            print(f"error: {e}", file=sys.stderr)
            return 1
        print(f"pushed {out} to https://huggingface.co/datasets/{args.push_to_hub}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
