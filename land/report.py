"""Table I and Fig. 7 from trajectories (stretches of engaged autonomy), for evaluate.py, reproduce.py
and the studies: a run's summary, its markdown row, its legend entry and the survival plot."""

from pathlib import Path

from .data import load, stretches
from .metrics import distance_stats, survival_curve


def summarise(name: str, trajectories: list[dict], checkpoint=None) -> dict:
    stats = distance_stats([t["metres"] for t in trajectories], [t["disengaged"] for t in trajectories],
                           [t["reason"] for t in trajectories])
    return {"policy": name, "checkpoint": checkpoint, **stats, "trajectories_list": trajectories}


def from_datasets(paths: list[str]) -> list[dict]:
    """Statistics of recorded datasets. Their episodes end at sim scene changes (land/drive.py) and
    nothing in the schema links the next one across it, so from a sim recording a trajectory is cut at
    every scene change: the average is the same as the drive's, the median, longest and > 50 m not."""
    results = []
    for path in paths:
        frames = load([path], images=False)
        trajectories = [{"metres": m, "disengaged": d, "reason": r} for m, d, r in stretches(frames)]
        results.append(summarise(Path(path).name, trajectories))
    return results


def markdown_table(results: list[dict]) -> str:
    rows = ["| Method | Avg. distance until disengagement (m) | Median (m) | Longest (m) | > 50 m | "
            "Disengagements | Reasons |", "|---|---:|---:|---:|---:|---:|---|"]
    for r in results:
        reasons = ", ".join(f"{k} {v}" for k, v in r["reasons"].items())
        rows.append(f"| {r['policy']} | {average(r)} | {r['median_m']:.1f} | {r['longest_m']:.1f} | "
                    f"{100 * r['fraction_over_50m']:.0f}% | {r['disengagements']} | {reasons} |")
    return "\n".join(rows) + "\n"


def most_in_one_scene(r: dict) -> str:
    """"51/98 (100000)": the most disengagements a run had in one sim scene (where each ended), of all of
    them. The monitor puts the robot back near its failure, so one scene a model cannot read can decide
    its average. "-" where nothing disengaged or the trajectories name no scene (a recording's)."""
    scenes = [t["last_scene"] for t in r["trajectories_list"] if t["disengaged"] and "last_scene" in t]
    if not scenes:
        return "-"
    worst = max(set(scenes), key=lambda s: (scenes.count(s), -s))
    return f"{scenes.count(worst)}/{r['disengagements']} ({worst})"


def average(r: dict) -> str:
    return f"{r['average_m']:.1f}" if r["average_m"] is not None else f"> {r['distance_m']:.0f} (none)"


def legend_label(r: dict) -> str:
    """One run's Fig. 7 legend entry: the statistic of Table I, named."""
    if r["average_m"] is None:
        return f"{r['policy']}: no disengagement in {r['distance_m']:.0f} m"
    return f"{r['policy']}: {r['average_m']:.1f} m per disengagement"


def plot_fig7(results: list[dict], path: Path, title: str, labels: list[str] | None = None):
    """Fig. 7: for each x, the fraction of trajectories longer than x. A linear x axis from 0, so the
    50 m line and the longest trajectory read off directly. labels: the legend entries
    (default legend_label(r), which is right for one run; pooled curves need their own). Returns the
    (closed) figure, for a reader of its axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    longest = max([r["longest_m"] for r in results] + [55.0])  # room for the 50 m line's label
    for r, label in zip(results, labels or [legend_label(r) for r in results]):
        x, frac = survival_curve([t["metres"] for t in r["trajectories_list"]])
        ax.step(x, frac, where="post", label=label)
    ax.axvline(50, color="grey", lw=0.8, ls=":")
    ax.annotate("50 m", (50, 1.0), xytext=(3, -3), textcoords="offset points", va="top", color="grey", fontsize=8)
    ax.set(xlabel="x: distance travelled (m)", ylabel="fraction of trajectories longer than x",
           xlim=(0, 1.05 * longest), ylim=(0, 1.02), title=title)
    fig.legend(loc="outside lower center", fontsize=8)  # below the axes: never over a curve
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return fig
