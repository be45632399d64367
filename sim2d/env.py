"""The sidewalk world as a gymnasium Env, with the simulated safety monitor of paper III-A.

One step drives the robot 0.5 m at constant speed while it changes heading by the action
(the original code's path model: yaw += turn over the step). pymunk moves the robot's body and
reports collisions; the ground raster says where its centre is. The monitor disengages on

  collision  the robot's footprint overlaps a solid obstacle (pymunk shape query),
  street     its centre crosses onto the curb, the grass strip by the curb or the street,
  driveway   its centre leaves the sidewalk into a driveway (either side of the sidewalk),
  lawn       its centre leaves the sidewalk onto the lawn (a failure of its own, reason 4),

and then does what the human does: puts the robot back on the sidewalk near the failure, clear of
obstacles, heading along the sidewalk with a little noise, and re-engages. The env therefore never
terminates; `info["disengaged"]` marks the step that failed. When the robot reaches the end of a
scene it carries on at the start of the next seed's scene and the step reports `truncated`.
"""

import math

import gymnasium as gym
import numpy as np
import pymunk

from land.spec import (
    FPS,
    IMAGE_HEIGHT,
    IMAGE_WIDTH,
    REASON_COLLISION,
    REASON_DRIVEWAY,
    REASON_LAWN,
    REASON_NONE,
    REASON_STREET,
    STEP_M,
    TURN_LIMIT,
)

from . import render
from . import scene as S

SUBSTEPS = 2  # checks every 25 cm: less than the robot's length, so no obstacle slips between them
_REASON_OF_MATERIAL = {
    S.SIDEWALK: REASON_NONE,
    S.LAWN: REASON_LAWN,
    S.DRIVEWAY: REASON_DRIVEWAY,
    S.APRON: REASON_DRIVEWAY,  # the driveway's own surface between the sidewalk and the street
    S.STRIP: REASON_STREET,
    S.CURB: REASON_STREET,
    S.STREET: REASON_STREET,
    S.MARKING: REASON_STREET,
}


