"""The real backend on a fake ``flexivrdk``: RDK commands, safety clamps, faults, watchdog, disconnect."""

import logging
import sys
import time

import fake_flexivrdk
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lerobot.cameras.realsense import RealSenseCameraConfig
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry.rotations import matrix_to_rot6d
from lerobot_lidea.robot import flexiv_rizon4 as flexiv_module
from lerobot_lidea.robot.backends.rdk_v2 import pose7_to_matrix
from lerobot_lidea.robot.calibration import CameraCalibration, RobotCalibration, save_calibration
from lerobot_lidea.robot.config_flexiv_rizon4 import (
    FlexivRizon4Config,
    GripperConfig,
    MotionLimitsConfig,
    WatchdogConfig,
)
from lerobot_lidea.robot.errors import ArmConnectionLostError, ArmFaultError, StaleDataError
from lerobot_lidea.robot.features import JOINT_ACTION_NAMES, TCP_ACTION_NAMES
from lerobot_lidea.robot.flexiv_rizon4 import FlexivRizon4
from lerobot_lidea.robot.safety import rotation_angle

SERIAL = "Rizon4-123456"


@pytest.fixture
def rdk(monkeypatch):
    monkeypatch.setitem(sys.modules, "flexivrdk", fake_flexivrdk.install())
    return fake_flexivrdk


def make_robot(tmp_path, **overrides) -> FlexivRizon4:
    settings_ = {
        "robot_serial": SERIAL,
        "gripper": GripperConfig(type="rdk"),
        "calibration_dir": tmp_path,
        "watchdog": WatchdogConfig(command_deadline_s=5.0),
        **overrides,
    }
    return FlexivRizon4(FlexivRizon4Config(**settings_))


def tcp_action(obs: dict, dx=0.0, dy=0.0, dz=0.0, width=None) -> dict:
    action = {name: obs[name] for name in TCP_ACTION_NAMES}
    action["tcp.x.pos"] += dx
    action["tcp.y.pos"] += dy
    action["tcp.z.pos"] += dz
    if width is not None:
        action["gripper.width.pos"] = width
    return action


def last_cartesian_pose() -> np.ndarray:
    return pose7_to_matrix(fake_flexivrdk.server.commands("SendCartesianMotionForce")[-1][2].pose_d)


def test_connect_enables_the_arm_and_goes_home_with_joint_commands(rdk, tmp_path):
    robot = make_robot(tmp_path)
    robot.connect()
    server = rdk.server
    names = [call[0] for call in server.calls]
    assert names[:2] == ["Robot", "Enable"]
    assert ("SwitchMode", rdk.Mode.NRT_JOINT_POSITION) in server.calls
    ((_, group, home_cmd),) = server.commands("SendJointPosition")
    assert group == rdk.JointGroup.ARM_1
    assert np.allclose(home_cmd.q_d, np.deg2rad([0, -40, 0, 90, 0, 40, 0]))
    assert home_cmd.dq_max == [0.6] * 7 and home_cmd.ddq_max == [1.5] * 7
    assert ("Gripper.Enable", "Robotiq-2F-85") in server.calls
    assert server.commands("Gripper.Move")[-1][1] == pytest.approx(0.085)
    robot.disconnect()


