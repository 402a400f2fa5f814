"""The Rizon 4 + Robotiq 2F-85 in MuJoCo: compiled from the project URDF, actuated, and driven by TCP targets.

MuJoCo compiles the URDF itself (``geometry.robot_model.urdf_mjspec``: static links kept so ``flange`` and
``tcp`` exist); this module adds what a URDF cannot carry: gravity compensation (the real arm's controller
does it), joint damping/armature, stiff joint position servos, the gripper's position servo with a force
limit and the 2F-85's finger speed, high-friction pads, a ``tcp`` site, and collision bits (the arm touches
objects and the table, never itself).

Control: :class:`TcpController` (a ``geometry.robot_model.TcpIK``) turns an absolute TCP target (pose in the
base frame + gripper width) into joint targets by damped-least-squares IK on MuJoCo's own Jacobian (with a
null-space pull towards the home posture), and interpolates the servo set-points over the physics substeps of
one control period.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, HOME_JOINTS_RAD
from lerobot_lidea.geometry.robot_model import FINGER_JOINT, TCP_LINK, IKResult, RobotModel, urdf_mjspec

PAD_FRICTION = (1.5, 0.02, 0.002)
JOINT_KP = (4000.0, 4000.0, 2500.0, 2500.0, 1200.0, 1200.0, 800.0)
GRIPPER_KP = 1500.0
GRIPPER_FORCE_N = 60.0
GRIPPER_FINGER_SPEED_MPS = 0.075  # each finger; the width changes at 150 mm/s


def robot_spec(robot: RobotModel, group: int, contype: int) -> mujoco.MjSpec:
    """MjSpec of the arm + gripper (collision geoms only), with servos, friction, collision bits and a
    ``tcp`` site."""
    spec = urdf_mjspec(robot.urdf_path, visual=False)
    for body in spec.bodies[1:]:
        body.gravcomp = 1.0
    for geom in spec.geoms:
        geom.group = group
        geom.contype = contype
        geom.conaffinity = 1
    for body_name in ("left_finger", "right_finger"):
        for geom in spec.body(body_name).geoms:
            geom.friction = PAD_FRICTION
            geom.condim = 4
    for joint_name, kp in zip(robot.joint_names, JOINT_KP, strict=True):
        joint = spec.joint(joint_name)
        joint.damping = [2.0, 0.0, 0.0]
        joint.armature = 0.1
        actuator = spec.add_actuator(name=joint_name, target=joint_name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=kp, dampratio=1.0)
        actuator.ctrlrange = joint.range
        actuator.ctrllimited = True
    for finger in robot.gripper_joints:
        spec.joint(finger).damping = [5.0, 0.0, 0.0]
        spec.joint(finger).armature = 0.01
    gripper = spec.add_actuator(name="gripper", target=FINGER_JOINT, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    gripper.set_to_position(kp=GRIPPER_KP, dampratio=1.0)
    gripper.ctrlrange = [0.0, GRIPPER_STROKE_M / 2]
    gripper.ctrllimited = True
    gripper.forcerange = [-GRIPPER_FORCE_N, GRIPPER_FORCE_N]
    gripper.forcelimited = True
    spec.body(TCP_LINK).add_site(name=TCP_LINK)
    return spec


def _orientation_error(R_target: np.ndarray, R_current: np.ndarray) -> np.ndarray:
    """Rotation vector (base frame) taking ``R_current`` to ``R_target``."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (R_target @ R_current.T).flatten())
    error = np.zeros(3)
    mujoco.mju_quat2Vel(error, quat, 1.0)
    return error


