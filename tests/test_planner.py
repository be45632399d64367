"""The planner: the update equations on hand-checkable cases, the fast rollout, the choice of its
fused kernels, the behaviour."""

import json
import os
import time

import numpy as np
import pytest
import torch

from land import kernels
from land import rollout as rollout_module
from land.model import DisengagementModel, ModelConfig
from land.planner import Planner, PlannerConfig, paths_of
from land.robot import Observation
from land.rollout import NAMES, FastRollout


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return DisengagementModel(ModelConfig()).eval()


def _planner(model, **kw):
    return Planner(model, PlannerConfig(**{"num_samples": 3, **kw}))


def test_filtered_samples_follow_the_original_recursion(model):
    p = _planner(model, beta=0.5)
    mean = torch.tensor([0.1, 0.2, 0.3, -0.1])
    eps = torch.tensor([[0.2, 0.0, 0.0, 0.0], [0.0, 0.4, -0.2, 0.0], [2.0, -2.0, 0.0, 0.0]])
    a = p.sample(mean, eps)
    # a_0 = b (m0 + e0) + (1 - b) m0;  a_h = b (m_shift[h] + e_h) + (1 - b) a_{h-1}, m_shift = (m1, m2, m3, m3)
    assert a[0].tolist() == pytest.approx([0.2, 0.25, 0.075, -0.0125])
    assert a[1].tolist() == pytest.approx([0.1, 0.4, 0.05, -0.025])
    # clipped to [-0.5, 0.5] after the recursion, as the original: a_1 uses the unclipped a_0 = 1.1
    assert a[2, 0] == pytest.approx(0.5) and a[2, 1] == pytest.approx(0.5 * (0.3 - 2.0) + 0.5 * 1.1)


def test_update_is_the_softmax_of_minus_gamma_cost_weighted_mean(model):
    p = _planner(model, gamma=2.0)
    actions = torch.tensor([[0.1, 0.1, 0.1, 0.1], [-0.2, 0.0, 0.2, 0.4], [0.4, 0.4, 0.4, 0.4]])
    cost = torch.tensor([1.0, 0.5, 3.0])
    w = np.exp(-2.0 * (np.array([1.0, 0.5, 3.0]) - 0.5))
    w /= w.sum()
    np.testing.assert_allclose(p.update(actions, cost).numpy(), w @ actions.numpy(), rtol=1e-6)


def test_cost_is_eq_2(model):
    p = _planner(model, alpha=2.0, goal=0.1)
    prob = torch.tensor([[0.1, 0.2, 0.3, 0.4]])
    actions = torch.tensor([[0.1, 0.3, -0.1, 0.1]])
    # sum_h d_h + alpha * (a_h - g)^2 = 1.0 + 2 * (0 + 0.04 + 0.04 + 0)
    assert float(p.cost(prob, actions)) == pytest.approx(1.16)


def _fused_kernels():
    if kernels.load() is None:
        pytest.skip("no C compiler with OpenMP here: the fused kernels cannot be built")
    return kernels.load()


@pytest.mark.parametrize("fused", list(NAMES), ids=["+".join(s) or "pytorch" for s in NAMES])
@pytest.mark.parametrize("sizes", [{}, {"lstm": 24, "head": 12, "action_embedding": 8},
                                   {"head": 80, "action_embedding": 72}],  # wider than the kernels take
                         ids=["paper", "odd", "wide"])
def test_fast_rollout_equals_the_model(fused, sizes):
    if fused:
        _fused_kernels()
    torch.manual_seed(1)
    m = DisengagementModel(ModelConfig(**sizes)).eval()
    with torch.no_grad():  # larger LSTM weights drive the gates into saturation, where approximations fail
        for p in m.lstm.parameters():
            p.mul_(4)
    rollout = FastRollout(m, fused)
    assert set(rollout.fused) <= set(fused) and ("step" in rollout.fused) == ("step" in fused)
    image = torch.randint(0, 255, (1, 96, 192, 3), dtype=torch.uint8)
    actions = torch.rand(50, 4) - 0.5
    with torch.inference_mode():
        h0, c0 = m.initial_state(image)
        np.testing.assert_allclose(rollout(h0, c0, actions, 7).numpy(), m.rollout(h0, c0, actions).numpy(),
                                   atol=1e-5)


