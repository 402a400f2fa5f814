"""Sparse ResNet14 encoders (RISE-2's ``ResNet14Mini`` cloud encoder and ``ResNet14Max`` scene encoder).

One ``BasicBlock`` per stage (conv3-BN-ReLU-conv3-BN + residual, ReLU); a 1x1 conv + BN shortcut where the
stride or width changes; a final 1x1 conv with bias. The optional stem is conv3-BN-ReLU + 2-cell average
pooling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from lerobot_lidea.policy.sparse.conv import SparseConv3d
from lerobot_lidea.policy.sparse.layers import SparseAvgPool, SparseBatchNorm, SparseReLU
from lerobot_lidea.policy.sparse.tensor import SparseVoxels


class SparseBasicBlock(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, stride: int = 1, dilation: int = 1):
        super().__init__()
        self.conv1 = SparseConv3d(in_channels, out_channels, 3, stride=stride, dilation=dilation)
        self.norm1 = SparseBatchNorm(out_channels)
        self.conv2 = SparseConv3d(out_channels, out_channels, 3, dilation=dilation)
        self.norm2 = SparseBatchNorm(out_channels)
        self.relu = SparseReLU()
        self.shortcut = (
            nn.Sequential(
                SparseConv3d(in_channels, out_channels, 1, stride=stride), SparseBatchNorm(out_channels)
            )
            if stride != 1 or in_channels != out_channels
            else None
        )

    def forward(self, x: SparseVoxels) -> SparseVoxels:
        out = self.norm2(self.conv2(self.relu(self.norm1(self.conv1(x)))))
        residual = x if self.shortcut is None else self.shortcut(x)
        if out.coords is not residual.coords:
            raise RuntimeError("residual and main branch ended on different coordinate sets")
        return out.with_feats(torch.relu(out.feats + residual.feats))


class SparseResNetEncoder(nn.Module):
    """Stem (optional) → one residual block per (planes, stride, dilation) stage → 1x1 conv with bias."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        planes: Sequence[int],
        strides: Sequence[int],
        dilations: Sequence[int],
        stem_channels: int | None = None,
        stem_bn_momentum: float = 0.02,
    ):
        super().__init__()
        if not len(planes) == len(strides) == len(dilations):
            raise ValueError(
                f"planes {planes}, strides {strides}, dilations {dilations} must have equal lengths"
            )
        self.stem = None
        width = in_channels
        if stem_channels is not None:
            self.stem = nn.Sequential(
                SparseConv3d(in_channels, stem_channels, 3),
                SparseBatchNorm(stem_channels, momentum=stem_bn_momentum),
                SparseReLU(),
                SparseAvgPool(2),
            )
            width = stem_channels
        blocks = []
        for channels, stride, dilation in zip(planes, strides, dilations, strict=True):
            blocks.append(SparseBasicBlock(width, channels, stride=stride, dilation=dilation))
            width = channels
        self.blocks = nn.Sequential(*blocks)
        self.head = SparseConv3d(width, out_channels, 1, bias=True)
        self.total_stride = (2 if self.stem is not None else 1) * math.prod(strides)

    def forward(self, x: SparseVoxels) -> SparseVoxels:
        if self.stem is not None:
            x = self.stem(x)
        return self.head(self.blocks(x))


def cloud_encoder(
    out_channels: int = 128,
    stem_channels: int = 32,
    planes: Sequence[int] = (32, 64, 128, 128),
    in_channels: int = 3,
) -> SparseResNetEncoder:
    """RISE-2 ``ResNet14Mini``: xyz (3; or xyz + rgb, 6) → ``out_channels`` at tensor stride 4."""
    return SparseResNetEncoder(
        in_channels,
        out_channels,
        planes,
        strides=(1, 1, 1, 2),
        dilations=(1, 2, 4, 8),
        stem_channels=stem_channels,
    )


def scene_encoder(
    in_channels: int = 256,
    out_channels: int = 512,
    planes: Sequence[int] = (256, 256, 512, 512),
    strides: Sequence[int] = (4, 2, 2, 2),
) -> SparseResNetEncoder:
    """RISE-2 ``ResNet14Max`` (no stem): stride-1 tensor on the 4-voxel lattice → tensor stride
    ``prod(strides)`` (RISE-2: 32). The first stage's dilation matches the lattice (4)."""
    return SparseResNetEncoder(
        in_channels, out_channels, planes, strides=strides, dilations=(4, *[1] * (len(strides) - 1))
    )
