"""Canonical gripper filling and the whole per-frame filter-and-fill pipeline (LIDEA Sec. III-C).

    P_hyb = P_bg  U  T_base_tcp . P^g(s)

Pipeline for one RGB-D frame, all in the robot base frame: unproject the depth -> drop hand/arm pixels (human
frames) -> crop to the workspace box -> voxel-downsample -> drop points within the margin of the robot's links
(robot frames, forward kinematics of the joint positions) -> add the virtual gripper at the TCP pose.
The first four stages run fused in one pass over the pixels (``voxel.depth_to_voxels``, the same voxels as
``depth_to_points`` -> ``workspace_mask`` -> ``voxel_downsample``); the robot filter then tests the voxel
means. The human filter runs before the voxel grid because it needs each point's pixel.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry.gripper_template import GripperTemplate, check_width
from lerobot_lidea.geometry.human_mask import dilate_mask, hand_mask_from_array
from lerobot_lidea.geometry.validation import (
    ArrayLike,
    check_embodiment,
    check_finite_number,
    check_image_shape,
    check_points,
    check_rigid_transform,
    to_numpy,
)
from lerobot_lidea.geometry.voxel import depth_to_voxels

if TYPE_CHECKING:
    from lerobot_lidea.geometry.robot_filter import RobotFilter

DEFAULT_GRIPPER_COLOR = (0.5, 0.5, 0.5)
# A parallel gripper's joints in a robot description (the bundled URDFs'), left out of the arm joints; where
# the robot model cannot map the width (an MJCF, a URDF without `tcp`) each is width / 2.
GRIPPER_JOINT_NAMES = ("finger_joint", "right_finger_joint")


def fill_gripper(
    background_points: np.ndarray,
    T_base_tcp: ArrayLike,
    width: float,
    template: GripperTemplate,
    background_colors: np.ndarray | None = None,
    gripper_color: tuple[float, float, float] = DEFAULT_GRIPPER_COLOR,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Hybrid cloud = background U T_base_tcp . P^g(width); the gripper points come last.

    Returns ``points`` ((N + M, 3) float32) or ``(points, colors)`` if ``background_colors`` is given (the
    gripper points get ``gripper_color``, RGB in [0, 1]).
    """
    check_points(background_points, "background_points", colors=background_colors)
    T = check_rigid_transform(T_base_tcp, "T_base_tcp").astype(np.float32)
    gripper_points = template.points(check_width(width)) @ T[:3, :3].T + T[:3, 3]
    points = np.concatenate([background_points.astype(np.float32, copy=False), gripper_points])
    if background_colors is None:
        return points
    gripper_colors = np.broadcast_to(np.asarray(gripper_color, dtype=np.float32), gripper_points.shape)
    return points, np.concatenate([background_colors.astype(np.float32, copy=False), gripper_colors])


