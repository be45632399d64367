"""How well each finetuning fits the run it was finetuned on: on every window of each seed's recorded
validation drive (scenes 302000 on), the eq. 1 loss and AUROC, and for the windows that end in a
disengagement the mean P(disengaged) at the disengagement step and the share of them above 0.5; for
the model before finetuning and after each finetuning given (run.sh / wise.sh TAGs).

    /work/main/.venv/bin/python results/val_table2_10.4km/fit.py TAG ...
"""
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import train  # noqa: E402
from land import model as M  # noqa: E402
from land.data import load  # noqa: E402
from land.windows import Windows  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
print("| seed | model | loss | AUROC | P at a disengagement | share > 0.5 |")
print("|---:|---|---:|---:|---:|---:|")
for seed in range(3):
    frames = load([ROOT / "data" / "val_table2_10.4km" / f"seed{seed}"])
    windows = Windows.of(frames, 4)
    failures = windows.starts[windows.positive]
    models = {"before": f"/work/repro_wt/runs/repro_zen5/land_seed{seed}_next_round/model.safetensors"}
    runs = ROOT / "runs" / "val_table2_10.4km"
    models |= {tag: runs / f"{tag}_seed{seed}" / "model.safetensors" for tag in sys.argv[1:]}
    for tag, path in models.items():
        model, _ = M.load(path)
        fit = train.evaluate(model, frames, windows, frames.turn, "cpu", cap=len(windows.starts))
        idx, actions, labels = windows.build(frames, failures, np.random.default_rng(0), frames.turn)
        with torch.no_grad():
            images, actions, _ = train.batch_tensors(frames, idx, actions, labels, "cpu")
            p = torch.sigmoid(model(images, actions))[:, -1].numpy()  # the disengagement step
        print(f"| {seed} | {tag} | {fit['holdout_loss']:.3f} | {fit['holdout_auroc']:.3f} | {p.mean():.2f} | "
              f"{(p > 0.5).mean():.2f} |")