def _build_for(march, monkeypatch, tmp_path):
    """The kernels built for another target (its vector width picks the fused rollout's panels and
    register blocking: AVX-512, AVX2, SSE2), in a cache of their own."""
    _fused_kernels()
    cpu = open("/proc/cpuinfo").read() if os.path.exists("/proc/cpuinfo") else ""
    needs = {"native": [], "haswell": [" avx2 ", " fma ", " bmi2 "], "x86-64": [" sse2 "]}[march]
    if not all(flag in cpu for flag in needs):
        pytest.skip(f"this CPU cannot run a -march={march} build")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(kernels, "TUNED", ([f"-march={march}"],))
    lib = kernels.load.__wrapped__()
    monkeypatch.setattr(kernels, "load", lambda: lib)
    return lib


@pytest.mark.parametrize("march", ["native", "haswell", "x86-64"])
@pytest.mark.parametrize("sizes", [{}, {"lstm": 24, "head": 12, "action_embedding": 8, "horizon": 7},
                                   {"lstm": 128, "horizon": 1}, {"action_features": "path"},
                                   {"action_features": "path", "action_embedding": 8, "horizon": 7}],
                         ids=["paper", "odd", "widest", "path", "path-odd"])
def test_every_build_of_the_fused_rollout_equals_the_model(march, sizes, monkeypatch, tmp_path):
    lib = _build_for(march, monkeypatch, tmp_path)
    torch.manual_seed(2)
    m = DisengagementModel(ModelConfig(**sizes)).eval()
    with torch.no_grad():
        for p in m.lstm.parameters():
            p.mul_(4)
    rollout, by_halves = (FastRollout(m, (stage,)) for stage in ("rollout", "rollout_by_halves"))
    assert rollout.fused == ("rollout",) and by_halves.fused == ("rollout_by_halves",)
    assert rollout.padded % lib.rollout_lanes() == 0
    image = torch.randint(0, 255, (1, 96, 192, 3), dtype=torch.uint8)
    with torch.inference_mode():
        h0, c0 = m.initial_state(image)
        for n in (1, 47, 48, 49, 1000):  # fewer rows than a block, one block, and partial last blocks
            actions = torch.rand(n, m.config.horizon) - 0.5
            got = rollout(h0, c0, actions, 2048)
            assert got.shape == (n, m.config.horizon)
            np.testing.assert_allclose(got.numpy(), m.rollout(h0, c0, actions).numpy(), atol=1e-5)
            assert torch.equal(by_halves(h0, c0, actions, 2048), got)  # each gate's sum in the same order


def test_fused_cell_is_the_lstm_cell_over_the_whole_range():
    lib = _fused_kernels()
    rows, hidden, stride = 64, 16, 20  # h written with a row stride, as into the planner's input rows
    gates = torch.randn(rows, 4 * hidden) * 6
    gates[:4], gates[4:8] = 90.0, -90.0  # saturated both ways
    i, f, o, g = gates.sigmoid().split(hidden, 1)[:3] + (gates[:, 3 * hidden:].tanh(),)  # order (i, f, o | g)
    c0 = torch.randn(1, hidden) * 3
    per_row = torch.randn(rows, hidden) * 3
    for c_prev, c, c_stride in [(c0, torch.empty(rows, hidden), 0),  # the first step: c0 broadcast over the rows
                                (per_row, per_row.clone(), hidden)]:  # later steps: c updated in place
        h = torch.full((rows, stride), 7.0)
        lib.lstm_step(gates.data_ptr(), c.data_ptr() if c_stride else c_prev.data_ptr(), c_stride, c.data_ptr(),
                      h.data_ptr(), stride, rows, hidden, None, 0, None, None, None, None)  # no head
        c_ref = f * c_prev + i * g
        np.testing.assert_allclose(c.numpy(), c_ref.numpy(), rtol=2e-6, atol=2e-6)
        np.testing.assert_allclose(h[:, :hidden].numpy(), (o * c_ref.tanh()).numpy(), atol=2e-6)
        assert (h[:, hidden:] == 7.0).all()  # nothing written past each row's h


