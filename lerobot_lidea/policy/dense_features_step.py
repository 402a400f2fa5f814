"""``lidea_dense_features``: RGB → frozen, embodiment-routed DINOv3 patch features (LeRobot processor step).

Human samples (``observation.embodiment`` = 1) go through E_H, robot samples (0, or no embodiment key, as in
deployment) through E_R. Because both encoders are frozen, the features of a dataset can be precomputed once
(:mod:`lerobot_lidea.policy.feature_cache`); with ``feature_cache`` set, training batches (which carry the
dataset's global ``index``) read their features from that cache instead of running the ViT.

Colour jitter (RISE-2: ``ColorJitter(0.4, 0.4, 0.2, 0.1)`` with probability ``color_jitter_p`` on the DINO
input only) is applied to labelled transitions only, i.e. training batches: deployment and ``lerobot-eval``
observations never carry an ``action``. A jittered sample is always encoded live, never read from the cache,
and the cache is opened on the first batch that carries a frame index (so a saved pre-processor loads without
it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.configs.types import FeatureType
from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry, TransitionKey
from torch import Tensor
from torchvision.transforms import v2

from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.configuration_lidea import RANDOM_INIT_BACKBONE
from lerobot_lidea.policy.dense_encoder import DenseImageEncoder, build_dinov3
from lerobot_lidea.policy.encoder_routing import EmbodimentRoutedEncoder, embodiment_ids
from lerobot_lidea.policy.feature_cache import DenseFeatureCache
from lerobot_lidea.vision.dinov3 import RESAMPLING

DEFAULT_BACKBONE = "facebook/dinov3-vitb16-pretrain-lvd1689m"


def dense_features_key(camera: str = contract.DEFAULT_CAMERA) -> str:
    """Observation key of the (B, D, h, w) patch-feature map of ``camera``."""
    return f"observation.dense_features.{camera}"


def build_routed_encoder(
    robot_encoder: str,
    human_encoder: str,
    image_size: tuple[int, int],
    random_vision_config: dict | None = None,
    random_vision_seed: int = 0,
) -> EmbodimentRoutedEncoder:
    """E_R and E_H from hub ids / local folders (or ``random-init``); one shared module if both are equal."""
    robot = DenseImageEncoder(
        build_dinov3(robot_encoder, random_vision_config, random_vision_seed, "robot_encoder"), image_size
    )
    if human_encoder == robot_encoder:
        return EmbodimentRoutedEncoder(robot, robot)
    human = DenseImageEncoder(
        build_dinov3(human_encoder, random_vision_config, random_vision_seed, "human_encoder"), image_size
    )
    return EmbodimentRoutedEncoder(robot, human)


@dataclass
@ProcessorStepRegistry.register("lidea_dense_features")
class DenseFeaturesProcessorStep(ObservationProcessorStep):
    """Write ``observation.dense_features.<cam>`` (B, D, h, w) float32 from ``observation.images.<cam>``.

    Reads ``observation.images.<camera>`` (B, 3, H, W) float in [0, 1] and ``observation.embodiment`` (B, 1)
    (optional; absent = robot), plus the ``index`` complementary key when ``feature_cache`` is set. An
    observation that already holds the feature key is passed through unchanged.
    """

    camera: str = contract.DEFAULT_CAMERA
    robot_encoder: str = DEFAULT_BACKBONE
    human_encoder: str = DEFAULT_BACKBONE
    random_vision_config: dict | None = None
    random_vision_seed: int = 0
    image_size: list[int] = field(default_factory=lambda: [288, 512])
    color_jitter: list[float] = field(default_factory=lambda: [0.4, 0.4, 0.2, 0.1])
    color_jitter_p: float = 0.0
    feature_cache: str | None = None

    def __post_init__(self) -> None:
        self.image_size = [int(v) for v in self.image_size]
        self.color_jitter = [float(v) for v in self.color_jitter]
        if not 0.0 <= self.color_jitter_p <= 1.0:
            raise ValueError(f"color_jitter_p must be in [0, 1], got {self.color_jitter_p}")
        self.encoder = build_routed_encoder(
            self.robot_encoder,
            self.human_encoder,
            tuple(self.image_size),
            self.random_vision_config,
            self.random_vision_seed,
        )
        brightness, contrast, saturation, hue = self.color_jitter
        self._jitter = v2.ColorJitter(brightness, contrast, saturation, hue)
        self._cache: DenseFeatureCache | None = None

    @property
    def cache(self) -> DenseFeatureCache | None:
        """The feature cache, opened on first use (deployment, which has no frame index, never opens it)."""
        if self.feature_cache and self._cache is None:
            self._cache = DenseFeatureCache(self.feature_cache, self.encoder_signature())
        return self._cache

    @property
    def output_key(self) -> str:
        return dense_features_key(self.camera)

    @property
    def sources(self) -> tuple[str, str]:
        return self.robot_encoder, self.human_encoder

    def encoder_signature(self) -> dict[str, Any]:
        """What determines the features: a cache is only valid for the same signature."""
        return {
            "camera": self.camera,
            "robot_encoder": self.robot_encoder,
            "human_encoder": self.human_encoder,
            "random_vision_config": self.random_vision_config
            if RANDOM_INIT_BACKBONE in self.sources
            else None,
            "random_vision_seed": self.random_vision_seed,
            "image_size": self.image_size,
            "resampling": RESAMPLING.value,
            "feature_dim": self.encoder.feature_dim,
            "grid_hw": list(self.encoder.grid_hw),
        }

    def encode(self, rgb: Tensor, embodiment: Tensor) -> Tensor:
        """(B, 3, H, W) in [0, 1], (B,) or (B, 1) embodiment → (B, D, h, w) features on ``rgb``'s device."""
        if next(self.encoder.parameters()).device != rgb.device:
            self.encoder.to(rgb.device)
        return self.encoder(rgb, embodiment)

    def _color_jitter(self, rgb: Tensor) -> tuple[Tensor, Tensor]:
        """Jitter each sample of a labelled (training) transition with probability ``color_jitter_p``;
        returns the images and which of them were jittered."""
        jittered = torch.zeros(len(rgb), dtype=torch.bool, device=rgb.device)
        if self.color_jitter_p > 0 and self.transition.get(TransitionKey.ACTION) is not None:
            jittered = torch.rand(len(rgb), device=rgb.device) < self.color_jitter_p
            if jittered.any():
                rgb = rgb.clone()
                for row in jittered.nonzero().squeeze(1).tolist():
                    rgb[row] = self._jitter(rgb[row])
        return rgb, jittered

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        if self.output_key in observation:
            return observation
        key = contract.rgb_key(self.camera)
        if key not in observation:
            raise KeyError(f"lidea_dense_features needs {key!r} (RGB image) in the observation")
        rgb = observation[key]
        unbatched = rgb.dim() == 3
        rgb = rgb.unsqueeze(0) if unbatched else rgb
        if rgb.dim() != 4 or rgb.shape[1] != 3:
            raise ValueError(f"{key!r} must be (B, 3, H, W) float in [0, 1], got shape {tuple(rgb.shape)}")
        embodiment = observation.get(contract.EMBODIMENT_KEY)
        if embodiment is None:
            embodiment = torch.full((len(rgb),), float(contract.Embodiment.ROBOT), device=rgb.device)
        ids = embodiment_ids(embodiment, len(rgb))

        rgb, jittered = self._color_jitter(rgb)
        index = (self.transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}).get("index")
        if index is not None and self.cache is not None:
            features = self.cache.lookup(index.reshape(-1)).to(rgb.device)
            if jittered.any():
                features[jittered] = self.encode(rgb[jittered], ids[jittered])
        else:
            features = self.encode(rgb, ids)
        observation[self.output_key] = features[0] if unbatched else features
        return observation

    def get_config(self) -> dict[str, Any]:
        return asdict(self)

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation_features = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        observation_features[self.output_key] = PolicyFeature(
            type=FeatureType.VISUAL, shape=(self.encoder.feature_dim, *self.encoder.grid_hw)
        )
        return {**features, PipelineFeatureType.OBSERVATION: observation_features}
