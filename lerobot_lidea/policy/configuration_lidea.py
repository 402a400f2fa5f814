"""Configuration of the LIDEA policy (``--policy.type=lidea``): RISE-2 with embodiment-routed DINOv3 encoders.

Defaults are the paper-scale RISE-2 sizes (DINOv3 ViT-B/16 at 288x512, 5 mm voxels, ResNet14Mini/Max widths,
4-layer readout transformer, ConditionalUnet1D with DDIM). ``configs/lidea_tiny.yaml`` shrinks everything so
that training runs on a CPU in minutes.

Frames: the hybrid point cloud, the image patch centres and the actions all live in the robot **base** frame
(the data contract's frame), not RISE-2's camera frame; the network only needs cloud and actions to share one
frame, and the base frame keeps the workspace crop and the normalisation range independent of the camera
placement.

Normalisation: every LeRobot ``normalization_mapping`` entry is IDENTITY. Images are normalised by the DINOv3
encoder step (ImageNet statistics), depth/masks/calibration/joints/embodiment must reach the point-cloud step
unchanged, and actions are normalised *inside the policy* after the point-cloud augmentation: xyz min-max to
[-1, 1] over ``action_xyz_min``/``action_xyz_max``, width ``w / gripper_width_max * 2 - 1``, rot6d unchanged.
The xyz range is fixed (RISE-2) when both are given; left at None it is fitted to the training data when the
policy is built: the dataset's action min/max widened by ``action_range_margin_m`` plus the augmentation's
translation (``fit_action_range``), and written back into the config so a saved policy keeps it. A range much
wider than the data wastes the diffusion head's precision (see docs/policy.md). The
normaliser steps stay in the pipelines so that LeRobot's processor overrides (``normalizer_processor``,
``unnormalizer_processor``) keep working.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.optim import AdamWConfig, DiffuserSchedulerConfig
from lerobot.utils.constants import ACTION

from lerobot_lidea.dataset import contract

RANDOM_INIT_BACKBONE = "random-init"
# RISE-2's fixed action range (base frame, m): the workspace plus its 0.2 m / 30 deg augmentation.
RISE2_ACTION_XYZ_MIN = (-0.3, -1.0, -0.35)
RISE2_ACTION_XYZ_MAX = (1.5, 1.0, 1.2)
DINOV3_PATCH_SIZE = 16
ENSEMBLE_MODES = ("new", "old", "avg", "act", "hato")
CLOUD_POINT_CHANNELS = {"xyz": 3, "xyzrgb": 6}  # `cloud_point_features` → the cloud encoder's input width
TOKEN_POSITIONS = ("lattice", "centroid")


def _random_vision_config() -> dict:
    return {
        "hidden_size": 96,
        "num_hidden_layers": 2,
        "num_attention_heads": 2,
        "intermediate_size": 384,
        "num_register_tokens": 4,
        "patch_size": 16,
    }


@PreTrainedConfig.register_subclass("lidea")
@dataclass
class LideaConfig(PreTrainedConfig):
    """LIDEA: hybrid point cloud + routed dense DINOv3 features → sparse 3D transformer → diffusion chunk.

    Args (selection; every field is a ``--policy.<name>`` flag):
        chunk_size: actions per predicted chunk (absolute TCP poses, 10-D each).
        n_action_steps: actions executed from a chunk before re-planning (RISE-2's
            ``deploy.num_inference_steps``).
        temporal_ensemble_mode: None = plain action queue; else RISE-2's ensembling of overlapping chunks:
            "new" (latest chunk wins), "old" (oldest wins), "avg", "act" (weights
            ``exp(-act_ensemble_decay*age)``), "hato" (``0.5**age``).
        vision_backbone: DINOv3 hub id or local path, or ``"random-init"`` (random init from
            ``random_vision_config``, seeded, for tests and the CPU preset).
        human_encoder / robot_encoder: E_H / E_R (outputs of the distillation); None = ``vision_backbone``.
        human_sampling_ratio: target share of human samples in the loss (None = as sampled from the dataset).
        gripper_command_widths: (shut, open) widths in metres for a binary gripper: every predicted width
            snaps to the nearer of the two, as a demo's commands are one or the other; None = the widths as
            predicted (a chunk unsure *when* to close otherwise commands half-shut jaws).
    """

    # Inputs / outputs.
    n_obs_steps: int = 1
    chunk_size: int = 20
    n_action_steps: int = 20
    temporal_ensemble_mode: str | None = None
    act_ensemble_decay: float = 0.01
    gripper_command_widths: tuple[float, float] | None = None
    camera: str = contract.DEFAULT_CAMERA

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ENV": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    # Action normalisation (base frame, metres): a fixed range, or None = fitted to the dataset's action
    # min/max widened by `action_range_margin_m` + `augment_translation_m` (see `fit_action_range`).
    action_xyz_min: tuple[float, float, float] | None = None
    action_xyz_max: tuple[float, float, float] | None = None
    action_range_margin_m: float = 0.05
    gripper_width_max: float = 0.1

    # Hybrid point cloud (the lidea_filter_and_fill pre-processor step; base frame, metres).
    depth_unit: str = "mm"
    robot_description: str = "builtin:rizon4_2f85"
    robot_filter_margin: float = 0.01
    # Order of a live arm's raw `observation.state` (lerobot-rollout, the lidea_raw_arm_observation step):
    # `<name>.pos` scalars of lerobot_lidea/dataset/raw_arm_layout.py, the joints named as in
    # `robot_description`. None = that module's default order for the description's arm joints.
    raw_state_names: list[str] | None = None
    # Filter-and-fill stages, on by default; off = the paper's Table IV ablations (lidea-benchmark).
    filter_robot: bool = True
    filter_human: bool = True
    fill_gripper: bool = True
    workspace_min: tuple[float, float, float] = (0.0, -0.7, -0.05)
    workspace_max: tuple[float, float, float] = (1.2, 0.7, 0.9)
    voxel_size: float = 0.005
    max_points: int = 40000
    # Spacing of the virtual gripper's surface samples; None = `voxel_size` (one sample per voxel). A coarser
    # spacing keeps the gripper from outnumbering the objects' voxels in a low-resolution cloud.
    gripper_point_spacing: float | None = None
    # Training only: a folder of precomputed background clouds (lerobot_lidea.processors.cloud_cache) that
    # training batches read instead of filtering their frames; built with the settings above.
    hybrid_cloud_cache: str | None = None

    # Dense 2D encoder (frozen DINOv3, routed by embodiment).
    vision_backbone: str = "facebook/dinov3-vitb16-pretrain-lvd1689m"
    human_encoder: str | None = None
    robot_encoder: str | None = None
    random_vision_config: dict = field(default_factory=_random_vision_config)
    random_vision_seed: int = 0
    image_size: tuple[int, int] = (288, 512)
    vision_feature_dim: int | None = None  # ViT width; None = read from the backbone's config
    image_feature_dim: int = 128
    dense_feature_cache: str | None = None

    # Sparse 3D encoders (MinkowskiEngine semantics, pure PyTorch).
    # Per-voxel input of the cloud encoder: "xyz" (RISE-2: colour reaches the cloud only through the dense
    # features) or "xyzrgb" (RISE's coloured points: the voxel's mean colour too).
    cloud_point_features: str = "xyz"
    cloud_stem_channels: int = 32
    cloud_encoder_planes: tuple[int, ...] = (32, 64, 128, 128)
    cloud_feature_dim: int = 128
    aligner_mlp_channels: tuple[int, ...] = (256, 256)  # after concat [image, cloud] features
    scene_encoder_planes: tuple[int, ...] = (256, 256, 512, 512)
    # Strides of the scene encoder's stages; the token cell is 4 * prod(strides[1:]) voxels (RISE-2: 32 voxels
    # = 16 cm at 5 mm).
    scene_encoder_strides: tuple[int, ...] = (4, 2, 2, 2)

    # Where a token sits for its position code: "lattice" (RISE-2: the corner of its token cell) or "centroid"
    # (the mean of its voxels, so a token cell's content is located below the cell size).
    token_positions: str = "lattice"

    # Readout transformer.
    # Add the tokens' position codes to the attention values too (RISE-2 adds them to the keys only, so the
    # readout learns *which* token matters but not *where* it is, other than through the features).
    readout_value_positions: bool = False
    hidden_dim: int = 512
    max_num_tokens: int = 150
    num_heads: int = 8
    num_layers: int = 4
    dim_feedforward: int = 2048
    dropout: float = 0.1

    # Diffusion head (ConditionalUnet1D + DDIM).
    down_dims: tuple[int, ...] = (256, 512)
    kernel_size: int = 5
    n_groups: int = 8
    diffusion_step_embed_dim: int = 256
    use_film_scale_modulation: bool = True
    gradient_checkpointing: bool = False
    num_train_timesteps: int = 100
    num_inference_steps: int = 20
    beta_schedule: str = "squaredcos_cap_v2"
    clip_sample: bool = True
    prediction_type: str = "epsilon"
    # Also condition the head on the TCP state (normalised like the actions). RISE-2 does not; the state is
    # embodiment-agnostic here (the robot's TCP, or a human frame's fitted virtual gripper).
    state_condition: bool = False
    # Auxiliary loss (not in RISE-2): an MLP on the condition regresses the normalised chunk, weighted by this
    # factor (0 = off). It supervises the scene path directly; the diffusion loss reaches it only through the
    # noisy samples' denoising (docs/policy.md, "Seventh round").
    action_regression_weight: float = 0.0
    # Where the executed chunk comes from: "diffusion" (the head's DDIM samples, as RISE-2) or "regression"
    # (the regressor's deterministic chunk; needs `action_regression_weight` > 0 at training).
    action_inference: str = "diffusion"
    # Centre the geometry on the TCP: the cloud, the patch centres and the action positions are expressed
    # relative to the current TCP position (base-frame axes), so "move to that object" is the same target
    # wherever the gripper is. The action range becomes symmetric (see `fit_action_range`).
    tcp_centred: bool = False

    # Training augmentation (RISE-2): rigid transform about the cloud centroid, colour jitter of DINO input.
    augment_translation_m: float = 0.2
    augment_rotation_deg: float = 30.0
    color_jitter: tuple[float, float, float, float] = (0.4, 0.4, 0.2, 0.1)
    color_jitter_p: float = 0.2

    # Mixed human + robot training.
    human_sampling_ratio: float | None = None

    # Optimiser preset (RISE-2: AdamW, cosine with warm-up, no gradient clipping).
    optimizer_lr: float = 3e-4
    optimizer_betas: tuple[float, float] = (0.95, 0.999)
    optimizer_weight_decay: float = 1e-6
    optimizer_grad_clip_norm: float = 0.0
    scheduler_warmup_steps: int = 2000
    # Exponential moving average of the weights for inference (Diffusion Policy's EMA; not in RISE-2): after
    # update n the average moves with decay min(ema_max_decay, 1 - (1 + n) ** -ema_power). None = off.
    ema_max_decay: float | None = None
    ema_power: float = 0.75

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError(f"`n_obs_steps` must be 1 (RISE-2 uses one frame), got {self.n_obs_steps}.")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"`n_action_steps` must be in [1, chunk_size={self.chunk_size}], got {self.n_action_steps}."
            )
        if self.temporal_ensemble_mode is not None and self.temporal_ensemble_mode not in ENSEMBLE_MODES:
            raise ValueError(
                f"`temporal_ensemble_mode` must be None or one of {ENSEMBLE_MODES}, "
                f"got {self.temporal_ensemble_mode!r}."
            )
        if self.gripper_command_widths is not None and not (
            len(self.gripper_command_widths) == 2
            and 0.0 <= self.gripper_command_widths[0] < self.gripper_command_widths[1]
        ):
            raise ValueError(
                "`gripper_command_widths` must be None or (shut, open) widths in metres with "
                f"0 <= shut < open, got {self.gripper_command_widths}."
            )
        if self.chunk_size % (2 ** (len(self.down_dims) - 1)) != 0:
            raise ValueError(
                f"`chunk_size`={self.chunk_size} must be divisible by 2**(len(down_dims)-1) for the U-Net "
                f"(down_dims={self.down_dims})."
            )
        if (self.action_xyz_min is None) != (self.action_xyz_max is None):
            raise ValueError(
                "`action_xyz_min` and `action_xyz_max` must both be set (a fixed range) or both be None "
                f"(fitted to the dataset), got {self.action_xyz_min} and {self.action_xyz_max}."
            )
        if self.action_xyz_min is not None and (
            len(self.action_xyz_min) != 3
            or len(self.action_xyz_max) != 3
            or any(lo >= hi for lo, hi in zip(self.action_xyz_min, self.action_xyz_max, strict=True))
        ):
            raise ValueError(
                f"`action_xyz_min` {self.action_xyz_min} must be 3 values below `action_xyz_max` "
                f"{self.action_xyz_max}."
            )
        if not self.action_range_margin_m >= 0:
            raise ValueError(f"`action_range_margin_m` must be >= 0 m, got {self.action_range_margin_m}.")
        if self.gripper_point_spacing is not None and not self.gripper_point_spacing > 0:
            raise ValueError(
                "`gripper_point_spacing` must be > 0 m or None (= voxel_size), "
                f"got {self.gripper_point_spacing}."
            )
        if self.hybrid_cloud_cache is not None and not self.hybrid_cloud_cache.strip():
            raise ValueError("`hybrid_cloud_cache` must be a cache folder or None, got an empty string.")
        if any(s % self.patch_size for s in self.image_size):
            raise ValueError(
                f"`image_size` {self.image_size} must be a multiple of the patch size {self.patch_size}."
            )
        if self.human_sampling_ratio is not None and not 0.0 <= self.human_sampling_ratio <= 1.0:
            raise ValueError(f"`human_sampling_ratio` must be in [0, 1], got {self.human_sampling_ratio}.")
        if self.depth_unit not in ("mm", "m"):
            raise ValueError(
                f"`depth_unit` must be 'mm' or 'm' (LeRobot's depth_output_unit), got {self.depth_unit!r}."
            )
        if self.token_positions not in TOKEN_POSITIONS:
            raise ValueError(
                f"`token_positions` must be one of {TOKEN_POSITIONS}, got {self.token_positions!r}."
            )
        if self.cloud_point_features not in CLOUD_POINT_CHANNELS:
            raise ValueError(
                f"`cloud_point_features` must be one of {sorted(CLOUD_POINT_CHANNELS)}, "
                f"got {self.cloud_point_features!r}."
            )
        if (
            len(self.scene_encoder_strides) != len(self.scene_encoder_planes)
            or min(self.scene_encoder_strides) < 1
        ):
            raise ValueError(
                f"`scene_encoder_strides` {self.scene_encoder_strides} must hold one stride >= 1 per "
                f"stage of `scene_encoder_planes` {self.scene_encoder_planes}."
            )
        if not self.action_regression_weight >= 0:
            raise ValueError(f"`action_regression_weight` must be >= 0, got {self.action_regression_weight}.")
        if self.action_inference not in ("diffusion", "regression"):
            raise ValueError(
                f"`action_inference` must be 'diffusion' or 'regression', got {self.action_inference!r}."
            )
        if self.action_inference == "regression" and not self.action_regression_weight > 0:
            raise ValueError("`action_inference='regression'` needs `action_regression_weight` > 0.")
        if self.ema_max_decay is not None and not 0.0 < self.ema_max_decay < 1.0:
            raise ValueError(f"`ema_max_decay` must be None or in (0, 1), got {self.ema_max_decay}.")
        if not self.ema_power > 0:
            raise ValueError(f"`ema_power` must be > 0, got {self.ema_power}.")
        if self.prediction_type not in ("epsilon", "sample"):
            raise ValueError(
                f"`prediction_type` must be 'epsilon' or 'sample', got {self.prediction_type!r}."
            )

    def fit_action_range(self, dataset_stats: dict[str, dict] | None) -> None:
        """Set ``action_xyz_min/max`` from the dataset's action min/max if they are None (no-op otherwise).

        The range is widened on every axis by ``action_range_margin_m + augment_translation_m``; rotations
        of the augmentation move targets further, which DDIM's ``clip_sample`` tolerates for those samples.
        With ``tcp_centred`` the range is ± the widened range's extent (targets relative to the TCP).
        """
        if self.action_xyz_min is not None:
            return
        stats = (dataset_stats or {}).get(ACTION, {})
        if "min" not in stats or "max" not in stats:
            logging.warning(
                "lidea: no dataset action min/max to fit the action range to (a policy built without a "
                "dataset); using RISE-2's fixed range %s..%s m. Set --policy.action_xyz_min/max to choose.",
                RISE2_ACTION_XYZ_MIN,
                RISE2_ACTION_XYZ_MAX,
            )
            self.action_xyz_min, self.action_xyz_max = RISE2_ACTION_XYZ_MIN, RISE2_ACTION_XYZ_MAX
            return
        margin = self.action_range_margin_m + self.augment_translation_m
        low = [float(v) - margin for v in list(stats["min"])[:3]]
        high = [float(v) + margin for v in list(stats["max"])[:3]]
        if self.tcp_centred:
            # A target is at most the action range's extent away from a TCP inside that range.
            extent = [hi - lo for lo, hi in zip(low, high, strict=True)]
            low, high = [-e for e in extent], extent
        self.action_xyz_min, self.action_xyz_max = tuple(low), tuple(high)

    @property
    def uses_random_backbone(self) -> bool:
        return self.vision_backbone == RANDOM_INIT_BACKBONE

    @property
    def patch_size(self) -> int:
        return (
            int(self.random_vision_config.get("patch_size", 16))
            if self.uses_random_backbone
            else DINOV3_PATCH_SIZE
        )

    @property
    def feature_grid(self) -> tuple[int, int]:
        """(h, w) of the dense patch-feature map."""
        return self.image_size[0] // self.patch_size, self.image_size[1] // self.patch_size

    @property
    def rgb_key(self) -> str:
        return contract.rgb_key(self.camera)

    @property
    def depth_key(self) -> str:
        return contract.depth_key(self.camera)

    @property
    def required_input_keys(self) -> tuple[str, ...]:
        """Observation keys every frame needs (robot frames also need joints, human frames the hand mask; the
        filter-and-fill step checks those per frame; no embodiment key = robot, as in deployment)."""
        return (
            self.rgb_key,
            self.depth_key,
            contract.intrinsics_key(self.camera),
            contract.extrinsics_key(self.camera),
            contract.STATE_KEY,
        )

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        return DiffuserSchedulerConfig(name="cosine", num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        """Check the data contract's keys are inputs and the action is the 10-D TCP vector."""
        missing = [key for key in self.required_input_keys if key not in (self.input_features or {})]
        if missing:
            raise ValueError(
                f"LIDEA needs the data-contract observation keys {missing} among `input_features` "
                f"(have {sorted(self.input_features or {})}); see lerobot_lidea/dataset/contract.py."
            )
        action = (self.output_features or {}).get(ACTION)
        if (
            action is None
            or action.type is not FeatureType.ACTION
            or tuple(action.shape) != (contract.STATE_DIM,)
        ):
            raise ValueError(
                f"LIDEA predicts `{ACTION}` of shape ({contract.STATE_DIM},) = [xyz, rot6d, width]; "
                f"got output_features={self.output_features}."
            )

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
