"""The ensemble (land/ensemble.py): its planner, the disagreement term, stop-and-ask in a real
closed loop, the offline ask count, calibration metrics, and tools/ensemble_study on a recorded drive."""


import numpy as np
import pytest
import torch

from land import model as M
from land.drive import run
from land.ensemble import EnsemblePlanner, StopAndAsk, asks_offline, ece, load_members, reliability
from land.planner import Planner, PlannerConfig
from land.sim import SimRobot
from sim2d import ScriptedPolicy

SMALL = PlannerConfig(num_samples=64, fused=False, seed=3)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Three untrained LaND models of different initialisations, saved and loaded as checkpoints."""
    root = tmp_path_factory.mktemp("members")
    paths = []
    for k in range(3):
        torch.manual_seed(k)
        model = M.DisengagementModel(M.ModelConfig())
        M.save(root / f"m{k}.safetensors", model, "land", model.config, {"seed": k})
        paths.append(root / f"m{k}.safetensors")
    return paths


def obs_of(seed=100_000):
    robot = SimRobot(seed=seed)
    robot.connect()
    return robot.get_observation()


def test_an_ensemble_of_one_model_repeated_plans_as_that_model(checkpoints):
    model = load_members(checkpoints[:1])[0]
    single, ensemble = Planner(model, SMALL), EnsemblePlanner([model, model, model], SMALL)
    obs = obs_of()
    for _ in range(3):  # warm starts included
        assert ensemble(obs) == pytest.approx(single(obs), abs=1e-6)
        assert ensemble.uncertainty == pytest.approx(0.0, abs=1e-7)  # identical members never disagree


def test_the_disagreement_term_adds_its_weight_times_the_spread(checkpoints):
    members = load_members(checkpoints)
    planner = EnsemblePlanner(members, PlannerConfig(num_samples=64, fused=False, disagreement=2.0))
    prob, actions = torch.rand(5, 4), torch.rand(5, 4) - 0.5
    spread = torch.rand(5, 4)
    paper = Planner(members[0], PlannerConfig(num_samples=64, fused=False))
    assert torch.allclose(planner.cost(prob, actions, spread), paper.cost(prob, actions) + 2.0 * spread.sum(1))
    assert torch.equal(paper.cost(prob, actions, spread), paper.cost(prob, actions))  # default 0: the paper's
    planner(obs_of())
    assert planner.uncertainty > 0 and 0 < planner.plan_prob < 1  # different initialisations disagree


def test_stop_and_ask_hands_the_drive_to_the_person_and_counts_requests(checkpoints):
    members = load_members(checkpoints[:2])
    for threshold, expect_requests in ((float("inf"), False), (-1.0, True)):
        robot = SimRobot(seed=100_000)
        policy = StopAndAsk(EnsemblePlanner(members, SMALL), ScriptedPolicy(robot.env), threshold, takeover_m=2.0)
        log, status = run(robot, policy, 30.0, None, "ask")
        assert status == 0 and log.metres == pytest.approx(30.0)
        if expect_requests:  # always asking: the person drives it all, 2 m (4 steps) a request
            assert policy.requests == 15 and policy.person_m == pytest.approx(30.0)
            assert not policy.log["uncertainty"] and log.disengagements == policy.person_failures
        else:
            assert policy.requests == 0 and policy.person_m == 0 and len(policy.log["uncertainty"]) == 60
            assert sum(policy.log["failed"]) == log.disengagements  # every failure is the planner's, logged


def test_asks_offline_counts_requests_and_the_failures_they_cover():
    score = np.array([0, 0.9, 0, 0, 0, 0, 0.8, 0.8, 0, 0])
    failed = np.array([0, 0, 1, 0, 0, 1, 0, 0, 1, 0], bool)
    assert asks_offline(score, failed, 0.5, 2) == (2, 1)  # asks at 1 (covers 1-2) and 6 (6-7): the 2nd failure
    assert asks_offline(score, failed, 0.5, 3) == (2, 2)  # 6-8 covers the 8th too
    assert asks_offline(score, failed, 1.0, 3) == (0, 0)


def test_reliability_and_ece():
    rng = np.random.default_rng(0)
    p = rng.random(20000)
    calibrated = rng.random(20000) < p
    assert ece(p, calibrated) < 0.02
    assert ece(np.full(1000, 0.9), np.arange(1000) < 100) == pytest.approx(0.8)
    r = reliability(np.array([0.05, 0.15, 0.15, 0.95]), np.array([0, 1, 0, 1]))
    assert r["count"].tolist() == [1, 2, 0, 0, 0, 0, 0, 0, 0, 1] and r["frequency"][1] == 0.5


def test_bad_members_are_refused_in_one_line(checkpoints, tmp_path):
    with pytest.raises(M.CheckpointError):
        load_members([checkpoints[0], tmp_path / "missing.safetensors"])
    model = M.DisengagementModel(M.ModelConfig(horizon=6))
    M.save(tmp_path / "h6.safetensors", model, "land", model.config, {})
    with pytest.raises(ValueError, match="one horizon"):
        load_members([checkpoints[0], tmp_path / "h6.safetensors"])


def test_the_study_records_its_drive_and_measures_calibration_on_it(checkpoints, tmp_path):
    from tools import ensemble_study

    members = load_members(checkpoints)
    args = ensemble_study.parse_args(["--km", "0.05", "--num-samples", "64"])
    result = ensemble_study.drive(members, 0, args, record=tmp_path / "test_drive")
    assert result["metres"] == pytest.approx(50.0) and result["requests"] == 0
    c = ensemble_study.calibration(members, tmp_path / "test_drive", prior=0.2)
    assert c["windows"] > 50 and 0 <= c["ensemble"]["ece"] <= 1
    assert c["ensemble_prior"]["mean_p"] < c["ensemble"]["mean_p"]  # a prior below the batches' half lowers P
    assert ensemble_study.corrected(np.array([0.5]), 0.2)[0] == pytest.approx(0.2)
    assert sum(c["member0"]["count"]) == c["windows"]
    curve = ensemble_study.offline_curve(result, 4)
    requests, avoided = np.array(curve["uncertainty"]).T
    assert np.all(np.diff(requests) <= 0) and np.all((0 <= avoided) & (avoided <= 1))  # higher threshold, fewer
