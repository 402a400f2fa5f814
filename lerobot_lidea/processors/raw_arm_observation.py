"""``lidea_raw_arm_observation``: a live observation of a LeRobot arm → the LIDEA data-contract keys.

``lerobot-rollout`` hands the policy pre-processor the robot's scalar features as one ``observation.state``
(the raw layout of :mod:`lerobot_lidea.dataset.raw_arm_layout`) plus the camera images, the depth still
``uint16`` millimetres. This step splits the raw state into ``observation.state`` (TCP vector),
``observation.joints`` (the arm joints in ``joint_names`` order), ``observation.camera.<cam>.K`` /
``.T_base_cam``, converts depth to float32 millimetres (what ``LeRobotDataset`` yields) and adds the
robot-frame constants of the contract (embodiment 0, zero hand keypoints, empty hand mask). Observations that
already carry the contract keys (training batches) pass through unchanged, so the step can sit in the
``lidea`` pre-processor for both training and deployment. Nothing here is specific to one robot: the layout is
configuration (``joint_names``, ``raw_state_names``), by default the Flexiv Rizon 4's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.configs.types import FeatureType
from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.raw_arm_layout import raw_state_names, split_raw_state


@dataclass
@ProcessorStepRegistry.register("lidea_raw_arm_observation")
class RawArmObservationStep(ObservationProcessorStep):
    """Split a raw arm ``observation.state`` into the data contract's keys (identity on contract data).

    ``joint_names``: the arm joints (robot-description names, without ``.pos``) in the description's order,
    which ``observation.joints`` keeps. ``raw_state_names``: the order of the raw state; None = the default
    layout for ``joint_names`` and ``camera`` (:func:`~lerobot_lidea.dataset.raw_arm_layout.raw_state_names`).
    """

    camera: str = contract.DEFAULT_CAMERA
    joint_names: list[str] = field(default_factory=lambda: list(contract.JOINT_NAMES))
    raw_state_names: list[str] | None = None

    def __post_init__(self) -> None:
        self.joint_names = list(self.joint_names)
        self.raw_state_names = list(
            self.raw_state_names
            if self.raw_state_names is not None
            else raw_state_names(self.joint_names, [self.camera])
        )

    def _is_raw_state(self, state_dim: int) -> bool:
        return state_dim == len(self.raw_state_names) and state_dim != contract.STATE_DIM

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        state = observation.get(contract.STATE_KEY)
        if state is None or contract.JOINTS_KEY in observation:
            return observation
        if not self._is_raw_state(state.shape[-1]):
            if state.shape[-1] == contract.STATE_DIM:
                return observation
            raise ValueError(
                f"{contract.STATE_KEY} has {state.shape[-1]} values: expected the {contract.STATE_DIM}-D "
                f"contract TCP vector or the {len(self.raw_state_names)}-D raw arm state "
                "(lerobot_lidea.dataset.raw_arm_layout)"
            )
        observation.update(
            split_raw_state(state.float(), self.raw_state_names, self.joint_names, self.camera)
        )
        batch_shape = state.shape[:-1]
        depth_key = contract.depth_key(self.camera)
        depth = observation.get(depth_key)
        if depth is not None and not torch.is_floating_point(depth):
            observation[depth_key] = depth.to(torch.float32)
        observation[contract.EMBODIMENT_KEY] = torch.full(
            (*batch_shape, 1), float(contract.Embodiment.ROBOT), device=state.device
        )
        observation[contract.HAND_KEYPOINTS_KEY] = torch.zeros(
            (*batch_shape, 3 * contract.NUM_HAND_KEYPOINTS), device=state.device
        )
        rgb = observation.get(contract.rgb_key(self.camera))
        if rgb is not None:
            observation[contract.hand_mask_key(self.camera)] = torch.zeros_like(
                rgb[..., :1, :, :], dtype=torch.float32
            )
        return observation

    def get_config(self) -> dict[str, Any]:
        return {
            "camera": self.camera,
            "joint_names": list(self.joint_names),
            "raw_state_names": list(self.raw_state_names),
        }

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation_features = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        state = observation_features.get(contract.STATE_KEY)
        if (
            state is None
            or contract.JOINTS_KEY in observation_features
            or not self._is_raw_state(state.shape[-1])
        ):
            return features
        shapes = {
            contract.STATE_KEY: contract.STATE_DIM,
            contract.JOINTS_KEY: len(self.joint_names),
            contract.intrinsics_key(self.camera): 9,
            contract.extrinsics_key(self.camera): 16,
            contract.HAND_KEYPOINTS_KEY: 3 * contract.NUM_HAND_KEYPOINTS,
            contract.EMBODIMENT_KEY: 1,
        }
        for key, dim in shapes.items():
            observation_features[key] = PolicyFeature(type=FeatureType.STATE, shape=(dim,))
        rgb = observation_features.get(contract.rgb_key(self.camera))
        if rgb is not None:
            observation_features[contract.hand_mask_key(self.camera)] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(1, *rgb.shape[1:])
            )
        return {**features, PipelineFeatureType.OBSERVATION: observation_features}


@dataclass
@ProcessorStepRegistry.register("lidea_flexiv_raw_observation")
class LegacyFlexivRawObservationStep(RawArmObservationStep):
    """The step's name before it was made generic: pre-processors saved then (``{"camera",
    "raw_state_names"}``, Flexiv joints ``joint1`` … ``joint7``) still load."""
