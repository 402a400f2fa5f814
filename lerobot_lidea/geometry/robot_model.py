"""An arm + gripper, built once from a URDF: FK to ``tcp``, joint limits, the gripper's width -> finger-joint
mapping, the URDF -> MuJoCo ``MjSpec`` preparation and the IK interface.

Every layer that needs the robot's kinematics (``sim/``, ``convert/``, ``robot/``) takes them from here. The
arm's joints are the movable joints of the serial chain to ``tcp``, in chain order (any number; the default
Rizon 4's are ``joint1..joint7``, the contract's default joint names). The gripper's driving joint is
``finger_joint``: a prismatic one is half the width (the repo's model), a revolute one is the 2F-85 knuckle
angle; ``<mimic>`` joints follow their multiplier and offset.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np
import pytorch_kinematics as pk
import torch

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M

TCP_LINK = "tcp"
FINGER_JOINT = "finger_joint"


def default_urdf_path() -> Path:
    """The packaged Rizon 4 + 2F-85 URDF (primitive collision and visual shapes)."""
    return Path(str(resources.files("lerobot_lidea") / "assets" / "rizon4_2f85.urdf"))


def robotiq_knuckle_angle(width_m: float) -> float:
    """2F-85 knuckle angle (rad, 0 = open) for a gripper width (inverse of its four-bar linkage)."""
    width = float(np.clip(width_m, 0.0, GRIPPER_STROKE_M))
    return float(np.clip(0.715 - math.asin(np.clip((width - 0.010) / 0.1143, -1.0, 1.0)), 0.0, 0.8))


@dataclass
class IKResult:
    """An IK solution and its remaining TCP error."""

    joints: np.ndarray  # (num_joints,) rad
    position_error_m: float
    rotation_error_rad: float

    def within(self, position_tolerance_m: float, rotation_tolerance_rad: float) -> bool:
        return (
            self.position_error_m <= position_tolerance_m
            and self.rotation_error_rad <= rotation_tolerance_rad
        )


class TcpIK(Protocol):
    """What an arm IK solver offers: the joints reaching ``T_base_tcp``, starting from ``q_start`` (rad)."""

    def solve(self, T_base_tcp: np.ndarray, q_start: np.ndarray) -> IKResult: ...


class RobotModel:
    """Kinematics of one URDF's arm + gripper; build it with :func:`robot_model` (cached per path)."""

    def __init__(self, urdf_path: Path):
        if not urdf_path.is_file():
            raise FileNotFoundError(f"robot URDF not found: {urdf_path}")
        self.urdf_path = urdf_path
        self.chain = pk.build_serial_chain_from_urdf(urdf_path.read_text(), TCP_LINK).to(dtype=torch.float64)
        self.joint_names: list[str] = self.chain.get_joint_parameter_names()
        if not self.joint_names:
            raise ValueError(f"{urdf_path}: the chain to {TCP_LINK!r} has no movable joint")
        lower, upper = self.chain.get_joint_limits()
        self.joint_lower = np.asarray(lower, dtype=np.float64)
        self.joint_upper = np.asarray(upper, dtype=np.float64)
        joints = {joint.get("name"): joint for joint in ET.parse(urdf_path).getroot().iter("joint")}
        # None for an arm without the gripper: FK and IK work, the gripper mapping raises.
        self.finger_type = joints[FINGER_JOINT].get("type") if FINGER_JOINT in joints else None
        self.mimic = {
            name: (mimic.get("joint"), float(mimic.get("multiplier", 1)), float(mimic.get("offset", 0)))
            for name, joint in joints.items()
            if (mimic := joint.find("mimic")) is not None
        }

    @property
    def num_joints(self) -> int:
        """Number of arm joints (the movable joints of the chain to ``tcp``)."""
        return len(self.joint_names)

    def check_joints(self, joint_positions: np.ndarray) -> np.ndarray:
        """``joint_positions`` as a float64 (num_joints,) array; raises naming the URDF and its joints."""
        q = np.asarray(joint_positions, dtype=np.float64)
        if q.shape != (self.num_joints,):
            raise ValueError(
                f"{self.urdf_path}: joint positions must have shape ({self.num_joints},), one per joint "
                f"{self.joint_names}, got shape {q.shape}"
            )
        return q

    @property
    def gripper_joints(self) -> tuple[str, ...]:
        """``finger_joint`` and the joints that mimic it."""
        followers = (name for name, (source, _, _) in self.mimic.items() if source == FINGER_JOINT)
        return (FINGER_JOINT, *followers)

    def tcp_pose(self, joint_positions: np.ndarray) -> np.ndarray:
        """``q (num_joints,) rad -> T_base_tcp (4, 4)``."""
        q = torch.as_tensor(self.check_joints(joint_positions))
        return self.chain.forward_kinematics(q).get_matrix()[0].numpy()

    def tcp_position(self, joint_positions: np.ndarray) -> np.ndarray:
        """``q (num_joints,) rad -> p_base_tcp (3,)``."""
        return self.tcp_pose(joint_positions)[:3, 3]

    def finger_target(self, width_m: float) -> float:
        """Gripper width (m, clipped to the stroke) -> ``finger_joint`` position (m or rad)."""
        if self.finger_type is None:
            raise ValueError(f"{self.urdf_path} has no {FINGER_JOINT!r} (the gripper's driving joint)")
        if self.finger_type == "prismatic":
            return float(np.clip(width_m, 0.0, GRIPPER_STROKE_M)) / 2
        return robotiq_knuckle_angle(width_m)

    def gripper_configuration(self, width_m: float) -> dict[str, float]:
        """{joint name: position} of ``finger_joint`` and the joints that mimic it, open to ``width_m``."""
        finger = self.finger_target(width_m)
        values = {FINGER_JOINT: finger}
        for name in self.gripper_joints[1:]:
            _, multiplier, offset = self.mimic[name]
            values[name] = multiplier * finger + offset
        return values

    def configuration(self, joints: np.ndarray, width_m: float) -> dict[str, float]:
        """{joint name: position} of the whole robot: the arm at ``joints`` (num_joints,) rad, the gripper
        (with its mimic joints) open to ``width_m``."""
        values = dict(zip(self.joint_names, self.check_joints(joints), strict=True))
        values.update(self.gripper_configuration(width_m))
        for name, (source, multiplier, offset) in self.mimic.items():
            if source != FINGER_JOINT:  # the gripper's followers are set above
                values[name] = multiplier * values.get(source, 0.0) + offset
        return values

    def pose(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        joints: np.ndarray,
        width_m: float,
        prefix: str = "",
    ) -> None:
        """Pose the robot in ``data.qpos``: :meth:`configuration` written by joint name (``prefix``: the
        robot's attach prefix in ``model``; joints ``model`` lacks are skipped). Call ``mj_forward`` after."""
        for name, value in self.configuration(joints, width_m).items():
            joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
            if joint_id >= 0:
                data.qpos[model.jnt_qposadr[joint_id]] = value


