"""The interface between the robot class (:mod:`lerobot_lidea.robot.flexiv_rizon4`) and an arm (real or sim).

A backend only translates already-validated commands: the safety filter and the watchdog live in the robot
class, so every backend gets the same protection. Poses are 4x4 ``T_base_tcp`` matrices in the robot base
frame (metres); joints are radians in ``joint1..joint7`` order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class CartesianMotionLimits:
    """Velocity/acceleration limits handed to the arm's own motion generator with each TCP target."""

    max_linear_vel: float
    max_angular_vel: float
    max_linear_acc: float
    max_angular_acc: float


@dataclass(frozen=True)
class JointMotionLimits:
    max_joint_vel: float
    max_joint_acc: float


@dataclass(frozen=True)
class ArmState:
    """One measurement of the arm. ``age_s``: time since the backend last saw the state change."""

    joint_positions: np.ndarray
    T_base_tcp: np.ndarray
    age_s: float


@runtime_checkable
class ArmBackend(Protocol):
    """What the robot class needs from an arm. Methods raise the exceptions of
    :mod:`lerobot_lidea.robot.errors`."""

    @property
    def is_connected(self) -> bool: ...

    def connect(self) -> None:
        """Connect, check for faults / e-stop and make the arm ready to move (may block for seconds)."""

    def check_health(self) -> None:
        """Raise ``ArmFaultError`` (fault, e-stop) or ``ArmConnectionLostError``; return if all is well."""

    def read_state(self) -> ArmState: ...

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint limits in rad, as the arm reports them (after :meth:`connect`)."""

    def send_tcp_target(self, T_base_tcp: np.ndarray, limits: CartesianMotionLimits) -> None:
        """Non-blocking: make the TCP move to ``T_base_tcp`` (switches to Cartesian control if needed)."""

    def send_joint_target(self, joint_positions: np.ndarray, limits: JointMotionLimits) -> None:
        """Non-blocking: make the joints move to ``joint_positions`` (switches to joint control if needed)."""

    def move_home(self, joint_positions: np.ndarray, limits: JointMotionLimits, timeout_s: float) -> None:
        """Blocking joint move to ``joint_positions``; raises on fault or if not reached within
        ``timeout_s``."""

    def stop(self) -> None:
        """Stop all motion now (blocking until stopped). Safe to call repeatedly and from another thread."""

    def disconnect(self) -> None:
        """Stop the arm, then release the connection. Never raises for a failed stop without logging it."""


@runtime_checkable
class GripperBackend(Protocol):
    """A parallel gripper commanded by its width in ``[0, stroke]`` metres."""

    @property
    def is_connected(self) -> bool: ...

    def connect(self) -> None: ...

    def width(self) -> float:
        """Current width (metres)."""

    def move(self, width_m: float) -> None:
        """Non-blocking move to ``width_m`` (the speed and force limits come from the gripper's
        configuration)."""

    def stop(self) -> None: ...

    def disconnect(self) -> None: ...
