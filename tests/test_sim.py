"""The simulator: deterministic scenes, a camera that shows what is there, the safety monitor."""

import numpy as np
import pytest

from land.spec import (
    IMAGE_HEIGHT,
    IMAGE_WIDTH,
    REASON_COLLISION,
    REASON_DRIVEWAY,
    REASON_LAWN,
    REASON_NONE,
    REASON_STREET,
)
from sim2d import SidewalkEnv, generate
from sim2d import scene as S


def test_scene_is_deterministic_per_seed():
    a, b, c = generate(7, 300), generate(7, 300), generate(8, 300)
    np.testing.assert_array_equal(a.xy, b.xy)
    assert [o.center for o in a.obstacles] == [o.center for o in b.obstacles]
    assert a.driveways == b.driveways and a.width == b.width
    assert not np.array_equal(a.xy[: len(c.xy)], c.xy[: len(a.xy)]) or a.width != c.width


def test_a_lot_that_runs_past_the_scene_end_still_generates():
    # Seed 134's last driveway ends beyond the last centreline sample (an IndexError once).
    sc = generate(134)
    assert max(i1 for _, i1, _ in sc.driveways) >= len(sc.xy) and sc.shadows


def test_generated_scene_has_the_parts_of_a_sidewalk():
    sc = generate(3, 1000)
    kinds = {o.kind for o in sc.obstacles}
    assert {"house", "hedge", "bicycle", "bin", "bush", "pole"} <= kinds
    assert 1.5 <= sc.width <= 2.5 and len(sc.driveways) > 20
    turns = np.degrees(np.abs(np.diff(np.unwrap(sc.heading)))).sum()
    assert turns > 180  # curves and corners, not just a straight line
    assert np.abs(sc.heading).max() <= np.pi / 2 + 1e-6  # never loops back onto itself


def test_every_sidewalk_obstacle_leaves_a_gap_for_the_robot():
    sc = generate(11, 1000)
    for ob in sc.obstacles:
        if not ob.solid or ob.kind in ("house", "hedge", "trunk"):
            continue
        i, _, _ = sc.project(ob.center)
        n = [sc.project(p, i)[2] for p in ob.polygon()]
        lo, hi = max(min(n), -sc.width / 2), min(max(n), sc.width / 2)
        free = max(lo + sc.width / 2, sc.width / 2 - hi)
        assert free >= S.MIN_GAP - 0.05, (ob.kind, free)


def _image_of(scene, x=1.0, y=0.0, yaw=0.0):
    env = SidewalkEnv()
    env.reset(options={"scene": scene})
    env.place((x, y), yaw)
    return env._image(), env


def test_camera_shows_the_sidewalk_below_and_an_obstacle_ahead_where_it_is():
    red = (220, 20, 20)
    scene = S.straight(width=2.0, obstacles=[S.box("bin", 4.0, 0.0, 0.6, 0.6, height=1.0, color=red)])
    img, env = _image_of(scene)
    assert img.shape == (IMAGE_HEIGHT, IMAGE_WIDTH, 3) and img.dtype == np.uint8
    sidewalk = env.ground.material_rgb(S.SIDEWALK)
    bottom_centre = img[-10:, 80:112].reshape(-1, 3).mean(0)
    assert np.abs(bottom_centre - sidewalk).max() < 40  # the pavement right in front of the robot
    redness = img[..., 0].astype(int) - img[..., 1]
    rows, cols = np.nonzero(redness > 120)
    assert len(cols) > 20
    assert abs(cols.mean() - (IMAGE_WIDTH - 1) / 2) < 3  # dead ahead: the middle columns
    assert rows.min() < env.camera.horizon < rows.max()  # it stands up through the horizon
    # The same bin 1 m to the left appears left of centre; off to the right of the robot, right.
    img_l, _ = _image_of(scene, y=-1.0)
    cols_l = np.nonzero((img_l[..., 0].astype(int) - img_l[..., 1]) > 120)[1]
    assert cols_l.mean() < (IMAGE_WIDTH - 1) / 2 - 5
    # Turned away, the bin is out of view.
    img_away, _ = _image_of(scene, yaw=np.pi)
    assert ((img_away[..., 0].astype(int) - img_away[..., 1]) > 120).sum() == 0


