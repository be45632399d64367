"""The sidewalk world in the shape of LeRobot's envs (gym-pusht, gym-aloha), registered as land/Sidewalk-v0.

    import gymnasium as gym, sim2d
    env = gym.make("land/Sidewalk-v0", obs_type="pixels_agent_pos")     # or "sim2d:land/Sidewalk-v0"
    envs = gym.make_vec("land/Sidewalk-v0", num_envs=4)

A thin wrapper: the world, the robot and the simulated safety monitor are SidewalkEnv's, unchanged
(the same seed drives the same steps). Only the observation changes, into the dict that lerobot's
preprocess_observation reads: "pixels", the (96, 192, 3) uint8 camera image (-> observation.image,
the dataset's image feature and LaND's whole observation), and with obs_type="pixels_agent_pos"
also "agent_pos", the map pose (x, y, yaw) (-> observation.state; the datasets keep it outside
observation.*, as `pose`, so that no policy trained on them learns where on the map it is). The
reward is -1 on a disengagement (SidewalkEnv's); info gains "is_success" (the scene's end reached
with no disengagement, as lerobot-eval counts it).

SidewalkEnv never terminates: the monitor puts the robot back and it drives on. With
terminate_on_disengagement=True an episode is instead one stretch of engaged autonomy, as a
dataset episode is: the disengaging step terminates, and the next reset() without a seed goes on
from where the person put the robot back (a reset with a seed starts the scene afresh).
"""

import gymnasium as gym
import numpy as np

from land.spec import REASON_NONE

from .env import SidewalkEnv

OBS_TYPES = ("pixels", "pixels_agent_pos")


class SidewalkPixels(gym.Env):
    """SidewalkEnv with LeRobot's observation dict; `sim` is the SidewalkEnv it drives."""

    metadata = SidewalkEnv.metadata

    def __init__(self, obs_type: str = "pixels", terminate_on_disengagement: bool = False,
                 render_mode: str | None = None, **sim_kwargs):
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {', '.join(OBS_TYPES)}, not {obs_type!r}")
        self.sim = SidewalkEnv(render_mode=render_mode, **sim_kwargs)
        self.obs_type, self.terminate_on_disengagement = obs_type, terminate_on_disengagement
        self.render_mode = render_mode
        spaces = {"pixels": self.sim.observation_space}
        if obs_type == "pixels_agent_pos":
            spaces["agent_pos"] = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = self.sim.action_space
        self._terminated = False  # the last step ended a stretch: reset() without a seed drives on

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._terminated and seed is None and not options:
            self._terminated = False
            return self._obs(self.sim._image()), self.sim._info(REASON_NONE, False) | {"is_success": False}
        self._terminated = False
        image, info = self.sim.reset(seed=seed, options=options)
        self._np_random, self._np_random_seed = self.sim.np_random, self.sim.np_random_seed  # one generator
        return self._obs(image), info | {"is_success": False}

    def step(self, action):
        image, reward, terminated, truncated, info = self.sim.step(action)
        self._terminated = self.terminate_on_disengagement and info["disengaged"]
        info = info | {"is_success": bool(truncated)}  # truncated: the scene ended, never on a disengagement
        return self._obs(image), reward, terminated or self._terminated, truncated, info

    def render(self):
        return self.sim.render()

    def _obs(self, image: np.ndarray) -> dict:
        obs = {"pixels": image}
        if self.obs_type == "pixels_agent_pos":
            obs["agent_pos"] = self.sim.pose.astype(np.float32)
        return obs