@dataclass
class RobotIndices:
    """Addresses of the arm in a compiled model (names carry the ``robot/`` attach prefix)."""

    qpos: np.ndarray
    dof: np.ndarray
    actuators: np.ndarray
    gripper_actuator: int
    finger_qpos: np.ndarray
    tcp_site: int
    joint_range: np.ndarray
    geom_ids: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel, prefix: str, robot: RobotModel) -> RobotIndices:
        joint_ids = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name) for name in robot.joint_names
        ]
        if min(joint_ids) < 0:
            raise ValueError(f"model lacks the arm joints {[prefix + n for n in robot.joint_names]}")
        fingers = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + n) for n in robot.gripper_joints
        ]
        body_names = [model.body(b).name for b in range(model.nbody)]
        arm_bodies = [b for b, name in enumerate(body_names) if name.startswith(prefix)]
        geom_ids = np.flatnonzero(np.isin(model.geom_bodyid, arm_bodies))
        return cls(
            qpos=model.jnt_qposadr[joint_ids],
            dof=model.jnt_dofadr[joint_ids],
            actuators=np.array(
                [
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + name)
                    for name in robot.joint_names
                ]
            ),
            gripper_actuator=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + "gripper"),
            finger_qpos=model.jnt_qposadr[fingers],
            tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, prefix + TCP_LINK),
            joint_range=model.jnt_range[joint_ids].copy(),
            geom_ids=geom_ids,
        )


class TcpController:
    """Absolute TCP targets -> joint servo set-points via damped least-squares IK on a scratch MjData."""

    def __init__(
        self, model: mujoco.MjModel, indices: RobotIndices, damping: float = 0.03, max_iterations: int = 60
    ):
        self.model = model
        self.indices = indices
        self.damping = damping
        self.max_iterations = max_iterations
        self._scratch = mujoco.MjData(model)
        self._jac_pos = np.zeros((3, model.nv))
        self._jac_rot = np.zeros((3, model.nv))

    def tcp_pose(self, data: mujoco.MjData) -> np.ndarray:
        """4x4 ``T_base_tcp`` of the arm in ``data`` (base frame = world frame)."""
        T = np.eye(4)
        T[:3, :3] = data.site_xmat[self.indices.tcp_site].reshape(3, 3)
        T[:3, 3] = data.site_xpos[self.indices.tcp_site]
        return T

    def solve(self, T_base_tcp: np.ndarray, q_start: np.ndarray, tolerance: float = 1e-4) -> IKResult:
        """Joint angles reaching ``T_base_tcp`` from ``q_start``, with the TCP error of the last evaluated
        iterate (the iteration stops when ``|[dp, 0.2 m/rad * dr]| < tolerance``)."""
        idx, scratch = self.indices, self._scratch
        q = np.clip(np.asarray(q_start, dtype=float).copy(), idx.joint_range[:, 0], idx.joint_range[:, 1])
        position_error = rotation_error = np.full(3, np.inf)
        for _ in range(self.max_iterations):
            scratch.qpos[idx.qpos] = q
            mujoco.mj_kinematics(self.model, scratch)
            mujoco.mj_comPos(self.model, scratch)
            position_error = T_base_tcp[:3, 3] - scratch.site_xpos[idx.tcp_site]
            rotation_error = _orientation_error(
                T_base_tcp[:3, :3], scratch.site_xmat[idx.tcp_site].reshape(3, 3)
            )
            error = np.concatenate([position_error, 0.2 * rotation_error])  # 0.2 m per rad
            error_norm = float(np.linalg.norm(error))
            if error_norm < tolerance:
                break
            mujoco.mj_jacSite(self.model, scratch, self._jac_pos, self._jac_rot, idx.tcp_site)
            J = np.vstack([self._jac_pos[:, idx.dof], 0.2 * self._jac_rot[:, idx.dof]])
            JJt = J @ J.T + self.damping**2 * np.eye(6)
            dq = J.T @ np.linalg.solve(JJt, error)
            null_space = np.eye(len(q)) - np.linalg.pinv(J) @ J
            dq += null_space @ (0.1 * (HOME_JOINTS_RAD - q))
            q = np.clip(q + dq, idx.joint_range[:, 0], idx.joint_range[:, 1])
        return IKResult(q, float(np.linalg.norm(position_error)), float(np.linalg.norm(rotation_error)))
