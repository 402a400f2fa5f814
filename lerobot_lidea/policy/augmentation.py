"""RISE-2 point-cloud augmentation: one random rigid transform per sample, applied consistently to the cloud,
the image patch centres and the action poses.

Rotation ``R = Rz · Ry · Rx`` with Euler angles ~ U[-max_rotation, max_rotation]³ about the centroid of the
sample's cloud, then a translation ~ U[-max_translation, max_translation]³ (metres). The 2D image is not
warped; image features follow the cloud through their 3D patch centres.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from lerobot_lidea.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix


def random_rigid_transforms(
    centroids: Tensor,
    max_translation: float,
    max_rotation_deg: float,
    generator: torch.Generator | None = None,
) -> Tensor:
    """(B, 3) rotation centres → (B, 4, 4) transforms ``p ↦ R (p - c) + c + t``."""
    # pytorch-kinematics (which loads MuJoCo): only when used, not on importing the policy
    from pytorch_kinematics.transforms import euler_angles_to_matrix

    batch_size, dtype, device = len(centroids), centroids.dtype, centroids.device

    def uniform(*shape: int, limit: float) -> Tensor:
        return (torch.rand(*shape, generator=generator, device=device, dtype=dtype) * 2 - 1) * limit

    angles = uniform(batch_size, 3, limit=math.radians(max_rotation_deg))  # about x, y, z
    R = euler_angles_to_matrix(angles.flip(-1), "ZYX")  # Rz @ Ry @ Rx
    t = uniform(batch_size, 3, limit=max_translation)
    T = torch.eye(4, dtype=dtype, device=device).repeat(batch_size, 1, 1)
    T[:, :3, :3] = R
    T[:, :3, 3] = centroids - (R @ centroids[:, :, None]).squeeze(-1) + t
    return T


def transform_points(T: Tensor, points: Tensor) -> Tensor:
    """(B, 4, 4) transforms, (B, N, 3) points → (B, N, 3)."""
    return points @ T[:, :3, :3].transpose(1, 2) + T[:, None, :3, 3]


def transform_tcp_vectors(T: Tensor, tcp: Tensor) -> Tensor:
    """(B, 4, 4) transforms, (B, T, 10) ``[xyz, rot6d, width]`` poses → transformed poses (same width)."""
    position = transform_points(T, tcp[..., :3])
    rotation = T[:, None, :3, :3] @ rot6d_to_matrix(tcp[..., 3:9])
    return torch.cat([position, matrix_to_rot6d(rotation), tcp[..., 9:]], dim=-1)
