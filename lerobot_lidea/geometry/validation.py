"""Argument checks shared by every function that accepts camera parameters, poses or images.

Each check raises ``ValueError`` naming the argument and what was expected, and returns the value as a float64
NumPy array in canonical shape so callers can use it directly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from lerobot_lidea.dataset.contract import Embodiment

ArrayLike = np.ndarray | torch.Tensor


def to_numpy(value: ArrayLike | Sequence[float], name: str) -> np.ndarray:
    """A NumPy view of an array, a tensor (moved to the CPU) or a sequence of numbers; rejects the rest."""
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().numpy()
    array = np.asarray(value)
    if array.dtype == object:
        raise TypeError(f"{name} must be a numpy array, torch tensor or sequence of numbers, got {value!r}")
    return array


def check_rigid_transform(T: ArrayLike, name: str, atol: float = 1e-4) -> np.ndarray:
    """Validate a 4x4 (or row-major (16,)) rigid transform: orthonormal R, det +1, last row 0 0 0 1."""
    T = np.asarray(to_numpy(T, name), dtype=np.float64)
    if T.shape == (16,):
        T = T.reshape(4, 4)
    if T.shape != (4, 4):
        raise ValueError(
            f"{name} must be a 4x4 rigid transform (or 16 row-major values), got shape {T.shape}"
        )
    if not np.isfinite(T).all():
        raise ValueError(f"{name} must be finite, got {T.tolist()}")
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=atol):
        raise ValueError(f"{name} last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    orthonormality_error = np.abs(R.T @ R - np.eye(3)).max()
    if orthonormality_error > atol:
        raise ValueError(
            f"{name} rotation block must be orthonormal (max |R^T R - I| <= {atol}), "
            f"got {orthonormality_error:.3g}"
        )
    det = np.linalg.det(R)
    if abs(det - 1.0) > atol:
        raise ValueError(f"{name} rotation block must have det +1 (a proper rotation), got {det:.6f}")
    return T


def check_intrinsics(K: ArrayLike, name: str) -> np.ndarray:
    """Validate pinhole intrinsics (3x3 or row-major (9,)): fx, fy > 0, finite, last row 0 0 1."""
    K = np.asarray(to_numpy(K, name), dtype=np.float64)
    if K.shape == (9,):
        K = K.reshape(3, 3)
    if K.shape != (3, 3):
        raise ValueError(
            f"{name} must be 3x3 pinhole intrinsics (or 9 row-major values), got shape {K.shape}"
        )
    if not np.isfinite(K).all():
        raise ValueError(f"{name} must be finite, got {K.tolist()}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"{name} focal lengths fx=K[0,0], fy=K[1,1] must be > 0, got {K[0, 0]}, {K[1, 1]}")
    if not np.allclose(K[1, 0], 0.0) or not np.allclose(K[2], (0.0, 0.0, 1.0)):
        raise ValueError(f"{name} must have the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
    return K


def check_image_shape(array: np.ndarray, name: str, height: int, width: int) -> None:
    """Raise if ``array``'s first two dimensions are not (height, width), e.g. a mask of another size."""
    if array.shape[:2] != (height, width):
        raise ValueError(
            f"{name} must have the depth image's size (H, W) = ({height}, {width}), got shape {array.shape}"
        )


def check_points(points: ArrayLike, name: str, colors: ArrayLike | None = None) -> None:
    """Raise unless ``points`` is an (N, 3) array and ``colors`` (if given) has N rows."""
    if not isinstance(points, np.ndarray | torch.Tensor):
        raise TypeError(f"{name} must be a numpy array or torch tensor, got {type(points).__name__}")
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {tuple(points.shape)}")
    if colors is not None and (colors.ndim != 2 or colors.shape[0] != points.shape[0]):
        raise ValueError(
            f"colors must have shape (N, C) with N = len({name}) = {points.shape[0]}, "
            f"got {tuple(colors.shape)}"
        )


def check_embodiment(value: object, name: str = "embodiment") -> Embodiment:
    """``Embodiment`` from a member or a number that is exactly 0 (robot) or 1 (human); anything else (0.7,
    0.4, NaN, 2) raises instead of being rounded or truncated."""
    if isinstance(value, Embodiment):
        return value
    array = to_numpy(value, name) if isinstance(value, torch.Tensor | np.ndarray) else value
    if isinstance(array, np.ndarray):
        if array.size != 1:
            raise ValueError(f"{name} must be one value, 0 (robot) or 1 (human), got shape {array.shape}")
        array = array.reshape(()).item()
    if isinstance(array, bool) or not isinstance(array, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be 0 (robot) or 1 (human), got {value!r}")
    number = float(array)
    if not math.isfinite(number) or number not in (0.0, 1.0):
        raise ValueError(f"{name} must be exactly 0 (robot) or 1 (human), got {number!r}")
    return Embodiment(int(number))


def check_finite_number(value: object, name: str, minimum: float | None = None) -> float:
    """A finite float (``>= minimum`` if given); NaN, inf and non-numbers raise."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number!r}")
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be >= {minimum:g}, got {number!r}")
    return number
