"""Camera calibration: the file, known-extrinsic entry through the CLI, and eye-to-hand on rendered boards."""

import json
import sys

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.raw_arm_layout import TCP_NAMES
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector, tcp_vector_to_pose
from lerobot_lidea.robot import cli_calibrate
from lerobot_lidea.robot.calibration import (
    CameraCalibration,
    CharucoBoardSpec,
    RobotCalibration,
    estimate_board_pose,
    load_calibration,
    save_calibration,
    solve_eye_to_hand,
)
from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.hand_eye import HandEyeConfig, run_hand_eye
from lerobot_lidea.sim.camera import D415Config, d415_camera

CAMERA = d415_camera(D415Config())  # the simulated D415's pose and intrinsics: a realistic set-up
BOARD = CharucoBoardSpec(squares_x=5, squares_y=4, square_m=0.06, marker_m=0.045)


def look_at_board(distance: float) -> np.ndarray:
    """T_cam_board: the board square to the camera, ``distance`` ahead, centred."""
    T = np.eye(4)
    T[:3, 3] = [-BOARD.squares_x * BOARD.square_m / 2, -BOARD.squares_y * BOARD.square_m / 2, distance]
    return T


def render_board(T_cam_board: np.ndarray, K: np.ndarray, width: int, height: int) -> np.ndarray:
    """RGB image of the board seen from the camera (pinhole, no distortion), grey background."""
    margin, px_per_square = 20, 100
    board_image = BOARD.board().generateImage(
        (BOARD.squares_x * px_per_square + 2 * margin, BOARD.squares_y * px_per_square + 2 * margin),
        marginSize=margin,
    )
    metres_per_px = BOARD.square_m / px_per_square
    board_px_to_metres = np.array(
        [[metres_per_px, 0, -margin * metres_per_px], [0, metres_per_px, -margin * metres_per_px], [0, 0, 1]]
    )
    H = K @ T_cam_board[:3, [0, 1, 3]] @ board_px_to_metres
    gray = cv2.warpPerspective(board_image, H, (width, height), flags=cv2.INTER_AREA, borderValue=128)
    return np.repeat(gray[..., None], 3, axis=2)


class BoardOnGripperRobot:
    """A perfectly tracking arm holding the board; the camera renders it. Implements CalibratableRobot."""

    def __init__(self):
        T_base_board = CAMERA.T_base_cam @ look_at_board(0.75)
        self.T_base_tcp = np.eye(4)
        self.T_base_tcp[:3, :3] = np.diag([1.0, -1.0, -1.0])
        self.T_base_tcp[:3, 3] = T_base_board[:3, 3] + [0.0, 0.0, 0.05]
        self.T_tcp_board = np.linalg.inv(self.T_base_tcp) @ T_base_board
        self.stored: dict[str, CameraCalibration] = {}

    def get_observation(self) -> dict:
        obs = dict(zip(TCP_NAMES, map(float, pose_to_tcp_vector(self.T_base_tcp, 0.085)), strict=True))
        T_cam_board = np.linalg.inv(CAMERA.T_base_cam) @ self.T_base_tcp @ self.T_tcp_board
        obs["front"] = render_board(T_cam_board, CAMERA.K, CAMERA.width, CAMERA.height)
        return obs

    def send_action(self, action: dict) -> dict:
        self.T_base_tcp = tcp_vector_to_pose(np.array([action[name] for name in TCP_ACTION_NAMES]))[0]
        return action

    def camera_intrinsics(self, camera: str) -> np.ndarray:
        return CAMERA.K

    def store_camera_calibration(self, camera: str, calibration: CameraCalibration) -> None:
        self.stored[camera] = calibration


def test_board_pose_is_recovered_from_a_rendered_image():
    T_cam_board = look_at_board(0.7)
    T_cam_board[:3, :3] = Rotation.from_euler("xyz", [15, -10, 5], degrees=True).as_matrix()
    image = render_board(T_cam_board, CAMERA.K, CAMERA.width, CAMERA.height)
    estimate = estimate_board_pose(image, CAMERA.K, BOARD.board())
    assert estimate is not None
    assert np.linalg.norm(estimate[:3, 3] - T_cam_board[:3, 3]) < 0.005
    assert estimate_board_pose(np.full_like(image, 128), CAMERA.K, BOARD.board()) is None


