"""Table II's two finetunings over every drive of 10.4 km they both have: the test drives of the Zen 5 run
(scenes 200000 on; before: the recorded drive of repro_zen5_graph, the same in repro_zen5_wise) and the
validation drives (summary.py's three stretches and scenes 330000, 340000 and 350000 on, 3 seeds each).
Per finetuning the disengagements before and after, their ratio with a 95% interval (a bootstrap over the
drives, paired), and the default's disengagements against the paper's finetuning's: over every drive, and
over the drives nothing was chosen on (the candidates were chosen on summary.py's nine).

    /work/main/.venv/bin/python results/val_table2_10.4km/pooled.py
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tools.failure_places import places  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from summary import FRESH, HERE, STRETCHES, driven, ratio_interval, recorded, recorded_drive  # noqa: E402

VALIDATION = {**STRETCHES, **FRESH}
TEST_RECORDED = Path("/work/repro_wt/data/repro_zen5_graph")  # the run's data (outside this repository)
FINETUNINGS = {  # name: (the validation drives' tag, the test run)
    "the default (half from the run, lr 3e-5, WiSE 0.7)": ("wise0.7_steps1000_share0.5_lr3e-5", "repro_zen5_wise"),
    "the paper's (every window alike, lr 1e-4)": ("steps1000_share0", "repro_zen5_graph")}


def counts(tag: str, test_run: str) -> dict:
    """{drive: (disengagements before, after)} for every drive the finetuning has."""
    out = {}
    for seed in range(3):
        before = recorded(TEST_RECORDED / f"table2_seed{seed}")
        out[f"test, seed {seed}"] = (len(places(before)), len(places(driven(HERE / test_run / f"table2_seed{seed}"))))
    for suffix in VALIDATION.values():
        for seed in range(3):
            folder = HERE / f"val_table2_10.4km{suffix}" / f"{tag}_seed{seed}"
            if (folder / "results.json").exists():
                out[f"validation{suffix or '_scenes302000'}, seed {seed}"] = (
                    len(places(recorded_drive(suffix, seed))), len(places(driven(folder))))
    return out


def report(runs: dict, drives: list[str], title: str) -> None:
    """Both finetunings' table over these drives, and the paper's disengagements after against the default's."""
    tests = sum(d.startswith("test") for d in drives)
    print(f"{title}: {len(drives)} drives of 10.4 km ({tests} of them the test's)\n")
    print("| finetuning | before | after | before / after (95%) |")
    print("|---|---:|---:|---:|")
    for name, c in runs.items():
        before, after = np.array([c[d][0] for d in drives]), np.array([c[d][1] for d in drives])
        lo, hi = ratio_interval(before, after)
        print(f"| {name} | {before.sum()} | {after.sum()} | {before.sum() / after.sum():.2f}x ({lo:.2f}-{hi:.2f}) |")
    default, paper = ([c[d][1] for d in drives] for c in runs.values())
    lo, hi = ratio_interval(paper, default)
    print(f"\nthe paper's finetuning's disengagements after / the default's: {sum(paper) / sum(default):.2f}x "
          f"({lo:.2f}-{hi:.2f}); the default fewer on {sum(p > d for p, d in zip(paper, default))} of {len(drives)}\n")


runs = {name: counts(*where) for name, where in FINETUNINGS.items()}
shared = sorted(set.intersection(*(set(c) for c in runs.values())))
report(runs, shared, "every drive")
unchosen = [d for d in shared if d.startswith("test") or any(f"{suffix}," in d for suffix in FRESH.values())]
report(runs, unchosen, "the drives nothing was chosen on (the test's and the fresh stretches')")
