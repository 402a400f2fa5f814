"""Key names and feature specs of the LIDEA data contract (see ``docs/data-contract.md``).

Every dataset the project writes or reads (simulated and converted robot demos, human demos, distillation
pairs) is a LeRobotDataset v3 whose features come from :func:`demo_features` or :func:`pair_features`.
Human and robot demos share one feature set so that LeRobot's ``aggregate_datasets`` can merge them for mixed
training.

Conventions: SI units (metres, radians); all poses in the robot base frame; ``T_a_b`` maps b-coordinates to
a-coordinates; rotations as RISE-2's 6D representation (the first two rows of the rotation matrix).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import IntEnum

import numpy as np
import PIL.Image

DEFAULT_CAMERA = "front"
ROBOT_TYPE = "flexiv_rizon4"
DEFAULT_FPS = 10
STATE_DIM = 10  # [x, y, z, r6 (6), gripper width]
# The default arm (Flexiv Rizon 4) has 7 joints; a dataset names its own arm's joints (see demo_features).
NUM_JOINTS = 7
NUM_HAND_KEYPOINTS = 21
GRIPPER_STROKE_M = 0.085
# Rizon 4 home configuration (degrees): the flange is at (0.687, -0.113, 0.327) m pointing down.
HOME_JOINTS_DEG = (0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0)
HOME_JOINTS_RAD = np.deg2rad(HOME_JOINTS_DEG)
# Depth is stored as uint16 millimetres (LeRobot's depth convention), 0 = no measurement.
MM_PER_M = 1000.0
MAX_DEPTH_MM = int(np.iinfo(np.uint16).max)


def depth_m_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """Depth in metres -> whole millimetres (float), the values a stored depth frame holds."""
    return np.round(np.asarray(depth_m) * MM_PER_M)


def stored_depth(depth_mm: np.ndarray) -> np.ndarray:
    """Depth in millimetres -> the uint16 the dataset stores (rounded, clipped to [0, MAX_DEPTH_MM])."""
    return np.clip(np.round(np.asarray(depth_mm)), 0, MAX_DEPTH_MM).astype(np.uint16)


STATE_KEY = "observation.state"
ACTION_KEY = "action"
JOINTS_KEY = "observation.joints"
HAND_KEYPOINTS_KEY = "observation.hand.keypoints"
EMBODIMENT_KEY = "observation.embodiment"
ROI_BOX_KEY = "observation.roi_box"

PAIR_HUMAN_KEY = "observation.images.human"
PAIR_PSEUDO_ROBOT_KEY = "observation.images.pseudo_robot"
PAIR_ROBOT_KEY = "observation.images.robot"

STATE_NAMES = ["tcp.x", "tcp.y", "tcp.z", *(f"tcp.r6_{i}" for i in range(6)), "gripper.width"]
JOINT_NAMES = [f"joint{i}" for i in range(1, NUM_JOINTS + 1)]  # the default arm's (Rizon 4)
HAND_KEYPOINT_NAMES = [f"kp{i}.{axis}" for i in range(NUM_HAND_KEYPOINTS) for axis in "xyz"]


class HandKeypoint(IntEnum):
    """Index of a joint in the 21-keypoint hand layout (OpenPose / MANO order, used by every source)."""

    WRIST = 0
    THUMB_CMC, THUMB_MCP, THUMB_IP, THUMB_TIP = 1, 2, 3, 4
    INDEX_MCP, INDEX_PIP, INDEX_DIP, INDEX_TIP = 5, 6, 7, 8
    MIDDLE_MCP, MIDDLE_PIP, MIDDLE_DIP, MIDDLE_TIP = 9, 10, 11, 12
    RING_MCP, RING_PIP, RING_DIP, RING_TIP = 13, 14, 15, 16
    LITTLE_MCP, LITTLE_PIP, LITTLE_DIP, LITTLE_TIP = 17, 18, 19, 20


class Embodiment(IntEnum):
    """Value of ``observation.embodiment``: selects E_R or E_H in the policy."""

    ROBOT = 0
    HUMAN = 1


def rgb_key(camera: str = DEFAULT_CAMERA) -> str:
    return f"observation.images.{camera}"


def depth_key(camera: str = DEFAULT_CAMERA) -> str:
    """LeRobot's depth convention: ``observation.images.<cam>_depth`` with ``info.is_depth_map``."""
    return f"observation.images.{camera}_depth"


def hand_mask_key(camera: str = DEFAULT_CAMERA) -> str:
    return f"observation.images.{camera}_hand_mask"


def intrinsics_key(camera: str = DEFAULT_CAMERA) -> str:
    """Row-major flattened 3x3 pinhole intrinsics K (pixels) of the colour (= aligned depth) image."""
    return f"observation.camera.{camera}.K"


def extrinsics_key(camera: str = DEFAULT_CAMERA) -> str:
    """Row-major flattened 4x4 ``T_base_cam`` (camera coordinates -> robot base coordinates)."""
    return f"observation.camera.{camera}.T_base_cam"


