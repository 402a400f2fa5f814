"""Spatial aligner: dense 2D patch features → sparse 3D points by 3-NN inverse-distance interpolation in 3D.

Each image patch gets a 3D centre (mean of its back-projected valid depth pixels, base frame; pixel centres
at integer coordinates: ``geometry/camera.py``). Every sparse voxel (on the stride-4 lattice) takes the
inverse-distance-weighted mean (``1 / (d + 1e-6)``, normalised) of the features of its 3 nearest patch
centres; the interpolated image features are concatenated to the voxel's cloud features and one shared MLP
(Linear without bias + BatchNorm1d + ReLU per layer) runs over the whole packed batch (RISE-2's Aug-2025 fix:
batch statistics over all samples, not per-sample BatchNorm). Patches without any valid depth pixel are
excluded from the neighbour search (RISE-2 instead fills depth holes with block means).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lerobot_lidea.geometry.camera import unproject_pixels
from lerobot_lidea.policy.sparse import SparseVoxels

NUM_NEIGHBOURS = 3
_EPS = 1e-6


def patch_centres(
    depth_m: Tensor, K: Tensor, T_base_cam: Tensor, grid_hw: tuple[int, int]
) -> tuple[Tensor, Tensor]:
    """Base-frame 3D centre of every patch of an ``grid_hw`` grid over the image.

    Every depth pixel back-projects through its centre (integer coordinates, ``geometry/camera.py``) and each
    patch's centre is the mean of its valid pixels' points (adaptive average pooling). Patch (i, j) of an
    h x w grid covers corner coordinates [j W / w, (j + 1) W / w] x [i H / h, (i + 1) H / h]; when the grid
    divides the image its pixels' centres average to ((j + 0.5) W / w - 0.5, (i + 0.5) H / h - 0.5), the
    centre of patch (i, j) of size p = W / w (that of the dense encoder's resized image, mapped back).

    Args:
        depth_m: (B, 1, H, W) z-depth in metres (0 = hole); K: (B, 3, 3) pixel intrinsics of that image;
        T_base_cam: (B, 4, 4) camera → base.
    Returns:
        centres (B, h*w, 3) metres, row-major over the grid, and valid (B, h*w) (patch has a depth pixel).
    """
    _, _, height, width = depth_m.shape
    v, u = torch.meshgrid(
        torch.arange(height, device=depth_m.device, dtype=depth_m.dtype),
        torch.arange(width, device=depth_m.device, dtype=depth_m.dtype),
        indexing="ij",
    )
    z = depth_m[:, 0]
    points_cam = unproject_pixels(u, v, z, K[:, None, None]).permute(0, 3, 1, 2)  # (B, 3, H, W)
    valid = (z > 0).to(depth_m.dtype)[:, None]
    pixel_share = F.adaptive_avg_pool2d(valid, grid_hw)
    mean_cam = F.adaptive_avg_pool2d(points_cam * valid, grid_hw) / pixel_share.clamp_min(_EPS)
    mean_cam = mean_cam.flatten(2).transpose(1, 2)  # (B, h*w, 3)
    centres = mean_cam @ T_base_cam[:, :3, :3].transpose(1, 2) + T_base_cam[:, None, :3, 3]
    return centres, pixel_share.flatten(1) > 0


def interpolate_patch_features(
    targets: Tensor, sources: Tensor, source_features: Tensor, num_neighbours: int = NUM_NEIGHBOURS
) -> Tensor:
    """Inverse-distance interpolation: (N, 3) targets from (P, 3) sources with (P, C) features → (N, C)."""
    if len(sources) == 0:
        return source_features.new_zeros(len(targets), source_features.shape[1])
    k = min(num_neighbours, len(sources))
    distance, neighbour = torch.cdist(targets, sources).topk(k, dim=1, largest=False)
    weight = 1.0 / (distance + _EPS)
    weight = weight / weight.sum(1, keepdim=True)
    return (weight[..., None] * source_features[neighbour]).sum(1)


class SpatialAligner(nn.Module):
    def __init__(self, image_channels: int, cloud_channels: int, mlp_channels: Sequence[int]):
        super().__init__()
        layers: list[nn.Module] = []
        width = image_channels + cloud_channels
        for channels in mlp_channels:
            layers += [nn.Linear(width, channels, bias=False), nn.BatchNorm1d(channels), nn.ReLU()]
            width = channels
        self.mlp = nn.Sequential(*layers)
        self.out_channels = width

    def forward(
        self, cloud: SparseVoxels, patch_features: Tensor, centres_voxels: Tensor, centres_valid: Tensor
    ) -> SparseVoxels:
        """Fuse (B, P, C_img) patch features at (B, P, 3) voxel-unit centres into the stride-4 cloud features.

        Returns a tensor on the same coordinates at tensor stride 1 (RISE-2 re-creates the sparse tensor
        there).
        """
        image = cloud.feats.new_zeros(len(cloud.coords), patch_features.shape[2])
        for b in range(cloud.batch_size):
            rows = (cloud.batch_index == b).nonzero().squeeze(1)
            if len(rows):
                valid = centres_valid[b]
                image[rows] = interpolate_patch_features(
                    cloud.coords[rows, 1:].to(patch_features.dtype),
                    centres_voxels[b][valid],
                    patch_features[b][valid],
                )
        fused = self.mlp(torch.cat([image, cloud.feats], dim=1))
        return SparseVoxels(cloud.coords, fused, stride=1, batch_size=cloud.batch_size)
