"""The scripted reference policy: pure pursuit along the free part of the sidewalk, read from the
ground-truth map (centreline, width and obstacle footprints), never from the image."""

import numpy as np

from land.spec import STEP_M, TURN_LIMIT

from . import scene as S

MARGIN = S.ROBOT_WIDTH / 2 + 0.12  # clearance kept from the sidewalk's edges and from obstacles
LOOKAHEAD = 1.2  # m


def free_lateral_targets(scene: S.Scene) -> np.ndarray:
    """Per centreline sample, the lateral offset to aim for: the middle of the widest free gap."""
    m = len(scene.xy)
    edge = scene.width / 2 - MARGIN
    blocked = [[] for _ in range(m)]
    for ob in scene.obstacles:
        if not ob.solid:
            continue
        i, _, _ = scene.project(ob.center)
        poly = ob.polygon()
        rel = poly - scene.xy[i]
        h = scene.heading[i]
        along = rel @ np.array([np.cos(h), np.sin(h)])
        n = rel @ np.array([-np.sin(h), np.cos(h)])
        if n.min() > scene.width / 2 + 0.5 or n.max() < -scene.width / 2 - 0.5:
            continue  # beside the sidewalk, not on it
        reach = S.ROBOT_LENGTH / 2 + 0.3
        lo = max(0, i + int((along.min() - reach) / S.PATH_DS))
        hi = min(m, i + int((along.max() + reach) / S.PATH_DS) + 1)
        for j in range(lo, hi):
            blocked[j].append((n.min() - MARGIN, n.max() + MARGIN))
    target = np.zeros(m)
    for j in range(m):
        gaps, start = [], -edge
        for a, b in sorted(blocked[j]):
            if a > start:
                gaps.append((start, min(a, edge)))
            start = max(start, b)
        if start < edge:
            gaps.append((start, edge))
        gaps = [g for g in gaps if g[1] > g[0]]
        if gaps:
            a, b = max(gaps, key=lambda g: g[1] - g[0])
            target[j] = np.clip(0.0, a, b) if b - a > 0.6 else (a + b) / 2
    # Ease into and out of a swerve: spread every required sideways shift to its neighbours with a
    # slope of 0.35 m per metre travelled, without ever shrinking it (an upper envelope per side).
    return _envelope(np.maximum(target, 0)) - _envelope(np.maximum(-target, 0))


def _envelope(v: np.ndarray, slope: float = 0.35 * S.PATH_DS) -> np.ndarray:
    out = v.copy()
    for j in range(1, len(out)):
        out[j] = max(out[j], out[j - 1] - slope)
    for j in range(len(out) - 2, -1, -1):
        out[j] = max(out[j], out[j + 1] - slope)
    return out


class ScriptedPolicy:
    """Reads the env's scene and pose; returns the heading change for the next 0.5 m."""

    def __init__(self, env):
        self.env = env
        self._scene, self._target = None, None

    def __call__(self, observation=None) -> float:
        env = self.env
        if env.scene is not self._scene:
            self._scene, self._target = env.scene, free_lateral_targets(env.scene)
        sc = self._scene
        x, y, yaw = env.pose
        i = min(env.path_index + int(LOOKAHEAD / S.PATH_DS), len(sc.xy) - 1)
        goal = sc.xy[i] + self._target[i] * sc.normal(i)
        dx, dy = goal[0] - x, goal[1] - y
        alpha = np.arctan2(dy, dx) - yaw
        alpha = (alpha + np.pi) % (2 * np.pi) - np.pi
        curvature = 2 * np.sin(alpha) / max(np.hypot(dx, dy), 1e-3)  # pure pursuit
        return float(np.clip(curvature * STEP_M, -TURN_LIMIT, TURN_LIMIT))