def test_without_a_compiler_the_planner_falls_back_to_pytorch(model, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "/bin/false")  # a "compiler" that fails every build
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    with pytest.warns(UserWarning, match="PyTorch ops"):
        assert kernels.load.__wrapped__() is None
    monkeypatch.setattr(kernels, "load", kernels.load.__wrapped__)
    with pytest.warns(UserWarning):
        planner = Planner(model, PlannerConfig(num_samples=64))
    assert planner.rollout.kernels is None
    obs = Observation(np.zeros((96, 192, 3), np.uint8), True, False, 0, np.zeros(3), 0.0)
    assert abs(planner(obs)) <= 0.5


def _fake_times(fastest=("embed", "step"), spread=0.0):
    """Timings as `rollout._times_ms` gives them, made up: `fastest` at 1 ms, the others at 2 ms."""
    def times(rollouts, *args, **kw):
        runs.append(sorted(rollouts))
        ms = {name: 2.0 for name in rollouts} | {NAMES[fastest]: 1.0}
        return {name: [m * (1 + spread * i / 10) for i in range(11)] for name, m in ms.items()}
    runs = []
    return times, runs


@pytest.fixture
def fresh_cache(monkeypatch, tmp_path):
    """No kernel choice made yet: an empty cache, and nothing kept in this process."""
    _fused_kernels()
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(rollout_module, "_UNKEPT", {})


@pytest.fixture
def quiet(fresh_cache, monkeypatch):
    """... and no other work on the machine while `choose` times."""
    monkeypatch.setattr(rollout_module, "_other_work", lambda: lambda: 0.0)


@pytest.fixture
def timings(quiet, monkeypatch):
    """Made-up steady timings: a list of the timing runs `choose` makes."""
    times, runs = _fake_times()
    monkeypatch.setattr(rollout_module, "_times_ms", times)
    return runs


def test_the_real_timing_picks_the_fastest_candidate(model, fresh_cache, tmp_path, capsys):
    choice = Planner(model, PlannerConfig(num_samples=256)).choice
    assert choice["measured"] and set(choice["medians_ms"]) == set(NAMES.values())  # PyTorch ops among them
    assert NAMES[tuple(choice["fused"])] == min(choice["medians_ms"], key=choice["medians_ms"].get)
    assert len(list(tmp_path.glob("land/rollout_choice-*.json"))) <= 1  # kept unless the machine was busy
    assert len(capsys.readouterr().err.splitlines()) == 1  # one note


def test_the_choice_is_measured_once_then_read_from_the_cache(model, timings, capsys):
    first = Planner(model, PlannerConfig(num_samples=256)).choice
    note = capsys.readouterr().err
    assert first["measured"] and len(timings) == 1 and len(note.splitlines()) == 1 and "kept in" in note
    assert set(timings[0]) == set(NAMES.values())  # every candidate timed, PyTorch ops alone included
    again = Planner(model, PlannerConfig(num_samples=256))
    assert not again.choice["measured"] and len(timings) == 1 and capsys.readouterr().err == ""
    assert again.choice["fused"] == first["fused"] and again.rollout.fused == tuple(first["fused"])
    Planner(model, PlannerConfig(num_samples=512))  # another size: measured for itself
    assert len(timings) == 2


@pytest.mark.parametrize("fastest", [(), ("step",)], ids=["pytorch-ops", "fused-cell+head"])
def test_unsteady_timings_are_kept_only_for_a_clear_win_of_the_kernels(model, quiet, monkeypatch, tmp_path,
                                                                        capsys, fastest):
    times, runs = _fake_times(fastest, spread=1.0)  # quartiles 40% apart (a busy machine), medians 2x apart
    monkeypatch.setattr(rollout_module, "_times_ms", times)
    assert Planner(model, PlannerConfig(num_samples=256)).rollout.fused == fastest
    kept = list(tmp_path.glob("land/rollout_choice-*"))
    if fastest:  # the kernels' slowest quarter faster than the PyTorch ops' fastest: no doubt, kept
        assert len(kept) == 1 and "kept in" in capsys.readouterr().err
        return
    assert not kept and "for this run only" in capsys.readouterr().err
    assert not Planner(model, PlannerConfig(num_samples=256)).choice["measured"] and len(runs) == 1
    monkeypatch.setattr(rollout_module, "_UNKEPT", {})  # the next run (a new process) ...
    assert Planner(model, PlannerConfig(num_samples=256)).choice["measured"] and len(runs) == 2  # measures again


