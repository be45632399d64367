"""evaluate.py's statistics, on constructed trajectories and on recordings; a short closed loop."""

import json

import numpy as np
import pytest

import evaluate
import plan
from land.metrics import auroc, bootstrap_average, distance_stats, interval, survival_curve
from land.spec import REASON_COLLISION, REASON_NONE, REASON_STREET

from .conftest import ROOT


def test_distance_statistics_on_constructed_trajectories():
    metres = [10.0, 30.0, 60.0, 100.0, 5.0]
    disengaged = [True, True, True, False, True]  # the last-but-one was cut short by the end of the drive
    reasons = [REASON_STREET, REASON_COLLISION, REASON_STREET, REASON_NONE, REASON_COLLISION]
    s = distance_stats(metres, disengaged, reasons)
    assert s["distance_m"] == 205 and s["disengagements"] == 4 and s["trajectories"] == 5
    assert s["average_m"] == pytest.approx(205 / 4)
    assert s["median_m"] == 30 and s["longest_m"] == 100
    assert s["fraction_over_50m"] == pytest.approx(2 / 5)
    assert s["reasons"] == {"collision": 2, "street": 2}
    x, frac = survival_curve(metres)
    assert x.tolist() == [0, 5, 10, 30, 60, 100] and frac.tolist() == pytest.approx([1, 0.8, 0.6, 0.4, 0.2, 0])
    assert distance_stats([40.0], [False], [REASON_NONE])["average_m"] is None  # no disengagement at all


def test_the_bootstrap_interval_covers_the_seeds_spread_and_pairs_seeds():
    rng = np.random.default_rng(0)

    def seed_run(mean):  # exponential trajectories, each ending in a disengagement
        return [{"metres": float(m), "disengaged": True} for m in rng.exponential(mean, 400)]

    alike, apart = [seed_run(50) for _ in range(3)], [seed_run(m) for m in (20, 50, 80)]
    r_alike, r_apart = bootstrap_average(alike), bootstrap_average(apart)
    lo, hi = interval(r_alike)
    assert lo < np.mean([sum(t["metres"] for t in run) / len(run) for run in alike]) < hi
    assert 40 < lo < 50 < hi < 60  # 1200 trajectories of mean 50: a few metres either side
    lo_apart, hi_apart = interval(r_apart)
    assert hi_apart - lo_apart > 3 * (hi - lo)  # seeds that disagree widen it: the seeds are resampled
    # The same seed draws the same seeds in each replicate (Table II's before and after are paired):
    # seeds whose every trajectory is k + 1 m, against the same seeds at twice that, give exactly 2.
    before = [[{"metres": k + 1.0, "disengaged": True}] * 5 for k in range(3)]
    after = [[{"metres": 2 * (k + 1.0), "disengaged": True}] * 7 for k in range(3)]
    assert np.allclose(bootstrap_average(after, seed=3) / bootstrap_average(before, seed=3), 2.0)
    assert not np.allclose(bootstrap_average(after, seed=4) / bootstrap_average(before, seed=3), 2.0)
    no_disengagement = [[{"metres": 30.0, "disengaged": False}]] * 2
    assert np.all(bootstrap_average(no_disengagement, reps=10) == 30.0)  # counted as one: a lower bound


def test_a_drive_without_disengagement_is_one_trajectory_longer_than_a_scene(tmp_path):
    out = tmp_path / "eval"
    assert evaluate.main(["--sim", "--policy", "scripted", "straight", "--km", "0.15", "--scene-length", "50",
                          "--out", str(out)]) == 0
    scripted, straight = json.loads((out / "results.json").read_text())
    [t] = scripted["trajectories_list"]  # through two scene changes, cut only by the km budget
    assert t["metres"] == pytest.approx(150.0) and not t["disengaged"]  # 150 m: three 50 m scenes
    assert t["last_scene"] - t["scene"] == 2 and scripted["longest_m"] == pytest.approx(150.0)
    assert straight["distance_m"] == pytest.approx(150.0)  # the budget still ends the drive where it did
    assert sum(not t["disengaged"] for t in straight["trajectories_list"]) <= 1  # only the drive's end cuts one


def test_the_calibration_table_is_reproduced(tmp_path):
    """README's calibration (results/calibration, written before trajectories carried on across scene
    changes): the same disengagements, reasons and averages; its trajectories joined at scene changes."""
    recorded = json.loads((ROOT / "results" / "calibration" / "results.json").read_text())
    out = tmp_path / "calibration"
    assert evaluate.main(["--sim", "--policy", "straight", "random", "scripted", "--km", "2.3", "--out", str(out)]) == 0
    for old, new in zip(recorded, json.loads((out / "results.json").read_text()), strict=True):
        for key in ("policy", "distance_m", "disengagements", "average_m", "reasons"):
            assert new[key] == old[key], (old["policy"], key)
        joined = []  # a stretch cut without a disengagement was cut by a scene change, but for the last
        for t in old["trajectories_list"]:
            if joined and not joined[-1][1]:
                joined[-1] = (joined[-1][0] + t["metres"], t["disengaged"], t["reason"])
            else:
                joined.append((t["metres"], t["disengaged"], t["reason"]))
        assert [(t["metres"], t["disengaged"], t["reason"]) for t in new["trajectories_list"]] == joined


