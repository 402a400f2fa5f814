"""``--robot.type=flexiv_rizon4``: Flexiv Rizon 4 + Robotiq 2F-85 + RealSense D415, real (flexivrdk) or
simulated.

Every field is a ``--robot.<name>`` flag (nested ones as ``--robot.limits.max_step_translation_m=0.02``).
``--robot.backend=sim`` alone gives the MuJoCo scene with its simulated D415 as camera ``front``. Units:
metres, radians (``home_joints_deg`` in degrees), seconds; poses in the robot base frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.cameras.realsense import RealSenseCameraConfig
from lerobot.robots.config import RobotConfig

from lerobot_lidea.dataset import contract
from lerobot_lidea.robot.cameras import SimD415CameraConfig

BACKENDS = ("real", "sim")
CONTROL_MODES = ("cartesian", "joint")
GRIPPER_TYPES = ("robotiq_modbus", "rdk")


@dataclass
class WorkspaceConfig:
    """TCP workspace box (base frame). The default covers the table in front of the arm, home included."""

    min_xyz: tuple[float, float, float] = (0.35, -0.40, 0.02)
    max_xyz: tuple[float, float, float] = (0.80, 0.30, 0.45)
    # Targets farther than this outside the box are refused (a unit/frame bug), closer ones are clamped.
    max_outside_m: float = 0.10
    # If the *measured* TCP is farther than this outside the box, motion is refused until it is jogged back.
    measured_tolerance_m: float = 0.02


@dataclass
class MotionLimitsConfig:
    """Per-command limits (enforced here) and the limits handed to the arm's motion generator."""

    max_step_translation_m: float = 0.03
    max_step_rotation_rad: float = 0.15
    max_step_width_m: float = 0.03
    max_step_joint_rad: float = 0.10
    # NRT Cartesian motion-force command limits (flexivrdk NrtCartesianCmd).
    max_linear_vel: float = 0.3
    max_angular_vel: float = 1.0
    max_linear_acc: float = 1.5
    max_angular_acc: float = 4.0
    # NRT joint position command limits (also used to go home).
    max_joint_vel: float = 0.6
    max_joint_acc: float = 1.5
    # Joint targets are clipped to the robot's limits shrunk by this margin.
    joint_limit_margin_rad: float = 0.05
    # Maximum contact wrench [fx, fy, fz, mx, my, mz] (N, Nm) of the Cartesian controller; RISE-2's values.
    max_contact_wrench: tuple[float, float, float, float, float, float] = (30.0, 30.0, 30.0, 10.0, 10.0, 10.0)


@dataclass
class WatchdogConfig:
    """Stop the arm on a missed command deadline; refuse to continue on stale state or camera frames."""

    # None: 0.5 s on the real arm, 5 s in simulation (software rendering makes each step slow there).
    command_deadline_s: float | None = None
    max_state_age_s: float = 0.2
    max_frame_age_s: float = 0.5


@dataclass
class GripperConfig:
    """The 2F-85: over Modbus RTU (USB-RS485) or as a device configured in Flexiv Elements (``type=rdk``)."""

    type: str = "robotiq_modbus"
    port: str = "/dev/ttyUSB0"
    baudrate: int = 115200
    slave_id: int = 9
    speed_mps: float = 0.1
    force_n: float = 60.0
    rdk_device_name: str = "Robotiq-2F-85"


@dataclass
class SimBackendConfig:
    """The MuJoCo tabletop behind ``backend=sim`` (tasks of :mod:`lerobot_lidea.sim.tasks`)."""

    task: str = "stack"
    seed: int = 0


def _default_sim_cameras() -> dict[str, CameraConfig]:
    return {contract.DEFAULT_CAMERA: SimD415CameraConfig(width=640, height=480, fps=contract.DEFAULT_FPS)}


@RobotConfig.register_subclass("flexiv_rizon4")
@dataclass(kw_only=True)
class FlexivRizon4Config(RobotConfig):
    """Rizon 4 arm with a Robotiq 2F-85 and a global RealSense D415 (see docs/flexiv.md)."""

    id: str | None = "rizon4"
    backend: str = "real"
    # Real arm: serial number as printed on the robot, e.g. "Rizon4-123456".
    robot_serial: str = ""
    joint_group: str | None = None
    network_interface_whitelist: list[str] = field(default_factory=list)
    # Flexiv Elements tool to activate (its TCP must be the 2F-85 TCP of the URDF, see docs/flexiv.md).
    rdk_tool_name: str | None = None
    control_mode: str = "cartesian"
    # Clear a *minor* fault on connect (critical faults are never cleared automatically).
    clear_faults_on_connect: bool = False
    enable_timeout_s: float = 30.0
    go_home_on_connect: bool = True
    home_joints_deg: tuple[float, float, float, float, float, float, float] = contract.HOME_JOINTS_DEG
    home_width_m: float = contract.GRIPPER_STROKE_M
    home_timeout_s: float = 30.0
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    limits: MotionLimitsConfig = field(default_factory=MotionLimitsConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    # Real: {front: {type: intelrealsense, serial_number_or_name: "...", width: 640, height: 480, fps: 30,
    # use_depth: true}}; sim: defaults to the simulated D415 as "front".
    cameras: dict[str, CameraConfig] = field(default_factory=dict)
    # Refuse to connect a real camera without a camera-to-base extrinsic (lidea-calibrate-camera writes it).
    require_camera_calibration: bool = True
    sim: SimBackendConfig = field(default_factory=SimBackendConfig)

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"--robot.backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.control_mode not in CONTROL_MODES:
            raise ValueError(
                f"--robot.control_mode must be one of {CONTROL_MODES}, got {self.control_mode!r}"
            )
        if self.gripper.type not in GRIPPER_TYPES:
            raise ValueError(
                f"--robot.gripper.type must be one of {GRIPPER_TYPES}, got {self.gripper.type!r}"
            )
        if not 0.0 <= self.home_width_m <= contract.GRIPPER_STROKE_M:
            raise ValueError(f"--robot.home_width_m must be in [0, {contract.GRIPPER_STROKE_M}]")
        if self.watchdog.command_deadline_s is None:
            self.watchdog.command_deadline_s = 0.5 if self.backend == "real" else 5.0
        if self.backend == "sim" and not self.cameras:
            self.cameras = _default_sim_cameras()
        for name, camera in self.cameras.items():
            if self.backend == "real" and isinstance(camera, SimD415CameraConfig):
                raise ValueError(f"camera {name!r}: type {camera.type} only exists with --robot.backend=sim")
            if self.backend == "sim" and not isinstance(camera, SimD415CameraConfig):
                raise ValueError(
                    f"camera {name!r}: --robot.backend=sim renders its cameras; use type lidea_sim_d415"
                )
            if self.backend == "real" and not isinstance(camera, RealSenseCameraConfig):
                raise ValueError(
                    f"camera {name!r}: the real backend needs RGB-D cameras of type intelrealsense"
                )
            if isinstance(camera, RealSenseCameraConfig) and not (camera.use_depth and camera.use_rgb):
                raise ValueError(
                    f"camera {name!r}: the data contract needs RGB and depth (use_rgb/use_depth: true)"
                )
        super().__post_init__()
