"""Sidewalks with junctions, and a route of turns at them: eq. 2's goal term put to the test.

The paper formulates C = sum_h d_hat_{t+h} + alpha * ||a_{t+h} - g||^2 (eq. 2), with g "either to
turn left, right, or continue straight when the robot encounters a junction", and sets alpha = 0
because its sidewalks had none. These scenes have them. generate(seed) is the scene of
sim2d.scene.generate(seed), unchanged but for side paths: every 25-45 m on a straight stretch
a sidewalk-paved path branches off to the left (50-90 deg, the main sidewalk's width, PATH_M
long, ending in the lawn); lawn-side obstacles and driveways (with their cars) in its way and
sidewalk obstacles at its mouth are taken away. Each junction has the route's command, left or straight (even odds).
The ordinary scenes never change: junctions are a flag (JunctionEnv), on any seed.

JunctionEnv is SidewalkEnv (the exact monitor) on these scenes, and it keeps the route:

  cue        route_cue() -> the command while the robot is within CUE_M before the junction's
             branch point and has not decided yet (smartphone directions: "turn left now"), else None
  decision   took left: the centre is DECIDE_M along the side path; took straight: DECIDE_M past
             the path's far edge on the main sidewalk; a disengagement in between fails the junction
  after      a left turn ends the route's leg (the side path is a dead end): the robot is put back on
             the main sidewalk past the junction, engaged, as the scene chaining puts it on the next
             one. Either way info["junction"] reports (command, what it took) on that step.
"""

from dataclasses import dataclass, field

import cv2
import numpy as np

from . import render
from . import scene as S
from .env import SidewalkEnv

PATH_M = 14.0  # side path length from the main centreline
CUE_M = 1.5  # the command is given this far before the branch point
DECIDE_M = 2.5  # how far into either arm counts as having taken it
EVERY_M = (25.0, 45.0)  # spacing of junction sites along the sidewalk
COMMANDS = ("left", "straight")


@dataclass
class Junction:
    index: int  # centreline sample of the branch point
    path: np.ndarray  # (M, 2) the side path's centreline, from the main centreline outwards
    angle: float  # off the main heading, to the left (rad)
    command: str  # the route: left or straight


@dataclass
class JunctionScene(S.Scene):
    junctions: list[Junction] = field(default_factory=list)


def _crossed_driveways(scene: S.Scene, path: np.ndarray) -> set[int]:
    """The driveways a side path runs across: points beyond the sidewalk's edge within their spans."""
    crossed = set()
    for p in path[::2]:
        i, _, n = scene.project(p)
        if n > scene.width / 2:
            crossed |= {k for k, (i0, i1, _) in enumerate(scene.driveways) if i0 - 8 <= i <= i1 + 8}
    return crossed


def generate(seed: int, length: float = S.SCENE_LENGTH) -> JunctionScene:
    """The scene of `seed` with junctions (deterministic; the base scene's own draws are untouched)."""
    base = S.generate(seed, length)
    scene = JunctionScene(**{f: getattr(base, f) for f in S.Scene.__dataclass_fields__})
    rng = np.random.default_rng([seed, 0x6A756E])  # 'jun': never the base scene's generator
    curv = scene.curvature()
    crossed: set[int] = set()
    s = rng.uniform(15, 25)
    while s < scene.length - 20:
        i = int(s / S.PATH_DS)
        angle = rng.uniform(np.radians(50), np.radians(90))
        command = COMMANDS[int(rng.integers(2))]
        s += rng.uniform(*EVERY_M)
        if not S._straight_enough(curv, i, int(6 / S.PATH_DS)):
            continue
        h = scene.heading[i] + angle
        path = scene.xy[i] + np.arange(0, PATH_M, S.PATH_DS)[:, None] * np.array([np.cos(h), np.sin(h)])
        crossed |= _crossed_driveways(scene, path)  # those lots lose their driveway, and its car
        scene.junctions.append(Junction(i, path, float(angle), command))
    gone = [scene.driveways[k][:2] for k in crossed]
    scene.driveways = [d for k, d in enumerate(scene.driveways) if k not in crossed]
    keep = []
    for ob in scene.obstacles:
        if ob.kind == "car" and any(i0 <= scene.project(ob.center)[0] <= i1 for i0, i1 in gone):
            continue
        near_mouth = any(abs(scene.project(ob.center)[0] - j.index) * S.PATH_DS < 4.0
                         and abs(scene.project(ob.center)[2]) < scene.width / 2 + 0.5 for j in scene.junctions)
        in_path = any(np.min(np.hypot(*(j.path - np.asarray(ob.center)).T)) - ob.radius_bound()
                      < scene.width / 2 + 0.3 for j in scene.junctions)
        if not ((near_mouth or in_path) and ob.bottom < S.ROBOT_HEIGHT + 1.0):  # high canopies stay
            keep.append(ob)
    scene.obstacles = keep
    return scene


