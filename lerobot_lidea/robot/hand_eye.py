"""Eye-to-hand camera calibration with a ChArUco board on the gripper: the library routine behind
``lidea-calibrate-camera --method=hand_eye`` and :meth:`FlexivRizon4.calibrate`."""

import logging
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from lerobot_lidea.dataset.raw_arm_layout import TCP_NAMES
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector, tcp_vector_to_pose
from lerobot_lidea.robot.calibration import (
    CameraCalibration,
    CharucoBoardSpec,
    estimate_board_pose,
    hand_eye_poses,
    now_iso,
    solve_eye_to_hand,
)
from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.safety import rotation_angle
from lerobot_lidea.utils.flags import check_min, check_positive

logger = logging.getLogger(__name__)


@dataclass
class HandEyeConfig:
    """Poses visited around the current TCP pose, and the board on the gripper."""

    num_poses: int = 15
    translation_m: float = 0.08
    rotation_deg: float = 25.0
    settle_s: float = 1.0
    reach_timeout_s: float = 15.0
    control_fps: int = 10
    min_detections: int = 8
    max_residual_m: float = 0.005
    seed: int = 0
    board: CharucoBoardSpec = field(default_factory=CharucoBoardSpec)

    def __post_init__(self) -> None:
        check_min(self.num_poses, "--hand_eye.num_poses", 3)
        check_min(self.min_detections, "--hand_eye.min_detections", 3)
        if self.min_detections > self.num_poses:
            raise ValueError(
                f"--hand_eye.min_detections ({self.min_detections}) must be <= --hand_eye.num_poses "
                f"({self.num_poses})"
            )
        check_min(self.control_fps, "--hand_eye.control_fps", 1)
        check_min(self.seed, "--hand_eye.seed", 0)
        check_min(self.settle_s, "--hand_eye.settle_s", 0, integer=False)
        for name in ("translation_m", "rotation_deg", "reach_timeout_s", "max_residual_m"):
            check_positive(getattr(self, name), f"--hand_eye.{name}")


class CalibratableRobot(Protocol):
    """What the hand-eye routine needs (``FlexivRizon4`` provides it)."""

    def get_observation(self) -> dict: ...

    def send_action(self, action: dict) -> dict: ...

    def camera_intrinsics(self, camera: str) -> np.ndarray: ...

    def store_camera_calibration(self, camera: str, calibration: CameraCalibration) -> None: ...


def _tcp_pose(observation: dict) -> np.ndarray:
    return tcp_vector_to_pose(np.array([observation[name] for name in TCP_NAMES]))[0]


def _move_to(
    robot: CalibratableRobot, T_target: np.ndarray, width: float, config: HandEyeConfig
) -> np.ndarray:
    """Step the (safety-filtered) robot towards ``T_target``; return the reached TCP pose."""
    action = dict(zip(TCP_ACTION_NAMES, map(float, pose_to_tcp_vector(T_target, width)), strict=True))
    deadline = time.monotonic() + config.reach_timeout_s
    while True:
        T = _tcp_pose(robot.get_observation())
        if (
            np.linalg.norm(T[:3, 3] - T_target[:3, 3]) < 1e-3
            and rotation_angle(T[:3, :3], T_target[:3, :3]) < 0.01
        ):
            return T
        if time.monotonic() > deadline:
            raise TimeoutError(f"did not reach the calibration pose within {config.reach_timeout_s} s")
        robot.send_action(action)
        time.sleep(1.0 / config.control_fps)


def run_hand_eye(robot: CalibratableRobot, camera: str, config: HandEyeConfig) -> CameraCalibration:
    """Visit poses around the current TCP, detect the board at each, solve and store ``T_base_cam``."""
    observation = robot.get_observation()
    T_center, width = _tcp_pose(observation), float(observation[TCP_NAMES[-1]])
    K, board = robot.camera_intrinsics(camera), config.board.board()
    rng = np.random.default_rng(config.seed)
    tcp_poses, board_poses = [], []
    for index, T_goal in enumerate(
        hand_eye_poses(T_center, config.num_poses, rng, config.translation_m, np.deg2rad(config.rotation_deg))
    ):
        T_reached = _move_to(robot, T_goal, width, config)
        time.sleep(config.settle_s)
        T_cam_board = estimate_board_pose(robot.get_observation()[camera], K, board)
        logger.info(
            "pose %d/%d: board %s",
            index + 1,
            config.num_poses,
            "found" if T_cam_board is not None else "missed",
        )
        if T_cam_board is not None:
            tcp_poses.append(T_reached)
            board_poses.append(T_cam_board)
    _move_to(robot, T_center, width, config)
    if len(tcp_poses) < config.min_detections:
        raise RuntimeError(
            f"the board was detected at {len(tcp_poses)} of {config.num_poses} poses (need "
            f"{config.min_detections}): check that it is in view, flat, lit and matches --hand_eye.board"
        )
    T_base_cam, residual = solve_eye_to_hand(tcp_poses, board_poses)
    if residual > config.max_residual_m:
        raise RuntimeError(
            f"hand-eye residual {residual * 1e3:.1f} mm exceeds {config.max_residual_m * 1e3:.1f} mm: the "
            "board moved on the gripper, the board size is wrong, or the intrinsics are off"
        )
    calibration = CameraCalibration(
        list(map(float, T_base_cam.ravel())), method="hand_eye", residual_m=residual, created=now_iso()
    )
    robot.store_camera_calibration(camera, calibration)
    logger.info("T_base_cam of %r from %d poses, residual %.2f mm", camera, len(tcp_poses), residual * 1e3)
    return calibration