def demo_features(
    height: int = 480,
    width: int = 640,
    camera: str = DEFAULT_CAMERA,
    use_videos: bool = False,
    joint_names: Sequence[str] = JOINT_NAMES,
) -> dict[str, dict]:
    """Features of a robot or human demo dataset (both embodiments carry every key).

    ``joint_names``: the arm's joints in its robot description's order (default: the Rizon 4's), the names
    and length of ``observation.joints``.
    """
    if not joint_names or len(set(joint_names)) != len(joint_names):
        raise ValueError(f"joint_names must be distinct names, one per arm joint, got {list(joint_names)}")
    visual = "video" if use_videos else "image"
    hwc = ["height", "width", "channels"]
    return {
        rgb_key(camera): {"dtype": visual, "shape": (height, width, 3), "names": hwc},
        depth_key(camera): {
            "dtype": visual,
            "shape": (height, width, 1),
            "names": hwc,
            "info": {"is_depth_map": True},
        },
        # Masks must be lossless: always stored as PNG images, never video.
        hand_mask_key(camera): {"dtype": "image", "shape": (height, width, 1), "names": hwc},
        intrinsics_key(camera): {"dtype": "float32", "shape": (9,), "names": [f"K{i}" for i in range(9)]},
        extrinsics_key(camera): {
            "dtype": "float32",
            "shape": (16,),
            "names": [f"T{i}" for i in range(16)],
        },
        STATE_KEY: {"dtype": "float32", "shape": (STATE_DIM,), "names": STATE_NAMES},
        ACTION_KEY: {"dtype": "float32", "shape": (STATE_DIM,), "names": STATE_NAMES},
        JOINTS_KEY: {"dtype": "float32", "shape": (len(joint_names),), "names": list(joint_names)},
        HAND_KEYPOINTS_KEY: {
            "dtype": "float32",
            "shape": (3 * NUM_HAND_KEYPOINTS,),
            "names": HAND_KEYPOINT_NAMES,
        },
        EMBODIMENT_KEY: {"dtype": "float32", "shape": (1,), "names": ["embodiment"]},
    }


def pair_features(
    stage: int, height: int = 288, width: int = 512, use_videos: bool = False, with_robot: bool = False
) -> dict[str, dict]:
    """Features of a paired distillation dataset: stage 1 {human, pseudo_robot}, stage 2 {pseudo_robot,
    robot}.

    One episode = one sequence of strictly paired frames; ``observation.roi_box`` is the Region-of-Interaction
    box ``[x_min, y_min, x_max, y_max]`` in pixels of the (shared) image frame. ``with_robot`` adds
    ``observation.images.robot`` to stage 1 (the pseudo-robot state as the real robot would look): triplets
    for checking the transitive alignment ``E_H(I_H) ~ E_R(I_R)``.
    """
    if stage not in (1, 2):
        raise ValueError(f"stage must be 1 or 2, got {stage!r}")
    if with_robot and stage != 1:
        raise ValueError("with_robot adds the robot image to stage-1 pairs; stage-2 pairs always have it")
    visual = "video" if use_videos else "image"
    hwc = ["height", "width", "channels"]
    keys = (PAIR_HUMAN_KEY, PAIR_PSEUDO_ROBOT_KEY) if stage == 1 else (PAIR_PSEUDO_ROBOT_KEY, PAIR_ROBOT_KEY)
    keys += (PAIR_ROBOT_KEY,) if with_robot else ()
    features = {k: {"dtype": visual, "shape": (height, width, 3), "names": hwc} for k in keys}
    features[ROI_BOX_KEY] = {"dtype": "float32", "shape": (4,), "names": ["x_min", "y_min", "x_max", "y_max"]}
    return features


# Written by the ``lidea_filter_and_fill`` processor step (not stored in datasets): the hybrid point cloud,
# robot base frame, padded to a fixed size: (B, N_max, 6) float32 [x, y, z (m), r, g, b in [0, 1]] and its
# (B, N_max) bool validity mask (valid points first). See docs/geometry.md.
POINTCLOUD_KEY = "observation.pointcloud"
POINTCLOUD_MASK_KEY = "observation.pointcloud_mask"


def hand_mask_frame_value(hand_mask: np.ndarray) -> PIL.Image.Image:
    """The value to pass to ``add_frame`` for the hand-mask key: an 8-bit greyscale PIL image, 255 = hand.

    LeRobot's image writer rejects single-channel uint8 arrays (1-channel arrays are uint16/float32 depth), so
    masks go in as PIL "L" images; they read back as float (1, H, W) in {0, 1}.
    """
    hand_mask = np.asarray(hand_mask)
    if hand_mask.ndim == 3 and hand_mask.shape[-1] == 1:
        hand_mask = hand_mask[..., 0]
    if hand_mask.ndim != 2:
        raise ValueError(f"hand_mask must be (H, W) or (H, W, 1), got shape {hand_mask.shape}")
    return PIL.Image.fromarray(np.where(hand_mask > 0, 255, 0).astype(np.uint8))  # 2-D uint8 -> mode "L"
