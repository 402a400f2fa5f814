"""Filter-and-fill geometry: depth -> cloud, embodiment filters (robot FK, human mask), virtual gripper.

The names below are imported on first use (PEP 562), so ``import lerobot_lidea`` (which LeRobot's plugin
discovery runs for every ``lerobot-*`` command) does not load trimesh, MuJoCo or pytorch-kinematics.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FilterAndFillParams": "lerobot_lidea.geometry.fill",
    "HybridCloud": "lerobot_lidea.geometry.fill",
    "fill_gripper": "lerobot_lidea.geometry.fill",
    "filter_and_fill": "lerobot_lidea.geometry.fill",
    "PinholeCamera": "lerobot_lidea.geometry.camera",
    "subsample_intrinsics": "lerobot_lidea.geometry.camera",
    "GripperTemplate": "lerobot_lidea.geometry.gripper_template",
    "fit_gripper_to_hand": "lerobot_lidea.geometry.hand_fit",
    "fit_gripper_to_hand_sequence": "lerobot_lidea.geometry.hand_fit",
    "dilate_mask": "lerobot_lidea.geometry.human_mask",
    "filter_human_points": "lerobot_lidea.geometry.human_mask",
    "hand_mask_from_array": "lerobot_lidea.geometry.human_mask",
    "hand_mask_from_coco_rle": "lerobot_lidea.geometry.human_mask",
    "hand_mask_from_instance_map": "lerobot_lidea.geometry.human_mask",
    "human_point_mask": "lerobot_lidea.geometry.human_mask",
    "load_hand_mask": "lerobot_lidea.geometry.human_mask",
    "CollisionShape": "lerobot_lidea.geometry.robot_description",
    "RobotDescription": "lerobot_lidea.geometry.robot_description",
    "RobotFilter": "lerobot_lidea.geometry.robot_filter",
    "matrix_to_quat_wxyz": "lerobot_lidea.geometry.rotations",
    "matrix_to_rot6d": "lerobot_lidea.geometry.rotations",
    "pose_to_tcp_vector": "lerobot_lidea.geometry.rotations",
    "quat_wxyz_to_matrix": "lerobot_lidea.geometry.rotations",
    "rot6d_to_matrix": "lerobot_lidea.geometry.rotations",
    "tcp_vector_to_pose": "lerobot_lidea.geometry.rotations",
    "crop_to_workspace": "lerobot_lidea.geometry.unproject",
    "depth_to_points": "lerobot_lidea.geometry.unproject",
    "workspace_mask": "lerobot_lidea.geometry.unproject",
    "check_intrinsics": "lerobot_lidea.geometry.validation",
    "check_rigid_transform": "lerobot_lidea.geometry.validation",
    "DepthVoxels": "lerobot_lidea.geometry.voxel",
    "BatchedVoxels": "lerobot_lidea.geometry.voxel",
    "depth_to_voxels": "lerobot_lidea.geometry.voxel",
    "depth_to_voxels_batched": "lerobot_lidea.geometry.voxel",
    "voxel_downsample": "lerobot_lidea.geometry.voxel",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
