"""Rotation representations used by the data contract and the policy.

rot6d is RISE-2's / pytorch3d's 6D representation: the first two ROWS of the rotation matrix, flattened
``[R00, R01, R02, R10, R11, R12]``; the inverse orthonormalises those rows with Gram-Schmidt and completes the
third row with their cross product. That is exactly pytorch-kinematics' ``matrix_to_rotation_6d`` /
``rotation_6d_to_matrix`` (ported from pytorch3d), which do the work here, so no transpose is needed. The TCP
vector of ``observation.state`` / ``action`` is ``[x, y, z, r6 (6), width]`` (metres), pose in the robot base
frame.

The rot6d and TCP-vector functions accept NumPy arrays or torch tensors with any leading batch dimensions and
return the same type (torch versions are differentiable, for the policy). Quaternion helpers are NumPy only
(scipy) and use the scalar-first ``(w, x, y, z)`` order.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import STATE_DIM

ArrayLike = np.ndarray | torch.Tensor


def _check_last_dims(x: ArrayLike, shape: tuple[int, ...], name: str) -> None:
    if tuple(x.shape[len(x.shape) - len(shape) :]) != shape:
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, shape))}), got {tuple(x.shape)}")


def _torch_library_call(function: Callable[[torch.Tensor], torch.Tensor], x: ArrayLike) -> ArrayLike:
    """``function(x)`` for a tensor; for a NumPy array, on a torch copy, returned as NumPy (same dtype)."""
    if isinstance(x, torch.Tensor):
        return function(x)
    return function(torch.from_numpy(np.array(x))).numpy()


def matrix_to_rot6d(R: ArrayLike) -> ArrayLike:
    """(..., 3, 3) rotation matrices -> (..., 6) first two rows, flattened."""
    # pytorch-kinematics (which loads MuJoCo): only when used, not on `import lerobot_lidea`
    from pytorch_kinematics.transforms import matrix_to_rotation_6d

    _check_last_dims(R, (3, 3), "R")
    return _torch_library_call(matrix_to_rotation_6d, R)


def rot6d_to_matrix(rot6d: ArrayLike) -> ArrayLike:
    """(..., 6) -> (..., 3, 3): Gram-Schmidt on the two rows, third row = row1 x row2 (a proper rotation)."""
    from pytorch_kinematics.transforms import rotation_6d_to_matrix  # only when used, as above

    _check_last_dims(rot6d, (6,), "rot6d")
    return _torch_library_call(rotation_6d_to_matrix, rot6d)


def pose_to_tcp_vector(T_base_tcp: ArrayLike, width: ArrayLike | float) -> ArrayLike:
    """(..., 4, 4) TCP pose and (...,) gripper width -> (..., 10) ``[x, y, z, r6, width]``."""
    _check_last_dims(T_base_tcp, (4, 4), "T_base_tcp")
    position = T_base_tcp[..., :3, 3]
    rot6d = matrix_to_rot6d(T_base_tcp[..., :3, :3])
    if isinstance(T_base_tcp, torch.Tensor):
        width = torch.as_tensor(width, dtype=T_base_tcp.dtype, device=T_base_tcp.device)
        return torch.cat([position, rot6d, width.expand(position.shape[:-1]).unsqueeze(-1)], dim=-1)
    width = np.broadcast_to(np.asarray(width, dtype=T_base_tcp.dtype), position.shape[:-1])
    return np.concatenate([position, rot6d, width[..., None]], axis=-1)


def tcp_vector_to_pose(tcp_vector: ArrayLike) -> tuple[ArrayLike, ArrayLike]:
    """(..., 10) ``[x, y, z, r6, width]`` -> ((..., 4, 4) T_base_tcp, (...,) width)."""
    _check_last_dims(tcp_vector, (STATE_DIM,), "tcp_vector")
    R = rot6d_to_matrix(tcp_vector[..., 3:9])
    position = tcp_vector[..., :3]
    batch_shape = tuple(tcp_vector.shape[:-1])
    if isinstance(tcp_vector, torch.Tensor):
        T = torch.zeros(*batch_shape, 4, 4, dtype=tcp_vector.dtype, device=tcp_vector.device)
    else:
        T = np.zeros((*batch_shape, 4, 4), dtype=tcp_vector.dtype)
    T[..., :3, :3] = R
    T[..., :3, 3] = position
    T[..., 3, 3] = 1.0
    return T, tcp_vector[..., 9]


def quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) scalar-first quaternions (normalised here) -> (..., 3, 3) rotation matrices."""
    quat_wxyz = np.asarray(quat_wxyz, dtype=np.float64)
    _check_last_dims(quat_wxyz, (4,), "quat_wxyz")
    flat = quat_wxyz.reshape(-1, 4)
    matrices = Rotation.from_quat(flat, scalar_first=True).as_matrix()
    return matrices.reshape(*quat_wxyz.shape[:-1], 3, 3)


def matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) scalar-first unit quaternions with w >= 0."""
    R = np.asarray(R, dtype=np.float64)
    _check_last_dims(R, (3, 3), "R")
    quat = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat(canonical=True, scalar_first=True)
    return quat.reshape(*R.shape[:-2], 4)
