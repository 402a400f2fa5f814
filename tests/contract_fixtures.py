"""Tiny, valid LIDEA demo datasets for tests across the project (LeRobotDataset.create, PNG images).

``make_demo_dataset(root)`` writes two episodes on a 64x48 camera: episode 0 is a robot demo (joints, TCP from
proprioception, empty hand mask, zero keypoints), episode 1 a human demo (zero joints, a synthetic hand whose
fitted virtual gripper is the state, a hand mask blob). The scene is a tilted table plane seen from above.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector

FIXTURE_HEIGHT, FIXTURE_WIDTH = 48, 64
FIXTURE_TASK = "put the cup on the plate"
HOME_JOINTS_RAD = np.deg2rad([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])


def fixture_intrinsics(height: int = FIXTURE_HEIGHT, width: int = FIXTURE_WIDTH) -> np.ndarray:
    focal = 0.9 * width
    return np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]])


def fixture_extrinsics() -> np.ndarray:
    """T_base_cam of a camera 0.9 m above the table looking down (camera z = -base z)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", 180, degrees=True).as_matrix()
    T[:3, 3] = [0.55, 0.0, 0.9]
    return T


def synthetic_hand_keypoints(T_base_tcp: np.ndarray, width: float) -> np.ndarray:
    """(21, 3) hand keypoints whose index/thumb tips sit on the virtual gripper's pad centres."""
    local = np.array([[0.0, 0.0, -0.16]] * contract.NUM_HAND_KEYPOINTS)
    fingers = np.linspace(-0.03, 0.03, 5)
    for finger, y in enumerate(fingers):
        for joint in range(4):
            local[1 + 4 * finger + joint] = [0.01 * finger - 0.02, y, -0.08 + 0.02 * joint]
    local[8] = [0.0, width / 2 + 0.004, 0.0]
    local[4] = [0.0, -width / 2 - 0.004, 0.0]
    local[5], local[9] = [0.0, 0.015, -0.08], [0.0, -0.015, -0.08]
    return local @ T_base_tcp[:3, :3].T + T_base_tcp[:3, 3]


def _tcp_pose(frame: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xz", [180.0, 10.0 * frame], degrees=True).as_matrix()  # pointing down
    T[:3, 3] = [0.5 + 0.02 * frame, -0.05, 0.25]
    return T


def _depth_mm(height: int, width: int) -> np.ndarray:
    """uint16 millimetres of a slightly tilted table, with a hole."""
    rows = np.arange(height, dtype=np.float64)[:, None]
    depth = np.broadcast_to(880.0 + 0.5 * rows, (height, width)).astype(np.uint16).copy()
    depth[0, 0] = 0
    return depth[..., None]


def demo_frame(embodiment: contract.Embodiment, frame: int, height: int, width: int) -> dict:
    """One frame dict for ``LeRobotDataset.add_frame`` with every contract key."""
    rng = np.random.default_rng(frame + 100 * int(embodiment))
    T_base_tcp = _tcp_pose(frame)
    gripper_width = 0.06 - 0.01 * frame
    mask = np.zeros((height, width, 1), dtype=np.uint8)
    joints = np.zeros(contract.NUM_JOINTS)
    keypoints = np.zeros((contract.NUM_HAND_KEYPOINTS, 3))
    if embodiment is contract.Embodiment.ROBOT:
        joints = HOME_JOINTS_RAD + 0.05 * frame
    else:
        keypoints = synthetic_hand_keypoints(T_base_tcp, gripper_width)
        T_base_tcp, gripper_width = fit_gripper_to_hand(keypoints)
        mask[height // 3 : height // 2, width // 3 : width // 2] = 255
    state = pose_to_tcp_vector(T_base_tcp, gripper_width)
    camera = contract.DEFAULT_CAMERA
    return {
        contract.rgb_key(camera): rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
        contract.depth_key(camera): _depth_mm(height, width),
        contract.hand_mask_key(camera): contract.hand_mask_frame_value(mask),
        contract.intrinsics_key(camera): fixture_intrinsics(height, width).reshape(-1).astype(np.float32),
        contract.extrinsics_key(camera): fixture_extrinsics().reshape(-1).astype(np.float32),
        contract.STATE_KEY: state.astype(np.float32),
        contract.ACTION_KEY: state.astype(np.float32),
        contract.JOINTS_KEY: joints.astype(np.float32),
        contract.HAND_KEYPOINTS_KEY: keypoints.reshape(-1).astype(np.float32),
        contract.EMBODIMENT_KEY: np.array([float(embodiment)], dtype=np.float32),
        "task": FIXTURE_TASK,
    }


def make_demo_dataset(
    root: str | Path,
    repo_id: str = "local/lidea_fixture",
    frames_per_episode: int = 3,
    height: int = FIXTURE_HEIGHT,
    width: int = FIXTURE_WIDTH,
) -> LeRobotDataset:
    """Write (and finalise) a valid two-episode demo dataset: robot episode 0, human episode 1."""
    dataset = LeRobotDataset.create(
        repo_id,
        fps=contract.DEFAULT_FPS,
        features=contract.demo_features(height, width, use_videos=False),
        root=root,
        robot_type=contract.ROBOT_TYPE,
        use_videos=False,
    )
    for embodiment in (contract.Embodiment.ROBOT, contract.Embodiment.HUMAN):
        for frame in range(frames_per_episode):
            dataset.add_frame(demo_frame(embodiment, frame, height, width))
        dataset.save_episode()
    dataset.finalize()
    return dataset
