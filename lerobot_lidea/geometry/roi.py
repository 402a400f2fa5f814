"""The Region-of-Interaction (RoInt) box of a pair frame: where the gripper meets the object, in pixels.

One definition for the simulator's pairs and the converters: the projected bounding box of the gripper pads
at the TCP pose (and of the interacted object's box where the source knows it), grown by ``margin_px`` on
every side and clipped to the pixel centres of the image. The distillation's RoInt crops add their own
context around it (``crops.roi_margin``).
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cache

import numpy as np

from lerobot_lidea.geometry.camera import PinholeCamera, project_points
from lerobot_lidea.geometry.gripper_template import PAD_SIZE, GripperTemplate

ROI_MARGIN_PX = 8.0
ROI_OBJECT_REACH_M = 0.12  # an object counts as interacted when one of its corners is this close to the TCP
MIN_DEPTH_M = 1e-3  # points nearer the camera plane than this are not projected

_BOX_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


@cache
def _gripper_template() -> GripperTemplate:
    return GripperTemplate()


def gripper_pad_corners(T_frame_tcp: np.ndarray, width: float) -> np.ndarray:
    """(16, 3) corners of the two gripper pads at a gripper width (m), in the frame of ``T_frame_tcp``."""
    corners = _BOX_SIGNS * (np.asarray(PAD_SIZE) / 2)
    pads_tcp = np.concatenate([corners + center for center in _gripper_template().pad_centers(width)])
    return pads_tcp @ T_frame_tcp[:3, :3].T + T_frame_tcp[:3, 3]


def nearest_object_corners(
    objects_corners: Iterable[np.ndarray], tcp_position: np.ndarray, reach_m: float = ROI_OBJECT_REACH_M
) -> np.ndarray | None:
    """The (M, 3) corners of the object nearest to the TCP (by its nearest corner) within ``reach_m``."""
    nearest, nearest_distance = None, reach_m
    for corners in objects_corners:
        distance = np.linalg.norm(corners - tcp_position, axis=1).min()
        if distance < nearest_distance:
            nearest, nearest_distance = corners, distance
    return nearest


def roi_box(
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    width: float,
    object_corners_base: np.ndarray | None = None,
    margin_px: float = ROI_MARGIN_PX,
) -> np.ndarray:
    """(4,) float32 ``[x_min, y_min, x_max, y_max]`` pixels around the gripper pads at ``T_base_tcp`` and
    ``object_corners_base`` (both in the frame of ``camera.T_base_cam``; an identity ``T_base_cam`` takes
    camera-frame poses). Points behind the camera are left out; the whole image when none is in front."""
    points_base = gripper_pad_corners(T_base_tcp, width)
    if object_corners_base is not None:
        points_base = np.concatenate([points_base, object_corners_base])
    T_cam_base = np.linalg.inv(camera.T_base_cam)
    points_cam = points_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
    last_centre = [camera.width - 1, camera.height - 1]
    in_front = points_cam[:, 2] > MIN_DEPTH_M
    if not in_front.any():
        return np.array([0.0, 0.0, *last_centre], dtype=np.float32)
    uv = project_points(points_cam[in_front], camera.K)
    low = np.clip(uv.min(axis=0) - margin_px, 0, last_centre)
    high = np.clip(uv.max(axis=0) + margin_px, 0, last_centre)
    return np.r_[low, high].astype(np.float32)
