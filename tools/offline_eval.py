"""Offline evaluation on recorded data: what the authors' scripts/eval.py showed, and scores.

    python tools/offline_eval.py --data data/berkeley_holdout --checkpoint runs/berkeley/model.safetensors \
        --rrd results/berkeley_offline.rrd --out results/berkeley_offline

It replays the recorded images and, as the authors' eval did, runs the planner on each one: the rerun
recording (.rrd; `rerun FILE` opens it) shows the image, the candidate paths coloured by the model's
predicted probability of disengagement, the chosen plan and the recorded path, and the planner's
heading change beside the recorded one. Beyond it: the model's AUROC on the recorded windows
(eq. 1's, padded as in training), per rollout and pooled, written to --out/offline_eval.json. Where
--data is the checkpoint's training data, only the stretches train.py held out are scored (the same
split); other data, never seen in training, is scored whole.
"""

import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

from land import config, flags
from land import model as M
from land.config import nested, option
from land.data import DatasetError, load
from land.metrics import auroc
from land.planner import Planner, PlannerConfig, paths_of
from land.windows import Windows, split_by_stretch


@dataclass
class OfflineEvalConfig:
    data: list[str] = option([], "datasets in our format (e.g. from tools/convert_hdf5.py)", required=True)
    checkpoint: str = option("", "a LaND model.safetensors from train.py", required=True)
    out: str = option("results/offline_eval", "directory for offline_eval.json")
    rrd: str | None = option(None, "write the replay to this .rrd file (default: --out/offline_eval.rrd)")
    rerun: bool = option(False, "open the rerun viewer live instead of writing a file")
    replay: int = option(10, "rollouts replayed through the planner into rerun (the AUROC covers every scored one); "
                             "0: none", rule=flags.at_least(0))
    candidates: int = option(64, "candidate paths drawn per frame", rule=flags.at_least(1))
    seed: int = option(0, "seeds the planner's noise", rule=flags.at_least(0))
    planner: PlannerConfig = nested(PlannerConfig)


def parse_args(argv=None) -> OfflineEvalConfig:
    return config.parse(OfflineEvalConfig, argv, __doc__)


def scored_mask(frames, data: list[str], train_config: dict) -> tuple[np.ndarray, np.ndarray, str]:
    """(frames to score, frames the padding actions come from, what was scored)."""
    same = [str(Path(d).resolve()) for d in data] == [str(Path(d).resolve()) for d in train_config.get("data", [])]
    if same:  # train.py's own split: the same datasets in the same order, its holdout and seed
        train_mask, hold_mask = split_by_stretch(frames, train_config["holdout"], train_config["seed"])
        return hold_mask, train_mask, "the checkpoint's holdout stretches of its training data"
    everything = np.ones(len(frames), bool)
    return everything, everything, "every stretch (data the checkpoint was not trained on)"


@torch.no_grad()
def window_scores(model, frames, windows: Windows, pad, batch: int = 512):
    """Predicted probabilities and labels (W, H) of every window, built as train.py's evaluate builds
    its holdout windows (the same padding draws), so the two agree where it scored them all."""
    rng = np.random.default_rng(123)
    probs, labels = [], []
    for s in range(0, len(windows.starts), batch):
        idx, acts, lab = windows.build(frames, windows.starts[s:s + batch], rng, pad)
        probs.append(torch.sigmoid(model(torch.from_numpy(frames.image[idx]), torch.from_numpy(acts))).numpy())
        labels.append(lab)
    return np.concatenate(probs), np.concatenate(labels)  # main() refuses data without a window


def per_rollout(frames, windows: Windows, probs, labels) -> list[dict]:
    rows = []
    stretch_of = frames.stretch[windows.starts]
    for k, s in enumerate(np.unique(stretch_of)):
        w = stretch_of == s
        idx = np.flatnonzero(frames.stretch == s)
        rows.append({"rollout": k, "stretch": int(s), "episode": int(frames.episode[idx[0]]), "frames": int(len(idx)),
                     "disengaged": bool(frames.disengaged[idx[-1]]), "windows": int(w.sum()),
                     "auroc": auroc(probs[w], labels[w])})  # nan: no disengagement in it, nothing to rank
    return rows


