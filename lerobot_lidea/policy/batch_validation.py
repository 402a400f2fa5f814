"""Checks of the pre-processed batch the LIDEA model consumes; errors name the key and what was expected."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.utils.constants import ACTION

from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.policy.dense_features_step import dense_features_key


def _tensor(batch: dict[str, Any], key: str, why: str) -> torch.Tensor:
    if key not in batch:
        raise KeyError(
            f"LIDEA batch is missing {key!r} ({why}); batches must go through the policy's pre-processor "
            f"(make_lidea_pre_post_processors). Present keys: {sorted(batch)}"
        )
    value = batch[key]
    if not isinstance(value, torch.Tensor):
        raise TypeError(f"LIDEA batch key {key!r} must be a torch.Tensor, got {type(value).__name__}")
    return value


def _shape(key: str, value: torch.Tensor, expected: tuple) -> None:
    """``expected`` uses None for free dimensions."""
    ok = value.dim() == len(expected) and all(
        e is None or e == s for e, s in zip(expected, value.shape, strict=True)
    )
    if not ok:
        wanted = "(" + ", ".join("*" if e is None else str(e) for e in expected) + ")"
        raise ValueError(f"LIDEA batch key {key!r} must have shape {wanted}, got {tuple(value.shape)}")


def _where(batch: dict[str, Any], bad_samples: torch.Tensor) -> str:
    """Where the first bad sample came from: its episode and dataset index when the batch carries them
    (LeRobot's pre-processor keeps ``episode_index`` and ``index``, not ``frame_index``)."""
    sample = int(bad_samples.nonzero()[0, 0])
    origin = [
        f"{name} {int(batch[key].reshape(-1)[sample])}"
        for key, name in (("episode_index", "episode"), ("index", "dataset index"))
        if isinstance(batch.get(key), torch.Tensor) and batch[key].numel() > sample
    ]
    return f" (sample {sample}" + "".join(f", {o}" for o in origin) + ")"


def _finite(key: str, value: torch.Tensor, batch: dict[str, Any]) -> None:
    if not value.is_floating_point():
        return
    finite = torch.isfinite(value).reshape(len(value), -1).all(1)
    if not finite.all():
        raise ValueError(f"LIDEA batch key {key!r} contains NaN or inf values{_where(batch, ~finite)}")


def validate_batch(batch: dict[str, Any], config: LideaConfig, with_action: bool) -> int:
    """Raise on missing keys, wrong shapes or non-finite values; return the batch size."""
    cloud = _tensor(batch, contract.POINTCLOUD_KEY, "hybrid point cloud from lidea_filter_and_fill")
    if cloud.dim() != 3 or cloud.shape[2] < 3:
        raise ValueError(
            f"{contract.POINTCLOUD_KEY!r} must be (B, N, >=3) xyz[...], got {tuple(cloud.shape)}"
        )
    batch_size, num_points = cloud.shape[:2]
    mask = _tensor(batch, contract.POINTCLOUD_MASK_KEY, "valid-point mask from lidea_filter_and_fill")
    _shape(contract.POINTCLOUD_MASK_KEY, mask, (batch_size, num_points))
    if mask.dtype != torch.bool:
        raise TypeError(f"{contract.POINTCLOUD_MASK_KEY!r} must be bool, got {mask.dtype}")
    bad_points = ~torch.isfinite(cloud[..., :3]).all(-1) & mask
    if bad_points.any():
        raise ValueError(
            f"LIDEA batch key {contract.POINTCLOUD_KEY!r} has NaN or inf among its valid points"
            f"{_where(batch, bad_points.any(1))}"
        )

    features_key = dense_features_key(config.camera)
    features = _tensor(batch, features_key, "dense DINOv3 features from lidea_dense_features")
    _shape(features_key, features, (batch_size, config.vision_feature_dim, *config.feature_grid))
    _finite(features_key, features, batch)

    depth = _tensor(batch, config.depth_key, "depth image, for the patch centres")
    _shape(config.depth_key, depth, (batch_size, 1, None, None))
    _finite(config.depth_key, depth, batch)
    for key, size in (
        (contract.intrinsics_key(config.camera), 9),
        (contract.extrinsics_key(config.camera), 16),
    ):
        value = _tensor(batch, key, "camera calibration")
        _shape(key, value, (batch_size, size))
        _finite(key, value, batch)
    if contract.EMBODIMENT_KEY in batch:
        _finite(contract.EMBODIMENT_KEY, _tensor(batch, contract.EMBODIMENT_KEY, "embodiment tag"), batch)
    if with_action:
        action = _tensor(batch, ACTION, "training target")
        _shape(ACTION, action, (batch_size, config.chunk_size, contract.STATE_DIM))
        _finite(ACTION, action, batch)
    return batch_size
