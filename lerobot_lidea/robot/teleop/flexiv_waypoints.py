"""A scripted teleoperator: the TCP follows a waypoint loop at constant speed (no input device needed)."""

from __future__ import annotations

from typing import Any

import numpy as np
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.teleop.config_flexiv_waypoints import FlexivWaypointsConfig
from lerobot_lidea.robot.teleop.ee_target import EndEffectorTarget


class FlexivWaypoints(Teleoperator):
    """Absolute TCP targets for ``--robot.type=flexiv_rizon4`` along a fixed waypoint loop."""

    config_class = FlexivWaypointsConfig
    name = "flexiv_waypoints"

    def __init__(self, config: FlexivWaypointsConfig) -> None:
        super().__init__(config)
        waypoints = np.asarray(config.waypoints, dtype=float)
        if waypoints.ndim != 2 or waypoints.shape[1] != 4 or len(waypoints) < 1:
            raise ValueError(f"--teleop.waypoints must be a list of [x, y, z, width], got {config.waypoints}")
        if config.fps <= 0:
            raise ValueError(f"--teleop.fps must be positive, got {config.fps}")
        self.config = config
        self.target = EndEffectorTarget.from_config(config)
        self.waypoints = waypoints
        self._next = 0
        self._connected = False

    @property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(TCP_ACTION_NAMES, float)

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        self._connected = True

    def calibrate(self) -> None:
        """Nothing to calibrate."""

    def configure(self) -> None:
        """Nothing to configure."""

    @check_if_not_connected
    def get_action(self) -> dict[str, float]:
        dt = 1.0 / self.config.fps
        goal = self.waypoints[self._next]
        offset = goal[:3] - self.target.T_base_tcp[:3, 3]
        distance = float(np.linalg.norm(offset))
        speed = self.config.linear_speed_mps
        velocity = offset / dt if distance <= speed * dt else offset / distance * speed
        width_gap = goal[3] - self.target.width
        width_speed = float(
            np.clip(width_gap / dt, -self.config.width_speed_mps, self.config.width_speed_mps)
        )
        self.target.step(velocity, np.zeros(3), width_speed, dt)
        reached = np.linalg.norm(goal[:3] - self.target.T_base_tcp[:3, 3]) < 1e-6
        if reached and abs(goal[3] - self.target.width) < 1e-6:
            self._next = (self._next + 1) % len(self.waypoints)
        return self.target.action()

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """Scripted: ignores feedback."""

    @check_if_not_connected
    def disconnect(self) -> None:
        self._connected = False
