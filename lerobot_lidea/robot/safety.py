"""Action safety filter: every command is validated and clamped here before it reaches an arm backend.

Pure functions of (target, measured state, limits), so they are easy to property-test. The invariants, for a
measured TCP position ``p_m``, rotation ``R_m`` and gripper width ``w_m``, and ``r = clamp_box(p_m)``:

* the commanded position lies in the workspace box and ``||p_cmd - r|| <= max_step_translation_m``;
* the commanded rotation is a proper rotation within ``max_step_rotation_rad`` of ``R_m``;
* the commanded width lies in ``[0, stroke]`` and within ``max_step_width_m`` of ``clip(w_m)``;
* joint commands lie in the (margin-shrunk) joint limits, within ``max_step_joint_rad`` of the clipped
  measured joints per joint, and their forward kinematics put the TCP in the workspace box.

Actions that are not finite, far out of range (a unit or frame mistake, not a small overshoot) or whose
rotation is degenerate raise :class:`UnsafeActionError`; the caller then holds the arm with :meth:`hold_tcp` /
:meth:`hold_joints`, which satisfy the same invariants.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, STATE_DIM
from lerobot_lidea.geometry.rotations import rot6d_to_matrix
from lerobot_lidea.robot.errors import UnsafeActionError

# Tolerance of range checks on values that are then clamped (a policy may overshoot the stroke slightly).
_WIDTH_REFUSE_MARGIN_M = 0.01
_MIN_ROT6D_ROW_NORM = 1e-3
_MIN_ROT6D_SIN_ANGLE = 1e-3
_MAX_ABS_VALUE = 1e3  # no position (m), angle (rad), rot6d entry or gripper width is ever this large


@dataclass(frozen=True)
class WorkspaceBox:
    """Axis-aligned box in the robot base frame (metres) that the TCP may never be commanded out of."""

    min_xyz: tuple[float, float, float]
    max_xyz: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.min_xyz, dtype=float), np.asarray(self.max_xyz, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)):
            raise ValueError(
                f"workspace min_xyz/max_xyz must be 3 finite numbers, got {self.min_xyz}, {self.max_xyz}"
            )
        if np.any(lo >= hi):
            raise ValueError(
                f"workspace min_xyz {self.min_xyz} must be below max_xyz {self.max_xyz} on every axis"
            )

    @property
    def low(self) -> np.ndarray:
        return np.asarray(self.min_xyz, dtype=float)

    @property
    def high(self) -> np.ndarray:
        return np.asarray(self.max_xyz, dtype=float)

    def clamp(self, position: np.ndarray) -> np.ndarray:
        return np.clip(position, self.low, self.high)

    def distance_outside(self, position: np.ndarray) -> float:
        """Euclidean distance from ``position`` to the box (0 inside)."""
        return float(np.linalg.norm(position - self.clamp(position)))


@dataclass(frozen=True)
class StepLimits:
    """Largest change one command may make relative to the measured state (per control step)."""

    translation_m: float
    rotation_rad: float
    width_m: float
    joint_rad: float

    def __post_init__(self) -> None:
        for name in ("translation_m", "rotation_rad", "width_m", "joint_rad"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"step limit {name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class TcpCommand:
    """A validated TCP target in the base frame and a gripper width (metres)."""

    position: np.ndarray
    rotation: np.ndarray
    width: float
    clamped: bool

    @property
    def T_base_tcp(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T


@dataclass(frozen=True)
class JointCommand:
    """Validated joint positions (rad) and a gripper width (metres)."""

    positions: np.ndarray
    width: float
    clamped: bool


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle (rad) between two rotation matrices."""
    return float(Rotation.from_matrix(R_a.T @ R_b).magnitude())


