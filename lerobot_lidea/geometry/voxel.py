"""Voxel-grid downsampling on one global lattice, and depth image -> voxel means in one pass.

Voxel of a point p = ``floor(p / voxel_size)``: a lattice anchored at the frame origin, so the same scene
point lands in the same voxel in every frame (and no cell is twice as wide at 0, as with truncation). Each
occupied voxel is replaced by the mean of its points (and of their colours). The output order is
deterministic: NumPy input keeps the order of each voxel's first point (hash-based grouping, ~4x faster
than sorting), torch input is in lattice order.

``depth_to_voxels`` gives the same voxels as ``depth_to_points`` -> ``workspace_mask`` -> ``voxel_downsample``
(bit for bit: the same float32 points, float64 sums in the same order, first-appearance order) without the
intermediate clouds: a numba kernel (``voxel_kernel``, imported on first call) walks the pixel grid once.
``depth_to_voxels_batched`` is its torch version for (B, H, W) depth on any device (lattice order).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd
import torch

from lerobot_lidea.geometry.camera import pixel_rays, subsample_intrinsics
from lerobot_lidea.geometry.unproject import (
    RGB_FLOAT_TOLERANCE,
    _as_depth_image,
    _as_rgb_image,
    _pixel_rays,
    workspace_box,
)
from lerobot_lidea.geometry.validation import (
    ArrayLike,
    check_image_shape,
    check_intrinsics,
    check_points,
    check_rigid_transform,
    to_numpy,
)


def _linear_voxel_keys(cells: list[ArrayLike]) -> ArrayLike:
    """Per-axis integer cells (arrays (N,), x, y, z, ...) -> (N,) int64 keys, in lexicographic order."""
    cells = [c - c.min() for c in cells]
    keys = cells[0]
    for cell in cells[1:]:
        keys = keys * (int(cell.max()) + 1) + cell
    return keys


def voxel_downsample(
    points: ArrayLike, voxel_size: float, colors: ArrayLike | None = None
) -> ArrayLike | tuple[ArrayLike, ArrayLike]:
    """Mean point (and colour) per occupied ``floor(p / voxel_size)`` voxel.

    Works on NumPy arrays or torch tensors (any device); returns the same type, float32.

    Returns:
        ``points`` ((V, 3)), or ``(points, colors)`` if ``colors`` ((N, C)) is given.
    """
    _check_voxel_size(voxel_size)
    check_points(points, "points", colors=colors)
    if isinstance(points, torch.Tensor):
        return _voxel_downsample_torch(points, voxel_size, colors)
    points = points.astype(np.float32, copy=False)
    if len(points) == 0:
        return points if colors is None else (points, colors.astype(np.float32, copy=False))
    # Column by column: NumPy broadcasting over a trailing axis of 3 is ~20x slower than flat arrays.
    inverse_size = np.float32(1.0 / voxel_size)
    cells = [np.floor(points[:, axis] * inverse_size).astype(np.int64) for axis in range(3)]
    voxel_of_point, voxel_keys = pd.factorize(_linear_voxel_keys(cells))
    num_voxels = len(voxel_keys)
    inverse_counts = 1.0 / np.bincount(voxel_of_point, minlength=num_voxels)

    def voxel_means(values: np.ndarray) -> np.ndarray:
        means = np.empty((num_voxels, values.shape[1]), dtype=np.float32)
        for column in range(values.shape[1]):
            means[:, column] = np.bincount(voxel_of_point, weights=values[:, column], minlength=num_voxels)
            means[:, column] *= inverse_counts
        return means

    return voxel_means(points) if colors is None else (voxel_means(points), voxel_means(colors))


def _voxel_downsample_torch(
    points: torch.Tensor, voxel_size: float, colors: torch.Tensor | None
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    values = points.float() if colors is None else torch.cat([points.float(), colors.float()], dim=1)
    if len(points) == 0:
        return values if colors is None else (values[:, :3], values[:, 3:])
    cells = torch.floor(points.float() * (1.0 / voxel_size)).long()
    keys = _linear_voxel_keys(list(cells.unbind(1)))
    _, voxel_of_point, counts = torch.unique(keys, return_inverse=True, return_counts=True)
    sums = values.new_zeros(len(counts), values.shape[1]).index_add_(0, voxel_of_point, values)
    means = sums / counts[:, None].to(values.dtype)
    return means if colors is None else (means[:, :3], means[:, 3:])


class DepthVoxels(NamedTuple):
    """Voxel means of one frame (``points`` (V, 3), ``colors`` (V, 3) or None, float32) and the number of
    valid-depth pixels, of those excluded by the mask, and of the points left after the workspace crop."""

    points: np.ndarray
    colors: np.ndarray | None
    num_valid: int
    num_excluded: int
    num_cropped: int


class BatchedVoxels(NamedTuple):
    """Voxel means of a batch, packed: ``points`` (V, 3), ``colors`` (V, C) or None, and the batch item of
    each voxel ``batch_index`` (V,) int64 (sorted; within an item, voxels are in lattice order)."""

    points: torch.Tensor
    colors: torch.Tensor | None
    batch_index: torch.Tensor


def _check_voxel_size(voxel_size: float) -> float:
    if not voxel_size > 0:
        raise ValueError(f"voxel_size must be > 0 (metres), got {voxel_size!r}")
    return float(voxel_size)


def _check_stride(pixel_stride: int) -> int:
    if isinstance(pixel_stride, bool) or not isinstance(pixel_stride, int | np.integer) or pixel_stride < 1:
        raise ValueError(f"pixel_stride must be >= 1 (an integer), got {pixel_stride!r}")
    return int(pixel_stride)


def _negative_depth_error(min_depth: float) -> ValueError:
    return ValueError(
        f"depth must be >= 0 (metres; 0, NaN and inf mark holes), got negative values (min {min_depth:.4g})"
    )


_table_size_hint = [1 << 14]  # initial hash-table size of the next depth_to_voxels call (a power of two)


def depth_to_voxels(
    depth: ArrayLike,
    K: ArrayLike,
    T_base_cam: ArrayLike,
    workspace_min: ArrayLike,
    workspace_max: ArrayLike,
    voxel_size: float,
    *,
    rgb: ArrayLike | None = None,
    excluded_pixels: ArrayLike | None = None,
    pixel_stride: int = 1,
) -> DepthVoxels:
    """Voxel means (base frame) of the depth pixels inside the workspace box, in one pass.

    Args:
        depth: (H, W) or (H, W, 1) float depth in metres; 0 / NaN / inf pixels are dropped.
        K, T_base_cam: 3x3 intrinsics of the full-resolution image and the camera -> base transform.
        workspace_min, workspace_max: corners of the base-frame crop box (inclusive), metres.
        voxel_size: edge of the ``floor(p / voxel_size)`` lattice, metres.
        rgb: optional (H, W, 3) colours (uint8 or float [0, 1]); ``colors`` is None without it.
        excluded_pixels: optional (H, W) bool, True for pixels to drop (e.g. the dilated hand mask).
        pixel_stride: use every n-th pixel along each image axis (``image[::n, ::n]``).

    Returns:
        :class:`DepthVoxels`; voxels in the order of their first point in row-major pixel order, equal
        (bit for bit) to ``voxel_downsample(crop(depth_to_points(...)))`` on the same pixels.
    """
    stride = _check_stride(pixel_stride)
    depth = np.asarray(to_numpy(depth, "depth"))
    if depth.ndim >= 2:
        depth = depth[::stride, ::stride]
    depth = _as_depth_image(depth)
    if depth.dtype not in (np.float32, np.float64):
        depth = depth.astype(np.float32)  # float16: exact
    height, width = depth.shape
    K = check_intrinsics(K, "K")
    if stride > 1:
        K = subsample_intrinsics(K, stride)
    T = check_rigid_transform(T_base_cam, "T_base_cam")
    lo, hi = workspace_box(workspace_min, workspace_max)
    inverse_voxel = np.float32(1.0 / _check_voxel_size(voxel_size))
    if rgb is None:
        rgb_pixels, rgb_scale = np.zeros((1, 1, 3), dtype=np.uint8), np.float32(1.0)
    else:
        rgb_pixels = _as_rgb_image(to_numpy(rgb, "rgb")[::stride, ::stride], height, width)
        if rgb_pixels.dtype == np.uint8:
            rgb_scale = np.float32(1.0 / 255.0)
        else:
            rgb_pixels, rgb_scale = rgb_pixels.astype(np.float32, copy=False), np.float32(1.0)
    if excluded_pixels is None:
        excluded = np.zeros((1, 1), dtype=bool)
    else:
        excluded = np.asarray(to_numpy(excluded_pixels, "excluded_pixels"), dtype=bool)[::stride, ::stride]
        check_image_shape(excluded, "excluded_pixels", height, width)
    from lerobot_lidea.geometry.voxel_kernel import fused_voxel_means  # imports numba

    rays = _pixel_rays(K.tobytes(), np.ascontiguousarray(T[:3, :3]).tobytes(), height, width)
    points, colors, num_valid, num_excluded, num_cropped, min_negative = fused_voxel_means(
        np.ascontiguousarray(depth),
        *rays,
        T[:3, 3].astype(np.float32),
        lo,
        hi,
        inverse_voxel,
        np.ascontiguousarray(rgb_pixels),
        rgb is not None,
        rgb_scale,
        np.ascontiguousarray(excluded),
        excluded_pixels is not None,
        _table_size_hint[0],
    )
    # Speed only: start the next frame's hash table at twice this frame's voxel count (rounded up to 2^k).
    _table_size_hint[0] = 1 << max(12, (2 * len(points)).bit_length())
    if min_negative < 0:
        raise _negative_depth_error(min_negative)
    return DepthVoxels(points, colors if rgb is not None else None, num_valid, num_excluded, num_cropped)


def _batched(value: ArrayLike, name: str, shape: tuple[int, ...], batch: int, device: torch.device):
    """(B, *shape) float64 tensor on ``device`` from a (*shape) or (B, *shape) array."""
    tensor = torch.as_tensor(value, dtype=torch.float64, device=device)
    if tensor.shape == shape:
        tensor = tensor.expand(batch, *shape)
    if tensor.shape != (batch, *shape):
        raise ValueError(f"{name} must have shape {shape} or ({batch}, *{shape}), got {tuple(tensor.shape)}")
    return tensor


def _check_rgb_batch(rgb: torch.Tensor, depth_shape: torch.Size) -> torch.Tensor:
    """(B, H, W, 3) uint8 or float [0, 1] colours, checked on their device (as ``_as_rgb_image``)."""
    if tuple(rgb.shape) != (*depth_shape, 3):
        raise ValueError(f"rgb must have shape {(*depth_shape, 3)} (B, H, W, 3), got {tuple(rgb.shape)}")
    if rgb.dtype != torch.uint8 and not rgb.is_floating_point():
        raise ValueError(f"rgb must be uint8 or float in [0, 1], got dtype {rgb.dtype}")
    if rgb.is_floating_point() and rgb.numel():
        low, high = float(rgb.min()), float(rgb.max())
        if not (low >= -RGB_FLOAT_TOLERANCE and high <= 1.0 + RGB_FLOAT_TOLERANCE):  # False for NaN
            raise ValueError(f"float rgb must be in [0, 1], got values in [{low:.4g}, {high:.4g}]")
    return rgb


def depth_to_voxels_batched(
    depth: torch.Tensor,
    K: ArrayLike,
    T_base_cam: ArrayLike,
    workspace_min: ArrayLike,
    workspace_max: ArrayLike,
    voxel_size: float,
    *,
    rgb: torch.Tensor | None = None,
    excluded_pixels: torch.Tensor | None = None,
    pixel_stride: int = 1,
) -> BatchedVoxels:
    """Batched :func:`depth_to_voxels` in torch, on ``depth``'s device (CPU or CUDA).

    Args:
        depth: (B, H, W) float depth in metres (0 / NaN / inf = hole).
        K, T_base_cam: (3, 3) and (4, 4), shared, or (B, 3, 3) and (B, 4, 4), one per item.
        rgb: optional (B, H, W, 3) colours, uint8 or float [0, 1]. excluded_pixels: optional (B, H, W) bool.
        Others as in :func:`depth_to_voxels`.

    Returns:
        :class:`BatchedVoxels`: the same voxels and means per item as :func:`depth_to_voxels` (points
        within float32 rounding of the summation order), in lattice order instead of first appearance.
    """
    stride = _check_stride(pixel_stride)
    if not isinstance(depth, torch.Tensor) or depth.ndim != 3 or not depth.is_floating_point():
        raise ValueError(f"depth must be a (B, H, W) float tensor in metres, got {depth!r:.80}")
    depth = depth[:, ::stride, ::stride]
    batch, height, width = depth.shape
    device = depth.device
    K = _batched(K, "K", (3, 3), batch, device)
    T = _batched(T_base_cam, "T_base_cam", (4, 4), batch, device)
    for item in range(batch):  # the NumPy checks, one small matrix each
        check_intrinsics(K[item].cpu(), "K")
        check_rigid_transform(T[item].cpu(), "T_base_cam")
    K = subsample_intrinsics(K, stride)
    lo, hi = (torch.from_numpy(corner).to(device) for corner in workspace_box(workspace_min, workspace_max))
    inverse_voxel = float(np.float32(1.0 / _check_voxel_size(voxel_size)))

    # Rays exactly as unproject._pixel_rays (float64, then float32), so the points match bit for bit.
    rows, cols = (
        torch.arange(height * width, dtype=torch.float64, device=device).div(width, rounding_mode="floor"),
        torch.arange(height * width, device=device).remainder(width).to(torch.float64),
    )
    x, y = pixel_rays(cols, rows, K[:, None])
    R, t = T[:, :3, :3], T[:, :3, 3].float()
    z = depth.reshape(batch, -1).float()
    finite = torch.isfinite(z)
    if bool((z[finite] < 0).any()):
        raise _negative_depth_error(float(z[finite].min()))
    keep = finite & (z > 0)
    if excluded_pixels is not None:
        excluded = torch.as_tensor(excluded_pixels, device=device).bool()[:, ::stride, ::stride]
        if excluded.shape != depth.shape:
            raise ValueError(
                f"excluded_pixels must have the depth's shape {tuple(depth.shape)}, "
                f"got {tuple(excluded.shape)}"
            )
        keep &= ~excluded.reshape(batch, -1)
    points = torch.stack(
        [
            ((R[:, axis, 0, None] * x + R[:, axis, 1, None] * y) + R[:, axis, 2, None]).float() * z
            + t[:, axis, None]
            for axis in range(3)
        ],
        dim=-1,
    )  # (B, H * W, 3)
    keep &= ((points >= lo) & (points <= hi)).all(dim=-1)
    batch_of_point, pixel = keep.nonzero(as_tuple=True)
    points = points[batch_of_point, pixel]
    values = [points.double()]
    if rgb is not None:
        colors = _check_rgb_batch(torch.as_tensor(rgb, device=device)[:, ::stride, ::stride], depth.shape)
        colors = colors.reshape(batch, -1, 3)[batch_of_point, pixel]
        if colors.dtype == torch.uint8:
            colors = colors.float() * float(np.float32(1.0 / 255.0))  # as unproject._to_unit_float
        values.append(colors.float().double())
    values = torch.cat(values, dim=1)
    if len(points) == 0:
        empty = points.new_zeros((0, 3))
        return BatchedVoxels(empty, None if rgb is None else empty.clone(), batch_of_point)
    cells = torch.floor(points * inverse_voxel).long()
    keys = _linear_voxel_keys([batch_of_point, *cells.unbind(1)])
    _, voxel_of_point, counts = torch.unique(keys, return_inverse=True, return_counts=True)
    sums = values.new_zeros(len(counts), values.shape[1]).index_add_(0, voxel_of_point, values)
    means = (sums.float().double() * (1.0 / counts.double())[:, None]).float()
    voxel_batch = batch_of_point.new_empty(len(counts)).scatter_(0, voxel_of_point, batch_of_point)
    return BatchedVoxels(means[:, :3], None if rgb is None else means[:, 3:], voxel_batch)
