"""TCP waypoints and the per-episode motion style of the scripted experts.

Tasks describe their expert as a generator of :class:`Waypoint` (evaluated lazily, so each waypoint can read
the scene as it is when the previous one is reached); :mod:`lerobot_lidea.sim.experts` time-parametrises
them with minimum-jerk profiles. A :class:`MotionStyle` holds the randomised, embodiment-dependent variation:
speed, approach tilt, grasp-point jitter, tremor, and which of an object's symmetric grasps is preferred.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import Embodiment


@dataclass
class Waypoint:
    """Reach TCP pose ``T_base_tcp`` with gripper ``width`` over ``duration`` s, then hold ``hold`` s."""

    T_base_tcp: np.ndarray
    width: float
    duration: float
    hold: float = 0.0


def top_down_rotation(closing_yaw: float) -> np.ndarray:
    """TCP rotation pointing straight down (z = -Z), closing axis y at ``closing_yaw`` in the table plane."""
    y = np.array([np.cos(closing_yaw), np.sin(closing_yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    return np.stack([np.cross(y, z), y, z], axis=1)


def pose(R: np.ndarray, position) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = position
    return T


def wrap_angle(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


@dataclass
class MotionStyle:
    """Randomised per-episode variation of a scripted demonstrator (robot teleoperator or human)."""

    embodiment: Embodiment
    speed: float
    tilt_std: float
    position_jitter: float
    tremor: float
    preferred_closing_yaw: float
    rng: np.random.Generator

    @classmethod
    def sample(
        cls,
        embodiment: Embodiment,
        rng: np.random.Generator,
        robot_home_yaw: float,
        shoulder_xy: np.ndarray,
        workspace_xy: np.ndarray,
    ) -> MotionStyle:
        """Humans move faster and less regularly, tilt more, tremble, and grasp with the forearm towards
        their shoulder; a teleoperated robot keeps near its home wrist yaw."""
        if embodiment is Embodiment.HUMAN:
            to_object = np.asarray(workspace_xy) - np.asarray(shoulder_xy)
            return cls(
                embodiment=embodiment,
                speed=rng.uniform(0.9, 1.35),
                tilt_std=np.deg2rad(5.0),
                position_jitter=0.003,
                tremor=0.0012,
                preferred_closing_yaw=float(np.arctan2(to_object[1], to_object[0])),
                rng=rng,
            )
        return cls(
            embodiment=embodiment,
            speed=rng.uniform(0.8, 1.15),
            tilt_std=np.deg2rad(2.5),
            position_jitter=0.002,
            tremor=0.0,
            preferred_closing_yaw=robot_home_yaw,
            rng=rng,
        )

    def duration(self, nominal: float) -> float:
        """A segment's duration: nominal / speed with +-15 % per-segment variation."""
        return nominal / self.speed * self.rng.uniform(0.85, 1.15)

    def jitter(self) -> np.ndarray:
        return self.rng.normal(0.0, self.position_jitter, size=3)

    def tilt(self, R: np.ndarray) -> np.ndarray:
        """``R`` rotated by a small random tilt about the TCP's x and y axes."""
        tilt_x, tilt_y = self.rng.normal(0.0, self.tilt_std, size=2)
        return R @ Rotation.from_euler("XY", [tilt_x, tilt_y]).as_matrix()  # intrinsic: R @ Rx @ Ry

    def closing_yaw(self, symmetric_yaws) -> float:
        """Among an object's equivalent closing-axis yaws, the one nearest the preferred yaw."""
        yaws = np.asarray(symmetric_yaws, dtype=float)
        differences = np.abs([wrap_angle(y - self.preferred_closing_yaw) for y in yaws])
        return float(yaws[int(np.argmin(differences))])
