"""The sidewalk simulator as a LeRobot env (`lerobot-eval --env.type=land_sidewalk`).

lerobot's scripts import installed plugins only by the prefixes lerobot_robot_, lerobot_camera_,
lerobot_teleoperator_ and lerobot_policy_ (lerobot 0.4.4 has no env plugins), so the env's config is
registered by this, the project's one plugin, beside the Jackal's.

    lerobot-eval --policy.path=outputs/train/act/checkpoints/last/pretrained_model \
        --env.type=land_sidewalk --eval.n_episodes=10 --eval.batch_size=1 --seed=100000

An episode is one stretch of engaged autonomy on land/Sidewalk-v0 (sim2d/gym_env.py): it ends at the
first disengagement (reward -1) or after episode_length steps of 0.5 m; "success" is reaching the end
of a scene without one. --seed picks the first scene: 100000 and up are the test sidewalks (below it
lie the training scenes). The policy's action is the dataset's, (heading change, speed); the
simulator drives at the Jackal's speed and reads the heading change.
"""

from dataclasses import dataclass, field

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE

from land.spec import FPS, IMAGE_HEIGHT, IMAGE_WIDTH


@EnvConfig.register_subclass("land_sidewalk")
@dataclass
class LandSidewalkEnv(EnvConfig):
    task: str | None = "Sidewalk-v0"
    fps: int = FPS  # a frame every 0.5 m at 1 m/s
    episode_length: int = 500  # steps of 0.5 m: 250 m, one scene
    # "agent_pos" (the map pose) becomes observation.state: lerobot 0.4.4's ACT takes its device from it
    # even when it reads no state, and our datasets hold none, so no policy trained on them reads it
    obs_type: str = "pixels_agent_pos"
    features: dict[str, PolicyFeature] = field(default_factory=lambda: {
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(2,)),
        "pixels": PolicyFeature(type=FeatureType.VISUAL, shape=(IMAGE_HEIGHT, IMAGE_WIDTH, 3)),
    })
    features_map: dict[str, str] = field(default_factory=lambda: {
        ACTION: ACTION, "pixels": OBS_IMAGE, "agent_pos": OBS_STATE})

    @property
    def package_name(self) -> str:  # imported by lerobot's make_env if the id is not registered yet
        return "sim2d"

    @property
    def gym_id(self) -> str:
        return f"land/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {"obs_type": self.obs_type, "terminate_on_disengagement": True, "render_mode": "rgb_array",
                "max_episode_steps": self.episode_length}  # rgb_array: lerobot-eval's videos, the top-down view