def test_fig7_reads_from_zero_names_its_axes_and_its_legend_statistic(tmp_path):
    import reproduce

    def run(*trajectories):
        return evaluate.summarise("x", [{"metres": m, "disengaged": d, "reason": REASON_STREET if d else REASON_NONE}
                                        for m, d in trajectories])

    one = evaluate.summarise("straight", run((10.0, True), (30.0, True), (80.0, False))["trajectories_list"])
    fig = evaluate.plot_fig7([one], tmp_path / "one.png", "one run")
    [ax] = fig.axes
    assert ax.get_xscale() == "linear" and ax.get_xlim()[0] == 0 and ax.get_xlim()[1] >= 80
    assert ax.get_ylabel() == "fraction of trajectories longer than x" and ax.get_ylim() == (0, 1.02)
    assert "50 m" in [t.get_text() for t in ax.texts]
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["straight: 60.0 m per disengagement"]
    assert (tmp_path / "one.png").stat().st_size > 10_000

    seeds = [run((100.0, True)), run((25.0, True), (25.0, True))]  # 100 and 25 m: mean 62.5, pooled 150 / 3
    results = {"table1": {m: seeds for m in ("land", "bc", "kendall")},
               "straight": run((12.0, True), (1.0, False))}
    fig = reproduce.fig7(results, reproduce.TINY, tmp_path / "fig7.png")
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[0] == "LaND (ours): 62.5 m per disengagement, mean of 2 seeds (50.0 m pooled)"
    assert legend[3] == "Straight ahead: 13.0 m per disengagement (one run: nothing to train)"
    assert "pooled over seeds" in fig.axes[0].get_title()


def test_auroc_matches_its_definition():
    rng = np.random.default_rng(0)
    scores, labels = rng.random(300), rng.random(300) < 0.3
    pairs = [(s1 > s0) + 0.5 * (s1 == s0) for s1 in scores[labels] for s0 in scores[~labels]]
    assert auroc(scores, labels) == pytest.approx(np.mean(pairs))
    assert auroc([0.1, 0.2, 0.9, 0.8], [0, 0, 1, 1]) == 1.0
    assert auroc([0.5, 0.5], [0, 1]) == 0.5


def test_statistics_from_a_recorded_dataset(small_dataset, tmp_path):
    assert evaluate.main(["--dataset", str(small_dataset), "--out", str(tmp_path)]) == 0
    [r] = json.loads((tmp_path / "results.json").read_text())
    assert r["distance_m"] == pytest.approx(600.0)  # 0.6 km recorded, 0.5 m a frame
    assert r["disengagements"] == sum(t["disengaged"] for t in r["trajectories_list"]) > 50
    assert "| random |" in (tmp_path / "table.md").read_text()
    assert (tmp_path / "fig7.png").stat().st_size > 10_000


def test_a_short_closed_loop_run_works(small_checkpoint, tmp_path, capsys):
    out = tmp_path / "eval"
    assert evaluate.main(["--sim", "--policy", "straight", f"land={small_checkpoint}", "--km", "0.05",
                          "--num-samples", "256", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert [r["policy"].split()[0] for r in results] == ["straight", "land"]
    assert all(r["distance_m"] == pytest.approx(50.0) for r in results)
    assert plan.main(["--sim", "--checkpoint", str(small_checkpoint), "--km", "0.03", "--num-samples", "256",
                      "--out", str(tmp_path / "planned"), "--rrd", str(tmp_path / "plan.rrd")]) == 0
    assert "control rate" in capsys.readouterr().out
    assert (tmp_path / "plan.rrd").stat().st_size > 1000
    from land.data import load

    assert len(load([tmp_path / "planned"], images=False)) == 60


def test_existing_results_are_replaced_only_with_overwrite(small_dataset, tmp_path, capsys):
    argv = ["--dataset", str(small_dataset), "--out", str(tmp_path)]
    assert evaluate.main(argv) == 0
    (tmp_path / "results.json").write_text("[]")  # recorded results a second run must not lose
    capsys.readouterr()
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "pass --overwrite" in err and "\n" not in err
    assert (tmp_path / "results.json").read_text() == "[]"
    assert evaluate.main(argv + ["--overwrite"]) == 0
    assert json.loads((tmp_path / "results.json").read_text())[0]["disengagements"] > 50


PLANNER_FLAGS = [("--num-samples", "0"), ("--sigma", "-1"), ("--sigma", "nan"), ("--beta", "1.5"),
                 ("--beta", "nan"), ("--gamma", "-50"), ("--gamma", "inf"), ("--alpha", "-1"), ("--goal", "nan"),
                 ("--seed", "-1")]


@pytest.mark.parametrize("script, flag, value", [
    *[("evaluate", f, v) for f, v in [("--km", "nan"), ("--km", "0"), ("--km", "-1"), ("--km", "inf"),
                                      *PLANNER_FLAGS]],
    *[("plan", f, v) for f, v in [("--km", "nan"), ("--km", "0"), ("--km", "-0.5"), ("--km", "inf"),
                                  ("--speed", "0"), ("--speed", "nan"), ("--speed", "5"), *PLANNER_FLAGS]]])
def test_bad_numbers_are_refused_in_one_line(script, flag, value, tmp_path, capsys):
    argv = {"evaluate": ["--sim", "--out", str(tmp_path / "out")],
            "plan": ["--sim", "--checkpoint", str(tmp_path / "model.safetensors")]}[script]
    with pytest.raises(SystemExit) as e:
        {"evaluate": evaluate.main, "plan": plan.main}[script]([*argv, f"{flag}={value}"])  # = takes "-1"
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert f"error: {flag} must be" in err and "\n" not in err
    assert not (tmp_path / "out").exists()
