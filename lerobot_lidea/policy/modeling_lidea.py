"""LIDEA policy: RISE-2 on the hybrid point cloud and embodiment-routed dense DINOv3 features.

Batch (after ``make_lidea_pre_post_processors``' pre-processor; B = batch, N = max points):
    ``observation.pointcloud`` (B, N, 6) + ``observation.pointcloud_mask`` (B, N): hybrid cloud, base frame;
    ``observation.dense_features.<cam>`` (B, D, h, w): frozen E_H / E_R patch features;
    ``observation.images.<cam>_depth`` (B, 1, H, W), ``observation.camera.<cam>.K`` (B, 9),
    ``observation.camera.<cam>.T_base_cam`` (B, 16): for the 3D patch centres;
    ``observation.embodiment`` (B, 1); training: ``action`` (B, chunk, 10) absolute base-frame TCP poses.

Pipeline: [training: rigid augmentation of cloud, patch centres and actions] → voxelise (``voxel_size``) →
sparse cloud encoder (tensor stride 4) → spatial aligner (3-NN interpolation of projected patch features,
shared MLP over the batch) → sparse scene encoder (stride 32) → ≤ ``max_num_tokens`` tokens/sample + 3D
sin/cos codes → readout transformer → ConditionalUnet1D + DDIM over the normalised chunk.
"""

from __future__ import annotations

import copy
from collections import deque
from typing import TYPE_CHECKING, Any

import torch
from huggingface_hub import ModelCard
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION
from torch import Tensor, nn
from torch.nn import functional as F

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.policy.action_ensemble import ChunkEnsembler
from lerobot_lidea.policy.action_normalization import ActionNormalizer
from lerobot_lidea.policy.augmentation import random_rigid_transforms, transform_points, transform_tcp_vectors
from lerobot_lidea.policy.batch_validation import validate_batch
from lerobot_lidea.policy.configuration_lidea import CLOUD_POINT_CHANNELS, LideaConfig
from lerobot_lidea.policy.dense_encoder import backbone_feature_dim
from lerobot_lidea.policy.dense_features_step import dense_features_key
from lerobot_lidea.policy.diffusion_head import DiffusionActionHead
from lerobot_lidea.policy.encoder_routing import embodiment_ids
from lerobot_lidea.policy.model_card import render_model_card
from lerobot_lidea.policy.position_encoding import SparsePositionalEncoding
from lerobot_lidea.policy.sparse import SparseVoxels, cloud_encoder, scene_encoder, sparse_quantize
from lerobot_lidea.policy.spatial_aligner import SpatialAligner, patch_centres
from lerobot_lidea.policy.transformer import ReadoutTransformer
from lerobot_lidea.processors.filter_and_fill import DEPTH_SCALE_TO_M

if TYPE_CHECKING:
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata


def mixing_weights(embodiment: Tensor, human_ratio: float | None) -> Tensor:
    """Per-sample loss weights (mean 1) giving human samples ``human_ratio`` of the batch loss.

    LeRobot 0.6.1's trainer always draws batches with its own ``EpisodeAwareSampler``, so the human:robot
    ratio is realised as importance weights on the per-sample loss; a batch with a single embodiment keeps
    uniform weights.
    """
    weights = torch.ones(len(embodiment), device=embodiment.device)
    if human_ratio is None:
        return weights
    is_human = embodiment == int(Embodiment.HUMAN)
    num_human = int(is_human.sum())
    num_robot = len(embodiment) - num_human
    if num_human and num_robot:
        weights[is_human] = human_ratio * len(embodiment) / num_human
        weights[~is_human] = (1.0 - human_ratio) * len(embodiment) / num_robot
    return weights