class JunctionGround(render.GroundMap):
    """The ground of a junction scene: the side paths paved as sidewalk, with expansion joints."""

    def _tile(self, key):
        if key in self.tiles:
            return self.tiles[key]
        code, obstacle = super()._tile(key)
        origin = np.array(key, float) * render.TILE_M
        paved, joints = np.zeros_like(code), np.zeros_like(code)
        width, spacing = self.scene.width, max(1, int(round(self.scene.style.joint_spacing / S.PATH_DS)))
        for j in self.scene.junctions:
            pts = self._px(j.path, origin)
            cv2.polylines(paved, [pts], False, 1, max(1, int(round(width / render.RES))), cv2.LINE_8, 4)
            h = np.arctan2(*(j.path[1] - j.path[0])[::-1])
            across = np.array([-np.sin(h), np.cos(h)]) * width / 2
            at = j.path[int(width / S.PATH_DS)::spacing]  # joints beyond the main sidewalk
            ends = np.stack([at - across, at + across], 1)
            cv2.polylines(joints, list(self._px(ends, origin)), False, 1, 1, cv2.LINE_8, 4)
        mask = paved.view(bool)
        low = code & np.uint8(2 * render.LEVELS - 1)  # texture level and shade bits, kept
        low[joints.view(bool) & mask] = (low[joints.view(bool) & mask] & 1) | 2  # level 1: a joint
        code[mask] = np.uint8(S.SIDEWALK * 2 * render.LEVELS) + low[mask]
        return code, obstacle


class JunctionEnv(SidewalkEnv):
    """SidewalkEnv on junction scenes, keeping the route (module docstring); `junctions_taken` lists every
    junction's (command, what it took) since reset()."""

    def reset(self, *, seed=None, options=None):
        self.junctions_taken: list[tuple[str, str]] = []
        return super().reset(seed=seed, options=options)

    def load_scene(self, scene: S.Scene) -> None:
        super().load_scene(scene)
        self.ground = JunctionGround(scene)
        self.camera = render.Camera(self.ground)
        self.next_junction = 0  # the junction the robot comes to next, along the route

    def _start(self, seed, options=None):
        if not (options and "scene" in options) and (seed is not None or self.scene is None):
            options = {**(options or {}), "scene": generate(0 if seed is None else seed, self.scene_length)}
        return super()._start(seed, options)

    def _where(self, j: Junction) -> tuple[float, float, float]:
        """(metres past the branch point along the main sidewalk, lateral offset from it, metres along
        the side path's centreline where the robot is within its width, else -1)."""
        sc, xy = self.scene, self.pose[:2]
        _, s, n = sc.project(xy, j.index)
        rel = xy - j.path[0]
        direction = (j.path[-1] - j.path[0]) / np.linalg.norm(j.path[-1] - j.path[0])
        along = float(rel @ direction)
        off = abs(float(rel @ np.array([-direction[1], direction[0]])))
        return s - j.index * S.PATH_DS, n, along if off < sc.width / 2 and along > 0 else -1.0

    def route_cue(self) -> str | None:
        """The command of the junction ahead, while the robot is within CUE_M of it and undecided."""
        junctions = getattr(self.scene, "junctions", [])
        if self.next_junction >= len(junctions):
            return None
        j = junctions[self.next_junction]
        ahead, _, _ = self._where(j)
        return j.command if ahead >= -CUE_M else None

    def step(self, action):
        image, reward, terminated, truncated, info = super().step(action)
        junctions = getattr(self.scene, "junctions", [])
        if truncated or self.next_junction >= len(junctions):
            return image, reward, terminated, truncated, info
        j = junctions[self.next_junction]
        if info["disengaged"]:  # where it failed, before the person put it back
            ahead, _, along = self._where_at(j, info["pose"])
            if ahead >= -CUE_M or along > 0:
                info["junction"] = (j.command, "disengaged")
                self._passed(j, "disengaged")
            elif self.path_index >= j.index:  # put back past the junction it never reached: not a trial
                info["junction"] = (j.command, "skipped")
                self._passed(j, "skipped")
            return image, reward, terminated, truncated, info
        ahead, n, along = self._where(j)
        mouth = self.scene.width / 2 / np.sin(j.angle)  # the side path's edge, along either arm
        took = None
        if along >= DECIDE_M + mouth:
            took = "left"
        elif ahead >= DECIDE_M + mouth and abs(n) < self.scene.width / 2 + 0.5:
            took = "straight"
        if took is not None:
            info["junction"] = (j.command, took)
            self._passed(j, took)
            if took == "left":  # the side path is a dead end: back onto the main sidewalk past it
                i = min(j.index + int((self.scene.width + 2.0) / S.PATH_DS), len(self.scene.xy) - 1)
                self.place(self.scene.xy[i], self.scene.heading[i])
                self.path_index = i
                image = self._image()
        return image, reward, terminated, truncated, info

    def _where_at(self, j: Junction, pose) -> tuple[float, float, float]:
        saved = self.pose
        self.place(pose[:2], pose[2])
        try:
            return self._where(j)
        finally:
            self.place(saved[:2], saved[2])

    def _passed(self, j: Junction, took: str) -> None:
        self.junctions_taken.append((j.command, took))
        self.next_junction += 1
        junctions = self.scene.junctions
        while self.next_junction < len(junctions) and junctions[self.next_junction].index <= self.path_index:
            self.next_junction += 1  # a person's reset (or the put-back) may land past the next one too

