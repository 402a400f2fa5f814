"""Packed sparse voxel tensors with MinkowskiEngine coordinate semantics, in pure PyTorch.

A batch of sparse 3D tensors is stored packed: ``coords`` (N, 4) int64 ``[batch, x, y, z]`` in *base-voxel
units* (coordinates never get divided when striding, as in MinkowskiEngine) and ``feats`` (N, C). ``stride``
is the tensor stride: every coordinate is a multiple of it. Strided outputs live at
``floor(c / s_out) * s_out`` (floor, also for negative coordinates, so striding commutes with translations by
multiples of ``s_out``).

Tensors that share a coordinate set share one ``cache`` dict, where kernel maps and strided coordinate sets
are memoised (MinkowskiEngine's coordinate manager), so a residual branch and the main branch land on the
same, identically ordered coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import Tensor

_AXIS_BITS = 18  # +-131072 voxels per axis (+-655 m at 5 mm)
_AXIS_OFFSET = 1 << (_AXIS_BITS - 1)
_MAX_BATCH = 1 << (63 - 3 * _AXIS_BITS)


def coordinate_keys(coords: Tensor) -> Tensor:
    """(N, 4) ``[b, x, y, z]`` int64 -> (N,) int64 keys, order-preserving (lexicographic in b, x, y, z)."""
    xyz = coords[:, 1:] + _AXIS_OFFSET
    key = coords[:, 0]
    for axis in range(3):
        key = (key << _AXIS_BITS) | xyz[:, axis]
    return key


def coordinate_key_deltas(offsets: Tensor) -> Tensor:
    """(K, 3) int64 xyz offsets -> (K,) key deltas: ``coordinate_keys(c + [0, d]) == coordinate_keys(c) +
    delta(d)`` while the shifted coordinates stay in range (the fields never carry into each other)."""
    scales = torch.tensor([1 << (2 * _AXIS_BITS), 1 << _AXIS_BITS, 1], device=offsets.device)
    return (offsets * scales).sum(1)


def check_coordinate_range(coords: Tensor) -> None:
    if coords.numel() == 0:
        return
    xyz = coords[:, 1:]
    if int(xyz.abs().max()) >= _AXIS_OFFSET - 1024 or int(coords[:, 0].max()) >= _MAX_BATCH:
        raise ValueError(
            f"sparse coordinates out of range: |xyz| must stay below {_AXIS_OFFSET - 1024} voxels and the "
            f"batch index below {_MAX_BATCH} (got max |xyz| {int(xyz.abs().max())}, "
            f"max batch {int(coords[:, 0].max())})"
        )


@dataclass
class SparseVoxels:
    """A packed batch of sparse voxel tensors (see the module docstring for the coordinate convention)."""

    coords: Tensor
    feats: Tensor
    stride: int = 1
    batch_size: int = 1
    cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.coords.dim() != 2 or self.coords.shape[1] != 4 or self.coords.dtype != torch.int64:
            raise ValueError(
                f"coords must be int64 of shape (N, 4), got {self.coords.dtype} {tuple(self.coords.shape)}"
            )
        if self.feats.dim() != 2 or self.feats.shape[0] != self.coords.shape[0]:
            raise ValueError(
                f"feats must have shape (N={self.coords.shape[0]}, C), got {tuple(self.feats.shape)}"
            )

    def with_feats(self, feats: Tensor) -> SparseVoxels:
        """Same coordinates (and cache), new features."""
        return SparseVoxels(self.coords, feats, self.stride, self.batch_size, self.cache)

    @property
    def batch_index(self) -> Tensor:
        return self.coords[:, 0]

    def strided_coords(self, out_stride: int) -> tuple[Tensor, Tensor, dict]:
        """Coordinates at tensor stride ``out_stride`` (multiple of ``stride``), the output index of every
        input voxel (its cell) and the cache shared by tensors on those coordinates."""
        if out_stride % self.stride:
            raise ValueError(f"out_stride {out_stride} must be a multiple of the tensor stride {self.stride}")
        key = ("strided", out_stride)
        if key not in self.cache:
            if out_stride == self.stride:
                self.cache[key] = (
                    self.coords,
                    torch.arange(len(self.coords), device=self.coords.device),
                    self.cache,
                )
            else:
                cells = self.coords.clone()
                cells[:, 1:] = torch.div(cells[:, 1:], out_stride, rounding_mode="floor") * out_stride
                out_coords, cell_of_input = _unique_rows(cells)
                self.cache[key] = (out_coords, cell_of_input, {})
        return self.cache[key]


def _unique_rows(coords: Tensor) -> tuple[Tensor, Tensor]:
    """Unique (b, x, y, z) rows sorted by key, and the inverse index."""
    keys = coordinate_keys(coords)
    unique_keys, inverse = torch.unique(keys, sorted=True, return_inverse=True)
    first = torch.full((len(unique_keys),), len(keys), dtype=torch.int64, device=keys.device)
    first.scatter_reduce_(0, inverse, torch.arange(len(keys), device=keys.device), reduce="amin")
    return coords[first], inverse


def sparse_quantize(
    points: Tensor,
    batch_index: Tensor,
    voxel_size: float,
    batch_size: int,
    features: Tensor | None = None,
) -> SparseVoxels:
    """Voxelise packed points (N, 3) metres with their sample index (N,) into a stride-1 ``SparseVoxels``.

    Voxel = ``floor(p / voxel_size)``; the feature of a voxel is the mean of its points' ``features`` (N, C),
    by default their xyz in metres (RISE-2's input feature).
    """
    if points.dim() != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {tuple(points.shape)}")
    if batch_index.shape != points.shape[:1]:
        raise ValueError(f"batch_index must have shape ({len(points)},), got {tuple(batch_index.shape)}")
    features = points if features is None else features
    if features.dim() != 2 or features.shape[0] != len(points):
        raise ValueError(f"features must have shape ({len(points)}, C), got {tuple(features.shape)}")
    cells = torch.floor(points / voxel_size).long()
    coords = torch.cat([batch_index.long()[:, None], cells], dim=1)
    check_coordinate_range(coords)
    voxel_coords, voxel_of_point = _unique_rows(coords)
    counts = torch.zeros(len(voxel_coords), dtype=features.dtype, device=points.device)
    counts.index_add_(0, voxel_of_point, torch.ones_like(features[:, 0]))
    sums = features.new_zeros(len(voxel_coords), features.shape[1]).index_add_(0, voxel_of_point, features)
    return SparseVoxels(voxel_coords, sums / counts[:, None], stride=1, batch_size=batch_size)