def _as_finite_vector(values: np.ndarray | list[float], size: int, what: str) -> np.ndarray:
    vector = np.asarray(values, dtype=np.float64)
    if vector.shape != (size,):
        raise UnsafeActionError(f"{what} must have {size} values, got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise UnsafeActionError(f"{what} contains NaN or inf: {vector.tolist()}")
    if np.any(np.abs(vector) > _MAX_ABS_VALUE):
        raise UnsafeActionError(
            f"{what} has absurdly large values (|v| > {_MAX_ABS_VALUE:g}): {vector.tolist()}"
        )
    return vector


def _checked_rotation(rot6d: np.ndarray) -> np.ndarray:
    a1, a2 = rot6d[:3], rot6d[3:]
    n1, n2 = np.linalg.norm(a1), np.linalg.norm(a2)
    if n1 < _MIN_ROT6D_ROW_NORM or n2 < _MIN_ROT6D_ROW_NORM:
        raise UnsafeActionError(f"degenerate rotation: rot6d rows have norms {n1:.2e}, {n2:.2e}")
    if np.linalg.norm(np.cross(a1, a2)) < _MIN_ROT6D_SIN_ANGLE * n1 * n2:
        raise UnsafeActionError("degenerate rotation: the two rot6d rows are parallel")
    return rot6d_to_matrix(rot6d)


class ActionSafetyFilter:
    """Clamp TCP/joint targets to the workspace box, joint limits and per-step limits; refuse unsafe ones.

    Args:
        workspace: TCP workspace box (base frame).
        step: per-command limits relative to the measured state.
        max_outside_workspace_m: targets farther than this outside the box are refused rather than clamped.
        measured_tolerance_m: if the *measured* TCP is farther than this outside the box, motion is refused.
        joint_lower / joint_upper: joint limits (rad) commands are clipped to, one per arm joint.
        max_joint_overshoot_rad: joint targets beyond the limits by more than this are refused.
        tcp_position_fn: forward kinematics ``q -> TCP position`` used to keep joint commands in the box.
    """

    def __init__(
        self,
        workspace: WorkspaceBox,
        step: StepLimits,
        max_outside_workspace_m: float,
        measured_tolerance_m: float,
        joint_lower: np.ndarray | None = None,
        joint_upper: np.ndarray | None = None,
        max_joint_overshoot_rad: float = 0.2,
        tcp_position_fn: Callable[[np.ndarray], np.ndarray] | None = None,
        stroke_m: float = GRIPPER_STROKE_M,
    ) -> None:
        self.workspace = workspace
        self.step = step
        self.max_outside_workspace_m = max_outside_workspace_m
        self.measured_tolerance_m = measured_tolerance_m
        self.joint_lower = None if joint_lower is None else np.asarray(joint_lower, dtype=float)
        self.joint_upper = None if joint_upper is None else np.asarray(joint_upper, dtype=float)
        self.max_joint_overshoot_rad = max_joint_overshoot_rad
        self.tcp_position_fn = tcp_position_fn
        self.stroke_m = stroke_m

    # ------------------------------------------------------------------ gripper width
    def _filter_width(self, target_width: float, measured_width: float) -> tuple[float, bool]:
        if not -_WIDTH_REFUSE_MARGIN_M <= target_width <= self.stroke_m + _WIDTH_REFUSE_MARGIN_M:
            raise UnsafeActionError(
                f"gripper width {target_width:.4f} m is outside [0, {self.stroke_m}] m (more than "
                f"{_WIDTH_REFUSE_MARGIN_M} m off: a unit mistake?)"
            )
        target = float(np.clip(target_width, 0.0, self.stroke_m))
        reference = float(np.clip(measured_width, 0.0, self.stroke_m))
        delta = float(np.clip(target - reference, -self.step.width_m, self.step.width_m))
        command = float(np.clip(reference + delta, 0.0, self.stroke_m))
        return command, abs(command - target_width) > 1e-9

    # ------------------------------------------------------------------ TCP
    def _reference_position(self, measured_position: np.ndarray) -> np.ndarray:
        outside = self.workspace.distance_outside(measured_position)
        if outside > self.measured_tolerance_m:
            raise UnsafeActionError(
                f"the measured TCP {np.round(measured_position, 3).tolist()} is {outside:.3f} m outside the "
                f"workspace box {self.workspace.min_xyz}..{self.workspace.max_xyz}; jog it back first"
            )
        return self.workspace.clamp(measured_position)

    def filter_tcp(
        self, target: np.ndarray | list[float], measured_T_base_tcp: np.ndarray, measured_width: float
    ) -> TcpCommand:
        """Validate and clamp a 10-D ``[x, y, z, r6, width]`` target against the measured TCP pose."""
        vector = _as_finite_vector(target, STATE_DIM, "TCP action")
        position, rot6d, width = vector[:3], vector[3:9], float(vector[9])
        outside = self.workspace.distance_outside(position)
        if outside > self.max_outside_workspace_m:
            raise UnsafeActionError(
                f"TCP target {np.round(position, 3).tolist()} is {outside:.3f} m outside the workspace box "
                f"{self.workspace.min_xyz}..{self.workspace.max_xyz} (refused beyond "
                f"{self.max_outside_workspace_m} m)"
            )
        R_target = _checked_rotation(rot6d)
        reference = self._reference_position(measured_T_base_tcp[:3, 3])

        boxed = self.workspace.clamp(position)
        delta = boxed - reference
        distance = float(np.linalg.norm(delta))
        if distance > self.step.translation_m:
            delta *= self.step.translation_m / distance
        position_cmd = self.workspace.clamp(reference + delta)

        R_measured = measured_T_base_tcp[:3, :3]
        rotvec = Rotation.from_matrix(R_measured.T @ R_target).as_rotvec()
        angle = float(np.linalg.norm(rotvec))
        rotation_clamped = angle > self.step.rotation_rad
        if rotation_clamped:
            rotvec *= self.step.rotation_rad / angle
        rotation_cmd = R_measured @ Rotation.from_rotvec(rotvec).as_matrix()

        width_cmd, width_clamped = self._filter_width(width, measured_width)
        clamped = bool(np.linalg.norm(position_cmd - position) > 1e-9 or rotation_clamped or width_clamped)
        return TcpCommand(position=position_cmd, rotation=rotation_cmd, width=width_cmd, clamped=clamped)

    def hold_tcp(self, measured_T_base_tcp: np.ndarray, measured_width: float) -> TcpCommand:
        """The command that keeps the arm where it is (its position projected into the box).

        Raises :class:`UnsafeActionError` if the measured TCP is too far outside the box to hold by
        projection;
        the caller must then stop the arm instead.
        """
        return TcpCommand(
            position=self._reference_position(measured_T_base_tcp[:3, 3]),
            rotation=Rotation.from_matrix(measured_T_base_tcp[:3, :3]).as_matrix(),
            width=float(np.clip(measured_width, 0.0, self.stroke_m)),
            clamped=False,
        )

    # ------------------------------------------------------------------ joints
    def _require_joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        if self.joint_lower is None or self.joint_upper is None or self.tcp_position_fn is None:
            raise UnsafeActionError(
                "joint actions need joint limits and forward kinematics in the safety filter"
            )
        return self.joint_lower, self.joint_upper

    def filter_joints(
        self,
        target_q: np.ndarray | list[float],
        target_width: float,
        measured_q: np.ndarray,
        measured_width: float,
    ) -> JointCommand:
        """Validate and clamp joint targets; the resulting TCP must stay in the workspace box."""
        lower, upper = self._require_joint_limits()
        q = _as_finite_vector(target_q, len(lower), "joint action")
        width = float(_as_finite_vector([target_width], 1, "gripper width")[0])
        overshoot = np.maximum(lower - q, q - upper)
        if np.any(overshoot > self.max_joint_overshoot_rad):
            joint = int(np.argmax(overshoot)) + 1
            raise UnsafeActionError(
                f"joint{joint} target {q[joint - 1]:.3f} rad is beyond its limits [{lower[joint - 1]:.3f}, "
                f"{upper[joint - 1]:.3f}] by more than {self.max_joint_overshoot_rad} rad"
            )
        reference = np.clip(measured_q, lower, upper)
        delta = np.clip(np.clip(q, lower, upper) - reference, -self.step.joint_rad, self.step.joint_rad)
        q_cmd = np.clip(reference + delta, lower, upper)
        tcp = np.asarray(self.tcp_position_fn(q_cmd), dtype=float)
        if self.workspace.distance_outside(tcp) > 0.0:
            raise UnsafeActionError(
                f"joint target puts the TCP at {np.round(tcp, 3).tolist()}, outside the workspace box "
                f"{self.workspace.min_xyz}..{self.workspace.max_xyz}"
            )
        width_cmd, width_clamped = self._filter_width(width, measured_width)
        clamped = bool(np.any(np.abs(q_cmd - q) > 1e-9) or width_clamped)
        return JointCommand(positions=q_cmd, width=width_cmd, clamped=clamped)

    def hold_joints(self, measured_q: np.ndarray, measured_width: float) -> JointCommand:
        lower, upper = self._require_joint_limits()
        return JointCommand(
            positions=np.clip(measured_q, lower, upper),
            width=float(np.clip(measured_width, 0.0, self.stroke_m)),
            clamped=False,
        )
