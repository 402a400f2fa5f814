"""``--teleop.type=flexiv_waypoints``: a scripted operator following TCP waypoints (headless sessions)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.teleoperators.config import TeleoperatorConfig

from lerobot_lidea.robot.teleop.ee_target import EndEffectorTeleopConfig


def _default_waypoints() -> list[list[float]]:
    """A reach-down, close, lift and return loop in front of the home pose: ``[x, y, z, width]``."""
    return [
        [0.60, -0.05, 0.20, 0.085],
        [0.60, -0.05, 0.08, 0.085],
        [0.60, -0.05, 0.08, 0.0],
        [0.60, -0.05, 0.20, 0.0],
        [0.687, -0.113, 0.197, 0.085],
    ]


@TeleoperatorConfig.register_subclass("flexiv_waypoints")
@dataclass(kw_only=True)
class FlexivWaypointsConfig(EndEffectorTeleopConfig):
    """Moves the TCP (orientation of the home pose) through ``waypoints`` ``[x, y, z, width]`` at
    ``linear_speed_mps`` / ``width_speed_mps``, advancing one ``1 / fps`` step per action; loops forever."""

    waypoints: list[list[float]] = field(default_factory=_default_waypoints)
    fps: int = 10
