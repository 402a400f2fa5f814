"""Canonical virtual gripper point cloud P^g(s), modelled on the Robotiq 2F-85.

TCP frame (the ``tcp`` link of ``assets/rizon4_2f85.urdf``): origin midway between the two finger pads (and
at the pads' mid-height), z = approach direction (wrist -> fingertips), y = closing axis pointing to the left
pad, x = y x z. The geometry is the URDF's gripper collision boxes expressed in that frame:

=============  =========================  ==============================================
part           size x, y, z (m)           centre in the TCP frame (s = gripper width)
=============  =========================  ==============================================
pads (2)       0.022, 0.008, 0.0375       (0, +-(s/2 + 0.004), 0): inner faces at y = +-s/2
finger links   0.022, 0.010, 0.020        (0, +-(s/2 + 0.013), -0.030)
base body      0.075, 0.085, 0.090        (0, 0, -0.085): top face 0.04 m behind the TCP
=============  =========================  ==============================================
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M

PAD_SIZE = (0.022, 0.008, 0.0375)
FINGER_LINK_SIZE = (0.022, 0.010, 0.020)
FINGER_LINK_Z = -0.030
BASE_SIZE = (0.075, 0.085, 0.090)
BASE_CENTER = (0.0, 0.0, -0.085)


def check_width(width: float, name: str = "gripper width") -> float:
    """Raise unless ``width`` is a finite gripper width within the 2F-85 stroke [0, 0.085] m."""
    width = float(width)
    if not (math.isfinite(width) and 0.0 <= width <= GRIPPER_STROKE_M + 1e-6):
        raise ValueError(f"{name} must be in [0, {GRIPPER_STROKE_M}] m (the 2F-85 stroke), got {width!r}")
    return min(width, GRIPPER_STROKE_M)


def box_surface_points(size: tuple[float, float, float], spacing: float) -> np.ndarray:
    """Points on the six faces of an origin-centred box, on a regular grid no coarser than ``spacing``."""
    half = np.asarray(size, dtype=np.float64) / 2
    axes = [np.linspace(-h, h, max(2, math.ceil(2 * h / spacing) + 1)) for h in half]
    faces = []
    for normal_axis in range(3):
        u_axis, v_axis = (a for a in range(3) if a != normal_axis)
        u, v = np.meshgrid(axes[u_axis], axes[v_axis], indexing="ij")
        for side in (-half[normal_axis], half[normal_axis]):
            face = np.empty((u.size, 3))
            face[:, u_axis], face[:, v_axis], face[:, normal_axis] = u.ravel(), v.ravel(), side
            faces.append(face)
    # Edges are shared by two faces: keep each point once.
    return np.unique(np.round(np.concatenate(faces), 9), axis=0)


class GripperTemplate:
    """Surface-sampled 2F-85 point cloud in the TCP frame as a function of the gripper width.

    Args:
        spacing: maximum distance (m) between neighbouring samples on each face; deterministic.
    """

    def __init__(self, spacing: float = 0.005):
        if not spacing > 0:
            raise ValueError(f"spacing must be > 0 (metres), got {spacing!r}")
        self.spacing = spacing
        self._pad = box_surface_points(PAD_SIZE, spacing)
        self._finger_link = box_surface_points(FINGER_LINK_SIZE, spacing)
        self._base = box_surface_points(BASE_SIZE, spacing) + np.asarray(BASE_CENTER)

    def pad_centers(self, width: float) -> np.ndarray:
        """(2, 3) centres of the left (+y) and right (-y) pads in the TCP frame."""
        offset = check_width(width) / 2 + PAD_SIZE[1] / 2
        return np.array([[0.0, offset, 0.0], [0.0, -offset, 0.0]])

    def points(self, width: float) -> np.ndarray:
        """(M, 3) float32 template points in the TCP frame for a gripper width in [0, 0.085] m."""
        half_width = check_width(width) / 2
        parts = [self._base]
        for side in (1.0, -1.0):
            pad_center = (0.0, side * (half_width + PAD_SIZE[1] / 2), 0.0)
            link_center = (0.0, side * (half_width + PAD_SIZE[1] + FINGER_LINK_SIZE[1] / 2), FINGER_LINK_Z)
            parts += [self._pad + pad_center, self._finger_link + link_center]
        return np.concatenate(parts).astype(np.float32)

    def __len__(self) -> int:
        """Number of points (independent of the width)."""
        return len(self._base) + 2 * (len(self._pad) + len(self._finger_link))