def token_centroids(voxels: SparseVoxels, scene: SparseVoxels) -> Tensor:
    """(T, 3) mean voxel-centre coordinate (base-voxel units) of each ``scene`` token's cell, from the
    stride-1 ``voxels`` the scene was encoded from (strided cells are floor cells, so ``scene.coords`` are the
    unique cells of ``voxels`` at ``scene.stride`` in the same sorted order)."""
    cells, cell_of_voxel, _ = voxels.strided_coords(scene.stride)
    if not torch.equal(cells, scene.coords):
        raise RuntimeError("scene tokens are not the strided cells of the voxels they were encoded from")
    centres = voxels.coords[:, 1:].to(voxels.feats.dtype) + 0.5
    sums = centres.new_zeros(len(cells), 3).index_add_(0, cell_of_voxel, centres)
    counts = torch.bincount(cell_of_voxel, minlength=len(cells)).clamp_min(1)
    return sums / counts[:, None]


def batch_tokens(
    scene: SparseVoxels, max_tokens: int, encoding: SparsePositionalEncoding, positions: Tensor | None = None
) -> tuple[Tensor, Tensor, Tensor]:
    """First ``max_tokens`` voxels per sample (lattice order) → tokens, position codes (B, T, d), pad mask.

    ``positions`` (N, 3) base-voxel units, one per scene voxel; None = the voxels' lattice coordinates."""
    batch_index = scene.batch_index
    counts = torch.bincount(batch_index, minlength=scene.batch_size)
    num_tokens = max(1, min(max_tokens, int(counts.max()) if len(counts) else 0))
    rank = (
        torch.arange(len(batch_index), device=batch_index.device) - (counts.cumsum(0) - counts)[batch_index]
    )
    keep = rank < num_tokens
    rows, slots = batch_index[keep], rank[keep]
    dim = scene.feats.shape[1]
    tokens = scene.feats.new_zeros(scene.batch_size, num_tokens, dim)
    codes = scene.feats.new_zeros(scene.batch_size, num_tokens, dim)
    padding = torch.ones(scene.batch_size, num_tokens, dtype=torch.bool, device=batch_index.device)
    tokens[rows, slots] = scene.feats[keep]
    codes[rows, slots] = encoding((scene.coords[:, 1:] if positions is None else positions)[keep])
    padding[rows, slots] = False
    return tokens, codes, padding


def shift_positions(tcp: Tensor, offset: Tensor) -> Tensor:
    """(B, T, 10) ``[xyz, rot6d, width]`` poses with ``offset`` (B, 1, 3) added to their positions."""
    return torch.cat([tcp[..., :3] + offset, tcp[..., 3:]], dim=-1)