def test_tcp_action_becomes_one_nrt_cartesian_command_with_the_configured_limits(rdk, tmp_path):
    robot = make_robot(tmp_path)
    robot.connect()
    obs = robot.get_observation()
    sent = robot.send_action(tcp_action(obs, dz=-0.01, width=0.05))
    robot.send_action(tcp_action(robot.get_observation(), dz=-0.01, width=0.05))
    commands = rdk.server.commands("SendCartesianMotionForce")
    assert len(commands) == 2
    _, group, first = commands[0]
    assert group == rdk.JointGroup.ARM_1
    assert np.allclose(first.pose_d[:3], [obs["tcp.x.pos"], obs["tcp.y.pos"], obs["tcp.z.pos"] - 0.01])
    assert np.allclose(np.abs(first.pose_d[3:]), [0.0, 1.0, 0.0, 0.0], atol=1e-9)  # TCP down: (0, 1, 0, 0)
    limits = (first.max_linear_vel, first.max_angular_vel, first.max_linear_acc, first.max_angular_acc)
    assert limits == (0.3, 1.0, 1.5, 4.0)
    assert first.wrench_d == [0.0] * 6 and first.twist_d == [0.0] * 6
    # The mode switch is cached: one SwitchMode for both commands, then the contact wrench is set.
    assert rdk.server.calls.count(("SwitchMode", rdk.Mode.NRT_CARTESIAN_MOTION_FORCE)) == 1
    assert rdk.server.commands("SetMaxContactWrench")[0][2] == [30.0, 30.0, 30.0, 10.0, 10.0, 10.0]
    # The width moves at most 0.03 m per command: 0.085 -> 0.055 -> 0.05.
    assert [call[1:] for call in rdk.server.commands("Gripper.Move")[-2:]] == [
        pytest.approx((0.055, 0.1, 60.0)),
        pytest.approx((0.05, 0.1, 60.0)),
    ]
    assert sent["tcp.z.pos"] == pytest.approx(obs["tcp.z.pos"] - 0.01)
    robot.disconnect()


def test_far_targets_are_clamped_before_they_reach_the_rdk(rdk, tmp_path):
    robot = make_robot(tmp_path)
    robot.connect()
    obs = robot.get_observation()
    R = np.diag([1.0, -1.0, -1.0]) @ Rotation.from_rotvec([0.0, 0.0, 1.2]).as_matrix()
    action = tcp_action(obs, dx=-0.25, dz=-0.25)  # 7 cm below the table: clamped onto the box
    for name, value in zip(TCP_ACTION_NAMES[3:9], matrix_to_rot6d(R), strict=True):
        action[name] = value
    robot.send_action(action)
    T = last_cartesian_pose()
    start = np.array([obs["tcp.x.pos"], obs["tcp.y.pos"], obs["tcp.z.pos"]])
    assert np.linalg.norm(T[:3, 3] - start) == pytest.approx(0.03)
    assert rotation_angle(np.diag([1.0, -1.0, -1.0]), T[:3, :3]) == pytest.approx(0.15)
    robot.disconnect()


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 42.0])
def test_unsafe_actions_are_refused_the_arm_holds_and_a_log_line_says_why(rdk, tmp_path, caplog, bad):
    robot = make_robot(tmp_path)
    robot.connect()
    obs = robot.get_observation()
    action = tcp_action(obs)
    action["tcp.y.pos"] = bad
    with caplog.at_level(logging.ERROR):
        sent = robot.send_action(action)
    assert "Refusing action" in caplog.text
    T = last_cartesian_pose()
    assert np.allclose(T[:3, 3], [obs["tcp.x.pos"], obs["tcp.y.pos"], obs["tcp.z.pos"]])
    assert all(np.isfinite(v) for v in sent.values())
    assert not rdk.server.commands("Gripper.Move")[1:]  # the gripper keeps its last command
    robot.disconnect()


def test_joint_mode_sends_step_limited_nrt_joint_position_commands(rdk, tmp_path):
    robot = make_robot(tmp_path, control_mode="joint")
    assert list(robot.action_features) == JOINT_ACTION_NAMES
    robot.connect()
    obs = robot.get_observation()
    action = {name: obs[name] for name in JOINT_ACTION_NAMES}
    action["joint7.pos"] += 1.0
    robot.send_action(action)
    _, _, command = rdk.server.commands("SendJointPosition")[-1]
    assert command.q_d[6] == pytest.approx(obs["joint7.pos"] + 0.10)
    assert np.allclose(command.q_d[:6], [obs[f"joint{i}.pos"] for i in range(1, 7)])
    robot.disconnect()


def test_a_minor_fault_is_cleared_on_connect_only_when_asked(rdk, tmp_path):
    rdk.server.inject_fault("minor", "Joint 3 exceeded its torque limit")
    robot = make_robot(tmp_path)
    with pytest.raises(ArmFaultError, match="Joint 3 exceeded its torque limit.*clear_faults_on_connect"):
        robot.connect()
    assert not rdk.server.commands("ClearFault") and not robot.is_connected

    robot = make_robot(tmp_path, clear_faults_on_connect=True)
    robot.connect()
    assert rdk.server.commands("ClearFault") and robot.is_connected
    robot.disconnect()


