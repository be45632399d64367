"""A LeRobot PreTrainedPolicy (ACT, diffusion, ...) trained on our datasets, as a policy every stage
drives with: `evaluate.py --policy lerobot=DIR`, `collect.py --policy lerobot --checkpoint DIR`.

DIR is a saved policy (config.json, model.safetensors and its processors, as save_pretrained and
lerobot-train's checkpoints/NNN/pretrained_model hold them; a lerobot-train output dir means its
checkpoints/last), or a Hub id where there is a network. The robot's observation reaches the policy
as lerobot-eval gives it from land/Sidewalk-v0 (sim2d/gym_env.py): lerobot's preprocess_observation
of "pixels" (the camera image, observation.image) and, for a policy that reads observation.state,
"agent_pos" (the pose), then the policy's own preprocessor (its normalisation). The first action
column is the heading change.
"""

from pathlib import Path

import numpy as np
import torch

from .data import TASK
from .model import CheckpointError
from .spec import IMAGE_HEIGHT, IMAGE_WIDTH, TURN_LIMIT

STATE = "observation.state"


def resolve(path: str) -> str:
    """The saved policy a local DIR names (itself, or a lerobot-train output's last checkpoint); else a Hub id."""
    p = Path(path)
    for candidate in (p, p / "checkpoints" / "last" / "pretrained_model"):
        if (candidate / "config.json").is_file():
            return str(candidate)
    if p.exists():
        raise CheckpointError(f"{path} holds no LeRobot policy (no config.json, nor checkpoints/last/pretrained_model)")
    return path


class LeRobotPolicy:
    """policy(observation) -> heading change; reset() empties the policy's action queue (a new stretch)."""

    def __init__(self, path: str, device: str | None = None):
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.configs.types import FeatureType
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        source = resolve(path)  # lerobot's own errors (no network for a Hub id ...): make_policy() makes them one line
        config = PreTrainedConfig.from_pretrained(source)
        config.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.policy = get_policy_class(config.type).from_pretrained(source, config=config)
        self.preprocessor, self.postprocessor = make_pre_post_processors(
            config, pretrained_path=source, preprocessor_overrides={"device_processor": {"device": config.device}})
        self.policy.eval()
        inputs = config.input_features
        images = [k for k, f in inputs.items() if f.type is FeatureType.VISUAL]
        others = sorted(set(inputs) - set(images) - {STATE})
        if len(images) != 1 or others:  # this robot has one camera and its pose, nothing else
            raise CheckpointError(f"the LeRobot policy {path} reads {sorted(inputs)}: this robot gives one camera "
                                  f"image and the pose ({STATE})")
        self.image_key = images[0]
        wants = {self.image_key: (3, IMAGE_HEIGHT, IMAGE_WIDTH), STATE: (3,)}
        for key, feature in inputs.items():
            if tuple(feature.shape) != wants[key]:
                raise CheckpointError(f"the LeRobot policy {path} reads {key} of shape {tuple(feature.shape)}, "
                                      f"this robot gives {wants[key]}")

    def reset(self) -> None:
        self.policy.reset()

    def __call__(self, obs) -> float:
        from lerobot.envs.utils import preprocess_observation

        batch = preprocess_observation({"pixels": obs.image, "agent_pos": np.asarray(obs.pose, np.float32)})
        # The pose goes along even to a policy that does not read it: lerobot 0.4.4's ACT takes its
        # latent's device from batch["observation.state"] regardless (modeling_act.py, ACT.forward).
        batch = {self.image_key: batch["observation.image"], STATE: batch[STATE], "task": [TASK]}
        with torch.inference_mode():
            action = self.postprocessor(self.policy.select_action(self.preprocessor(batch)))
        return float(np.clip(action[0, 0].item(), -TURN_LIMIT, TURN_LIMIT))  # what is recorded is what is driven