class LideaModel(nn.Module):
    """Observation encoder + diffusion head (all trainable parts of the policy)."""

    def __init__(self, config: LideaConfig):
        super().__init__()
        self.config = config
        self.image_projection = nn.Linear(config.vision_feature_dim, config.image_feature_dim)
        self.cloud_encoder = cloud_encoder(
            config.cloud_feature_dim,
            config.cloud_stem_channels,
            config.cloud_encoder_planes,
            in_channels=CLOUD_POINT_CHANNELS[config.cloud_point_features],
        )
        self.aligner = SpatialAligner(
            config.image_feature_dim, config.cloud_feature_dim, config.aligner_mlp_channels
        )
        self.scene_encoder = scene_encoder(
            self.aligner.out_channels,
            config.hidden_dim,
            config.scene_encoder_planes,
            config.scene_encoder_strides,
        )
        self.position_encoding = SparsePositionalEncoding(config.hidden_dim)
        self.transformer = ReadoutTransformer(
            config.hidden_dim,
            config.num_heads,
            config.num_layers,
            config.dim_feedforward,
            config.dropout,
            config.readout_value_positions,
        )
        state_dim = contract.STATE_DIM if config.state_condition else 0
        cond_dim = config.hidden_dim + state_dim
        self.head = DiffusionActionHead(config, cond_dim=cond_dim)
        self.action_regressor = (
            nn.Sequential(
                nn.Linear(cond_dim, cond_dim),
                nn.Mish(),
                nn.Linear(cond_dim, config.chunk_size * config.action_feature.shape[0]),
            )
            if config.action_regression_weight > 0
            else None
        )
        self.action_normalizer = ActionNormalizer(
            config.action_xyz_min, config.action_xyz_max, config.gripper_width_max
        )

    def observation_geometry(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Cloud xyz (B, N, 3), its mask, patch centres (B, P, 3) and their validity, base frame, metres."""
        cfg = self.config
        cloud = batch[contract.POINTCLOUD_KEY][..., :3].float()
        mask = batch[contract.POINTCLOUD_MASK_KEY]
        depth_m = batch[cfg.depth_key].float() * DEPTH_SCALE_TO_M[cfg.depth_unit]
        K = batch[contract.intrinsics_key(cfg.camera)].float().view(-1, 3, 3)
        T_base_cam = batch[contract.extrinsics_key(cfg.camera)].float().view(-1, 4, 4)
        centres, centres_valid = patch_centres(depth_m, K, T_base_cam, cfg.feature_grid)
        return cloud, mask, centres, centres_valid

    def voxelize(self, batch: dict[str, Tensor], cloud: Tensor, mask: Tensor) -> SparseVoxels:
        """The valid points of the (possibly moved) cloud (B, N, 3) as voxels carrying
        ``cloud_point_features`` (the colours come from the batch's cloud)."""
        rows, columns = mask.nonzero(as_tuple=True)
        points = cloud[rows, columns]
        features = None
        if self.config.cloud_point_features == "xyzrgb":
            colors = batch[contract.POINTCLOUD_KEY][rows, columns, 3:6].float()
            features = torch.cat([points, colors], dim=1)
        return sparse_quantize(points, rows, self.config.voxel_size, len(cloud), features)

    def encode(
        self, batch: dict[str, Tensor], cloud: Tensor, mask: Tensor, centres: Tensor, centres_valid: Tensor
    ) -> tuple[Tensor, dict[str, float]]:
        """Readout (B, hidden) from the (possibly augmented) geometry and the dense features."""
        cfg = self.config
        batch_size = len(cloud)
        voxels = self.voxelize(batch, cloud, mask)
        cloud_features = self.cloud_encoder(voxels)
        dense = batch[dense_features_key(cfg.camera)].float()
        patch_features = self.image_projection(dense.flatten(2).transpose(1, 2))
        fused = self.aligner(cloud_features, patch_features, centres / cfg.voxel_size, centres_valid)
        scene = self.scene_encoder(fused)
        centroids = token_centroids(voxels, scene) if cfg.token_positions == "centroid" else None
        tokens, positions, padding = batch_tokens(
            scene, cfg.max_num_tokens, self.position_encoding, centroids
        )
        stats = {
            "voxels_per_sample": len(voxels.coords) / batch_size,
            "tokens_per_sample": float((~padding).sum()) / batch_size,
        }
        return self.transformer(tokens, positions, padding), stats

    def augmentation(self, cloud: Tensor, mask: Tensor) -> Tensor:
        """(B, 4, 4) random rigid transforms about each sample's cloud centroid."""
        weights = mask.to(cloud.dtype)[..., None]
        centroids = (cloud * weights).sum(1) / weights.sum(1).clamp_min(1.0)
        return random_rigid_transforms(
            centroids, self.config.augment_translation_m, self.config.augment_rotation_deg
        )

    def condition(self, readout: Tensor, state: Tensor) -> Tensor:
        """The diffusion head's global condition: the readout, plus the normalised TCP state (the robot's, or
        a human frame's fitted virtual gripper) with ``state_condition``."""
        if not self.config.state_condition:
            return readout
        return torch.cat([readout, self.action_normalizer.normalize(state)], dim=-1)

    def encode_condition(
        self,
        batch: dict[str, Tensor],
        cloud: Tensor,
        mask: Tensor,
        centres: Tensor,
        centres_valid: Tensor,
        state: Tensor,
    ) -> tuple[Tensor, Tensor, dict[str, float]]:
        """The head's condition, the geometry's origin (B, 1, 3) and encoder stats.

        The origin is the TCP position with ``tcp_centred`` (cloud, patch centres, state and actions are then
        relative to it), else zero (base frame).
        """
        origin = state[:, None, :3] if self.config.tcp_centred else torch.zeros_like(state[:, None, :3])
        readout, stats = self.encode(batch, cloud - origin, mask, centres - origin, centres_valid)
        return self.condition(readout, shift_positions(state[:, None], -origin)[:, 0]), origin, stats

    def compute_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Per-sample loss (B,) on the normalised, augmented chunk: diffusion (+ the weighted regression)."""
        cloud, mask, centres, centres_valid = self.observation_geometry(batch)
        actions = batch[ACTION].float()
        state = batch[contract.STATE_KEY].float()
        if self.training and (self.config.augment_translation_m > 0 or self.config.augment_rotation_deg > 0):
            transforms = self.augmentation(cloud, mask)
            cloud = transform_points(transforms, cloud)
            centres = transform_points(transforms, centres)
            actions = transform_tcp_vectors(transforms, actions)
            state = transform_tcp_vectors(transforms, state[:, None])[:, 0]
        cond, origin, stats = self.encode_condition(batch, cloud, mask, centres, centres_valid, state)
        target = self.normalized_target(actions, origin)
        loss = self.head.loss(target, cond)
        if self.action_regressor is not None:
            regressed = self.regressed_chunk(cond)
            regression = F.mse_loss(regressed, target, reduction="none").mean(dim=(1, 2))
            stats["loss_action_regression"] = float(regression.detach().mean())
            loss = loss + self.config.action_regression_weight * regression
        return loss, stats

    def regressed_chunk(self, cond: Tensor) -> Tensor:
        """The regressor's normalised chunk (B, chunk, 10) from the head's condition."""
        return self.action_regressor(cond).view(len(cond), self.config.chunk_size, -1)

    def normalized_target(self, actions: Tensor, origin: Tensor) -> Tensor:
        """(B, T, 10) base-frame poses → the head's normalised target, relative to ``origin`` (B, 1, 3)."""
        return self.action_normalizer.normalize(shift_positions(actions, -origin))

    @torch.no_grad()
    def generate_actions(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """(B, chunk, 10) absolute base-frame TCP poses."""
        state = batch[contract.STATE_KEY].float()
        cond, origin, _ = self.encode_condition(batch, *self.observation_geometry(batch), state)
        if self.config.action_inference == "regression":
            chunk = self.regressed_chunk(cond).clamp(-1.0, 1.0)
        else:
            chunk = self.head.sample(cond, noise=noise)
        return shift_positions(self.action_normalizer.unnormalize(chunk), origin)


class LideaPolicy(PreTrainedPolicy):
    """LeRobot policy wrapper: validation, human:robot loss mixing, action queue / chunk ensembling."""

    config_class = LideaConfig
    name = "lidea"

    def __init__(
        self, config: LideaConfig, dataset_stats: dict[str, dict[str, Tensor]] | None = None, **kwargs: Any
    ):
        super().__init__(config)
        config.validate_features()
        config.fit_action_range(dataset_stats)
        if config.vision_feature_dim is None:
            config.vision_feature_dim = backbone_feature_dim(
                config.robot_encoder or config.vision_backbone, config.random_vision_config
            )
        self.config = config
        self.model = LideaModel(config)
        # The weights' moving average (`ema_max_decay`): in the checkpoint beside the trained weights, so a
        # resumed run goes on averaging; inference uses it.
        self.ema_model = copy.deepcopy(self.model).requires_grad_(False) if config.ema_max_decay else None
        if self.ema_model is not None:
            self.register_buffer("ema_updates", torch.zeros((), dtype=torch.long))
        self.reset()

    @property
    def inference_model(self) -> LideaModel:
        """The model actions are sampled from: the moving average if kept, else the trained weights."""
        return self.model if self.ema_model is None else self.ema_model

    def get_optim_params(self) -> Any:
        return self.model.parameters()

    @torch.no_grad()
    def update(self) -> None:
        """After each optimiser step (``lerobot-train`` calls it): move the average towards the weights."""
        if self.ema_model is None:
            return
        self.ema_updates += 1
        warm_up = 1.0 - (1.0 + float(self.ema_updates)) ** -self.config.ema_power
        decay = min(self.config.ema_max_decay, warm_up)
        torch._foreach_lerp_(list(self.ema_model.parameters()), list(self.model.parameters()), 1.0 - decay)
        for average, current in zip(self.ema_model.buffers(), self.model.buffers(), strict=True):
            average.copy_(current)

    def reset(self) -> None:
        """Start of an episode: drop queued actions and ensembled chunks."""
        self._action_queue: deque[Tensor] = deque(maxlen=self.config.n_action_steps)
        self._ensembler = (
            ChunkEnsembler(
                self.config.temporal_ensemble_mode,
                self.config.chunk_size,
                self.config.n_action_steps,
                self.config.act_ensemble_decay,
            )
            if self.config.temporal_ensemble_mode
            else None
        )

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """(B, chunk_size, 10) absolute base-frame TCP poses (un-normalised)."""
        validate_batch(batch, self.config, with_action=False)
        return self.gripper_command(self.inference_model.generate_actions(batch, noise=noise))

    def gripper_command(self, actions: Tensor) -> Tensor:
        """(..., 10) actions with each width snapped to the nearer `gripper_command_widths` (if set)."""
        if self.config.gripper_command_widths is None:
            return actions
        shut, opened = self.config.gripper_command_widths
        width = actions[..., -1:]
        return torch.cat([actions[..., :-1], torch.where(width > (shut + opened) / 2, opened, shut)], dim=-1)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """(B, 10) action for this step: from the queue (re-planning when empty) or the chunk ensembler."""
        if self._ensembler is not None:
            if self._ensembler.needs_chunk:
                self._ensembler.add(self.predict_action_chunk(batch, noise=noise))
            return self.gripper_command(self._ensembler.pop_action())  # averaged widths snap again
        if not self._action_queue:
            chunk = self.predict_action_chunk(batch, noise=noise)[:, : self.config.n_action_steps]
            self._action_queue.extend(chunk.transpose(0, 1))
        return self._action_queue.popleft()

    def generate_model_card(
        self,
        dataset_repo_id: str,
        model_type: str,
        license: str | None,
        tags: list[str] | None,
        cfg: TrainPipelineConfig | None = None,
        dataset_meta: LeRobotDatasetMetadata | None = None,
    ) -> ModelCard:
        """The LIDEA card (``hub_cards/lidea_policy_card.md``), used by ``push_model_to_hub``."""
        card = render_model_card(self, dataset_repo_id, license, tags, cfg, dataset_meta)
        card.validate()
        return card

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict[str, float]]:
        """Diffusion loss; ``reduction="none"`` gives the per-sample (B,) loss (LeRobot sample weighting)."""
        if reduction not in ("mean", "none"):
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
        batch_size = validate_batch(batch, self.config, with_action=True)
        embodiment = batch.get(contract.EMBODIMENT_KEY)
        ids = (
            torch.zeros(batch_size, dtype=torch.long, device=batch[ACTION].device)
            if embodiment is None
            else embodiment_ids(embodiment, batch_size)
        )
        per_sample, info = self.model.compute_loss(batch)
        weighted = per_sample * mixing_weights(ids, self.config.human_sampling_ratio)
        is_human = (ids == int(Embodiment.HUMAN)).to(per_sample.dtype)
        unweighted = per_sample.detach()
        # Every batch reports the same keys (ranks reduce metrics key by key): each embodiment's share of the
        # unweighted mean loss; averaged over steps, share / human_fraction is that embodiment's mean loss.
        info = {
            **info,
            "human_fraction": float(is_human.mean()),
            "loss_human_part": float((unweighted * is_human).mean()),
            "loss_robot_part": float((unweighted * (1 - is_human)).mean()),
        }
        loss = weighted if reduction == "none" else weighted.mean()
        info["loss"] = float(weighted.detach().mean())
        return loss, info
