"""Junction scenes (sim2d/junctions.py): the ordinary scenes untouched, side paths paved and clear,
the route's cue and decisions in a real closed loop, and tools/junction_study's drive."""

import numpy as np
import pytest

from land.planner import PlannerConfig
from land.spec import REASON_NONE
from sim2d import ScriptedPolicy, SidewalkEnv
from sim2d import scene as S
from sim2d.junctions import CUE_M, DECIDE_M, JunctionEnv, generate

SEED = 150_000


def test_the_ordinary_scene_of_a_seed_is_unchanged_and_the_junction_scene_builds_on_it():
    plain = S.generate(SEED)
    image_before = SidewalkEnv().reset(seed=SEED)[0]
    scene = generate(SEED)
    again = S.generate(SEED)
    assert np.array_equal(plain.xy, again.xy) and len(plain.obstacles) == len(again.obstacles)
    assert np.array_equal(SidewalkEnv().reset(seed=SEED)[0], image_before)  # the frozen world's render
    assert np.array_equal(scene.xy, plain.xy) and np.array_equal(scene.style.sidewalk, plain.style.sidewalk)
    assert len(scene.junctions) >= 3 and {j.command for j in scene.junctions} <= {"left", "straight"}
    assert len(scene.obstacles) <= len(plain.obstacles)
    assert generate(SEED).junctions[0].index == scene.junctions[0].index  # deterministic


def test_side_paths_are_paved_and_nothing_solid_stands_on_them():
    scene = generate(SEED)
    env, plain = JunctionEnv(), SidewalkEnv()
    env.reset(options={"scene": scene})
    plain.reset(seed=SEED)
    for j in scene.junctions:
        spot = j.path[int(6.0 / S.PATH_DS)]  # 6 m along the side path, beyond the main sidewalk
        heading = float(np.arctan2(*(j.path[1] - j.path[0])[::-1]))
        env.place(spot, heading)
        assert env._check() == REASON_NONE  # the monitor accepts the path
        plain.place(spot, heading)
        assert plain._check() != REASON_NONE  # where the ordinary scene has lawn (or a house)
        for ob in scene.obstacles:
            if ob.solid:
                gap = np.min(np.hypot(*(j.path - np.asarray(ob.center)).T)) - ob.radius_bound()
                assert gap >= scene.width / 2


def follow(env, arm):
    """A map-reading driver for the tests: the scripted policy, but onto the side path when `arm` is
    left and the robot is at a junction."""
    scripted = ScriptedPolicy(env)

    def policy():
        if arm == "left" and env.route_cue() is not None:
            j = env.scene.junctions[env.next_junction]
            target = j.path[int(min(6.0, 1.0 + env._where(j)[2] + 1.5) / S.PATH_DS)]
            x, y, yaw = env.pose
            error = (np.arctan2(target[1] - y, target[0] - x) - yaw + np.pi) % (2 * np.pi) - np.pi
            return float(np.clip(error, -0.5, 0.5))
        return scripted()
    return policy


@pytest.mark.parametrize("arm", ["straight", "left"])
def test_the_route_is_decided_at_every_junction_and_a_left_turn_is_put_back(arm):
    env = JunctionEnv()
    env.reset(seed=SEED)
    scene, drive = env.scene, follow(env, arm)
    cues, puts_back = [], 0
    for _ in range(int(scene.length / 0.5) - 20):
        cue = env.route_cue()
        before = env.pose
        _, _, _, truncated, info = env.step([drive()])
        cues.append(cue)
        if truncated:
            break
        if info.get("junction", (None, None))[1] == "left":
            puts_back += np.hypot(*(env.pose[:2] - before[:2])) > 1.0  # moved back onto the main sidewalk
    took = [t for _, t in env.junctions_taken]
    assert len(env.junctions_taken) == len(scene.junctions) and took == [arm] * len(took)
    assert [c for c, _ in env.junctions_taken] == [j.command for j in scene.junctions]
    assert puts_back == (len(took) if arm == "left" else 0)
    assert sum(c is not None for c in cues) >= len(scene.junctions) * (CUE_M + DECIDE_M) / 0.5


def test_the_study_drives_junction_scenes_and_counts_the_route(small_checkpoint):
    from land.model import load
    from tools import junction_study

    model = load(small_checkpoint, "land")[0]
    result = junction_study.drive(model, SEED, 10.0, 0.4, 0.12, PlannerConfig(num_samples=64))
    assert result["metres"] == pytest.approx(120.0)
    assert result["junctions"] >= 1 and 0 <= result["success"] <= 1
    assert all(took in ("left", "straight", "disengaged", "skipped") for _, took in result["outcomes"])


def test_the_left_probe_scores_turns_at_every_left_cue_against_the_truth(small_checkpoint):
    from land.model import load
    from tools import junction_study

    model = load(small_checkpoint, "land")[0]
    scene = SEED + 1  # its first junction, 17 m in, is a left command
    assert generate(scene).junctions[0].command == "left"
    result = junction_study.probe(model, scene, 0.04, PlannerConfig(num_samples=64))
    assert result["cue_steps"] >= 1
    assert result["turns"] == list(junction_study.PROBE_TURNS)
    for share, when_safe, when_failing in zip(result["truly_safe"], result["p_when_safe"], result["p_when_failing"]):
        assert 0 <= share <= 1
        assert (when_safe is None) == (share == 0) and (when_failing is None) == (share == 1)
        assert all(0 <= p <= 1 for p in (when_safe, when_failing) if p is not None)
