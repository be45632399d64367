"""Table II's failure places on the validation drives by what the monitor saw (collision, driveway, ...):
of the recorded drives' failures, those a finetuning fixed (none after within 15 m) and those it kept,
and of its failures after, the new ones; summed over the drives each TAG has.

    /work/main/.venv/bin/python results/val_table2_10.4km/reasons.py TAG ...
"""
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land.spec import REASON_NAMES  # noqa: E402
from tools.failure_places import places  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from summary import HERE, STRETCHES, driven, recorded_drive  # noqa: E402

print("| finetuning | fixed | kept | new |")
print("|---|---|---|---|")
for tag in sys.argv[1:]:
    fixed, kept, new = Counter(), Counter(), Counter()
    for suffix in STRETCHES.values():
        for seed in range(3):
            path = HERE / f"val_table2_10.4km{suffix}" / f"{tag}_seed{seed}" / "results.json"
            if not path.exists():
                continue
            before, after = recorded_drive(suffix, seed), driven(path.parent)
            near = np.abs(places(before)[:, None] - places(after)[None, :]) <= 15
            for i, t in enumerate(t for t in before if t["disengaged"]):
                (kept if near[i].any() else fixed)[t["reason"]] += 1
            for j, t in enumerate(t for t in after if t["disengaged"]):
                new[REASON_NAMES[t["reason"]]] += not near[:, j].any()  # results.json keeps the number
    show = lambda c: ", ".join(f"{k} {v}" for k, v in c.most_common() if v)  # noqa: E731
    print(f"| {tag} | {show(fixed)} | {show(kept)} | {show(new)} |")
