"""Hand masks for converted frames: segmenter files (via ``lerobot_lidea.geometry``) and a keypoint skeleton.

Every function returns an (H, W) bool mask (True = hand/arm pixel) or raises :class:`BadInputError`.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

import cv2
import numpy as np

from lerobot_lidea.convert.errors import BadInputError
from lerobot_lidea.geometry.camera import project_points
from lerobot_lidea.geometry.human_mask import load_hand_mask

# OpenPose hand skeleton: wrist -> each finger base, then along the finger; and the palm polygon.
HAND_BONES = [
    bone
    for finger_base in (1, 5, 9, 13, 17)
    for bone in [(0, finger_base)] + [(joint, joint + 1) for joint in range(finger_base, finger_base + 3)]
]
PALM_POLYGON = [0, 1, 5, 9, 13, 17]
FINGER_WIDTH_M = 0.02


def read_hand_mask(path: Path, class_names: Collection[str] | None, height: int, width: int) -> np.ndarray:
    """A mask file in any format :func:`load_hand_mask` reads (Grounded-SAM2 JSON / .npy, DexYCB, PNG)."""
    try:
        mask = load_hand_mask(path, class_names=class_names)
    except (OSError, ValueError, KeyError) as error:
        raise BadInputError(path, "hand_mask", str(error)) from None
    if mask.shape != (height, width):
        raise BadInputError(
            path, "hand_mask", f"mask size {mask.shape} does not match the image {(height, width)}"
        )
    return mask


def hand_mask_from_keypoints(
    keypoints_cam: np.ndarray, K: np.ndarray, height: int, width: int, finger_width_m: float = FINGER_WIDTH_M
) -> np.ndarray:
    """Approximate hand mask: the skeleton drawn with finger-width strokes plus the filled palm polygon."""
    mask = np.zeros((height, width), dtype=np.uint8)
    depth = float(np.median(keypoints_cam[:, 2]))
    if depth <= 1e-3:
        return mask.astype(bool)
    uv = np.clip(np.round(project_points(keypoints_cam, K)), -4 * width, 4 * width).astype(np.int32)
    thickness = max(1, int(round(K[0, 0] * finger_width_m / depth)))
    for parent, child in HAND_BONES:
        cv2.line(mask, tuple(map(int, uv[parent])), tuple(map(int, uv[child])), 1, thickness=thickness)
    cv2.fillPoly(mask, [uv[PALM_POLYGON]], 1)
    return mask.astype(bool)