def test_eye_to_hand_recovers_the_camera_pose_from_noisy_pairs():
    rng = np.random.default_rng(0)
    T_tcp_board = np.eye(4)
    T_tcp_board[:3, 3] = [0.02, -0.01, 0.08]
    tcp_poses, board_poses = [], []
    for _ in range(12):
        T_base_tcp = np.eye(4)
        T_base_tcp[:3, :3] = Rotation.from_rotvec(rng.normal(size=3) * 0.4).as_matrix()
        T_base_tcp[:3, 3] = [0.6, 0.0, 0.2] + rng.uniform(-0.08, 0.08, 3)
        T_cam_board = np.linalg.inv(CAMERA.T_base_cam) @ T_base_tcp @ T_tcp_board
        T_cam_board[:3, 3] += rng.normal(scale=0.0005, size=3)
        tcp_poses.append(T_base_tcp)
        board_poses.append(T_cam_board)
    T_base_cam, residual = solve_eye_to_hand(tcp_poses, board_poses)
    assert np.linalg.norm(T_base_cam[:3, 3] - CAMERA.T_base_cam[:3, 3]) < 0.005
    assert residual < 0.002
    with pytest.raises(ValueError, match=">= 3 paired poses"):
        solve_eye_to_hand(tcp_poses[:2], board_poses[:2])


def test_hand_eye_routine_moves_detects_solves_and_stores():
    robot = BoardOnGripperRobot()
    start = robot.T_base_tcp.copy()
    config = HandEyeConfig(num_poses=10, settle_s=0.0, control_fps=1000, min_detections=6, board=BOARD)
    calibration = run_hand_eye(robot, "front", config)
    T = calibration.T_base_cam_matrix
    assert np.linalg.norm(T[:3, 3] - CAMERA.T_base_cam[:3, 3]) < 0.01
    assert np.degrees(Rotation.from_matrix(T[:3, :3].T @ CAMERA.T_base_cam[:3, :3]).magnitude()) < 1.0
    assert calibration.method == "hand_eye" and calibration.residual_m < 0.005
    assert robot.stored["front"] is calibration
    assert np.allclose(robot.T_base_tcp, start)  # back where it started


def test_manual_extrinsic_through_the_cli_lands_in_the_robot_calibration_file(tmp_path, monkeypatch):
    quat_wxyz = Rotation.from_euler("xyz", [-120, 0, 60], degrees=True).as_quat(scalar_first=True)
    argv = [
        "lidea-calibrate-camera",
        "--robot.type=flexiv_rizon4",
        f"--robot.calibration_dir={tmp_path}",
        "--robot.id=lab_arm",
        "--method=manual",
        "--xyz=[1.2, -0.5, 0.7]",
        f"--quat_wxyz=[{', '.join(map(str, quat_wxyz))}]",
        "--K=[600, 0, 320, 0, 600, 240, 0, 0, 1]",
    ]
    monkeypatch.setattr(sys, "argv", argv)
    cli_calibrate.main()
    stored = json.loads((tmp_path / "lab_arm.json").read_text())["cameras"]["front"]
    T = np.array(stored["T_base_cam"]).reshape(4, 4)
    assert np.allclose(T[:3, 3], [1.2, -0.5, 0.7])
    assert np.allclose(T[:3, :3], Rotation.from_quat(quat_wxyz, scalar_first=True).as_matrix())
    assert stored["K"][0] == 600 and stored["method"] == "manual"


def test_calibration_file_rejects_non_rigid_transforms(tmp_path):
    with pytest.raises(ValueError, match="not a proper rotation"):
        CameraCalibration(list((2 * np.eye(4)).ravel()))
    path = tmp_path / "rizon4.json"
    save_calibration(path, RobotCalibration({"front": CameraCalibration(list(np.eye(4).ravel()))}))
    assert load_calibration(path).cameras["front"].T_base_cam_matrix.tolist() == np.eye(4).tolist()
    path.write_text('{"cameras": {"front": {"T_base_cam": [1, 2, 3]}}}')
    with pytest.raises(ValueError, match="invalid robot calibration file"):
        load_calibration(path)


def test_a_wrong_board_size_is_caught_by_the_residual():
    config = HandEyeConfig(
        num_poses=10, settle_s=0.0, control_fps=1000, min_detections=6
    )  # 3 cm default board
    with pytest.raises(RuntimeError, match="board size is wrong"):
        run_hand_eye(BoardOnGripperRobot(), "front", config)
