"""SpaceMouse end-effector teleoperator for the Flexiv arm (optional dependency ``pyspacemouse``)."""

from __future__ import annotations

import time
from typing import Any, Protocol

import numpy as np
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.teleop.config_flexiv_spacemouse import FlexivSpaceMouseConfig
from lerobot_lidea.robot.teleop.ee_target import EndEffectorTarget


class SpaceMouseState(Protocol):
    """What ``pyspacemouse.read()`` returns: axes in [-1, 1] and a button list."""

    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float
    buttons: list[int]


def state_to_velocities(
    state: SpaceMouseState, config: FlexivSpaceMouseConfig
) -> tuple[np.ndarray, np.ndarray, float]:
    axes = np.array([state.x, state.y, state.z, state.roll, state.pitch, state.yaw], dtype=float)
    axes = np.where(np.abs(axes) < config.deadzone, 0.0, np.clip(axes, -1.0, 1.0)) * np.asarray(
        config.axis_signs
    )
    buttons = list(state.buttons) + [0, 0]
    width_velocity = (float(bool(buttons[1])) - float(bool(buttons[0]))) * config.width_speed_mps
    return axes[:3] * config.linear_speed_mps, axes[3:] * config.angular_speed_radps, width_velocity


class FlexivSpaceMouse(Teleoperator):
    """Absolute TCP targets for ``--robot.type=flexiv_rizon4`` from a SpaceMouse."""

    config_class = FlexivSpaceMouseConfig
    name = "flexiv_spacemouse"

    def __init__(self, config: FlexivSpaceMouseConfig) -> None:
        super().__init__(config)
        self.config = config
        self.target = EndEffectorTarget.from_config(config)
        self._device: Any = None
        self._last_time: float | None = None

    @property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(TCP_ACTION_NAMES, float)

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._device is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        try:
            import pyspacemouse
        except ImportError as e:
            raise ImportError("flexiv_spacemouse needs pyspacemouse: pip install pyspacemouse") from e
        if not pyspacemouse.open():
            raise ConnectionError("no SpaceMouse found (check the USB connection and the hidraw permissions)")
        self._device = pyspacemouse

    def calibrate(self) -> None:
        """The SpaceMouse needs no calibration."""

    def configure(self) -> None:
        """Nothing to configure."""

    @check_if_not_connected
    def get_action(self) -> dict[str, float]:
        now = time.monotonic()
        dt = 0.0 if self._last_time is None else min(now - self._last_time, self.config.max_dt_s)
        self._last_time = now
        self.target.step(*state_to_velocities(self._device.read(), self.config), dt)
        return self.target.action()

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """No force feedback."""

    @check_if_not_connected
    def disconnect(self) -> None:
        self._device.close()
        self._device = None