def test_critical_faults_and_estop_are_never_cleared_on_connect(rdk, tmp_path):
    rdk.server.inject_fault("critical", "Encoder failure on joint 2")
    with pytest.raises(ArmFaultError, match="critical fault.*Encoder failure on joint 2"):
        make_robot(tmp_path, clear_faults_on_connect=True).connect()
    assert not rdk.server.commands("ClearFault")
    rdk.server.fault = None
    rdk.server.estop_pressed = True
    with pytest.raises(ArmFaultError, match="emergency stop"):
        make_robot(tmp_path).connect()


def test_unreachable_robot_reports_the_setup_to_check(rdk, tmp_path):
    rdk.server.unreachable = True
    with pytest.raises(ArmConnectionLostError, match="Remote.*RDK version matches the robot software"):
        make_robot(tmp_path).connect()


@pytest.mark.parametrize(
    "inject, error, message",
    [
        (lambda s: s.inject_fault("minor", "Collision detected"), ArmFaultError, "Collision detected"),
        (lambda s: setattr(s, "estop_pressed", True), ArmFaultError, "emergency stop"),
        (lambda s: setattr(s, "disconnected", True), ArmConnectionLostError, "lost the connection"),
    ],
)
def test_faults_during_operation_stop_the_arm_and_raise_the_rdk_message(
    rdk, tmp_path, inject, error, message
):
    robot = make_robot(tmp_path)
    robot.connect()
    obs = robot.get_observation()
    inject(rdk.server)
    stops_before = len(rdk.server.commands("Stop"))
    with pytest.raises(error, match=message):
        robot.send_action(tcp_action(obs, dz=-0.01))
    assert len(rdk.server.commands("Stop")) == stops_before + 1
    assert not rdk.server.commands("SendCartesianMotionForce")
    with pytest.raises(error):
        robot.get_observation()
    robot.disconnect()


def test_stale_robot_state_stops_the_arm(rdk, tmp_path):
    robot = make_robot(tmp_path, watchdog=WatchdogConfig(command_deadline_s=5.0, max_state_age_s=0.05))
    robot.connect()
    robot.get_observation()
    rdk.server.frozen_state = True
    robot.get_observation()  # the first frozen read only starts the clock
    time.sleep(0.1)
    with pytest.raises(StaleDataError, match="robot state is stale"):
        robot.get_observation()
    assert rdk.server.calls[-2:] == [("Stop",), ("Gripper.Stop",)]
    robot.disconnect()


def test_a_missed_command_deadline_stops_the_arm_until_the_next_command(rdk, tmp_path):
    robot = make_robot(tmp_path, watchdog=WatchdogConfig(command_deadline_s=0.1))
    robot.connect()
    obs = robot.get_observation()
    robot.send_action(tcp_action(obs, dz=-0.01))
    time.sleep(0.4)
    assert rdk.server.calls[-1] == ("Stop",)
    assert rdk.server.calls.count(("Stop",)) == 1  # fires once per silence
    robot.send_action(tcp_action(robot.get_observation(), dz=-0.01))
    assert rdk.server.calls.count(("SwitchMode", rdk.Mode.NRT_CARTESIAN_MOTION_FORCE)) == 2
    robot.disconnect()


def test_disconnect_always_stops_the_arm_even_after_a_fault(rdk, tmp_path):
    robot = make_robot(tmp_path)
    robot.connect()
    rdk.server.inject_fault("minor", "Collision detected")
    robot.disconnect()
    assert rdk.server.calls[-2:] == [("Stop",), ("Gripper.Stop",)]
    assert not robot.is_connected


class FakeRGBDCamera:
    """A RealSense stand-in: fixed frames, device intrinsics, and a switch to make frames stale."""

    def __init__(self, config):
        self.config, self.is_connected, self.stale = config, False, False

    def connect(self, warmup=True):
        self.is_connected = True

    def _check(self, max_age_ms):
        if self.stale:
            raise TimeoutError(f"latest frame is too old (max allowed: {max_age_ms} ms)")

    def read_latest(self, max_age_ms=500):
        self._check(max_age_ms)
        return np.full((self.config.height, self.config.width, 3), 127, dtype=np.uint8)

    def read_latest_depth(self, max_age_ms=500):
        self._check(max_age_ms)
        return np.full((self.config.height, self.config.width, 1), 800, dtype=np.uint16)

    def intrinsics(self):
        return np.array([[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]])

    def disconnect(self):
        self.is_connected = False


