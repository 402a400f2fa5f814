"""The action safety filter: clamps, refusals and its invariants over random and adversarial actions."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry.robot_model import robot_model
from lerobot_lidea.geometry.rotations import matrix_to_rot6d
from lerobot_lidea.robot.errors import UnsafeActionError
from lerobot_lidea.robot.safety import ActionSafetyFilter, StepLimits, WorkspaceBox, rotation_angle

BOX = WorkspaceBox((0.35, -0.40, 0.02), (0.80, 0.30, 0.45))
STEP = StepLimits(translation_m=0.03, rotation_rad=0.15, width_m=0.03, joint_rad=0.1)
FK = robot_model()
HOME_Q = np.deg2rad([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0])
TCP_DOWN = np.diag([1.0, -1.0, -1.0])


def make_filter() -> ActionSafetyFilter:
    return ActionSafetyFilter(
        BOX,
        STEP,
        max_outside_workspace_m=0.1,
        measured_tolerance_m=0.02,
        joint_lower=FK.joint_lower + 0.05,
        joint_upper=FK.joint_upper - 0.05,
        tcp_position_fn=FK.tcp_position,
    )


def pose(position, R=TCP_DOWN) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, position
    return T


def action(position, R=TCP_DOWN, width=0.05) -> np.ndarray:
    return np.concatenate([position, matrix_to_rot6d(R), [width]])


def assert_tcp_invariants(command, measured: np.ndarray, measured_width: float) -> None:
    reference = BOX.clamp(measured[:3, 3])
    assert np.all(command.position >= BOX.low - 1e-9) and np.all(command.position <= BOX.high + 1e-9)
    assert np.linalg.norm(command.position - reference) <= STEP.translation_m + 1e-9
    R = command.rotation
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0
    assert rotation_angle(measured[:3, :3], R) <= STEP.rotation_rad + 1e-6
    assert 0.0 <= command.width <= 0.085
    assert abs(command.width - np.clip(measured_width, 0, 0.085)) <= STEP.width_m + 1e-12


def test_rotation_angle_is_accurate_down_to_small_angles():
    for angle in (1e-6, 0.15, 3.0):
        R = Rotation.from_rotvec(angle * np.array([0.6, -0.8, 0.0])).as_matrix()
        assert rotation_angle(TCP_DOWN, TCP_DOWN @ R) == pytest.approx(angle, rel=1e-9)


def test_target_within_limits_passes_unchanged():
    measured = pose([0.6, 0.0, 0.2])
    command = make_filter().filter_tcp(action([0.61, 0.005, 0.19], width=0.06), measured, 0.05)
    assert np.allclose(command.position, [0.61, 0.005, 0.19])
    assert np.allclose(command.rotation, TCP_DOWN) and command.width == pytest.approx(0.06)
    assert not command.clamped


def test_far_target_is_step_limited_towards_it():
    measured = pose([0.6, 0.0, 0.2])
    command = make_filter().filter_tcp(action([0.7, 0.0, 0.2]), measured, 0.05)
    assert np.allclose(command.position, [0.63, 0.0, 0.2]) and command.clamped


def test_target_slightly_outside_box_is_clamped_onto_it():
    measured = pose([0.79, 0.0, 0.03])
    command = make_filter().filter_tcp(action([0.85, 0.0, -0.02]), measured, 0.05)
    assert command.position[0] == pytest.approx(0.80) and command.position[2] == pytest.approx(0.02)


def test_rotation_is_limited_per_step_about_the_requested_axis():
    measured = pose([0.6, 0.0, 0.2])
    R_target = TCP_DOWN @ Rotation.from_rotvec([0.0, 0.0, 1.0]).as_matrix()
    command = make_filter().filter_tcp(action([0.6, 0.0, 0.2], R_target), measured, 0.05)
    relative = Rotation.from_matrix(TCP_DOWN.T @ command.rotation).as_rotvec()
    assert np.allclose(relative, [0.0, 0.0, STEP.rotation_rad], atol=1e-9)


@pytest.mark.parametrize(
    "bad, reason",
    [
        (action([np.nan, 0.0, 0.2]), "NaN"),
        (action([0.6, np.inf, 0.2]), "NaN or inf"),
        (action([600.0, 0.0, 200.0]), "outside the workspace"),  # millimetres instead of metres
        (action([0.6, 1e300, 0.2]), "absurdly large"),
        (action([0.6, 0.0, 0.2], width=85.0), "gripper width"),
        (np.concatenate([[0.6, 0.0, 0.2], np.zeros(6), [0.05]]), "degenerate rotation"),
        (np.concatenate([[0.6, 0.0, 0.2], [1, 0, 0, 2, 0, 0], [0.05]]), "parallel"),
        (np.zeros(9), "10 values"),
    ],
)
def test_unsafe_actions_are_refused_with_the_reason(bad, reason):
    with pytest.raises(UnsafeActionError, match=reason):
        make_filter().filter_tcp(bad, pose([0.6, 0.0, 0.2]), 0.05)


def test_motion_is_refused_while_the_measured_tcp_is_far_outside_the_box():
    with pytest.raises(UnsafeActionError, match="measured TCP"):
        make_filter().filter_tcp(action([0.6, 0.0, 0.2]), pose([1.0, 0.0, 0.2]), 0.05)
    with pytest.raises(UnsafeActionError, match="measured TCP"):
        make_filter().hold_tcp(pose([1.0, 0.0, 0.2]), 0.05)


def test_joint_targets_are_step_limited_clipped_and_kept_in_the_box():
    safety = make_filter()
    command = safety.filter_joints(HOME_Q + 0.5, 0.04, HOME_Q, 0.05)
    assert np.allclose(command.positions, HOME_Q + STEP.joint_rad)
    with pytest.raises(UnsafeActionError, match="beyond its limits"):
        safety.filter_joints(HOME_Q + np.array([0, 0, 0, 0, 0, 0, 4.0]), 0.04, HOME_Q, 0.05)
    # joint2 folded forward a lot: the TCP would leave the box below the table.
    low_q = HOME_Q + np.array([0.0, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(UnsafeActionError, match="outside the workspace box"):
        safety.filter_joints(low_q, 0.04, low_q - 0.05, 0.05)


finite = st.floats(min_value=-2.0, max_value=2.0, allow_nan=False)
adversarial = st.one_of(
    finite,
    st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324, 0.0, 1000.0]),
    st.floats(allow_nan=True, allow_infinity=True),
)


@st.composite
def measured_poses(draw):
    position = np.array(
        [draw(st.floats(lo - 0.02, hi + 0.02)) for lo, hi in zip(BOX.low, BOX.high, strict=True)]
    )
    rotvec = np.array([draw(st.floats(-np.pi, np.pi)) for _ in range(3)])
    return pose(position, Rotation.from_rotvec(rotvec).as_matrix()), draw(st.floats(-0.01, 0.1))


@settings(max_examples=300, deadline=None)
@given(measured_poses(), st.lists(adversarial, min_size=10, max_size=10))
def test_no_command_ever_violates_the_limits(measured, values):
    T_measured, width = measured
    safety = make_filter()
    try:
        command = safety.filter_tcp(np.array(values), T_measured, width)
    except UnsafeActionError:
        try:
            command = safety.hold_tcp(T_measured, width)
        except UnsafeActionError:  # the robot then stops the arm: no command at all
            assert BOX.distance_outside(T_measured[:3, 3]) > 0.02
            return
    assert_tcp_invariants(command, T_measured, width)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.lists(finite, min_size=10, max_size=10), min_size=5, max_size=25))
def test_a_stream_of_random_targets_moves_at_most_one_step_at_a_time(stream):
    """Feed each command back as the next measurement (a perfectly tracking arm)."""
    safety = make_filter()
    T, width = pose([0.6, 0.0, 0.2]), 0.05
    for values in stream:
        try:
            command = safety.filter_tcp(np.array(values), T, width)
        except UnsafeActionError:
            command = safety.hold_tcp(T, width)
        assert_tcp_invariants(command, T, width)
        T, width = command.T_base_tcp, command.width
