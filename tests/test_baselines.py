"""The paper's comparisons: behavioural cloning and Kendall et al. (VAE + offline DDPG)."""

import numpy as np
import pytest
import torch

import evaluate
import train
from land import baselines
from land.data import Frames


def _frames(lengths, ends_disengaged):
    n = sum(lengths)
    stretch = np.repeat(np.arange(len(lengths)), lengths)
    disengaged = np.zeros(n, bool)
    ends = np.cumsum(lengths) - 1
    disengaged[ends[np.asarray(ends_disengaged)]] = True
    return Frames(image=np.zeros((n, 1, 1, 3), np.uint8), turn=np.linspace(-0.5, 0.5, n).astype(np.float32),
                  disengaged=disengaged, reason=disengaged * 1, pose=np.zeros((n, 3)), scene_seed=np.zeros(n, int),
                  episode=stretch, stretch=stretch, source=np.zeros(n, int))


def test_bc_leaves_out_exactly_the_frames_within_2_m_of_a_disengagement():
    f = _frames([12, 8, 3], [True, False, True])
    keep = baselines.bc_keep(f)
    # stretch 0 (frames 0-11) ends in a disengagement at frame 11: frames 7-11 are within 2 m (0..2.0 m)
    assert keep[:12].tolist() == [True] * 7 + [False] * 5
    assert keep[12:20].all()  # stretch 1 was cut short: nothing to avoid
    assert not keep[20:].any()  # stretch 2 is 1.5 m long and ends in one


def test_bc_bins_are_5_degrees():
    assert np.allclose(np.degrees(baselines.BC_BINS.numpy()), np.arange(-25, 26, 5))
    labels = baselines.bc_labels(np.radians(np.array([0.0, 2.4, 2.6, -24.0, 28.0])).astype(np.float32))
    assert np.degrees(baselines.BC_BINS.numpy()[labels]).round().tolist() == [0, 0, 5, -25, 25]


def test_kendall_rewards_and_terminal_flags():
    f = _frames([4, 3], [True, False])
    z = torch.arange(7, dtype=torch.float32)[:, None]
    t = baselines.transitions(f, z)
    # frames 0-3 (the last one terminal, reward -1), 4-5 (frame 6 ends a cut-short stretch: left out)
    assert t.z[:, 0].tolist() == [0, 1, 2, 3, 4, 5]
    assert t.reward.tolist() == [0, 0, 0, -1, 0, 0]
    assert t.done.tolist() == [0, 0, 0, 1, 0, 0]
    assert t.next_z[:, 0].tolist() == [1, 2, 3, 3, 5, 6]
    np.testing.assert_allclose(t.action.numpy(), f.turn[:6])


def test_ddpg_learns_the_value_of_a_terminal_state():
    torch.manual_seed(0)
    model = baselines.KendallModel()
    target = baselines.target_copy(model)
    z = torch.tensor([[1.0] * 32, [0.0] * 32])
    batch = baselines.Transitions(z, torch.zeros(2), torch.tensor([-1.0, 0.0]), z, torch.tensor([1.0, 0.0]))
    opt_a = torch.optim.Adam(model.actor.parameters(), lr=1e-3)
    opt_c = torch.optim.Adam(model.critic.parameters(), lr=1e-3)
    for _ in range(300):
        baselines.ddpg_update(model, target, batch, opt_a, opt_c)
    q = model.q(z, torch.zeros(2)).detach()
    assert q[0] == pytest.approx(-1.0, abs=0.15)  # the disengagement: -1 and nothing after it
    assert q[0] < q[1]


@pytest.mark.parametrize("method, extra", [("bc", []), ("kendall", ["--rl-steps", "200"])])
def test_each_baseline_trains_and_drives_the_sim(method, extra, small_dataset, tmp_path):
    out = tmp_path / method
    assert train.main(["--method", method, "--data", str(small_dataset), "--steps", "40", "--eval-every", "20",
                       "--out", str(out), *extra]) == 0
    assert evaluate.main(["--sim", "--policy", f"{method}={out / 'model.safetensors'}", "--km", "0.05",
                          "--out", str(tmp_path / "eval")]) == 0
    [r] = __import__("json").loads((tmp_path / "eval" / "results.json").read_text())
    assert r["distance_m"] == pytest.approx(50.0) and r["policy"].startswith(method)
