"""Camera calibration of the Flexiv robot: the file format, known-extrinsic entry and eye-to-hand calibration.

The result lives in LeRobot's robot calibration file ``<calibration_dir>/<id>.json`` (default
``$HF_LEROBOT_CALIBRATION/robots/flexiv_rizon4/rizon4.json``)::

    {"cameras": {"front": {"T_base_cam": [16 floats, row-major], "K": null or [9 floats],
                            "method": "hand_eye" | "manual", "residual_m": 0.002, "created": "..."}}}

Other top-level keys of the file (LeRobot's own calibration, notes) are kept when a calibration is saved.
``T_base_cam`` maps camera (OpenCV: x right, y down, z forward) coordinates to robot base coordinates. ``K``
overrides the intrinsics the camera reports (leave ``null`` for a RealSense, whose factory intrinsics are read
from the device); both follow the camera model of ``geometry/camera.py`` (OpenCV's: pixel centres at integer
coordinates), as does the board detection below (``cv2.solvePnP``). Every observation of the robot carries
both (``<cam>.K*`` / ``<cam>.T_base_cam*``).

Eye-to-hand calibration: a ChArUco board is fixed to the gripper, the arm visits ``N`` poses, and at each one
the board pose in the camera ``T_cam_board`` is estimated from the image. With the unknown but constant board
pose in the TCP frame, ``T_base_tcp_i · T_tcp_board = T_base_cam · T_cam_board_i`` for all ``i``; OpenCV's
``calibrateHandEye`` solves it when given the *inverse* TCP poses (the eye-to-hand form of the AX = XB
problem).
"""

from __future__ import annotations

import datetime
import json
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry.rotations import quat_wxyz_to_matrix
from lerobot_lidea.geometry.validation import check_intrinsics

CALIBRATION_METHODS = ("manual", "hand_eye")


@dataclass
class CameraCalibration:
    """Extrinsics (and optionally intrinsics) of one camera."""

    T_base_cam: list[float]
    K: list[float] | None = None
    method: str = "manual"
    residual_m: float | None = None
    created: str = ""

    def __post_init__(self) -> None:
        T = np.asarray(self.T_base_cam, dtype=float)
        if T.shape != (16,):
            raise ValueError(f"T_base_cam must have 16 values (row-major 4x4), got {T.shape}")
        check_rigid_transform(T.reshape(4, 4), "T_base_cam")
        if self.K is not None:
            if np.shape(self.K) != (9,):
                raise ValueError(f"K must have 9 values (row-major 3x3) or be null, got {np.shape(self.K)}")
            check_intrinsics(np.asarray(self.K, dtype=float), "K")  # fx, fy > 0, finite, last row 0 0 1
        if self.method not in CALIBRATION_METHODS:
            raise ValueError(f"method must be one of {CALIBRATION_METHODS}, got {self.method!r}")

    @property
    def T_base_cam_matrix(self) -> np.ndarray:
        return np.asarray(self.T_base_cam, dtype=np.float64).reshape(4, 4)

    @property
    def K_matrix(self) -> np.ndarray | None:
        return None if self.K is None else check_intrinsics(self.K, "K")


@dataclass
class RobotCalibration:
    """Content of the robot's calibration file: the cameras, and the file's other top-level keys."""

    cameras: dict[str, CameraCalibration] = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


def check_rigid_transform(T: np.ndarray, name: str, tolerance: float = 1e-4) -> None:
    """Raise ValueError unless ``T`` is a 4x4 rigid transform (orthonormal rotation, det +1, last row 0 0 0
    1)."""
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"{name} must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=tolerance) or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: the rotation block is not a proper rotation (R^T R != I or det < 0)")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tolerance):
        raise ValueError(f"{name}: the last row must be [0, 0, 0, 1], got {T[3].tolist()}")


def transform_from_xyz_quat(xyz: list[float], quat_wxyz: list[float]) -> np.ndarray:
    """4x4 from a translation (m) and a scalar-first quaternion."""
    if len(xyz) != 3 or len(quat_wxyz) != 4:
        raise ValueError(
            f"expected xyz (3 values) and quat_wxyz (4 values), got {len(xyz)} and {len(quat_wxyz)}"
        )
    if np.linalg.norm(quat_wxyz) < 1e-6:
        raise ValueError("quat_wxyz must not be zero")
    T = np.eye(4)
    T[:3, :3] = quat_wxyz_to_matrix(np.asarray(quat_wxyz, dtype=float))
    T[:3, 3] = xyz
    return T


