"""``lidea-calibrate-camera``: write the camera-to-base extrinsic the Flexiv robot's observations carry.

Known extrinsic (e.g. from a CAD mount or another calibration tool)::

    lidea-calibrate-camera --robot.type=flexiv_rizon4 --robot.id=rizon4 --camera=front --method=manual \\
        --xyz='[1.22, -0.52, 0.74]' --quat_wxyz='[0.27, -0.65, 0.65, -0.27]'
    # or --T_base_cam='[16 row-major numbers]'; optionally --K='[9 numbers]' to override device intrinsics

Eye-to-hand calibration with a ChArUco board fixed to the gripper (the arm moves! keep the area clear)::

    lidea-calibrate-camera --robot.type=flexiv_rizon4 --robot.robot_serial=Rizon4-123456 \\
        --robot.cameras='{front: {type: intelrealsense, serial_number_or_name: "...", width: 640, height: 480,
        fps: 30, use_depth: true}}' --method=hand_eye --hand_eye.num_poses=15

The result goes to the robot's calibration file (``<calibration_dir>/<id>.json``, see
:mod:`lerobot_lidea.robot.calibration`).
"""

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from lerobot.configs import parser
from lerobot.robots.config import RobotConfig
from lerobot.utils.constants import HF_LEROBOT_CALIBRATION, ROBOTS

from lerobot_lidea.geometry.rotations import pose_to_tcp_vector, tcp_vector_to_pose
from lerobot_lidea.geometry.validation import check_intrinsics
from lerobot_lidea.robot.calibration import (
    CameraCalibration,
    CharucoBoardSpec,
    check_rigid_transform,
    estimate_board_pose,
    hand_eye_poses,
    load_calibration,
    now_iso,
    save_calibration,
    solve_eye_to_hand,
    transform_from_xyz_quat,
)
from lerobot_lidea.robot.config_flexiv_rizon4 import FlexivRizon4Config
from lerobot_lidea.robot.features import TCP_ACTION_NAMES, TCP_NAMES
from lerobot_lidea.robot.safety import rotation_angle
from lerobot_lidea.utils.cli import command
from lerobot_lidea.utils.flags import check_min, check_positive

logger = logging.getLogger(__name__)

ROBOT_NAME = "flexiv_rizon4"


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


@dataclass
class CalibrateCameraConfig:
    robot: RobotConfig
    camera: str = "front"
    method: str = "manual"
    # manual: either the 16 row-major numbers of T_base_cam, or xyz (m) + quat_wxyz
    T_base_cam: list[float] | None = None
    xyz: list[float] | None = None
    quat_wxyz: list[float] | None = None
    # Optional 9 row-major intrinsics overriding what the camera reports.
    K: list[float] | None = None
    hand_eye: HandEyeConfig = field(default_factory=HandEyeConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, FlexivRizon4Config):
            raise ValueError(f"--robot.type must be {ROBOT_NAME}")
        if self.method not in ("manual", "hand_eye"):
            raise ValueError(f"--method must be 'manual' or 'hand_eye', got {self.method!r}")
        for name, size in (("T_base_cam", 16), ("xyz", 3), ("quat_wxyz", 4), ("K", 9)):
            value = getattr(self, name)
            if value is not None and len(value) != size:
                raise ValueError(f"--{name} needs {size} numbers, got {len(value)}")
        if self.K is not None:
            try:
                check_intrinsics(np.asarray(self.K, dtype=float), "K")
            except ValueError as error:
                raise ValueError(f"--K (9 row-major numbers) is not valid intrinsics: {error}") from None


class CalibratableRobot(Protocol):
    """What the hand-eye routine needs (``FlexivRizon4`` provides it)."""

    def get_observation(self) -> dict: ...

    def send_action(self, action: dict) -> dict: ...

    def camera_intrinsics(self, camera: str) -> np.ndarray: ...

    def store_camera_calibration(self, camera: str, calibration: CameraCalibration) -> None: ...


def calibration_path(config: FlexivRizon4Config) -> Path:
    """The robot's calibration file, as LeRobot's ``Robot.__init__`` computes it."""
    directory = (
        Path(config.calibration_dir)
        if config.calibration_dir
        else HF_LEROBOT_CALIBRATION / ROBOTS / ROBOT_NAME
    )
    return directory / f"{config.id}.json"


def manual_calibration(config: CalibrateCameraConfig) -> CameraCalibration:
    if config.T_base_cam is not None:
        if config.xyz is not None or config.quat_wxyz is not None:
            raise ValueError("give either --T_base_cam or --xyz/--quat_wxyz, not both")
        T = np.asarray(config.T_base_cam, dtype=float)
        if T.shape != (16,):
            raise ValueError(f"--T_base_cam needs 16 row-major numbers, got {T.size}")
        T = T.reshape(4, 4)
    elif config.xyz is not None and config.quat_wxyz is not None:
        T = transform_from_xyz_quat(config.xyz, config.quat_wxyz)
    else:
        raise ValueError("--method=manual needs --T_base_cam or both --xyz and --quat_wxyz")
    check_rigid_transform(T, "T_base_cam")
    return CameraCalibration(list(map(float, T.ravel())), K=config.K, method="manual", created=now_iso())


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


# No `from __future__ import annotations` here: parser.wrap reads the real annotation type.
@parser.wrap()
def calibrate_camera(config: CalibrateCameraConfig) -> CameraCalibration:
    if config.method == "manual":
        path = calibration_path(config.robot)
        calibration = load_calibration(path)
        calibration.cameras[config.camera] = manual_calibration(config)
        save_calibration(path, calibration)
        logger.info("Wrote T_base_cam of %r to %s", config.camera, path)
        return calibration.cameras[config.camera]

    from lerobot_lidea.robot.flexiv_rizon4 import FlexivRizon4

    robot = FlexivRizon4(config.robot)
    robot.connect(calibrate=False)  # the camera may not be calibrated yet
    try:
        return run_hand_eye(robot, config.camera, config.hand_eye)
    finally:
        robot.disconnect()


@command("lidea-calibrate-camera", (RuntimeError, TimeoutError))
def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    calibrate_camera()
