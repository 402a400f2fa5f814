"""Shared part of this arm's teleoperators: an absolute TCP target integrated from velocity commands.

``lerobot-record`` stores the teleoperator's action as the dataset action and never tells the teleoperator
where the arm is, so these teleoperators keep their own target: it starts at the TCP of the robot's home
posture (the robot goes home on connect) and stays inside the same workspace box. Keep ``home_joints_deg`` and
the workspace equal to the robot's (both default to the same values); the robot's per-step limits catch up
with a target that runs ahead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from lerobot.teleoperators.config import TeleoperatorConfig
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, HOME_JOINTS_DEG
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector
from lerobot_lidea.robot.config_flexiv_rizon4 import WorkspaceConfig
from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.safety import WorkspaceBox


@dataclass(kw_only=True)
class EndEffectorTeleopConfig(TeleoperatorConfig):
    """Speeds, start pose and workspace of an end-effector teleoperator (base of the registered configs)."""

    linear_speed_mps: float = 0.10
    angular_speed_radps: float = 0.6
    width_speed_mps: float = 0.08
    home_joints_deg: tuple[float, float, float, float, float, float, float] = HOME_JOINTS_DEG
    home_width_m: float = GRIPPER_STROKE_M
    workspace_min_xyz: tuple[float, float, float] = WorkspaceConfig.min_xyz
    workspace_max_xyz: tuple[float, float, float] = WorkspaceConfig.max_xyz


def home_tcp_pose(home_joints_deg: tuple[float, ...]) -> np.ndarray:
    from lerobot_lidea.geometry.robot_model import robot_model  # pytorch-kinematics: only when used

    return robot_model().tcp_pose(np.deg2rad(home_joints_deg))


class EndEffectorTarget:
    """An absolute TCP pose + gripper width moved by velocity commands and clamped to a workspace box."""

    def __init__(self, T_base_tcp: np.ndarray, width: float, workspace: WorkspaceBox) -> None:
        self.workspace = workspace
        self.T_base_tcp = T_base_tcp.copy()
        self.T_base_tcp[:3, 3] = workspace.clamp(T_base_tcp[:3, 3])
        self.width = float(np.clip(width, 0.0, GRIPPER_STROKE_M))

    @classmethod
    def from_config(cls, config: EndEffectorTeleopConfig) -> EndEffectorTarget:
        workspace = WorkspaceBox(tuple(config.workspace_min_xyz), tuple(config.workspace_max_xyz))
        return cls(home_tcp_pose(config.home_joints_deg), config.home_width_m, workspace)

    def step(
        self,
        linear_velocity_base: np.ndarray,
        angular_velocity_tcp: np.ndarray,
        width_velocity: float,
        dt: float,
    ) -> None:
        """Translate in the base frame, rotate about the TCP's own axes, open/close; then clamp."""
        self.T_base_tcp[:3, 3] = self.workspace.clamp(
            self.T_base_tcp[:3, 3] + np.asarray(linear_velocity_base) * dt
        )
        rotation = Rotation.from_rotvec(np.asarray(angular_velocity_tcp, dtype=float) * dt).as_matrix()
        self.T_base_tcp[:3, :3] = Rotation.from_matrix(self.T_base_tcp[:3, :3] @ rotation).as_matrix()
        self.width = float(np.clip(self.width + width_velocity * dt, 0.0, GRIPPER_STROKE_M))

    def action(self) -> dict[str, float]:
        """The robot action (absolute TCP target + gripper width) under the robot's action names."""
        return dict(
            zip(TCP_ACTION_NAMES, map(float, pose_to_tcp_vector(self.T_base_tcp, self.width)), strict=True)
        )
