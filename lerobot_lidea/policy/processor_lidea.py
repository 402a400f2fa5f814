"""Pre/post-processor pipelines of the LIDEA policy (``make_lidea_pre_post_processors``).

Pre-processor (standard step names kept, so LeRobot's CLI overrides apply):
    rename_observations_processor → to_batch_processor → lidea_raw_arm_observation (a live arm's raw state →
    contract keys) → lidea_filter_and_fill (hybrid cloud, on the CPU, from the state/joints/depth) →
    device_processor → normalizer_processor (IDENTITY for every feature type, see ``configuration_lidea``) →
    lidea_dense_features (frozen E_H / E_R, on the policy device).
Post-processor: unnormalizer_processor → device_processor (cpu). The policy already returns metres.

Training and deployment run this same pipeline, so the point cloud and the features are built by one code
path. The caches (``dense_feature_cache``, ``hybrid_cloud_cache``) are read only by batches that carry the
dataset's frame ``index``, i.e. training batches.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.policy.dense_features_step import DenseFeaturesProcessorStep
from lerobot_lidea.processors.cloud_cache import dataset_fingerprint
from lerobot_lidea.processors.filter_and_fill import FilterAndFillProcessorStep, robot_arm_joint_names
from lerobot_lidea.processors.raw_arm_observation import RawArmObservationStep

if TYPE_CHECKING:
    from lerobot.datasets import LeRobotDatasetMetadata


def make_filter_and_fill_step(
    config: LideaConfig, training: bool = True, dataset_meta: LeRobotDatasetMetadata | None = None
) -> FilterAndFillProcessorStep:
    """``training=False`` leaves out the hybrid-cloud cache; with ``dataset_meta`` (the training dataset's)
    the cache must have been built from that dataset."""
    cache = config.hybrid_cloud_cache if training else None
    return FilterAndFillProcessorStep(
        camera=config.camera,
        depth_unit=config.depth_unit,
        robot_description=config.robot_description,
        robot_margin=config.robot_filter_margin,
        workspace_min=list(config.workspace_min),
        workspace_max=list(config.workspace_max),
        voxel_size=config.voxel_size,
        max_points=config.max_points,
        gripper_point_spacing=config.gripper_point_spacing or config.voxel_size,
        filter_robot=config.filter_robot,
        filter_human=config.filter_human,
        fill_gripper=config.fill_gripper,
        hybrid_cloud_cache=cache,
        cache_dataset=dataset_fingerprint(dataset_meta) if cache and dataset_meta is not None else None,
    )


def make_raw_arm_observation_step(config: LideaConfig) -> RawArmObservationStep:
    """Raw layout ``config.raw_state_names``; joints = the arm joints of ``config.robot_description``."""
    return RawArmObservationStep(
        camera=config.camera,
        joint_names=robot_arm_joint_names(config.robot_description),
        raw_state_names=config.raw_state_names,
    )


def make_dense_features_step(config: LideaConfig, training: bool = True) -> DenseFeaturesProcessorStep:
    """E_R = ``robot_encoder`` and E_H = ``human_encoder``, each defaulting to ``vision_backbone``.

    ``training=False`` leaves out what only training uses (colour jitter, the feature cache).
    """
    return DenseFeaturesProcessorStep(
        camera=config.camera,
        robot_encoder=config.robot_encoder or config.vision_backbone,
        human_encoder=config.human_encoder or config.vision_backbone,
        random_vision_config=dict(config.random_vision_config) if config.uses_random_backbone else None,
        random_vision_seed=config.random_vision_seed,
        image_size=list(config.image_size),
        color_jitter=list(config.color_jitter),
        color_jitter_p=config.color_jitter_p if training else 0.0,
        feature_cache=config.dense_feature_cache if training else None,
    )


def make_lidea_pre_post_processors(
    config: LideaConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    dataset_meta: LeRobotDatasetMetadata | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """``dataset_meta`` defaults to the metadata ``make_policy`` attached to ``config`` (lerobot-train)."""
    steps = make_default_policy_processor_steps(config, dataset_stats)
    dataset_meta = (
        dataset_meta if dataset_meta is not None else getattr(config, "_runtime_dataset_meta", None)
    )
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        # Live arm observations (lerobot-rollout) carry one flat raw state: split into the contract keys.
        make_raw_arm_observation_step(config),
        make_filter_and_fill_step(config, dataset_meta=dataset_meta),
        steps.to_device,
        steps.normalize,
        make_dense_features_step(config),
    ]
    return make_policy_processor_pipelines(input_steps, [steps.unnormalize, steps.to_cpu])
