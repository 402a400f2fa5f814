"""``FlexivRizon4``: the LeRobot ``Robot`` for a Rizon 4 + Robotiq 2F-85 + D415, real or simulated.

Observations and actions use the raw feature names of :mod:`lerobot_lidea.robot.features` (absolute TCP
targets ``[x, y, z, r6, width]`` by default, joint targets with ``control_mode=joint``). Every action goes
through the :class:`~lerobot_lidea.robot.safety.ActionSafetyFilter` before reaching the backend; a refused
action holds the arm. Faults, e-stop, lost connections and stale data stop the arm and raise (ending
``lerobot-record`` / ``lerobot-rollout``, whose clean-up then calls :meth:`disconnect`); a missed command
deadline stops the arm until the next command. :meth:`disconnect` always stops the arm first.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from lerobot.cameras import Camera
from lerobot.robots import Robot
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_lidea.dataset.raw_arm_layout import TCP_NAMES, extrinsics_names, intrinsics_names
from lerobot_lidea.geometry.robot_model import robot_model
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector
from lerobot_lidea.robot.backends.base import (
    ArmBackend,
    ArmState,
    CartesianMotionLimits,
    GripperBackend,
    JointMotionLimits,
)
from lerobot_lidea.robot.calibration import (
    CameraCalibration,
    RobotCalibration,
    load_calibration,
    save_calibration,
)
from lerobot_lidea.robot.cameras import device_intrinsics, make_real_cameras
from lerobot_lidea.robot.config_flexiv_rizon4 import FlexivRizon4Config
from lerobot_lidea.robot.errors import StaleDataError, UnsafeActionError
from lerobot_lidea.robot.features import (
    JOINT_ACTION_NAMES,
    JOINT_POSITION_NAMES,
    TCP_ACTION_NAMES,
    raw_state_names,
)
from lerobot_lidea.robot.hand_eye import HandEyeConfig, run_hand_eye
from lerobot_lidea.robot.safety import ActionSafetyFilter, JointCommand, StepLimits, TcpCommand, WorkspaceBox
from lerobot_lidea.robot.watchdog import CommandWatchdog, require_fresh

logger = logging.getLogger(__name__)

T = TypeVar("T")


class FlexivRizon4(Robot):
    """Flexiv Rizon 4 with a Robotiq 2F-85 and RGB-D cameras (see :class:`FlexivRizon4Config`)."""

    config_class = FlexivRizon4Config
    name = "flexiv_rizon4"

    def __init__(self, config: FlexivRizon4Config) -> None:
        self.camera_calibration = RobotCalibration()
        super().__init__(config)
        self.config = config
        self.kinematics = robot_model()
        self.arm, self.gripper, self.cameras = self._make_backends(config)
        self._camera_K: dict[str, np.ndarray] = {}
        self._camera_T: dict[str, np.ndarray] = {}
        self._safety: ActionSafetyFilter | None = None
        self._watchdog = CommandWatchdog(config.watchdog.command_deadline_s, self._on_missed_deadline)
        self._cartesian_limits = CartesianMotionLimits(
            config.limits.max_linear_vel,
            config.limits.max_angular_vel,
            config.limits.max_linear_acc,
            config.limits.max_angular_acc,
        )
        self._joint_limits = JointMotionLimits(config.limits.max_joint_vel, config.limits.max_joint_acc)
        self._check_home_in_workspace()

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _make_backends(config: FlexivRizon4Config) -> tuple[ArmBackend, GripperBackend, dict[str, Camera]]:
        if config.backend == "sim":
            from lerobot_lidea.robot.backends.sim import SimScene

            scene = SimScene(config.sim.task, config.sim.seed, config.cameras)
            return scene.arm, scene.gripper, scene.cameras

        from lerobot_lidea.robot.backends.rdk_v2 import RdkV2Arm

        arm = RdkV2Arm(
            serial=config.robot_serial,
            joint_group=config.joint_group,
            network_interface_whitelist=config.network_interface_whitelist,
            clear_minor_faults=config.clear_faults_on_connect,
            enable_timeout_s=config.enable_timeout_s,
            tool_name=config.rdk_tool_name,
            max_contact_wrench=config.limits.max_contact_wrench,
        )
        g = config.gripper
        if g.type == "rdk":
            from lerobot_lidea.robot.gripper.rdk_gripper import RdkGripper

            gripper: GripperBackend = RdkGripper(
                lambda: arm.rdk_robot, g.rdk_device_name, g.speed_mps, g.force_n
            )
        else:
            from lerobot_lidea.robot.gripper.robotiq_modbus import Robotiq2F85Modbus

            gripper = Robotiq2F85Modbus(g.port, g.baudrate, g.slave_id, g.speed_mps, g.force_n)
        return arm, gripper, make_real_cameras(config.cameras)

    def _check_home_in_workspace(self) -> None:
        home_tcp = self.kinematics.tcp_position(np.deg2rad(self.config.home_joints_deg))
        if self.workspace_box.distance_outside(home_tcp) > 0:
            raise ValueError(
                f"the home pose (joints {self.config.home_joints_deg} deg) puts the TCP at "
                f"{np.round(home_tcp, 3)}, outside the workspace box "
                f"{self.workspace_box.min_xyz}..{self.workspace_box.max_xyz}"
            )

    @cached_property
    def workspace_box(self) -> WorkspaceBox:
        return WorkspaceBox(tuple(self.config.workspace.min_xyz), tuple(self.config.workspace.max_xyz))

    def _make_safety_filter(self, joint_lower: np.ndarray, joint_upper: np.ndarray) -> ActionSafetyFilter:
        limits, margin = self.config.limits, self.config.limits.joint_limit_margin_rad
        return ActionSafetyFilter(
            workspace=self.workspace_box,
            step=StepLimits(
                translation_m=limits.max_step_translation_m,
                rotation_rad=limits.max_step_rotation_rad,
                width_m=limits.max_step_width_m,
                joint_rad=limits.max_step_joint_rad,
            ),
            max_outside_workspace_m=self.config.workspace.max_outside_m,
            measured_tolerance_m=self.config.workspace.measured_tolerance_m,
            joint_lower=joint_lower + margin,
            joint_upper=joint_upper - margin,
            tcp_position_fn=self.kinematics.tcp_position,
        )

    # ------------------------------------------------------------------ features
    @property
    def observation_features(self) -> dict[str, type | tuple]:
        features: dict[str, type | tuple] = dict.fromkeys(raw_state_names(list(self.config.cameras)), float)
        for name, camera in self.config.cameras.items():
            features[name] = (camera.height, camera.width, 3)
            features[f"{name}_depth"] = (camera.height, camera.width, 1)
        return features

    @property
    def action_features(self) -> dict[str, type]:
        names = TCP_ACTION_NAMES if self.config.control_mode == "cartesian" else JOINT_ACTION_NAMES
        return dict.fromkeys(names, float)

    # ------------------------------------------------------------------ calibration file
    def _load_calibration(self, fpath: Path | None = None) -> None:
        self.camera_calibration = load_calibration(fpath or self.calibration_fpath)

    def _save_calibration(self, fpath: Path | None = None) -> None:
        save_calibration(fpath or self.calibration_fpath, self.camera_calibration)

    @property
    def is_calibrated(self) -> bool:
        if self.config.backend == "sim":
            return True
        return all(name in self.camera_calibration.cameras for name in self.config.cameras)

    def calibrate(self) -> None:
        """Eye-to-hand camera calibration with a ChArUco board on the gripper (``lidea-calibrate-camera``)."""
        for camera in self.config.cameras:
            run_hand_eye(self, camera, HandEyeConfig())

    def configure(self) -> None:
        """Nothing to write to the arm: limits travel with each command."""

    # ------------------------------------------------------------------ connection
    @property
    def is_connected(self) -> bool:
        return (
            self.arm.is_connected
            and self.gripper.is_connected
            and all(camera.is_connected for camera in self.cameras.values())
        )

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        """Connect arm, gripper and cameras, then go home.

        Never moves the arm to calibrate on its own (run ``lidea-calibrate-camera`` once). ``calibrate=False``
        (what ``lerobot-calibrate`` passes before calling :meth:`calibrate`) accepts uncalibrated cameras.
        """
        try:
            self.arm.connect()
            self.gripper.connect()
            for camera in self.cameras.values():
                camera.connect()
            self._resolve_camera_geometry(
                require_extrinsics=calibrate and self.config.require_camera_calibration
            )
            robot_lower, robot_upper = self.arm.joint_limits()
            self._safety = self._make_safety_filter(
                np.maximum(self.kinematics.joint_lower, robot_lower),
                np.minimum(self.kinematics.joint_upper, robot_upper),
            )
            if self.config.go_home_on_connect:
                self.arm.move_home(
                    np.deg2rad(self.config.home_joints_deg), self._joint_limits, self.config.home_timeout_s
                )
                self.gripper.move(self.config.home_width_m)
            self._watchdog.start()
        except BaseException:
            self._shutdown()
            raise
        logger.info(
            "%s connected (%s backend, %s control)", self, self.config.backend, self.config.control_mode
        )

    def _resolve_camera_geometry(self, require_extrinsics: bool) -> None:
        for name, camera in self.cameras.items():
            stored = self.camera_calibration.cameras.get(name)
            K = stored.K_matrix if stored is not None and stored.K is not None else device_intrinsics(camera)
            if K is None:
                raise ValueError(f"camera {name!r} reports no intrinsics and the calibration file has no K")
            extrinsics = getattr(camera, "extrinsics", None)
            if extrinsics is not None:
                T_base_cam = np.asarray(extrinsics(), dtype=np.float64)
            elif stored is not None:
                T_base_cam = stored.T_base_cam_matrix
            elif require_extrinsics:
                raise ValueError(
                    f"camera {name!r} has no camera-to-base extrinsic in {self.calibration_fpath}: run "
                    f"`lidea-calibrate-camera --robot.type=flexiv_rizon4 --robot.id={self.id} ...` "
                    "(docs/flexiv.md)"
                )
            else:
                logger.warning("camera %r is uncalibrated: its T_base_cam is NaN until calibrated", name)
                T_base_cam = np.full((4, 4), np.nan)
            self._camera_K[name], self._camera_T[name] = K, T_base_cam

    def camera_intrinsics(self, camera: str) -> np.ndarray:
        """The 3x3 intrinsics the observations of ``camera`` carry (after :meth:`connect`)."""
        return self._camera_K[camera].copy()

    def store_camera_calibration(self, camera: str, calibration: CameraCalibration) -> None:
        """Save ``calibration`` to the calibration file and use it in the observations from now on."""
        previous = self.camera_calibration.cameras.get(camera)
        if calibration.K is None and previous is not None:
            calibration.K = previous.K
        self.camera_calibration.cameras[camera] = calibration
        self._save_calibration()
        self._camera_T[camera] = calibration.T_base_cam_matrix
        if calibration.K is not None:
            self._camera_K[camera] = calibration.K_matrix

    # ------------------------------------------------------------------ safety plumbing
    def _guarded(self, operation: Callable[[], T]) -> T:
        """Run ``operation``; on any error (robot fault, stale data, an RDK exception) stop the arm before
        re-raising."""
        try:
            return operation()
        except Exception as e:
            logger.error("Stopping the arm: %s", e)
            self._stop_motion()
            raise

    def _stop_motion(self) -> None:
        self._watchdog.disarm()
        for device, what in ((self.arm, "arm"), (self.gripper, "gripper")):
            try:
                if device.is_connected:
                    device.stop()
            except Exception:
                logger.exception("Stopping the %s failed", what)

    def _on_missed_deadline(self, late_s: float) -> None:
        logger.warning(
            "No command for %.2f s (deadline %.2f s): stopping the arm until the next command",
            late_s,
            self.config.watchdog.command_deadline_s,
        )
        self.arm.stop()

    def _measure(self) -> tuple[ArmState, float]:
        self.arm.check_health()
        state = self.arm.read_state()
        require_fresh(state.age_s, self.config.watchdog.max_state_age_s, "robot state")
        return state, self.gripper.width()

    # ------------------------------------------------------------------ observation
    @check_if_not_connected
    def get_observation(self) -> dict[str, Any]:
        return self._guarded(self._observe)

    def _observe(self) -> dict[str, Any]:
        state, width = self._measure()
        observation: dict[str, Any] = dict(
            zip(TCP_NAMES, map(float, pose_to_tcp_vector(state.T_base_tcp, width)), strict=True)
        )
        observation.update(zip(JOINT_POSITION_NAMES, map(float, state.joint_positions), strict=True))
        for name in self.cameras:
            observation.update(
                zip(intrinsics_names(name), map(float, self._camera_K[name].ravel()), strict=True)
            )
            observation.update(
                zip(extrinsics_names(name), map(float, self._camera_T[name].ravel()), strict=True)
            )
        max_age_ms = int(self.config.watchdog.max_frame_age_s * 1e3)
        for name, camera in self.cameras.items():
            try:
                observation[name] = camera.read_latest(max_age_ms=max_age_ms)
                observation[f"{name}_depth"] = camera.read_latest_depth(max_age_ms=max_age_ms)
            except TimeoutError as e:
                raise StaleDataError(f"camera {name!r}: {e}") from e
        return observation

    # ------------------------------------------------------------------ action
    @check_if_not_connected
    def send_action(self, action: dict[str, Any]) -> dict[str, float]:
        return self._guarded(lambda: self._act(action))

    def _act(self, action: dict[str, Any]) -> dict[str, float]:
        state, width = self._measure()
        names = list(self.action_features)
        try:
            missing = [name for name in names if name not in action]
            if missing:
                raise UnsafeActionError(f"action lacks {missing}")
            values = np.array([float(action[name]) for name in names], dtype=np.float64)
            command = self._filter(values, state, width)
        except UnsafeActionError as e:
            logger.error("Refusing action: %s; holding the arm", e)
            return self._hold(state, width)
        self._send(command)
        since_last = self._watchdog.kick()
        if since_last is not None and since_last > self.config.watchdog.command_deadline_s:
            logger.warning("Missed the control deadline: %.2f s since the previous command", since_last)
        if command.clamped:
            logger.debug("Action clamped by the safety limits")
        return self._command_values(command)

    def _filter(self, values: np.ndarray, state: ArmState, width: float) -> TcpCommand | JointCommand:
        if self.config.control_mode == "cartesian":
            return self._safety.filter_tcp(values, state.T_base_tcp, width)
        return self._safety.filter_joints(values[:-1], values[-1], state.joint_positions, width)

    def _hold(self, state: ArmState, width: float) -> dict[str, float]:
        try:
            if self.config.control_mode == "cartesian":
                command = self._safety.hold_tcp(state.T_base_tcp, width)
                self.arm.send_tcp_target(command.T_base_tcp, self._cartesian_limits)
            else:
                command = self._safety.hold_joints(state.joint_positions, width)
                self.arm.send_joint_target(command.positions, self._joint_limits)
        except UnsafeActionError as e:
            logger.error("Cannot hold by command (%s): stopping the arm", e)
            self.arm.stop()
            return {}
        self._watchdog.kick()
        return self._command_values(command)

    def _send(self, command: TcpCommand | JointCommand) -> None:
        # Gripper first: the simulated arm applies the latched gripper target with its next arm command.
        self.gripper.move(command.width)
        if isinstance(command, TcpCommand):
            self.arm.send_tcp_target(command.T_base_tcp, self._cartesian_limits)
        else:
            self.arm.send_joint_target(command.positions, self._joint_limits)

    @staticmethod
    def _command_values(command: TcpCommand | JointCommand) -> dict[str, float]:
        if isinstance(command, TcpCommand):
            return dict(
                zip(
                    TCP_ACTION_NAMES,
                    map(float, pose_to_tcp_vector(command.T_base_tcp, command.width)),
                    strict=True,
                )
            )
        return dict(zip(JOINT_ACTION_NAMES, map(float, [*command.positions, command.width]), strict=True))

    # ------------------------------------------------------------------ disconnect
    @check_if_not_connected
    def disconnect(self) -> None:
        """Stop the arm, then release arm, gripper and cameras (each even if another one fails)."""
        self._shutdown()
        logger.info("%s disconnected (arm stopped)", self)

    def _shutdown(self) -> None:
        self._watchdog.stop()
        for name, device in (("arm", self.arm), ("gripper", self.gripper), *self.cameras.items()):
            try:
                if name == "arm" or device.is_connected:
                    device.disconnect()
            except Exception:
                logger.exception("Disconnecting %s failed", name)
