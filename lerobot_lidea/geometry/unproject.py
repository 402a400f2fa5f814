"""Depth image -> point cloud, and the workspace crop.

Pinhole model (``geometry/camera.py``): a pixel (u = column, v = row) with depth z (metres, along the optical
axis) maps to the camera point ``z * K^-1 [u, v, 1]``; pixel centres are at integer coordinates.
Depth holes, i.e. pixels with depth 0, NaN or +-inf, are dropped; negative depth is an error.
"""

from __future__ import annotations

import functools

import numpy as np

from lerobot_lidea.geometry.camera import pixel_rays
from lerobot_lidea.geometry.validation import (
    ArrayLike,
    check_image_shape,
    check_intrinsics,
    check_points,
    check_rigid_transform,
    to_numpy,
)


def valid_depth_mask(depth: np.ndarray) -> np.ndarray:
    """(H, W) True where depth is a usable measurement (finite and > 0); raises on negative depth."""
    finite = np.isfinite(depth)
    if (depth[finite] < 0).any():
        raise ValueError(
            "depth must be >= 0 (metres; 0, NaN and inf mark holes), got negative values "
            f"(min {depth[finite].min():.4g})"
        )
    return finite & (depth > 0)


def _as_depth_image(depth: ArrayLike) -> np.ndarray:
    depth = to_numpy(depth, "depth")
    if depth.ndim == 3 and depth.shape[-1] == 1:
        depth = depth[..., 0]
    if depth.ndim != 2:
        raise ValueError(f"depth must be an (H, W) or (H, W, 1) image in metres, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(
            f"depth must be floating point in metres, got dtype {depth.dtype} (convert uint16 millimetres "
            "with depth.astype(np.float32) / 1000)"
        )
    return depth


# Float colours may exceed [0, 1] by this much (resampling round-off).
RGB_FLOAT_TOLERANCE = 1e-3


def _as_rgb_image(rgb: ArrayLike, height: int, width: int) -> np.ndarray:
    """Validated (H, W, 3) uint8 [0, 255] or float [0, 1] colour image; float values outside [0, 1] (e.g.
    0-255 floats) or NaN raise instead of being passed on as colours."""
    rgb = to_numpy(rgb, "rgb")
    if rgb.ndim != 3 or rgb.shape[-1] != 3:
        raise ValueError(f"rgb must be an (H, W, 3) image, got shape {rgb.shape}")
    check_image_shape(rgb, "rgb", height, width)
    if rgb.dtype != np.uint8 and not np.issubdtype(rgb.dtype, np.floating):
        raise ValueError(f"rgb must be uint8 or float in [0, 1], got dtype {rgb.dtype}")
    if rgb.dtype != np.uint8 and rgb.size:
        low, high = float(rgb.min()), float(rgb.max())
        if not (low >= -RGB_FLOAT_TOLERANCE and high <= 1.0 + RGB_FLOAT_TOLERANCE):  # False for NaN
            hint = (
                " (0-255 colours: pass uint8, or divide by 255)" if high > 1.0 + RGB_FLOAT_TOLERANCE else ""
            )
            raise ValueError(f"float rgb must be in [0, 1], got values in [{low:.4g}, {high:.4g}]{hint}")
    return rgb


def _to_unit_float(colors: np.ndarray) -> np.ndarray:
    if colors.dtype == np.uint8:
        return colors.astype(np.float32) * np.float32(1.0 / 255.0)
    return colors.astype(np.float32, copy=False)


@functools.lru_cache(maxsize=8)
def _pixel_rays(K_bytes: bytes, R_bytes: bytes, height: int, width: int) -> tuple[np.ndarray, ...]:
    """Per-pixel ray directions (3 flat float32 arrays, one per axis) with unit camera z, rotated by R.

    Cached: a camera's K and pose rarely change, and this is the costliest part of the unprojection.
    """
    K = np.frombuffer(K_bytes).reshape(3, 3)
    R = np.frombuffer(R_bytes).reshape(3, 3)
    rows, cols = np.divmod(np.arange(height * width, dtype=np.float64), width)
    x, y = pixel_rays(cols, rows, K)
    return tuple((R[axis, 0] * x + R[axis, 1] * y + R[axis, 2]).astype(np.float32) for axis in range(3))