def test_a_choice_timed_while_other_work_took_the_cores_is_not_kept(model, timings, monkeypatch, tmp_path,
                                                                    capsys):
    cores = os.cpu_count()
    monkeypatch.setattr(rollout_module, "_other_work", lambda: lambda: cores - torch.get_num_threads() + 0.5)
    assert Planner(model, PlannerConfig(num_samples=256)).choice["measured"]
    assert "other work took" in capsys.readouterr().err and not list(tmp_path.glob("land/rollout_choice-*"))
    monkeypatch.setattr(rollout_module, "_UNKEPT", {})  # the next run, on a quiet machine: measured, kept
    monkeypatch.setattr(rollout_module, "_other_work", lambda: lambda: 0.0)
    assert Planner(model, PlannerConfig(num_samples=256)).choice["measured"] and len(timings) == 2
    assert len(list(tmp_path.glob("land/rollout_choice-*"))) == 1


def test_other_work_is_measured_in_cores():
    other_work = rollout_module._other_work()
    time.sleep(0.2)  # this process idle: whatever ran was other work, at most every core
    assert 0.0 <= other_work() <= os.cpu_count() + 0.5


@pytest.mark.parametrize("damage", ["corrupt", "stale", "unknown-stage"])
def test_a_corrupt_or_stale_choice_is_measured_again(model, timings, tmp_path, damage):
    Planner(model, PlannerConfig(num_samples=256))
    (path,) = tmp_path.glob("land/rollout_choice-*.json")
    record = json.loads(path.read_text())
    if damage == "corrupt":
        path.write_text(path.read_text()[:40])  # cut short, as by a crash mid-write
    elif damage == "stale":  # kept for another torch (the file name is only a digest of the key)
        path.write_text(json.dumps({**record, "key": {**record["key"], "torch": "0.0"}}))
    else:
        path.write_text(json.dumps({**record, "fused": ["warp"]}))
    planner = Planner(model, PlannerConfig(num_samples=256))
    assert planner.choice["measured"] and len(timings) == 2
    assert json.loads(path.read_text())["key"] == record["key"]  # rewritten, and good again
    assert not Planner(model, PlannerConfig(num_samples=256)).choice["measured"]


@pytest.mark.parametrize("fastest", list(NAMES), ids=["+".join(s) or "pytorch" for s in NAMES])
def test_the_fastest_path_is_chosen_and_plans_as_pytorch_does(model, fresh_cache, monkeypatch, fastest):
    monkeypatch.setattr(rollout_module, "_times_ms", _fake_times(fastest)[0])  # as if so measured
    obs = Observation(np.random.default_rng(0).integers(0, 255, (96, 192, 3), dtype=np.uint8), True, False, 0,
                      np.zeros(3), 0.0)
    chosen = Planner(model, PlannerConfig(num_samples=1000))
    assert chosen.rollout.fused == fastest and chosen.choice["fused"] == list(fastest)
    pytorch = Planner(model, PlannerConfig(num_samples=1000, fused=False))
    for _ in range(3):  # the same samples (same seed), the same plans to float rounding
        assert chosen(obs) == pytest.approx(pytorch(obs), abs=1e-5)
    np.testing.assert_allclose(chosen.last[3].numpy(), pytorch.last[3].numpy(), atol=1e-6)


def test_no_fused_kernels_forces_pytorch_without_measuring(model, timings):
    import plan
    from land import config

    def planner_of(argv):
        return config.parse(plan.PlanConfig, ["--sim", "--checkpoint", "m.safetensors", *argv]).planner

    planner = Planner(model, planner_of(["--no-fused-kernels", "--num-samples", "64"]))
    assert planner.rollout.kernels is None and planner.rollout.fused == () and planner.choice is None
    assert timings == []
    assert planner_of([]).fused  # by default: the kernels where they measured faster