def load_calibration(path: Path) -> RobotCalibration:
    """Read a calibration file; a missing file is an empty calibration."""
    if not path.is_file():
        return RobotCalibration()
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("cameras", {}), dict):
            raise ValueError('expected a JSON object {"cameras": {<name>: {...}}, ...}')
        cameras = {}
        for name, entry in data.get("cameras", {}).items():
            try:
                cameras[name] = CameraCalibration(**entry)
            except (TypeError, ValueError) as e:
                raise ValueError(f"cameras.{name}: {e}") from e
    except (json.JSONDecodeError, UnicodeDecodeError, TypeError, ValueError) as e:
        raise ValueError(f"invalid robot calibration file {path}: {e}") from e
    return RobotCalibration(cameras=cameras, extra={k: v for k, v in data.items() if k != "cameras"})


def _other_keys_on_disk(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return {k: v for k, v in data.items() if k != "cameras"} if isinstance(data, dict) else {}


def save_calibration(path: Path, calibration: RobotCalibration) -> None:
    """Write atomically (temporary file + rename), so an interrupted write never leaves a truncated file.

    The file's other top-level keys (those on disk, updated by ``calibration.extra``) are kept."""
    path.parent.mkdir(parents=True, exist_ok=True)
    content = {**_other_keys_on_disk(path), **calibration.extra}
    content["cameras"] = {k: asdict(v) for k, v in calibration.cameras.items()}
    payload = json.dumps(content, indent=2)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(payload + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def now_iso() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


# ---------------------------------------------------------------------------------------------- ChArUco board
@dataclass(frozen=True)
class CharucoBoardSpec:
    """A printed ChArUco board (OpenCV): squares x squares, square and marker side lengths in metres."""

    squares_x: int = 5
    squares_y: int = 4
    square_m: float = 0.03
    marker_m: float = 0.022
    dictionary: str = "DICT_5X5_100"

    def board(self) -> cv2.aruco.CharucoBoard:
        dictionary_id = getattr(cv2.aruco, self.dictionary, None)
        if dictionary_id is None:
            raise ValueError(f"unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_5X5_100)")
        dictionary = cv2.aruco.getPredefinedDictionary(dictionary_id)
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary
        )


def estimate_board_pose(
    rgb: np.ndarray, K: np.ndarray, board: cv2.aruco.CharucoBoard, min_corners: int = 6
) -> np.ndarray | None:
    """``T_cam_board`` (4x4) of a ChArUco board in an RGB image, or None if too few corners were found."""
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(gray)
    if ids is None or len(ids) < min_corners:
        return None
    object_points, image_points = board.matchImagePoints(corners, ids)
    ok, rvec, tvec = cv2.solvePnP(object_points, image_points, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return T


# ---------------------------------------------------------------------------------------------- eye-to-hand
def solve_eye_to_hand(
    T_base_tcp: list[np.ndarray], T_cam_board: list[np.ndarray]
) -> tuple[np.ndarray, float]:
    """``T_base_cam`` from paired TCP poses and board detections; returns it and the RMS residual (metres).

    The residual is the spread of the implied board position in the TCP frame over all poses (it is constant
    for a perfect calibration).
    """
    if len(T_base_tcp) != len(T_cam_board) or len(T_base_tcp) < 3:
        raise ValueError(
            f"need >= 3 paired poses, got {len(T_base_tcp)} TCP poses and {len(T_cam_board)} detections"
        )
    T_tcp_base = [np.linalg.inv(T) for T in T_base_tcp]
    R_base2cam, t_base2cam = cv2.calibrateHandEye(
        [T[:3, :3] for T in T_tcp_base],
        [T[:3, 3] for T in T_tcp_base],
        [T[:3, :3] for T in T_cam_board],
        [T[:3, 3] for T in T_cam_board],
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    T_base_cam = np.eye(4)
    T_base_cam[:3, :3] = Rotation.from_matrix(R_base2cam).as_matrix()  # re-orthonormalise
    T_base_cam[:3, 3] = t_base2cam.ravel()
    board_in_tcp = np.array(
        [(Tt @ T_base_cam @ Tc)[:3, 3] for Tt, Tc in zip(T_tcp_base, T_cam_board, strict=True)]
    )
    residual = float(np.sqrt(np.mean(np.sum((board_in_tcp - board_in_tcp.mean(axis=0)) ** 2, axis=1))))
    return T_base_cam, residual


def hand_eye_poses(
    T_center: np.ndarray, count: int, rng: np.random.Generator, translation_m: float, rotation_rad: float
) -> list[np.ndarray]:
    """``count`` TCP poses around ``T_center``: uniform offsets within ``translation_m`` per axis and
    rotations of up to ``rotation_rad`` about random axes (enough rotation diversity for AX = XB)."""
    poses = []
    for _ in range(count):
        T = T_center.copy()
        T[:3, 3] += rng.uniform(-translation_m, translation_m, size=3)
        axis = rng.normal(size=3)
        angle = rng.uniform(0.5, 1.0) * rotation_rad
        T[:3, :3] = T_center[:3, :3] @ Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
        poses.append(T)
    return poses
