"""Why a finetuned model fails again at a place it was finetuned on: its second drive of scenes 302000 on
recorded (collect.py, the same drive as evaluate.py's), and at each of its failures, 2 m (H = 4 steps)
before the disengagement, what the model that drove predicted: P(disengaged at the failure) for the
heading changes it took, and the least P over 8192 uniformly random heading-change sequences from there
(low: an escape it did not see or take; high: it saw every way as failing). Failures are at a kept
place (a failure of the recorded first drive within 15 m) or new; beside them the same for the first
drive's failures, which that model was finetuned on.

    /work/main/.venv/bin/python results/val_table2_10.4km/redrive.py TAG   (data/val_table2_10.4km_redrive/TAG_seedK)
"""
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land import model as M  # noqa: E402
from land.data import load  # noqa: E402
from land.data.loader import stretches  # noqa: E402
from land.spec import TURN_LIMIT  # noqa: E402
from tools.failure_places import places  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
H = 4
tag = sys.argv[1]
KEPT, NEW, FIRST = "the second drive's, at a kept place", "the second drive's, new", "the first drive's (finetuned on)"
rows = {KEPT: [], NEW: [], FIRST: []}  # (P of the actions taken, least P)
generator = torch.Generator().manual_seed(0)


def predicted_ahead(frames, model) -> list[tuple[float, float]]:
    """(P for the heading changes taken, least P over random ones) H steps before each failure."""
    out = []
    ends = frames.stretch_bounds()[1:] - 1  # each stretch's last frame: the disengagement, where it ended in one
    for end in ends[frames.disengaged[ends]]:
        start = end - (H - 1)  # the window whose last step is the disengagement
        if frames.stretch[start] != frames.stretch[end]:
            out.append((np.nan, np.nan))  # a stretch shorter than the horizon
            continue
        image = torch.from_numpy(frames.image[start:start + 1])
        taken = torch.from_numpy(frames.turn[start:start + H].astype(np.float32))[None]
        explore = TURN_LIMIT * (2 * torch.rand(8192, H, generator=generator) - 1)
        with torch.no_grad():
            h0, c0 = model.initial_state(image)
            out.append((float(torch.sigmoid(model.rollout(h0, c0, taken))[0, -1]),
                        float(torch.sigmoid(model.rollout(h0, c0, explore))[:, -1].min())))
    return out


def failure_places(frames) -> np.ndarray:
    return places([{"metres": m, "disengaged": d} for m, d, _ in stretches(frames)])


for seed in range(3):
    path = ROOT / "data" / "val_table2_10.4km_redrive" / f"{tag}_seed{seed}"
    if not path.exists():
        continue
    model, _ = M.load(ROOT / "runs" / "val_table2_10.4km" / f"{tag}_seed{seed}" / "model.safetensors")
    first_frames = load([ROOT / "data" / "val_table2_10.4km" / f"seed{seed}"])
    first = failure_places(first_frames)
    rows[FIRST] += predicted_ahead(first_frames, model)
    frames = load([path])
    for place, p in zip(failure_places(frames), predicted_ahead(frames, model)):
        rows[KEPT if np.abs(first - place).min() <= 15 else NEW].append(p)
print(f"{tag}: the model that drove, 2 m before each of its failures")
print("| failures | n | P, the heading changes taken | share > 0.5 | least P, 8192 random ones | share > 0.5 |")
print("|---|---:|---:|---:|---:|---:|")
for kind, r in rows.items():
    r = np.array(r).reshape(-1, 2)
    r = r[~np.isnan(r[:, 0])]
    print(f"| {kind} | {len(r)} | {r[:, 0].mean():.2f} | {(r[:, 0] > 0.5).mean():.2f} | {r[:, 1].mean():.2f} | "
          f"{(r[:, 1] > 0.5).mean():.2f} |")