def test_the_planner_steers_away_from_what_the_model_predicts_disengages(model):
    torch.manual_seed(0)
    m = DisengagementModel(ModelConfig()).eval()
    with torch.no_grad():  # make d_hat depend only on the actions: logit = 20 * a (left turns fail)
        for p in m.parameters():
            p.zero_()
        m.action_embedding[0].weight[0, 0] = 1.0
        m.action_embedding[2].weight[0, 0] = 1.0
        m.lstm.bias_ih_l0[:] = -20  # gates closed ...
        m.lstm.bias_ih_l0[128:192] = 0  # ... but the cell input g passes the embedding through
        m.lstm.bias_ih_l0[192:256] = 20  # and the output gate is open
        m.lstm.bias_ih_l0[0:64] = 20  # input gate open
        m.lstm.weight_ih_l0[128, 0] = 5.0
        m.output_head[0].weight[0, 0] = 20.0
        m.output_head[2].weight[0, 0] = 1.0
        m.output_head[2].bias[0] = -3.0
    planner = Planner(m, PlannerConfig(num_samples=512))
    obs = Observation(np.zeros((96, 192, 3), np.uint8), True, False, 0, np.zeros(3), 0.0)
    turns = [planner(obs) for _ in range(5)]
    assert all(t < 0 for t in turns[1:]), turns  # it learns to keep away from left turns


def test_paths_follow_the_original_path_model():
    p = paths_of(np.array([[0.0, 0.0], [np.pi / 2, 0.0]]))
    np.testing.assert_allclose(p[0], [[0, 0], [0.5, 0], [1.0, 0]], atol=1e-9)
    np.testing.assert_allclose(p[1], [[0, 0], [0, 0.5], [0, 1.0]], atol=1e-9)


def test_candidate_paths_leave_the_planners_generator_alone(model):
    planner = Planner(model, PlannerConfig(num_samples=100))
    obs = Observation(np.zeros((96, 192, 3), np.uint8), True, False, 0, np.zeros(3), 0.0)
    planner(obs)
    state = planner.generator.get_state()
    paths, prob = planner.candidate_paths(count=10)
    assert paths.shape == (10, planner.horizon + 1, 2) and prob.shape == (10,)
    assert torch.equal(planner.generator.get_state(), state)  # the next plan is the same, watched or not
    np.testing.assert_allclose(paths[0], paths_of(planner.mean[None].numpy())[0])  # row 0: the executed plan


def _first_turn(model, config) -> float:
    obs = Observation(np.zeros((96, 192, 3), np.uint8), True, False, 0, np.zeros(3), 0.0)
    return Planner(model, config)(obs)


@pytest.mark.parametrize("script", ["plan", "collect", "evaluate"])
def test_every_scripts_seed_reaches_the_planner(model, script, tmp_path, monkeypatch):
    """Each script that drives with LaND, run for a few steps: its --seed seeds the planner's noise."""
    import importlib

    from land.model import save

    checkpoint = tmp_path / "model.safetensors"
    save(checkpoint, model, "land", model.config, {})
    seeds, init = [], Planner.__init__

    def recording(self, model, config=PlannerConfig()):
        seeds.append((config.seed, config.num_samples))
        init(self, model, config)

    monkeypatch.setattr(Planner, "__init__", recording)
    argv = {"plan": ["--sim", "--checkpoint", str(checkpoint)],
            "collect": ["--sim", "--policy", f"land={checkpoint}", "--out", str(tmp_path / "d")],
            "evaluate": ["--sim", "--policy", f"land={checkpoint}", "--out", str(tmp_path / "r")]}[script]
    assert importlib.import_module(script).main(argv + ["--seed", "7", "--num-samples", "64", "--km", "0.005"]) == 0
    assert seeds == [(7, 64)]
    assert _first_turn(model, PlannerConfig(num_samples=64, seed=7)) != _first_turn(model, PlannerConfig(
        num_samples=64, seed=8))


def test_make_policy_seeds_the_planner(model, tmp_path):
    from land.model import save
    from land.policies import make_policy

    checkpoint = tmp_path / "model.safetensors"
    save(checkpoint, model, "land", model.config, {})
    given = PlannerConfig(num_samples=64, seed=1)
    a, b = (make_policy("land", checkpoint=str(checkpoint), seed=s, planner=given) for s in (2, 3))
    assert a.config.seed == 2 and b.config.seed == 3 and a.config.num_samples == 64
    assert not torch.equal(a.generator.get_state(), b.generator.get_state())
