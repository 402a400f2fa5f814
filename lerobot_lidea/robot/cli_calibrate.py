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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lerobot.configs import parser
from lerobot.robots.config import RobotConfig
from lerobot.utils.constants import HF_LEROBOT_CALIBRATION, ROBOTS

from lerobot_lidea.geometry.validation import check_intrinsics
from lerobot_lidea.robot.calibration import (
    CameraCalibration,
    check_rigid_transform,
    load_calibration,
    now_iso,
    save_calibration,
    transform_from_xyz_quat,
)
from lerobot_lidea.robot.config_flexiv_rizon4 import FlexivRizon4Config
from lerobot_lidea.robot.hand_eye import HandEyeConfig, run_hand_eye
from lerobot_lidea.utils.cli import command

logger = logging.getLogger(__name__)

ROBOT_NAME = "flexiv_rizon4"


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
