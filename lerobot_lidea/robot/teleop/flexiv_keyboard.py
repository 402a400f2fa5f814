"""Keyboard end-effector teleoperator for the Flexiv arm, on LeRobot's pynput keyboard teleoperator."""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np
from lerobot.teleoperators.keyboard.teleop_keyboard import KeyboardTeleop
from lerobot.utils.decorators import check_if_not_connected

from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.teleop.config_flexiv_keyboard import FlexivKeyboardConfig
from lerobot_lidea.robot.teleop.ee_target import EndEffectorTarget

# key -> (index into [vx, vy, vz, wx, wy, wz, width], sign)
KEY_BINDINGS: dict[str, tuple[int, float]] = {
    "w": (0, 1.0), "s": (0, -1.0), "a": (1, 1.0), "d": (1, -1.0), "r": (2, 1.0), "f": (2, -1.0),
    "j": (3, 1.0), "l": (3, -1.0), "i": (4, 1.0), "k": (4, -1.0), "u": (5, 1.0), "o": (5, -1.0),
    "v": (6, 1.0), "c": (6, -1.0),
}  # fmt: skip


def keys_to_velocities(
    pressed: Iterable[str], linear: float, angular: float, width: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Held keys → (linear velocity in the base frame, angular velocity about TCP axes, width velocity)."""
    command = np.zeros(7)
    for key in pressed:
        if key in KEY_BINDINGS:
            index, sign = KEY_BINDINGS[key]
            command[index] += sign
    command = np.clip(command, -1.0, 1.0)
    return command[:3] * linear, command[3:6] * angular, float(command[6] * width)


class FlexivKeyboard(KeyboardTeleop):
    """Absolute TCP targets for ``--robot.type=flexiv_rizon4`` from held letter keys."""

    config_class = FlexivKeyboardConfig
    name = "flexiv_keyboard"

    def __init__(self, config: FlexivKeyboardConfig) -> None:
        super().__init__(config)
        self.config = config
        self.target = EndEffectorTarget.from_config(config)
        self._last_time: float | None = None

    @property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(TCP_ACTION_NAMES, float)

    @property
    def is_calibrated(self) -> bool:
        return True

    @check_if_not_connected
    def get_action(self) -> dict[str, float]:
        self._drain_pressed_keys()
        now = time.monotonic()
        dt = 0.0 if self._last_time is None else min(now - self._last_time, self.config.max_dt_s)
        self._last_time = now
        pressed = [key for key, down in self.current_pressed.items() if down and isinstance(key, str)]
        c = self.config
        self.target.step(
            *keys_to_velocities(pressed, c.linear_speed_mps, c.angular_speed_radps, c.width_speed_mps), dt
        )
        return self.target.action()
