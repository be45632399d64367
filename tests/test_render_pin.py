"""The frozen world: the test sidewalks' camera images pinned by hash (the learning issue's rule that
gains come from learning, not from an easier simulator), and the C render (sim2d/render_kernel.c)
drawing what the numpy one draws, bit for bit."""

import hashlib

import numpy as np
import pytest

from sim2d import TEST_SEED_BASE, render
from sim2d.env import SidewalkEnv
from sim2d.junctions import JunctionEnv

# sha256 of every image of drive() on the first test sidewalks of seeds 0, 1, 2, computed with the
# numpy render at commit e5f487c (before the C render existed): a change here is a change of the world.
PINNED = {
    TEST_SEED_BASE: "a6452a9c8485c21b844a2b7a79d1f72bcf654ec319d936f04bcd070f9eba1244",
    TEST_SEED_BASE + 1000: "8ce5b5521712ca0dce4c519278a899036dc3dcb2005725cf67b2f4dd02ddf1c6",
    TEST_SEED_BASE + 2000: "d6dfd4d981df4cb7c450fcbdc12a4927c0f39937d3a284676479fc613d06836e",
}


def drive(seed: int, steps: int = 600) -> str:
    """300 m from the start of the scene `seed` (into the next one, chained at 250 m), straight and
    random turns in turn, through the disengagements and resets they bring: the images' sha256."""
    rng = np.random.default_rng(seed)
    turns = np.where(np.arange(steps) % 2 == 0, 0.0, rng.uniform(-0.5, 0.5, steps))
    env = SidewalkEnv()
    digest = hashlib.sha256(env.reset(seed=seed)[0].tobytes())
    for turn in turns:
        digest.update(env.step(np.array([turn], np.float32))[0].tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("seed", sorted(PINNED))
def test_the_test_sidewalks_render_as_pinned(seed):
    assert drive(seed) == PINNED[seed]


def test_the_numpy_render_draws_the_pinned_images_too(monkeypatch):
    monkeypatch.setattr(render, "kernel", lambda: None)  # as where no C compiler is at hand
    env = SidewalkEnv()
    env.reset(seed=TEST_SEED_BASE)
    assert env.camera.kernel is None
    assert drive(TEST_SEED_BASE) == PINNED[TEST_SEED_BASE]


@pytest.mark.parametrize("seed, env_type", [(1_000, SidewalkEnv), (20_000, SidewalkEnv),
                                            (TEST_SEED_BASE + 7, SidewalkEnv), (150_000, JunctionEnv)])
def test_the_c_render_draws_what_numpy_draws(seed, env_type):
    """Training and test palettes, and a junction scene (its own ground map)."""
    if render.kernel() is None:
        pytest.skip("no C compiler here: only the numpy render runs")
    env = env_type()
    env.reset(seed=seed)
    camera, sc, rng = env.camera, env.scene, np.random.default_rng(seed)
    for i in rng.integers(0, len(sc.xy), 150):  # anywhere along it, off the path, facing anywhere
        x, y = sc.xy[i] + rng.normal(0, 2.0) * sc.normal(i)
        yaw = sc.heading[i] + rng.normal(0, 0.6)
        fast = camera.render(x, y, yaw)
        camera.kernel = None
        slow = camera.render(x, y, yaw)
        camera.kernel = render.kernel()
        assert np.array_equal(fast, slow), (seed, i)


def test_without_a_compiler_the_camera_renders_with_numpy(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "/bin/false")  # a "compiler" that fails every build
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    with pytest.warns(UserWarning, match="renders with numpy"):
        assert render.kernel.__wrapped__() is None