class SidewalkEnv(gym.Env):
    """reset(seed) picks the scene; step(turn) -> (image, -disengaged, False, truncated, info)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}  # a step is 0.5 m at 1 m/s

    def __init__(self, scene_length: float = S.SCENE_LENGTH, heading_noise: float = 0.1,
                 render_mode: str | None = None):
        self.scene_length = scene_length
        self.heading_noise = heading_noise
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0, 255, (IMAGE_HEIGHT, IMAGE_WIDTH, 3), np.uint8)
        self.action_space = gym.spaces.Box(-TURN_LIMIT, TURN_LIMIT, (1,), np.float32)
        self.scene: S.Scene | None = None
        self.odometry = 0.0  # engaged metres in total since reset() (chained scenes carry on counting)
        self.engaged_distance = 0.0  # metres since the last (re-)engagement

    # --- scene and robot ----------------------------------------------------------------------
    def load_scene(self, scene: S.Scene) -> None:
        """Use a given (for example hand-built) scene; reset() then starts at its beginning."""
        self.scene = scene
        self.ground = render.GroundMap(scene)
        self.camera = render.Camera(self.ground)
        self.space = pymunk.Space()
        for ob in scene.obstacles:
            if not ob.solid:
                continue
            if ob.is_circle:
                shape = pymunk.Circle(self.space.static_body, ob.size[0], tuple(ob.center))
            else:
                shape = pymunk.Poly(self.space.static_body, [tuple(p) for p in ob.polygon()])
            shape.obstacle = ob
            self.space.add(shape)
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.robot = pymunk.Poly.create_box(self.body, (S.ROBOT_LENGTH, S.ROBOT_WIDTH))
        self.space.add(self.body, self.robot)
        self.path_index = 0

    def place(self, xy, yaw: float) -> None:
        """Put the robot at a pose (as the person does when resetting it)."""
        self.body.position = (float(xy[0]), float(xy[1]))
        self.body.angle = float(yaw)
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.body)

    @property
    def pose(self) -> np.ndarray:
        x, y = self.body.position
        return np.array([x, y, self.body.angle])

    def _clear(self, xy, yaw: float) -> bool:
        self.place(xy, yaw)
        return self._check() == REASON_NONE

    def _colliding(self) -> bool:
        return len(self.space.shape_query(self.robot)) > 0

    def _check(self, load_ground: bool = True) -> int:
        """The monitor's verdict on the robot's current pose."""
        if self._colliding():
            return REASON_COLLISION
        position = self.body.position
        if load_ground:  # (a step loads the ground it drives over once, up front)
            self.ground.window(position, self.body.angle)
        return _REASON_OF_MATERIAL[self.ground.material_at(position)]

    def _verdict(self) -> int:
        """The monitor's decision after each substep of step(): the exact monitor disengages on the
        failure itself (sim2d/monitor.py gives it a person's reaction delay, misses, false alarms and margin)."""
        return self._check(load_ground=False)

    # --- gymnasium ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.odometry = 0.0  # a new episode: the same seed gives the same info (gymnasium's check_env)
        return self._start(seed, options)

    def _start(self, seed: int | None, options: dict | None = None):
        """The start of a scene, for reset() and for the next scene chained on in step()."""
        super().reset(seed=seed)
        if options and "scene" in options:
            self.load_scene(options["scene"])
        elif seed is not None or self.scene is None:
            self.load_scene(S.generate(0 if seed is None else seed, self.scene_length))
        start = int(1.0 / S.PATH_DS)
        self.place(self.scene.xy[start], self.scene.heading[start])
        self.path_index = start
        self.engaged_distance = 0.0
        return self._image(), self._info(REASON_NONE, False)

    def _drive(self, turn, verdict) -> int:
        """Drive one 0.5 m step changing heading by `turn`, substep by substep, until `verdict()`
        (called after each substep) names a failure; that reason, or REASON_NONE. The caller loads the
        ground first (GroundMap.window)."""
        body, dt = self.body, 1.0 / SUBSTEPS
        body.angular_velocity = float(turn)
        for _ in range(SUBSTEPS):
            yaw_mid = body.angle + 0.5 * turn * dt  # constant curvature over the substep
            body.velocity = (STEP_M * math.cos(yaw_mid), STEP_M * math.sin(yaw_mid))
            self.space.step(dt)
            reason = verdict()
            if reason != REASON_NONE:
                return reason
        return REASON_NONE

    def step(self, action):
        turn = min(max(float(np.asarray(action).reshape(-1)[0]), -TURN_LIMIT), TURN_LIMIT)
        self.ground.window(self.body.position, self.body.angle)  # covers the next 0.5 m: it reaches 15 m ahead
        reason = self._drive(turn, self._verdict)
        self.path_index = self.scene.nearest_index(self.body.position, self.path_index)
        self.odometry += STEP_M
        self.engaged_distance += STEP_M
        info = self._info(reason, reason != REASON_NONE)
        truncated = False
        if reason != REASON_NONE:
            self._human_reset()
        elif self.path_index >= len(self.scene.xy) - int(2.0 / S.PATH_DS):
            self._start(self.scene.seed + 1)  # the next sidewalk, chained: odometry carries on
            truncated = True
        return self._image(), -float(reason != REASON_NONE), False, truncated, info

    def outcomes(self, actions: np.ndarray) -> np.ndarray:
        """Ground truth for diagnostics: for heading-change sequences (K, H) driven from the current
        pose, whether the monitor would have disengaged by each step (K, H). The robot is put back."""
        pose, body = self.pose, self.body
        out = np.zeros(actions.shape, bool)
        truth = lambda: self._check(load_ground=False)
        for k, seq in enumerate(actions):
            self.place(pose[:2], pose[2])
            for h, turn in enumerate(seq):
                self.ground.window(body.position, body.angle)
                if self._drive(turn, truth) != REASON_NONE:
                    out[k, h:] = True
                    break
        self.place(pose[:2], pose[2])
        return out

    def _human_reset(self) -> None:
        """Put the robot back on the sidewalk near the failure, clear of obstacles, and re-engage."""
        sc, rng = self.scene, self.np_random
        edge = sc.width / 2 - S.ROBOT_WIDTH / 2 - 0.05
        lateral = np.linspace(-edge, edge, 9)
        preferred = rng.uniform(-0.2, 0.2) * sc.width
        lateral = lateral[np.argsort(np.abs(lateral - preferred))]
        last, failed_at = len(sc.xy) - int(3.0 / S.PATH_DS), self.path_index
        for ahead in np.arange(0.0, 12.0, 0.5):
            i = min(failed_at + int(ahead / S.PATH_DS), last)
            yaw = sc.heading[i] + float(np.clip(rng.normal(0, self.heading_noise), -0.25, 0.25))
            heading = np.array([np.cos(yaw), np.sin(yaw)])
            for n in lateral:
                spot = sc.xy[i] + n * sc.normal(i)
                # Clear where it stands and along the first metre ahead, as a person would place it.
                if all(self._clear(spot + ahead_m * heading, yaw) for ahead_m in (1.0, 0.5, 0.0)):
                    self.engaged_distance = 0.0
                    self.path_index = sc.project(spot, i)[0]
                    return
        raise RuntimeError(f"no clear spot on the sidewalk near s={self.path_index * S.PATH_DS:.1f} m")

    def _image(self) -> np.ndarray:
        x, y, yaw = self.pose
        return self.camera.render(x, y, yaw)

    def _info(self, reason: int, disengaged: bool) -> dict:
        return {
            "disengaged": disengaged,
            "reason": reason,
            "pose": self.pose,
            "engaged_distance": self.engaged_distance,
            "odometry": self.odometry,
            "scene_seed": self.scene.seed,
            "progress": self.path_index * S.PATH_DS,
        }

    def render(self):
        """The top-down view around the robot (for debugging, the README and the visualiser)."""
        x, y, yaw = self.pose
        return render.top_down(self.ground, x, y, yaw)