class Replay:
    """The rerun recording: each frame's image, plan and predictions on a timeline of recorded frames."""

    def __init__(self, rrd: str | None, spawn: bool):
        import rerun as rr

        self.rr = rr
        rr.init("land-offline-eval", spawn=spawn and rrd is None)
        if rrd:
            rr.save(rrd)

    def frame(self, t: int, k: int, image, recorded: float, planned: float, paths, path_probs, recorded_path,
              recorded_prob: np.ndarray, disengaged: bool) -> None:
        rr = self.rr
        rr.set_time("frame", sequence=t)
        rr.log("camera", rr.Image(image).compress(jpeg_quality=85))
        rr.log("turn/recorded", rr.Scalars(recorded))
        rr.log("turn/planned", rr.Scalars(planned))
        rr.log("probability/recorded_actions", rr.Scalars(float(recorded_prob.mean())))
        # Top-down in the robot frame, forward up and left on the left (rerun's 2D y points down).
        view = lambda p: np.stack([-p[..., 1], -p[..., 0]], -1)
        colour = np.stack([255 * path_probs, 255 * (1 - path_probs), np.zeros_like(path_probs)], 1).astype(np.uint8)
        rr.log("plan/candidates", rr.LineStrips2D(view(paths[1:]), colors=colour[1:], radii=0.01))
        rr.log("plan/planned", rr.LineStrips2D(view(paths[:1]), colors=[[60, 140, 255]], radii=0.03))
        rr.log("plan/recorded", rr.LineStrips2D(view(recorded_path), colors=[[255, 255, 255]], radii=0.03))
        if disengaged:
            rr.log("events", rr.TextLog(f"rollout {k}: disengaged at frame {t}", level=rr.TextLogLevel.WARN))

    def close(self) -> None:
        self.rr.disconnect()  # flushes: without it the file can lack its last frames until the process exits


def replay(frames, stretches: list[int], model, args, rrd) -> dict:
    """The planner on every recorded image of the given stretches, as the authors' eval stepped through them."""
    view = Replay(rrd, args.rerun)
    plan = Planner(model, replace(args.planner, seed=args.seed))
    h = model.config.horizon
    planned, recorded = [], []
    for k, s in enumerate(stretches):
        idx = np.flatnonzero(frames.stretch == s)
        plan.reset()  # a fresh stretch: no warm start, as after a disengagement
        for t in idx:
            turn = plan(SimpleNamespace(image=frames.image[t]))
            paths, probs = plan.candidate_paths(args.candidates)
            ahead = frames.turn[t:min(t + h, idx[-1] + 1)]  # the recorded turns, up to the stretch's end
            with torch.no_grad():
                rec_prob = torch.sigmoid(model(torch.from_numpy(frames.image[t:t + 1]),
                                               torch.from_numpy(ahead[None].astype(np.float32)))).numpy()[0]
            view.frame(int(t), k, frames.image[t], float(frames.turn[t]), turn, paths, probs, paths_of(ahead[None])[0],
                       rec_prob, bool(frames.disengaged[t]))
            planned.append(turn)
            recorded.append(float(frames.turn[t]))
    view.close()
    planned, recorded = np.array(planned), np.array(recorded)
    return {"replayed_frames": int(len(planned)),
            "turn_mean_abs_difference": float(np.abs(planned - recorded).mean()) if len(planned) else None,
            "turn_correlation": float(np.corrcoef(planned, recorded)[0, 1]) if len(planned) > 2 else None}


def shown(x) -> str:
    """A score for the table: '-' where there is none (a rollout without a disengagement ranks nothing)."""
    return "-" if x is None or not np.isfinite(x) else f"{x:.3f}"


def nan_to_none(x):
    """JSON has no nan: null where a score is undefined."""
    if isinstance(x, dict):
        return {k: nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [nan_to_none(v) for v in x]
    return None if isinstance(x, float) and not np.isfinite(x) else x


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    try:
        model, meta = M.load(args.checkpoint, "land")
        frames = load(args.data)
        mask, pad_mask, what = scored_mask(frames, args.data, meta.get("train_config", {}))
        windows = Windows.of(frames, model.config.horizon, mask)
        if not len(windows.starts):
            raise ValueError(f"no window of {model.config.horizon} frames to score in {', '.join(args.data)}")
        probs, labels = window_scores(model, frames, windows, frames.turn[pad_mask])
        rows = per_rollout(frames, windows, probs, labels)
        summary = {"checkpoint": args.checkpoint, "data": args.data, "scored": what, "windows": int(len(probs)),
                   "auroc": auroc(probs, labels), "rollouts": rows}
        rrd = None if args.rerun else (args.rrd or str(out / "offline_eval.rrd"))
        out.mkdir(parents=True, exist_ok=True)
        if args.replay:
            summary.update(replay(frames, [r["stretch"] for r in rows[:args.replay]], model, args, rrd))
    except (DatasetError, M.CheckpointError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    (out / "offline_eval.json").write_text(json.dumps(nan_to_none(summary), indent=1))
    print(f"scored {what}: {len(rows)} rollouts, {summary['windows']} windows, AUROC {shown(summary['auroc'])}")
    print("| rollout | episode | frames | disengaged | windows | AUROC |\n|---:|---:|---:|---|---:|---:|")
    for r in rows:
        print(f"| {r['rollout']} | {r['episode']} | {r['frames']} | {'yes' if r['disengaged'] else 'no'} | "
              f"{r['windows']} | {shown(r['auroc'])} |")
    if args.replay:
        print(f"replayed {summary['replayed_frames']} frames through the planner: planned vs recorded heading change, "
              f"mean |difference| {shown(summary['turn_mean_abs_difference'])} rad, correlation "
              f"{shown(summary['turn_correlation'])}; {rrd or 'the rerun viewer'}")
    print(f"wrote {out / 'offline_eval.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
