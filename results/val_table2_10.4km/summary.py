"""Table II's finetunings on the validation drives (3 stretches x 3 seeds, 10.4 km each): per finetuning,
disengagements before (the recorded drive) and after, the ratio of the totals with a 95% interval
(a bootstrap over the drives, paired), and the failure places gone and new (within 15 m, as
tools/failure_places.py counts them). A finetuning missing on some drive is summed over the drives it has.
With --fresh, the same over the stretches on which nothing was chosen (FRESH) instead.

    /work/main/.venv/bin/python results/val_table2_10.4km/summary.py [--fresh] TAG ...   (e.g. steps1000_share0)
"""
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from land.data import load  # noqa: E402
from land.data.loader import stretches  # noqa: E402
from land.spec import REASON_NAMES  # noqa: E402
from tools.failure_places import gone_and_new, places  # noqa: E402

HERE = Path(__file__).resolve().parents[1]
STRETCHES = {302000: "", 310000: "_scenes310000", 320000: "_scenes320000"}  # the candidates were chosen on these
FRESH = {first: f"_scenes{first}" for first in (330000, 340000, 350000)}  # nothing was chosen on these


def recorded(path) -> list[dict]:
    """The trajectories of a recorded drive (a dataset), as evaluate.py's results.json lists them."""
    return [{"metres": m, "disengaged": d, "reason": REASON_NAMES[r]} for m, d, r in
            stretches(load([path], images=False))]


def recorded_drive(suffix: str, seed: int) -> list[dict]:
    return recorded(HERE.parent / "data" / f"val_table2_10.4km{suffix}" / f"seed{seed}")


def driven(path) -> list[dict]:
    """The trajectories of evaluate.py's drive in the folder path."""
    return json.loads((path / "results.json").read_text())[0]["trajectories_list"]


def ratio_interval(before, after, draws: int = 4000) -> tuple[float, float]:
    """95% interval of sum(before) / sum(after), a bootstrap over the drives (paired)."""
    pick = np.random.default_rng(0).integers(0, len(before), (draws, len(before)))
    ratios = np.asarray(before)[pick].sum(1) / np.maximum(np.asarray(after)[pick].sum(1), 1)
    return tuple(np.percentile(ratios, [2.5, 97.5]))


def main(tags: list[str], stretches: dict = STRETCHES) -> None:
    print("| finetuning | drives | before | after | before / after (95%) | places gone | new |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for tag in tags:
        rows = []  # before, after, gone, new per drive
        for suffix in stretches.values():
            for seed in range(3):
                path = HERE / f"val_table2_10.4km{suffix}" / f"{tag}_seed{seed}" / "results.json"
                if not path.exists():
                    continue
                a, b = places(recorded_drive(suffix, seed)), places(driven(path.parent))
                rows.append((len(a), len(b), *gone_and_new(a, b, 15)))
        if not rows:
            continue
        r = np.array(rows)
        lo, hi = ratio_interval(r[:, 0], r[:, 1])
        before, after, gone, new = r.sum(0)
        print(f"| {tag} | {len(r)} | {before} | {after} | {before / after:.2f}x ({lo:.2f}-{hi:.2f}) | {gone} | {new} |")


if __name__ == "__main__":
    fresh = "--fresh" in sys.argv
    main([tag for tag in sys.argv[1:] if tag != "--fresh"], FRESH if fresh else STRETCHES)
