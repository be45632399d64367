"""The monitor as a person (sim2d/monitor.py): each habit on hand-built sidewalks, the exact monitor
step for step the same world, and collect.py recording the monitor's decisions as the labels."""

import numpy as np
import pytest

import collect
from land.data import load
from land.policies import Random
from land.spec import REASON_COLLISION, REASON_HUMAN, REASON_LAWN, REASON_NONE
from sim2d import SidewalkEnv
from sim2d import scene as S
from sim2d.monitor import NOTICED_AFTER_M, MonitorConfig, MonitoredEnv

GRAZE_N = S.ROBOT_WIDTH / 2 + 0.125 - 0.05  # a 0.25 m wide box overlapping the robot's side by 5 cm


def drive(env, turns, scene=None, seed=100_000):
    """[(step, disengaged, reason, true reason)] of a drive: a scene (or seed) and the turns (a list,
    or a function of the env)."""
    env.reset(seed=seed, options={"scene": scene} if scene is not None else None)
    out = []
    for k, turn in enumerate(turns if isinstance(turns, list) else [None] * 180):
        _, _, _, _, info = env.step([turn if turn is not None else turns(env)])
        out.append((k, info["disengaged"], info["reason"], info.get("true_reason", info["reason"])))
    return out


def first_disengagement(log):
    return next(((k, reason) for k, d, reason, _ in log if d), None)


def obstacle_scene(n=0.0, width=0.5):
    return S.straight(40.0, obstacles=[S.box("bin", 10.0, n, 0.5, width)])


def test_the_exact_monitor_is_the_same_world_step_for_step():
    plain, monitored = SidewalkEnv(), MonitoredEnv(MonitorConfig(seed=7))
    for env in (plain, monitored):
        env.reset(seed=100_000)
    policy = Random(3)
    for _ in range(400):
        turn = policy(None)
        a, b = plain.step([turn]), monitored.step([turn])
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]  # image, reward, terminated, truncated
        assert a[4]["disengaged"] == b[4]["disengaged"] and a[4]["reason"] == b[4]["reason"]
        assert np.array_equal(a[4]["pose"], b[4]["pose"])
    assert MonitorConfig().exact and MonitorConfig().name() == "exact"


def test_a_reaction_delay_disengages_that_many_metres_later():
    exact = first_disengagement(drive(MonitoredEnv(), [0.0] * 40, obstacle_scene()))
    late = first_disengagement(drive(MonitoredEnv(MonitorConfig(delay=1.0)), [0.0] * 40, obstacle_scene()))
    assert exact[1] == late[1] == REASON_COLLISION
    assert (late[0] - exact[0]) * 0.5 == pytest.approx(1.0)  # a step is 0.5 m


def test_a_cautious_monitor_disengages_before_the_failure_and_a_lenient_one_lets_a_graze_pass():
    head_on = obstacle_scene()
    exact = first_disengagement(drive(MonitoredEnv(), [0.0] * 40, head_on))
    cautious = first_disengagement(drive(MonitoredEnv(MonitorConfig(margin=0.5)), [0.0] * 40, head_on))
    assert cautious[1] == REASON_COLLISION and cautious[0] < exact[0]
    graze = obstacle_scene(n=GRAZE_N, width=0.25)
    assert first_disengagement(drive(MonitoredEnv(), [0.0] * 40, graze))[1] == REASON_COLLISION
    lenient = drive(MonitoredEnv(MonitorConfig(margin=-0.1)), [0.0] * 40, graze)
    assert first_disengagement(lenient) is None  # only 5 cm into the box: not enough for this person ...
    assert any(truth == REASON_COLLISION for *_, truth in lenient)  # ... though the robot did touch it