def depth_to_points(
    depth: ArrayLike,
    K: ArrayLike,
    T_base_cam: ArrayLike | None = None,
    rgb: ArrayLike | None = None,
    return_pixel_indices: bool = False,
) -> np.ndarray | tuple[np.ndarray, ...]:
    """Unproject a depth image (metres) to an (N, 3) float32 cloud, holes dropped.

    Args:
        depth: (H, W) or (H, W, 1) float depth in metres; 0 / NaN / inf pixels are dropped.
        K: 3x3 (or (9,) row-major) intrinsics of the depth image.
        T_base_cam: optional camera -> base transform; points are in the camera frame if None.
        rgb: optional (H, W, 3) colour image aligned with the depth (uint8 or float [0, 1]).
        return_pixel_indices: also return the row-major flat pixel index ``v * W + u`` of every point.

    Returns:
        ``points``, followed by ``colors`` ((N, 3) float32 in [0, 1]) if ``rgb`` is given and by
        ``pixel_indices`` ((N,) int64) if requested. Points are in row-major pixel order.
    """
    depth = _as_depth_image(depth)
    height, width = depth.shape
    K = check_intrinsics(K, "K")
    T = np.eye(4) if T_base_cam is None else check_rigid_transform(T_base_cam, "T_base_cam")
    colors = None if rgb is None else _as_rgb_image(rgb, height, width)
    pixel_indices = np.flatnonzero(valid_depth_mask(depth))
    z = depth.reshape(-1).take(pixel_indices).astype(np.float32, copy=False)
    rays = _pixel_rays(K.tobytes(), np.ascontiguousarray(T[:3, :3]).tobytes(), height, width)
    # Column by column: NumPy broadcasting over a trailing axis of 3 is ~20x slower than flat arrays.
    points = np.empty((len(z), 3), dtype=np.float32)
    for axis in range(3):
        points[:, axis] = rays[axis].take(pixel_indices) * z + np.float32(T[axis, 3])
    outputs: list[np.ndarray] = [points]
    if colors is not None:
        outputs.append(_to_unit_float(colors.reshape(-1, 3).take(pixel_indices, axis=0)))
    if return_pixel_indices:
        outputs.append(pixel_indices)
    return outputs[0] if len(outputs) == 1 else tuple(outputs)


def workspace_box(lo: ArrayLike, hi: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The float32 corners of an axis-aligned box, checked: (3,) each and ``lo <= hi`` on every axis."""
    lo = np.asarray(to_numpy(lo, "lo"), dtype=np.float32)
    hi = np.asarray(to_numpy(hi, "hi"), dtype=np.float32)
    if lo.shape != (3,) or hi.shape != (3,):
        raise ValueError(f"lo and hi must be (3,) box corners, got shapes {lo.shape} and {hi.shape}")
    if (lo > hi).any():
        raise ValueError(f"workspace lo must be <= hi on every axis, got lo={lo.tolist()} hi={hi.tolist()}")
    return lo, hi


def workspace_mask(points: np.ndarray, lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    """(N,) True for points inside the axis-aligned box [lo, hi] (inclusive), in the points' frame."""
    check_points(points, "points")
    lo, hi = workspace_box(lo, hi)
    inside = (points[:, 0] >= lo[0]) & (points[:, 0] <= hi[0])
    for axis in (1, 2):
        inside &= (points[:, axis] >= lo[axis]) & (points[:, axis] <= hi[axis])
    return inside


def crop_to_workspace(
    points: np.ndarray, lo: ArrayLike, hi: ArrayLike, colors: np.ndarray | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Keep the points inside the box [lo, hi]; returns ``points`` or ``(points, colors)``."""
    check_points(points, "points", colors=colors)
    rows = np.flatnonzero(workspace_mask(points, lo, hi))
    return (
        points.take(rows, axis=0)
        if colors is None
        else (points.take(rows, axis=0), colors.take(rows, axis=0))
    )