@pytest.fixture
def camera_config(monkeypatch):
    monkeypatch.setattr(
        flexiv_module, "make_real_cameras", lambda configs: {k: FakeRGBDCamera(c) for k, c in configs.items()}
    )
    return {
        "front": RealSenseCameraConfig(
            serial_number_or_name="123", width=64, height=48, fps=30, use_depth=True
        )
    }


def test_observations_carry_joints_rgbd_and_the_stored_calibration(rdk, tmp_path, camera_config):
    T_base_cam = np.eye(4)
    T_base_cam[:3, 3] = [1.2, -0.5, 0.7]
    save_calibration(
        tmp_path / "rizon4.json", RobotCalibration({"front": CameraCalibration(list(T_base_cam.ravel()))})
    )
    robot = make_robot(tmp_path, cameras=camera_config)
    robot.connect()
    obs = robot.get_observation()
    assert list(obs) == list(robot.observation_features)
    assert obs["front"].shape == (48, 64, 3) and obs["front_depth"].shape == (48, 64, 1)
    assert [obs[f"front.T_base_cam{i}.pos"] for i in range(16)] == list(T_base_cam.ravel())
    assert obs["front.K0.pos"] == 60.0 and obs["front.K2.pos"] == 31.5
    assert np.allclose([obs[f"joint{i}.pos"] for i in range(1, 8)], fake_flexivrdk.HOME_Q)
    robot.disconnect()


def test_a_camera_without_extrinsics_refuses_to_connect(rdk, tmp_path, camera_config):
    with pytest.raises(ValueError, match="lidea-calibrate-camera"):
        make_robot(tmp_path, cameras=camera_config).connect()
    assert rdk.server.calls[-1] == ("Gripper.Stop",)  # everything was released again


def test_stale_camera_frames_stop_the_arm(rdk, tmp_path, camera_config):
    save_calibration(
        tmp_path / "rizon4.json", RobotCalibration({"front": CameraCalibration(list(np.eye(4).ravel()))})
    )
    robot = make_robot(tmp_path, cameras=camera_config)
    robot.connect()
    robot.cameras["front"].stale = True
    with pytest.raises(StaleDataError, match="camera 'front'"):
        robot.get_observation()
    assert ("Stop",) in rdk.server.calls
    robot.disconnect()


action_values = st.one_of(
    st.floats(-1.5, 1.5),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e9, 0.0]),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stream=st.lists(st.lists(action_values, min_size=10, max_size=10), min_size=1, max_size=15))
def test_no_command_outside_the_limits_ever_reaches_the_rdk(rdk, tmp_path, stream):
    limits = MotionLimitsConfig()
    robot = make_robot(tmp_path)
    robot.connect()
    box_low, box_high = np.array(robot.config.workspace.min_xyz), np.array(robot.config.workspace.max_xyz)
    for values in stream:
        before = pose7_to_matrix(rdk.server.tcp_pose)
        width_before = rdk.server.gripper_width
        count = len(rdk.server.commands("SendCartesianMotionForce"))
        robot.send_action(dict(zip(TCP_ACTION_NAMES, values, strict=True)))
        commands = rdk.server.commands("SendCartesianMotionForce")
        assert len(commands) == count + 1  # a command (possibly the hold) for every action
        T = pose7_to_matrix(commands[-1][2].pose_d)
        assert np.all(T[:3, 3] >= box_low - 1e-9) and np.all(T[:3, 3] <= box_high + 1e-9)
        assert (
            np.linalg.norm(T[:3, 3] - np.clip(before[:3, 3], box_low, box_high))
            <= limits.max_step_translation_m + 1e-9
        )
        assert rotation_angle(before[:3, :3], T[:3, :3]) <= limits.max_step_rotation_rad + 1e-6
        width = rdk.server.gripper_width
        assert 0.0 <= width <= 0.085 and abs(width - width_before) <= limits.max_step_width_m + 1e-12
    robot.disconnect()