@dataclass(frozen=True)
class FilterAndFillParams:
    """Settings of :func:`filter_and_fill` (base frame, metres). The ``filter_*``/``fill`` switches give the
    paper's ablations (w/o filter human / robot / both)."""

    workspace_min: tuple[float, float, float] = (0.0, -0.7, -0.05)
    workspace_max: tuple[float, float, float] = (1.2, 0.7, 0.9)
    voxel_size: float = 0.005
    hand_dilation_px: int = 5
    pixel_stride: int = 1  # unproject every n-th pixel along each image axis (n^2 fewer points)
    gripper_color: tuple[float, float, float] = DEFAULT_GRIPPER_COLOR
    filter_robot: bool = True
    filter_human: bool = True
    fill: bool = True

    def __post_init__(self):
        lo = _finite_vector(self.workspace_min, "workspace_min", 3)
        hi = _finite_vector(self.workspace_max, "workspace_max", 3)
        if (lo > hi).any():
            raise ValueError(
                f"workspace_min must be <= workspace_max on every axis, got {lo.tolist()} and {hi.tolist()}"
            )
        if not check_finite_number(self.voxel_size, "voxel_size") > 0:
            raise ValueError(f"voxel_size must be > 0 (metres), got {self.voxel_size!r}")
        for name, minimum in (("hand_dilation_px", 0), ("pixel_stride", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
                raise ValueError(f"{name} must be >= {minimum} (an integer), got {value!r}")
        color = _finite_vector(self.gripper_color, "gripper_color", 3)
        if (color < 0).any() or (color > 1).any():
            raise ValueError(f"gripper_color must be RGB in [0, 1], got {color.tolist()}")


def _finite_vector(values: object, name: str, size: int) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {values!r}") from None
    if array.shape != (size,) or not np.isfinite(array).all():
        raise ValueError(f"{name} must be {size} finite numbers, got {values!r}")
    return array


@dataclass
class HybridCloud:
    """Output of :func:`filter_and_fill`: base-frame points, RGB in [0, 1] (None without an image), a flag per
    point marking the virtual gripper (always the last points), and the point count after each stage."""

    points: np.ndarray
    colors: np.ndarray | None
    is_gripper: np.ndarray
    stage_counts: dict[str, int] = field(default_factory=dict)


def arm_joint_names(joint_names: Sequence[str]) -> tuple[str, ...]:
    """The arm joints among a robot description's actuated ``joint_names``: all but the gripper's."""
    return tuple(name for name in joint_names if name not in GRIPPER_JOINT_NAMES)


def robot_joint_vector(robot_filter: RobotFilter, joints: ArrayLike, width: float) -> np.ndarray:
    """Arrange the arm joints (the description's non-gripper joints in its order, rad or m) and the gripper
    width into ``robot_filter.joint_names`` order."""
    arm = arm_joint_names(robot_filter.joint_names)
    joints = np.asarray(joints, dtype=np.float64).reshape(-1)
    if joints.shape != (len(arm),) or not np.isfinite(joints).all():
        raise ValueError(
            f"joint_positions must be {len(arm)} finite positions of the arm joints {list(arm)}, got "
            f"{joints.tolist()}"
        )
    values = dict(zip(arm, joints, strict=True))
    values.update(gripper_joint_positions(robot_filter, width))
    return np.array([values[name] for name in robot_filter.joint_names])


def gripper_joint_positions(robot_filter: RobotFilter, width: float) -> dict[str, float]:
    """{joint name: position} of the gripper open to ``width`` (m).

    A URDF description with a ``tcp`` link and a ``finger_joint`` uses the robot model's mapping
    (:meth:`~lerobot_lidea.geometry.robot_model.RobotModel.gripper_configuration`: prismatic or 2F-85 knuckle,
    ``<mimic>`` joints); any other (an MJCF, a URDF without ``tcp``) sets :data:`GRIPPER_JOINT_NAMES` to
    width / 2, a prismatic parallel gripper.
    """
    from lerobot_lidea.geometry.robot_model import TCP_LINK, robot_model  # loaded with the robot filter

    width = check_width(width)
    urdf_path = robot_filter.description.urdf_path
    if urdf_path is not None and TCP_LINK in robot_filter.link_names:
        model = robot_model(urdf_path)
        if model.finger_type is not None:
            return model.gripper_configuration(width)
    return dict.fromkeys(GRIPPER_JOINT_NAMES, width / 2)


def _take(keep: np.ndarray, *arrays: np.ndarray | None) -> list[np.ndarray | None]:
    """Rows of each array where ``keep``; ``take`` is several times faster than boolean indexing of (N, 3)."""
    rows = np.flatnonzero(keep)
    return [None if a is None else a.take(rows, axis=0) for a in arrays]


def filter_and_fill(
    depth: ArrayLike,
    K: ArrayLike,
    T_base_cam: ArrayLike,
    T_base_tcp: ArrayLike,
    width: float,
    embodiment: Embodiment | int,
    *,
    rgb: ArrayLike | None = None,
    joint_positions: ArrayLike | None = None,
    hand_mask: ArrayLike | None = None,
    robot_filter: RobotFilter | None = None,
    template: GripperTemplate | None = None,
    params: FilterAndFillParams = FilterAndFillParams(),
) -> HybridCloud:
    """Filter-and-fill one RGB-D frame into the embodiment-agnostic hybrid cloud (robot base frame).

    Args:
        depth: (H, W) depth in metres (holes 0/NaN/inf dropped). K, T_base_cam: the camera (3x3, 4x4).
        T_base_tcp, width: the TCP pose and gripper width (robot proprioception, or the fitted virtual
            gripper of a human frame, i.e. ``observation.state``).
        embodiment: ``Embodiment.ROBOT`` (needs ``joint_positions``, the arm joints of ``robot_filter``'s
            description in its order, and ``robot_filter``) or
            ``Embodiment.HUMAN`` (needs ``hand_mask`` (H, W) in any format ``hand_mask_from_array`` takes).
        rgb: optional (H, W, 3) colours. template: defaults to ``GripperTemplate()``.
    """
    embodiment = check_embodiment(embodiment)
    T_base_tcp = check_rigid_transform(T_base_tcp, "T_base_tcp")
    width = check_width(width)
    depth = np.asarray(to_numpy(depth, "depth"))
    excluded_pixels = None
    if embodiment is Embodiment.HUMAN and params.filter_human:
        if hand_mask is None:
            raise ValueError(
                "hand_mask is required to filter a human frame (or set params.filter_human=False)"
            )
        mask = hand_mask_from_array(hand_mask)
        check_image_shape(mask, "hand_mask", *depth.shape[:2])
        excluded_pixels = dilate_mask(mask, params.hand_dilation_px)
    # Unproject -> drop hand pixels -> crop -> voxel means, in one pass over the (strided) pixels.
    voxels = depth_to_voxels(
        depth,
        K,
        T_base_cam,
        params.workspace_min,
        params.workspace_max,
        params.voxel_size,
        rgb=rgb,
        excluded_pixels=excluded_pixels,
        pixel_stride=params.pixel_stride,
    )
    points, colors = voxels.points, voxels.colors
    counts = {"unprojected": voxels.num_valid}
    if excluded_pixels is not None:
        counts["human_filtered"] = voxels.num_valid - voxels.num_excluded
    counts["cropped"] = voxels.num_cropped
    counts["voxelized"] = len(points)

    if embodiment is Embodiment.ROBOT and params.filter_robot:
        if robot_filter is None or joint_positions is None:
            raise ValueError(
                "robot_filter and joint_positions are required to filter a robot frame "
                "(or set params.filter_robot=False)"
            )
        robot = robot_filter.robot_mask(points, robot_joint_vector(robot_filter, joint_positions, width))
        points, colors = _take(~robot, points, colors)
        counts["robot_filtered"] = len(points)

    num_background = len(points)
    if params.fill:
        template = template if template is not None else GripperTemplate()
        filled = fill_gripper(points, T_base_tcp, width, template, colors, params.gripper_color)
        points, colors = filled if colors is not None else (filled, None)
    counts["hybrid"] = len(points)
    is_gripper = np.arange(len(points)) >= num_background
    return HybridCloud(points=points, colors=colors, is_gripper=is_gripper, stage_counts=counts)