def test_street_is_on_the_right_and_lawn_on_the_left_in_the_image():
    img, env = _image_of(S.straight(width=2.0))
    lawn, street = env.ground.material_rgb(S.LAWN), env.ground.material_rgb(S.STREET)
    row = env.camera.first_ground_row + int(np.argmin(np.abs(env.camera.ground_dist - 4.0)))  # ground 4 m away
    left, right = img[row, 5:30].mean(0), img[row, -30:-5].mean(0)
    assert np.abs(left - lawn).sum() < np.abs(left - street).sum()
    assert np.abs(right - street).sum() < np.abs(right - lawn).sum()


def _drive(scene, turns, start=(1.0, 0.0)):
    env = SidewalkEnv()
    env.reset(seed=0, options={"scene": scene})
    env.place(start, 0.0)
    for turn in turns:
        _, reward, _, _, info = env.step([turn])
        if info["disengaged"]:
            return info, reward, env
    return info, reward, env


@pytest.mark.parametrize("name, scene, turns, reason", [
    ("collision", S.straight(obstacles=[S.box("bin", 4.0, 0.0, 0.6, 0.6)]), [0.0] * 10, REASON_COLLISION),
    ("street", S.straight(), [-0.3] + [0.0] * 10, REASON_STREET),
    ("driveway", S.straight(driveways=[(2.0, 8.0)]), [0.3] + [0.0] * 10, REASON_DRIVEWAY),
    ("lawn", S.straight(), [0.3] + [0.0] * 10, REASON_LAWN),
])
def test_each_disengagement_reason_triggers(name, scene, turns, reason):
    info, reward, env = _drive(scene, turns)
    assert info["disengaged"] and info["reason"] == reason, name
    assert reward == -1.0
    # The person's reset: back on the sidewalk, clear of obstacles, heading along it.
    x, y, yaw = env.pose
    assert env._check() == REASON_NONE and abs(y) < scene.width / 2 and abs(yaw) < 0.3
    assert x >= info["pose"][0] - 1.0  # near the failure, not back at the start


def test_straight_driving_on_a_clear_sidewalk_never_disengages():
    info, _, env = _drive(S.straight(length=40), [0.0] * 40)
    assert not info["disengaged"] and info["engaged_distance"] == pytest.approx(0.5 * 40)


def test_env_is_a_gymnasium_env():
    import gymnasium as gym

    env = SidewalkEnv()
    assert isinstance(env, gym.Env)
    img, info = env.reset(seed=5)
    assert env.observation_space.contains(img)
    for key in ("disengaged", "reason", "pose", "engaged_distance"):
        assert key in info
    img2, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(img2)
    top = env.render()
    assert top.ndim == 3 and top.shape[2] == 3


def test_env_passes_gymnasiums_env_checker_without_warnings():
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    # Made from a spec, so the checker also renders in every declared render mode.
    env = gym.make(gym.envs.registration.EnvSpec("SidewalkEnv-v0", entry_point=SidewalkEnv),
                   disable_env_checker=True).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_odometry_restarts_at_reset_and_carries_on_into_a_chained_scene():
    from sim2d import ScriptedPolicy

    env = SidewalkEnv(scene_length=50)
    env.reset(seed=3)
    policy = ScriptedPolicy(env)
    for step in range(1, 400):
        _, _, _, truncated, info = env.step([policy(None)])
        assert info["odometry"] == pytest.approx(0.5 * step)  # drive.py counts metres from its differences
        if truncated:
            break
    assert truncated and env.scene.seed == 4 and env.odometry == pytest.approx(0.5 * step)
    _, info = env.reset(seed=3)
    assert info["odometry"] == 0.0