def test_a_missed_failure_goes_unlabelled_unless_it_lasts():
    never = MonitorConfig(miss=0.999999)
    graze = drive(MonitoredEnv(never), [0.0] * 40, obstacle_scene(n=GRAZE_N, width=0.25))
    assert first_disengagement(graze) is None and any(truth == REASON_COLLISION for *_, truth in graze)
    onto_the_lawn = [0.15] * 6 + [0.0] * 30  # leaves the 2 m sidewalk to the left and stays on the lawn
    exact = drive(MonitoredEnv(), onto_the_lawn, S.straight(40.0))
    missed = drive(MonitoredEnv(never), onto_the_lawn, S.straight(40.0))
    (k_exact, reason_exact), (k_missed, reason_missed) = first_disengagement(exact), first_disengagement(missed)
    assert reason_exact == reason_missed == REASON_LAWN
    onset = next(k for k, _, _, truth in missed if truth == REASON_LAWN)
    assert onset == k_exact  # the same failure, seen by the truth at once ...
    assert (k_missed - onset) * 0.5 == pytest.approx(NOTICED_AFTER_M, abs=0.5)  # ... noticed once it lasted


def test_false_alarms_disengage_on_a_clear_sidewalk_with_reason_human():
    def centre(env):  # back to the centre of the straight sidewalk along +x after every reset
        x, y, yaw = env.pose
        return float(np.clip(-yaw - 0.5 * y, -0.5, 0.5))

    clear = S.straight(100.0)
    assert first_disengagement(drive(MonitoredEnv(), centre, clear)) is None
    log = drive(MonitoredEnv(MonitorConfig(false_alarms=20.0)), centre, clear)
    alarms = [(reason, truth) for _, d, reason, truth in log if d]
    assert all(reason == REASON_HUMAN and truth == REASON_NONE for reason, truth in alarms)
    assert 5 <= len(alarms) <= 40  # 20 per 100 m over about 90 m of driving: 18 expected


def test_collect_records_the_monitors_decisions_as_labels(tmp_path):
    root = tmp_path / "alarmed"
    assert collect.main(["--sim", "--policy", "straight", "--km", "0.2", "--scene-length", "50", "--seed", "5",
                         "--monitor-false-alarms", "20", "--out", str(root)]) == 0
    frames = load([root], images=False)
    human = frames.reason == REASON_HUMAN
    assert human.sum() > 0 and frames.disengaged[human].all()
    assert (frames.reason[frames.disengaged] != REASON_NONE).all()


@pytest.mark.parametrize("flags", [["--monitor-miss", "1"], ["--monitor-delay", "nan"], ["--monitor-margin", "-1"],
                                   ["--monitor-false-alarms", "-2"]])
def test_bad_monitor_settings_are_refused_before_anything_is_written(tmp_path, flags, capsys):
    with pytest.raises(SystemExit) as e:
        collect.main(["--sim", "--km", "0.1", "--out", str(tmp_path / "x"), *flags])
    assert e.value.code == 2 and not (tmp_path / "x").exists()
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_robots_person_is_the_monitor(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        collect.main(["--robot", "/dev/null", "--out", str(tmp_path / "x"), "--monitor-delay", "1"])
    assert e.value.code == 2 and "person is the monitor" in capsys.readouterr().err


def test_the_study_runs_each_setting_through_collect_train_and_evaluate(tmp_path, monkeypatch):
    """tools/monitor_study.py at a toy scale, in a scratch directory: two settings, one seed."""
    import json

    from tools import monitor_study, ranking

    monkeypatch.chdir(tmp_path)
    np.savez("probe.npz", **ranking.probe(12, 8, 4, 90_000))
    assert monitor_study.main(["--seeds", "0", "--only", "exact", "delay=2", "--random-km", "0.1", "--straight-km",
                               "0.05", "--steps", "30", "--eval-km", "0.05", "--truth-km", "0.05", "--num-samples",
                               "32", "--probe", "probe.npz", "--figure", "fig.png"]) == 0
    rows = json.loads((tmp_path / "results/beyond/monitor/summary.json").read_text())
    assert [r["setting"] for r in rows] == ["exact", "delay=2"] and rows[0]["straight_m"] is not None
    for r in rows:
        assert r["labels"]["km"] == pytest.approx(0.15) and 0 <= r["truth_auroc"] <= 1 and 0 <= r["pick_fails"] <= 1
    assert (tmp_path / "fig.png").stat().st_size > 10_000
