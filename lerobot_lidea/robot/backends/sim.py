"""``backend=sim``: the robot's arm, gripper and D415 on the MuJoCo tabletop of :mod:`lerobot_lidea.sim`.

A thin adapter over :class:`~lerobot_lidea.sim.scene.TabletopSim`. Simulated time advances by one control
period (``1 / camera fps``) per arm command: the gripper target is latched by ``gripper.move`` and applied
with the next arm command, so the robot class sends the gripper first. Cameras render the state after the
latest step (one render per step, shared by colour and depth). The scene is built and reset on ``connect``.
"""

from __future__ import annotations

import threading
from typing import Any

import mujoco
import numpy as np
from lerobot.cameras import Camera

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M
from lerobot_lidea.robot.backends.base import ArmState, CartesianMotionLimits, JointMotionLimits
from lerobot_lidea.robot.cameras import SimD415CameraConfig
from lerobot_lidea.robot.errors import ArmConnectionLostError, FlexivRobotError
from lerobot_lidea.sim.camera import D415Config
from lerobot_lidea.sim.scene import Embodiment, SimConfig, TabletopSim
from lerobot_lidea.sim.tasks import make_task

_HOME_TOLERANCE_RAD = 0.01


class SimScene:
    """One simulated tabletop shared by :class:`SimArm`, :class:`SimGripper` and :class:`SimD415Camera`."""

    def __init__(self, task: str, seed: int, cameras: dict[str, SimD415CameraConfig]) -> None:
        if len(cameras) != 1:
            raise ValueError(f"the sim scene has exactly one D415; got cameras {sorted(cameras)}")
        ((name, camera),) = cameras.items()
        self.task = task
        self.sim_config = SimConfig(
            camera=D415Config(width=camera.width, height=camera.height, depth_noise=camera.depth_noise),
            control_fps=camera.fps,
        )
        self.rng = np.random.default_rng(seed)
        self.sim: TabletopSim | None = None
        self.lock = threading.RLock()
        self.step_count = 0
        self.width_target = GRIPPER_STROKE_M
        self._frame: tuple[int, np.ndarray, np.ndarray] | None = None
        self.arm = SimArm(self)
        self.gripper = SimGripper(self)
        self.cameras: dict[str, Camera] = {name: SimD415Camera(camera, self)}

    def open(self) -> TabletopSim:
        with self.lock:
            if self.sim is None:
                sim = TabletopSim(make_task(self.task), self.sim_config)
                sim.reset(Embodiment.ROBOT, self.rng)
                self.sim, self.width_target, self.step_count = sim, sim.gripper_width(), 0
            return self.sim

    def require(self) -> TabletopSim:
        if self.sim is None:
            raise ArmConnectionLostError("the simulated robot is not connected")
        return self.sim

    def close(self) -> None:
        with self.lock:
            if self.sim is not None:
                self.sim.close()
            self.sim, self._frame = None, None

    def step_tcp(self, T_base_tcp: np.ndarray) -> None:
        with self.lock:
            self.require().step_robot(T_base_tcp, self.width_target)
            self.step_count += 1

    def step_joints(self, joint_positions: np.ndarray) -> None:
        """One control period interpolating the joint servos to ``joint_positions`` (and the gripper)."""
        with self.lock:
            sim = self.require()
            actuators, gripper = sim.robot.actuators, sim.robot.gripper_actuator
            q_start = sim.data.ctrl[actuators].copy()
            finger_goal = sim.robot_model.finger_target(self.width_target)
            for i in range(1, sim.n_substeps + 1):
                sim.data.ctrl[actuators] = q_start + (joint_positions - q_start) * i / sim.n_substeps
                sim.data.ctrl[gripper] = finger_goal
                mujoco.mj_step(sim.model, sim.data)
            self.step_count += 1

    def hold(self) -> None:
        """Freeze the servo set-points at the measured joints (the simulated ``Stop``)."""
        with self.lock:
            if self.sim is not None:
                self.sim.data.ctrl[self.sim.robot.actuators] = self.sim.joint_positions()

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(RGB uint8 (H, W, 3), depth uint16 millimetres (H, W, 1)) of the current step."""
        with self.lock:
            if self._frame is None or self._frame[0] != self.step_count:
                rendered = self.require().render(depth=True, hand_mask=False, rng=self.rng)
                depth_mm = contract.stored_depth(contract.depth_m_to_mm(rendered["depth"]))
                self._frame = (self.step_count, rendered["rgb"], depth_mm[..., None])
            return self._frame[1], self._frame[2]


class SimArm:
    """:class:`~lerobot_lidea.robot.backends.base.ArmBackend` of the simulated Rizon 4 (never faults)."""

    def __init__(self, scene: SimScene) -> None:
        self.scene = scene

    @property
    def is_connected(self) -> bool:
        return self.scene.sim is not None

    def connect(self) -> None:
        self.scene.open()

    def check_health(self) -> None:
        self.scene.require()

    def read_state(self) -> ArmState:
        with self.scene.lock:
            sim = self.scene.require()
            return ArmState(joint_positions=sim.joint_positions(), T_base_tcp=sim.tcp_pose(), age_s=0.0)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        joint_range = self.scene.require().robot.joint_range
        return joint_range[:, 0].copy(), joint_range[:, 1].copy()

    def send_tcp_target(self, T_base_tcp: np.ndarray, limits: CartesianMotionLimits) -> None:
        self.scene.step_tcp(T_base_tcp)

    def send_joint_target(self, joint_positions: np.ndarray, limits: JointMotionLimits) -> None:
        self.scene.step_joints(np.asarray(joint_positions, dtype=np.float64))

    def move_home(self, joint_positions: np.ndarray, limits: JointMotionLimits, timeout_s: float) -> None:
        steps = int(np.ceil(timeout_s * self.scene.sim_config.control_fps))
        for _ in range(steps):
            if np.max(np.abs(self.read_state().joint_positions - joint_positions)) < _HOME_TOLERANCE_RAD:
                return
            self.send_joint_target(joint_positions, limits)
        raise FlexivRobotError(f"the simulated arm did not reach home within {timeout_s:.0f} s of sim time")

    def stop(self) -> None:
        self.scene.hold()

    def disconnect(self) -> None:
        self.scene.hold()
        self.scene.close()


class SimGripper:
    """:class:`~lerobot_lidea.robot.backends.base.GripperBackend` of the simulated 2F-85."""

    def __init__(self, scene: SimScene) -> None:
        self.scene = scene
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected and self.scene.sim is not None

    def connect(self) -> None:
        self.scene.open()
        self._connected = True

    def width(self) -> float:
        with self.scene.lock:
            return self.scene.require().gripper_width()

    def move(self, width_m: float) -> None:
        self.scene.width_target = float(width_m)

    def stop(self) -> None:
        with self.scene.lock:
            if self.scene.sim is not None:
                self.scene.width_target = self.scene.sim.gripper_width()

    def disconnect(self) -> None:
        self._connected = False


class SimD415Camera(Camera):
    """LeRobot ``Camera`` rendering the scene's D415 (colour + aligned depth in millimetres)."""

    def __init__(self, config: SimD415CameraConfig, scene: SimScene) -> None:
        super().__init__(config)
        self.scene = scene
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected and self.scene.sim is not None

    @staticmethod
    def find_cameras() -> list[dict[str, Any]]:
        return []

    def connect(self, warmup: bool = True) -> None:
        self.scene.open()
        self._connected = True

    def read(self) -> np.ndarray:
        return self.scene.frame()[0]

    def async_read(self, timeout_ms: float = 200) -> np.ndarray:
        return self.read()

    def read_latest(self, max_age_ms: int = 500) -> np.ndarray:
        return self.read()

    def read_depth(self) -> np.ndarray:
        return self.scene.frame()[1]

    def read_latest_depth(self, max_age_ms: int = 500) -> np.ndarray:
        return self.read_depth()

    def intrinsics(self) -> np.ndarray:
        return self.scene.require().camera.K.copy()

    def extrinsics(self) -> np.ndarray:
        return self.scene.require().camera.T_base_cam.copy()

    def disconnect(self) -> None:
        self._connected = False
