"""Helpers shared by the dataset readers: frame conventions, unit tables, camera selection and the joint
names of a LeRobot dataset's arm."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.convert.config import BaseFrame
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.dataset import contract

# Depth units of the datasets' raw files (documented in docs/converters.md).
DEXYCB_DEPTH_UNITS_PER_METRE = 1000.0  # aligned_depth_to_color_*.png: uint16 millimetres
TACO_DEPTH_UNITS_PER_METRE = 4000.0  # egocentric depth: uint16, 0.25 mm (current TACO README; older: 1000)


def require_key(
    mapping: object, key: str, path: object, field: str | None = None, scope: Scope = Scope.EPISODE
):
    """``mapping[key]``, or a BadInputError naming the file and field when it is missing."""
    if not isinstance(mapping, dict) or key not in mapping:
        raise BadInputError(path, field or key, "missing", scope)
    return mapping[key]


def check_joint_names(features: dict, dataset_root: object, joint_names: list[str], urdf_path: Path) -> None:
    """A BadInputError naming ``meta/info.json`` when the dataset's ``observation.joints`` does not name the
    joints of the robot at ``urdf_path``."""
    names = features[contract.JOINTS_KEY].get("names")
    if names != joint_names:
        raise BadInputError(
            Path(str(dataset_root)) / "meta/info.json",
            contract.JOINTS_KEY,
            f"names the joints {names}, the URDF {urdf_path} has {joint_names}",
            Scope.EPISODE,
        )


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def rigid_from_3x4(values: Iterable[float], path: str, field: str) -> np.ndarray:
    """4x4 transform from 12 row-major values ``[R | t]``."""
    array = np.asarray(list(values), dtype=np.float64)
    if array.size != 12 or not np.isfinite(array).all():
        raise BadInputError(
            path, field, f"expected 12 finite values (3x4 row-major), got {array.size}", Scope.EPISODE
        )
    T = np.eye(4)
    T[:3] = array.reshape(3, 4)
    return T


def quat_wxyz_to_axis_angle(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) OakInk / OakInk2 / manotorch scalar-first quaternions -> (..., 3) axis-angle."""
    quat_wxyz = np.asarray(quat_wxyz, dtype=np.float64)
    flat = quat_wxyz.reshape(-1, 4)
    return Rotation.from_quat(flat, scalar_first=True).as_rotvec().reshape(*quat_wxyz.shape[:-1], 3)


def camera_in_base(base_frame: BaseFrame, T_world_cam: np.ndarray) -> np.ndarray:
    """``T_base_cam`` for the chosen base frame: identity for ``camera``, the camera pose for ``world``."""
    return np.eye(4) if base_frame == BaseFrame.CAMERA else np.asarray(T_world_cam, dtype=np.float64)


def select_cameras(available: list[str], wanted: list[str] | None, path: str) -> list[str]:
    """``wanted`` (in their given order) or every available camera; an unknown id is an error."""
    if wanted is None:
        return available
    unknown = [camera for camera in wanted if camera not in available]
    if unknown:
        raise BadInputError(path, "cameras", f"unknown camera ids {unknown}; this dataset has {available}")
    return list(wanted)
