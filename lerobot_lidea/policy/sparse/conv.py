"""Sparse 3D convolution with MinkowskiEngine semantics: sort + searchsorted kernel maps, gather-GEMM-scatter.

At input tensor stride ``s`` and dilation ``d`` an odd kernel of size ``k`` reads the inputs at offsets
``(i - k // 2) * s * d`` (i in 0..k-1, per axis) from each output coordinate; an even kernel reads
``i * s * d``. Outputs of a strided convolution are the input cells
``floor(c / (s * stride)) * (s * stride)``: the active set is quantised, never dilated. Weights are stored as
(K, C_in, C_out) with the offsets ordered x-major (like the flattened ``(kx, ky, kz)`` of a dense ``conv3d``
kernel).

The kernel map lists, per offset, the (input row, output row) pairs of occupied neighbours (sort +
searchsorted on 64-bit coordinate keys, the neighbour keys being the output keys plus each offset's key
delta; deterministic, CPU and GPU). The convolution gathers the inputs of all pairs at once, multiplies each
offset's run by that offset's (C_in, C_out) weight into one buffer and scatters it with a single
``index_add_``; only occupied pairs are touched (on a CPU this beats one GEMM over zero-padded
27-neighbourhoods by about 2x).
"""

from __future__ import annotations

import functools
import math

import torch
from torch import Tensor, nn
from torch.autograd.function import once_differentiable

from lerobot_lidea.policy.sparse.tensor import SparseVoxels, coordinate_key_deltas, coordinate_keys


@functools.cache
def kernel_offsets(kernel_size: int, tensor_stride: int, dilation: int, device: torch.device) -> Tensor:
    """(K, 3) int64 offsets in base-voxel units, x-major (memoised: do not modify the result)."""
    steps = torch.arange(kernel_size, device=device) - (kernel_size // 2 if kernel_size % 2 else 0)
    steps = steps * tensor_stride * dilation
    grid = torch.meshgrid(steps, steps, steps, indexing="ij")
    return torch.stack(grid, dim=-1).reshape(-1, 3)


def build_kernel_map(
    in_coords: Tensor, out_coords: Tensor, offsets: Tensor
) -> tuple[Tensor, Tensor, list[int]]:
    """(input row, output row) pairs per offset, concatenated in offset order, and the count per offset."""
    num_offsets, num_out = len(offsets), len(out_coords)
    if len(in_coords) == 0 or num_out == 0:
        empty = torch.zeros(0, dtype=torch.int64, device=in_coords.device)
        return empty, empty, [0] * num_offsets
    sorted_keys, order = torch.sort(coordinate_keys(in_coords))
    queries = (coordinate_key_deltas(offsets)[:, None] + coordinate_keys(out_coords)[None]).view(-1)
    position = torch.searchsorted(sorted_keys, queries).clamp_(max=len(sorted_keys) - 1)
    hit = sorted_keys[position] == queries
    pairs = hit.nonzero().squeeze(1)
    in_index = order[position[pairs]]
    out_index = pairs % num_out
    counts = hit.view(num_offsets, num_out).sum(1).tolist()
    return in_index, out_index, counts


class _SparseConvFunction(torch.autograd.Function):
    """out[o] = sum_k feats[i_k] @ W[k]; saves only (feats, W, maps), re-gathers in backward."""

    @staticmethod
    def forward(ctx, feats, weight, in_index, out_index, counts, num_out):  # noqa: D102
        gathered = feats[in_index]
        products = feats.new_empty(len(in_index), weight.shape[2])
        for k, rows in _offset_runs(counts):
            torch.mm(gathered[rows], weight[k], out=products[rows])
        ctx.save_for_backward(feats, weight, in_index, out_index)
        ctx.counts = counts
        return feats.new_zeros(num_out, weight.shape[2]).index_add_(0, out_index, products)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out):  # noqa: D102
        feats, weight, in_index, out_index = ctx.saved_tensors
        need_feats, need_weight = ctx.needs_input_grad[:2]
        grad_pairs = grad_out[out_index]
        gathered = feats[in_index] if need_weight else None
        grad_gathered = feats.new_empty(len(in_index), feats.shape[1]) if need_feats else None
        grad_weight = torch.zeros_like(weight) if need_weight else None
        for k, rows in _offset_runs(ctx.counts):
            if need_weight:
                torch.mm(gathered[rows].T, grad_pairs[rows], out=grad_weight[k])
            if need_feats:
                torch.mm(grad_pairs[rows], weight[k].T, out=grad_gathered[rows])
        grad_feats = torch.zeros_like(feats).index_add_(0, in_index, grad_gathered) if need_feats else None
        return grad_feats, grad_weight, None, None, None, None


def _offset_runs(counts: list[int]) -> list[tuple[int, slice]]:
    """(offset, rows of its pairs) for every offset with pairs, in kernel-map order."""
    runs, start = [], 0
    for k, n in enumerate(counts):
        if n:
            runs.append((k, slice(start, start + n)))
            start += n
    return runs


class SparseConv3d(nn.Module):
    """MinkowskiEngine-style ``MinkowskiConvolution`` (bias off by default, like ME)."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int = 3,
        stride: int = 1,
        dilation: int = 1,
        bias: bool = False,
    ):
        super().__init__()
        if kernel_size < 1 or stride < 1 or dilation < 1:
            raise ValueError(
                f"kernel_size, stride, dilation must be >= 1, got {kernel_size}, {stride}, {dilation}"
            )
        self.in_channels, self.out_channels = in_channels, out_channels
        self.kernel_size, self.stride, self.dilation = kernel_size, stride, dilation
        self.weight = nn.Parameter(torch.empty(kernel_size**3, in_channels, out_channels))
        self.bias = nn.Parameter(torch.zeros(out_channels)) if bias else None
        nn.init.normal_(self.weight, std=math.sqrt(2.0 / (kernel_size**3 * out_channels)))  # kaiming, fan_out

    def extra_repr(self) -> str:
        return (
            f"{self.in_channels}, {self.out_channels}, kernel_size={self.kernel_size}, stride={self.stride}, "
            f"dilation={self.dilation}, bias={self.bias is not None}"
        )

    def forward(self, x: SparseVoxels) -> SparseVoxels:
        if x.feats.shape[1] != self.in_channels:
            raise ValueError(f"{self}: expected {self.in_channels} input channels, got {x.feats.shape[1]}")
        out_stride = x.stride * self.stride
        out_coords, _, out_cache = x.strided_coords(out_stride)
        if self.kernel_size == 1 and self.stride == 1:
            feats = x.feats @ self.weight[0]
        else:
            key = ("kernel_map", self.kernel_size, self.dilation, out_stride)
            if key not in x.cache:
                offsets = kernel_offsets(self.kernel_size, x.stride, self.dilation, x.coords.device)
                x.cache[key] = build_kernel_map(x.coords, out_coords, offsets)
            in_index, out_index, counts = x.cache[key]
            # one dtype throughout (autocast off): the scatter-add accumulates in the input's dtype
            dtype = torch.promote_types(x.feats.dtype, self.weight.dtype)
            with torch.autocast(device_type=x.feats.device.type, enabled=False):
                feats = _SparseConvFunction.apply(
                    x.feats.to(dtype), self.weight.to(dtype), in_index, out_index, counts, len(out_coords)
                )
        if self.bias is not None:
            feats = feats + self.bias
        return SparseVoxels(out_coords, feats, out_stride, x.batch_size, out_cache)
