"""Contract frames, as ``LeRobotDataset.add_frame`` takes them (without ``task``): one builder for every
writer (the simulator's demos and pairs, every converter)."""

from __future__ import annotations

import numpy as np

from lerobot_lidea.dataset import contract


def demo_frame(
    *,
    rgb: np.ndarray,
    depth_mm: np.ndarray | None,
    K: np.ndarray,
    T_base_cam: np.ndarray,
    state: np.ndarray,
    action: np.ndarray,
    embodiment: contract.Embodiment | np.ndarray,
    hand_mask: np.ndarray | None = None,
    joints: np.ndarray | None = None,
    hand_keypoints_base: np.ndarray | None = None,
    camera: str = contract.DEFAULT_CAMERA,
) -> dict[str, object]:
    """A demo frame with exactly the contract's keys.

    ``rgb`` (H, W, 3) uint8; ``depth_mm`` (H, W) millimetres (None: no measurement, all 0); ``K`` 3x3 and
    ``T_base_cam`` 4x4 (any shape with 9 and 16 values); ``state`` / ``action`` the (10,) TCP vectors in the
    base frame; ``hand_mask`` (H, W) or (H, W, 1), nonzero = hand (None: empty, a robot frame); ``joints``
    the arm's joints (rad, the dataset's ``observation.joints`` order; None: the default arm's 7 zeros) and
    ``hand_keypoints_base`` (21, 3) m (None: zeros).
    """
    height, width = rgb.shape[:2]
    if depth_mm is None:
        depth_mm = np.zeros((height, width))
    if hand_mask is None:
        hand_mask = np.zeros((height, width), dtype=bool)
    if joints is None:
        joints = np.zeros(contract.NUM_JOINTS)
    if hand_keypoints_base is None:
        hand_keypoints_base = np.zeros(3 * contract.NUM_HAND_KEYPOINTS)
    return {
        contract.rgb_key(camera): rgb,
        contract.depth_key(camera): contract.stored_depth(depth_mm)[..., None],
        contract.hand_mask_key(camera): contract.hand_mask_frame_value(hand_mask),
        contract.intrinsics_key(camera): np.asarray(K, dtype=np.float32).reshape(9),
        contract.extrinsics_key(camera): np.asarray(T_base_cam, dtype=np.float32).reshape(16),
        contract.STATE_KEY: np.asarray(state, dtype=np.float32),
        contract.ACTION_KEY: np.asarray(action, dtype=np.float32),
        contract.JOINTS_KEY: np.asarray(joints, dtype=np.float32),
        contract.HAND_KEYPOINTS_KEY: np.asarray(hand_keypoints_base, dtype=np.float32).reshape(-1),
        contract.EMBODIMENT_KEY: np.asarray(embodiment, dtype=np.float32).reshape(1),
    }


def pair_frame(images: dict[str, np.ndarray], roi_box: np.ndarray) -> dict[str, np.ndarray]:
    """A distillation pair frame: its images by contract key and the (4,) RoInt box (pixels)."""
    return {**images, contract.ROI_BOX_KEY: np.asarray(roi_box, dtype=np.float32)}
