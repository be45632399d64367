"""Table II's finetunings on the validation drives (3 stretches x 3 seeds, 10.4 km each): per finetuning,
disengagements before (the recorded drive) and after, the ratio of the totals with a 95% interval
(a bootstrap over the drives, paired), and the failure places gone and new (within 15 m, as
tools/failure_places.py counts them). A finetuning missing on some drive is summed over the drives it has.

    /work/main/.venv/bin/python results/val_table2_10.4km/summary.py TAG ...   (e.g. steps1000_share0 retest_noise1)
"""
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land.data import load  # noqa: E402
from land.data.loader import stretches  # noqa: E402
from tools.failure_places import gone_and_new, places  # noqa: E402

HERE = Path(__file__).resolve().parents[1]
STRETCHES = {302000: "", 310000: "_scenes310000", 320000: "_scenes320000"}


def recorded(suffix: str, seed: int) -> list[dict]:
    return [{"metres": m, "disengaged": d} for m, d, *_ in
            stretches(load([HERE.parent / "data" / f"val_table2_10.4km{suffix}" / f"seed{seed}"], images=False))]


print("| finetuning | drives | before | after | before / after (95%) | places gone | new |")
print("|---|---:|---:|---:|---:|---:|---:|")
for tag in sys.argv[1:]:
    rows = []  # before, after, gone, new per drive
    for suffix in STRETCHES.values():
        for seed in range(3):
            path = HERE / f"val_table2_10.4km{suffix}" / f"{tag}_seed{seed}" / "results.json"
            if not path.exists():
                continue
            a = places(recorded(suffix, seed))
            b = places(json.loads(path.read_text())[0]["trajectories_list"])
            rows.append((len(a), len(b), *gone_and_new(a, b, 15)))
    if not rows:
        continue
    r = np.array(rows)
    draws = np.random.default_rng(0).integers(0, len(r), (4000, len(r)))
    ratios = r[draws, 0].sum(1) / np.maximum(r[draws, 1].sum(1), 1)
    lo, hi = np.percentile(ratios, [2.5, 97.5])
    before, after, gone, new = r.sum(0)
    print(f"| {tag} | {len(r)} | {before} | {after} | {before / after:.2f}x ({lo:.2f}-{hi:.2f}) | {gone} | {new} |")
