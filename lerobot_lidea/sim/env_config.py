"""``--env.type=lidea_tabletop``: LeRobot's env config for the MuJoCo tabletop (registered at import).

    lerobot-eval --policy.path=<ckpt>/pretrained_model --env.type=lidea_tabletop --env.task=stack

The gym ids ``gym_lidea_tabletop/<task>`` are registered here too (lazily: the MuJoCo env module is imported
only when an env is made), so forkserver workers that unpickle this config find them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_lidea.dataset import contract

ENV_TYPE = "lidea_tabletop"
TASK_NAMES = ("stack", "close_lid", "prepare_bread")
ENTRY_POINT = "lerobot_lidea.sim.env:LideaTabletopEnv"


def register_gym_envs() -> None:
    """Register ``gym_lidea_tabletop/<task>`` for every task (idempotent)."""
    for task in TASK_NAMES:
        gym_id = f"gym_{ENV_TYPE}/{task}"
        if gym_id not in gym.registry:
            gym.register(id=gym_id, entry_point=ENTRY_POINT, kwargs={"task": task})


@EnvConfig.register_subclass(ENV_TYPE)
@dataclass
class LideaTabletopEnvConfig(EnvConfig):
    """The simulated tabletop; observations carry the data contract's keys (see ``lerobot_lidea.sim.env``)."""

    task: str | None = "stack"
    fps: int = contract.DEFAULT_FPS
    episode_length: int | None = None  # default: the task's
    embodiment: str = "robot"
    obs_type: str = "pixels_agent_pos"
    observation_width: int = 640
    observation_height: int = 480
    depth_noise: bool = True  # as lidea-sim-demos records: evaluation sees what training saw
    ood: bool = False
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.task not in TASK_NAMES:
            raise ValueError(f"env.task must be one of {TASK_NAMES}, got {self.task!r}")
        h, w, camera = self.observation_height, self.observation_width, contract.DEFAULT_CAMERA
        vectors = {
            "agent_pos": (OBS_STATE, contract.STATE_DIM),
            "joints": (contract.JOINTS_KEY, contract.NUM_JOINTS),
            "hand.keypoints": (contract.HAND_KEYPOINTS_KEY, 3 * contract.NUM_HAND_KEYPOINTS),
            "embodiment": (contract.EMBODIMENT_KEY, 1),
            f"camera.{camera}.K": (contract.intrinsics_key(camera), 9),
            f"camera.{camera}.T_base_cam": (contract.extrinsics_key(camera), 16),
        }
        self.features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(contract.STATE_DIM,))}
        self.features_map = {ACTION: ACTION}
        for env_key, (policy_key, size) in vectors.items():
            self.features[env_key] = PolicyFeature(type=FeatureType.STATE, shape=(size,))
            self.features_map[env_key] = policy_key
        if self.obs_type == "pixels_agent_pos":
            visual = {
                f"pixels/{camera}": (contract.rgb_key(camera), 3),
                f"pixels/{camera}_hand_mask": (contract.hand_mask_key(camera), 1),
                f"images.{camera}_depth": (contract.depth_key(camera), 1),
            }
            for env_key, (policy_key, channels) in visual.items():
                self.features[env_key] = PolicyFeature(type=FeatureType.VISUAL, shape=(h, w, channels))
                self.features_map[env_key] = policy_key

    @property
    def gym_kwargs(self) -> dict:
        kwargs = {
            "embodiment": self.embodiment,
            "obs_type": self.obs_type,
            "observation_width": self.observation_width,
            "observation_height": self.observation_height,
            "depth_noise": self.depth_noise,
            "ood": self.ood,
            "fps": self.fps,
            "render_mode": self.render_mode,
        }
        if self.episode_length is not None:
            kwargs["episode_length"] = self.episode_length
        return kwargs


register_gym_envs()
