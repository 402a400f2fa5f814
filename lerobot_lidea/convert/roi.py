"""Region of Interaction (RoInt) boxes: where the hand or gripper meets the object, in pixels."""

from __future__ import annotations

import numpy as np

from lerobot_lidea.geometry.camera import project_points
from lerobot_lidea.geometry.gripper_template import GripperTemplate

DEFAULT_MARGIN = 0.25  # grow the tight box by this fraction of its size on every side
MIN_SIZE_PX = 16

_TEMPLATE = GripperTemplate(spacing=0.01)


def gripper_points_cam(T_cam_tcp: np.ndarray, width_m: float) -> np.ndarray:
    """(M, 3) points of the virtual 2F-85 at a TCP pose in the camera frame."""
    points = _TEMPLATE.points(float(np.clip(width_m, 0.0, None)))
    return points @ T_cam_tcp[:3, :3].T + T_cam_tcp[:3, 3]


def interaction_box(
    points_cam: np.ndarray, K: np.ndarray, height: int, width: int, margin: float = DEFAULT_MARGIN
) -> np.ndarray:
    """(4,) [x_min, y_min, x_max, y_max] around the projections of ``points_cam`` (those in front of the
    camera), grown by ``margin`` and at least MIN_SIZE_PX wide, clipped to the image; the whole image when no
    point is visible."""
    in_front = points_cam[:, 2] > 1e-3
    if not in_front.any():
        return np.array([0.0, 0.0, width - 1.0, height - 1.0], dtype=np.float32)
    uv = project_points(points_cam[in_front], K)
    low, high = uv.min(axis=0), uv.max(axis=0)
    center = (low + high) / 2
    half = np.maximum((high - low) * (0.5 + margin), MIN_SIZE_PX / 2)
    box = np.concatenate([center - half, center + half])
    box = np.clip(box, 0.0, [width - 1.0, height - 1.0, width - 1.0, height - 1.0])
    return box.astype(np.float32)
