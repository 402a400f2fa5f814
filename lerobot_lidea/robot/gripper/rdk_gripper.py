"""A gripper configured as a device in Flexiv Elements, driven through ``flexivrdk.Gripper`` (2.0 API)."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M
from lerobot_lidea.robot.backends.rdk_v2 import import_flexivrdk
from lerobot_lidea.robot.errors import ArmConnectionLostError

logger = logging.getLogger(__name__)


class RdkGripper:
    """:class:`~lerobot_lidea.robot.backends.base.GripperBackend` sharing the arm's ``flexivrdk.Robot``.

    Args:
        get_robot: returns the connected ``flexivrdk.Robot`` (the arm backend connects first).
        device_name: the gripper's device name in Flexiv Elements (Settings → Devices).
        speed_mps / force_n: finger speed and force limit, clipped to the device's ranges (``params()``).
    """

    def __init__(self, get_robot: Any, device_name: str, speed_mps: float, force_n: float) -> None:
        self._get_robot = get_robot
        self.device_name = device_name
        self.speed_mps = speed_mps
        self.force_n = force_n
        self._gripper: Any = None
        self._last_target: float | None = None

    @property
    def is_connected(self) -> bool:
        return self._gripper is not None

    def connect(self) -> None:
        robot = self._get_robot()
        if robot is None:
            raise ArmConnectionLostError("the RDK gripper needs the arm to be connected first")
        gripper = import_flexivrdk().Gripper(robot)
        gripper.Enable(self.device_name)
        params = gripper.params()
        self._min_width, self._max_width = float(params.min_width), float(params.max_width)
        self.speed_mps = float(np.clip(self.speed_mps, params.min_vel, params.max_vel))
        self.force_n = float(np.clip(self.force_n, params.min_force, params.max_force))
        if abs(self._max_width - GRIPPER_STROKE_M) > 0.005:
            logger.warning(
                "RDK gripper %r opens to %.3f m, not the 2F-85's %.3f m: widths are clipped to its range",
                params.name,
                self._max_width,
                GRIPPER_STROKE_M,
            )
        self._gripper = gripper
        logger.info("RDK gripper %r enabled (%.3f..%.3f m)", params.name, self._min_width, self._max_width)

    def width(self) -> float:
        if self._gripper is None:
            raise ArmConnectionLostError(f"RDK gripper {self.device_name!r} is not connected")
        return float(self._gripper.states().width)

    def move(self, width_m: float) -> None:
        if self._gripper is None:
            raise ArmConnectionLostError(f"RDK gripper {self.device_name!r} is not connected")
        target = float(np.clip(width_m, self._min_width, self._max_width))
        if self._last_target is not None and abs(target - self._last_target) < 1e-4:
            return
        self._gripper.Move(target, self.speed_mps, self.force_n)
        self._last_target = target

    def stop(self) -> None:
        if self._gripper is not None:
            self._gripper.Stop()
            self._last_target = None

    def disconnect(self) -> None:
        if self._gripper is None:
            return
        try:
            self.stop()
        except Exception:
            logger.exception("Stopping the RDK gripper %r failed", self.device_name)
        finally:
            self._gripper = None
