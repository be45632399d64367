"""Training windows: the padding and balancing of paper III-B produce the windows they should."""

import numpy as np

from land.data import Frames
from land.windows import Windows, split_by_stretch


def _frames(stretch_lengths, disengaged_ends):
    """Frames of several stretches; turn = frame index / 100 so every action is recognisable."""
    n = sum(stretch_lengths)
    stretch = np.repeat(np.arange(len(stretch_lengths)), stretch_lengths)
    disengaged = np.zeros(n, bool)
    ends = np.cumsum(stretch_lengths) - 1
    disengaged[ends[np.asarray(disengaged_ends)]] = True
    return Frames(image=np.zeros((n, 1, 1, 3), np.uint8), turn=np.arange(n) / 100, disengaged=disengaged,
                  reason=disengaged.astype(int) * 2, pose=np.zeros((n, 3)), scene_seed=np.zeros(n, int),
                  episode=stretch.copy(), stretch=stretch, source=np.zeros(n, int))


def test_windows_padding_and_labels():
    # stretch 0: frames 0-5, ends in a disengagement; stretch 1: frames 6-10, cut short (no labels past it)
    f = _frames([6, 5], [True, False])
    w = Windows.of(f, horizon=4)
    assert w.starts.tolist() == [0, 1, 2, 3, 4, 5, 6, 7]  # frames 8-10 would need labels past the end
    assert w.positive.tolist() == [False, False, True, True, True, True, False, False]
    pad = np.array([0.33])
    _, actions, labels = w.build(f, np.array([0, 2, 4, 5, 7]), np.random.default_rng(0), pad)
    np.testing.assert_allclose(actions[0], [0.00, 0.01, 0.02, 0.03])
    np.testing.assert_allclose(actions[2], [0.04, 0.05, 0.33, 0.33])  # padded with dataset actions
    np.testing.assert_allclose(actions[3], [0.05, 0.33, 0.33, 0.33])
    np.testing.assert_allclose(actions[4], [0.07, 0.08, 0.09, 0.10])  # stretch 1 never pads
    assert labels[0].tolist() == [0, 0, 0, 0]
    assert labels[1].tolist() == [0, 0, 0, 1]  # frame 5 is the disengagement
    assert labels[2].tolist() == [0, 1, 1, 1]  # and it stays disengaged after it
    assert labels[3].tolist() == [1, 1, 1, 1]
    assert labels[4].tolist() == [0, 0, 0, 0]


def test_padding_draws_from_the_given_actions():
    f = _frames([3], [True])
    w = Windows.of(f, horizon=4)
    pad = np.array([-0.4, 0.2, 0.45])
    _, actions, _ = w.build(f, np.repeat(w.starts, 200), np.random.default_rng(0), pad)
    padded = actions[np.arange(4)[None, :] + np.repeat(w.starts, 200)[:, None] > 2]
    assert set(np.round(padded.astype(float), 6)) == {-0.4, 0.2, 0.45}


def test_balanced_batches_are_half_disengagement_windows():
    f = _frames([40, 40, 40], [True, False, True])
    w = Windows.of(f, horizon=4)
    starts = w.balanced(64, np.random.default_rng(0))
    positive = dict(zip(w.starts, w.positive))
    assert sum(positive[s] for s in starts) == 32
    assert w.positive.mean() < 0.1  # while they are rare in the data


def test_a_focus_share_of_each_half_comes_from_the_focus_windows():
    f = _frames([40, 40, 40, 40], [True, False, True, True])
    w = Windows.of(f, horizon=4)
    focus = f.stretch[w.starts] == 3  # one stretch of four, as a newest run is a small part of the data
    starts = w.balanced(64, np.random.default_rng(0), focus, share=0.25)
    positive, focused = dict(zip(w.starts, w.positive)), dict(zip(w.starts, focus))
    assert sum(positive[s] for s in starts) == 32  # still half with a disengagement
    assert sum(positive[s] and focused[s] for s in starts) == 8  # a quarter of them from the focus
    assert sum(not positive[s] and focused[s] for s in starts) == 8  # and a quarter of the rest
    assert np.array_equal(w.balanced(64, np.random.default_rng(0), focus, share=0.0),
                          w.balanced(64, np.random.default_rng(0)))  # share 0 is the paper's sampling, draw for draw
    only = w.balanced(64, np.random.default_rng(0), f.stretch[w.starts] == 1, share=0.5)  # no focus positives
    assert sum(positive[s] for s in only) == 32


def test_holdout_keeps_whole_stretches_apart():
    f = _frames([10] * 30, [True] * 30)
    train, hold = split_by_stretch(f, 0.2, seed=1)
    assert hold.any() and train.any() and not (train & hold).any()
    assert not set(f.stretch[train]) & set(f.stretch[hold])