@cache
def _robot_model(urdf_path: Path) -> RobotModel:
    return RobotModel(urdf_path)


def robot_model(urdf_path: str | Path | None = None) -> RobotModel:
    """The robot model of ``urdf_path`` (default: :func:`default_urdf_path`), built once per path."""
    return _robot_model(Path(urdf_path) if urdf_path is not None else default_urdf_path())


def resolve_mesh_path(filename: str, urdf_dir: Path, package_dirs: Mapping[str, Path]) -> str:
    """A URDF mesh filename (``package://``, ``file://``, relative or absolute) -> an absolute path.

    ``package://<pkg>/...`` uses ``package_dirs[<pkg>]``, else the first folder above the URDF holding it.
    """
    if filename.startswith("package://"):
        package, _, relative = filename[len("package://") :].partition("/")
        if package in package_dirs:
            return str(Path(package_dirs[package]) / relative)
        for parent in (urdf_dir, *urdf_dir.parents):
            candidate = parent / package / relative if parent.name != package else parent / relative
            if candidate.is_file():
                return str(candidate)
        raise FileNotFoundError(
            f"mesh {filename}: package {package!r} not found; pass its folder in package_dirs"
        )
    path = Path(filename.removeprefix("file://"))
    return str(path if path.is_absolute() else urdf_dir / path)


def urdf_mjspec(
    urdf_path: str | Path, *, visual: bool, package_dirs: Mapping[str, Path] | None = None
) -> mujoco.MjSpec:
    """MuJoCo's import of a URDF, static links kept as bodies (``flange``, ``tcp`` have frames).

    ``visual``: keep the ``<visual>`` geoms (group 1, no collisions) next to the ``<collision>`` ones (group
    0). Mesh filenames become absolute paths (see :func:`resolve_mesh_path`).
    """
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise FileNotFoundError(f"robot URDF not found: {urdf_path}")
    root = ET.parse(urdf_path).getroot()
    if root.tag != "robot":
        raise ValueError(f"{urdf_path}: the root element must be <robot>, got <{root.tag}>")
    for mesh in root.iter("mesh"):
        filename = resolve_mesh_path(mesh.get("filename", ""), urdf_path.parent, package_dirs or {})
        mesh.set("filename", filename)
    options = ET.Element("mujoco")
    ET.SubElement(
        options,
        "compiler",
        fusestatic="false",
        discardvisual="false" if visual else "true",
        strippath="false",
    )
    root.insert(0, options)
    return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
