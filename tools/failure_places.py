"""Where Table II's failures are, before and after finetuning: does finetuning fix the places it
recorded a failure at, and how many of its failures after are new?

    python tools/failure_places.py --run results/repro_zen5_graph [--within 15]

A failure's place is the engaged metres driven before it, summed along the drive (Table II drives the
same sidewalk twice; the person puts the robot back 0-12 m past a failure, so places drift by a few
metres). A failure before and one after within --within metres count as the same place.
"""

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from land import config, flags
from land.config import option


@dataclass
class PlacesConfig:
    run: str = option("", "a reproduce.py results directory (its results.json)", metavar="RESULTS_DIR",
                      required=True)
    within: float = option(15.0, "metres within which a failure before and one after are the same place",
                           rule=flags.NON_NEGATIVE)


def places(trajectories: list[dict]) -> np.ndarray:
    along = np.cumsum([t["metres"] for t in trajectories])
    return along[[t["disengaged"] for t in trajectories]]


def gone_and_new(before: np.ndarray, after: np.ndarray, within: float) -> tuple[int, int]:
    """(failures before with none after within `within` m, failures after with none before within it)."""
    near = np.abs(before[:, None] - after[None, :]) <= within
    return int((~near.any(1)).sum()), int((~near.any(0)).sum())


def main(argv=None) -> int:
    args = config.parse(PlacesConfig, argv, __doc__)
    try:
        table2 = json.loads((Path(args.run) / "results.json").read_text())["table2"]
    except (OSError, ValueError, KeyError) as e:
        return flags.fail(f"{args.run} holds no finished reproduce.py run ({e})")
    print(f"| seed | failures before | gone after | failures after | new (none before within {args.within:g} m) |")
    print("|---|---:|---:|---:|---:|")
    totals = np.zeros(4, int)
    for seed, run in enumerate(table2):
        before, after = places(run["before"]["trajectories_list"]), places(run["after"]["trajectories_list"])
        gone, new = gone_and_new(before, after, args.within)
        row = np.array([len(before), gone, len(after), new])
        totals += row
        print(f"| {seed} | " + " | ".join(map(str, row)) + " |")
    print("| all | " + " | ".join(map(str, totals)) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
