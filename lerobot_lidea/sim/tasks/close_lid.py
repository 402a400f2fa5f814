"""Close Lid (the paper's articulated *Close Laptop*): push a laptop's open lid down about its hinge.

The laptop's base is fixed to the table (pose randomised each episode); its lid hangs on a hinge with friction
(it stays wherever it is left, like a real laptop's), opened 95-115 deg towards the robot.
Stages: I "push" = the lid is pushed past 75 deg (over its balance point, towards closed);
II "close" = the lid is shut (below 6 deg).
OOD: a green lid instead of a red one, with a red closed laptop-like box as a distractor.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.sim.appearance import ObjectColor
from lerobot_lidea.sim.motion import MotionStyle, Waypoint, pose
from lerobot_lidea.sim.tasks.base import TabletopTask, add_box_body, park_free_body, set_free_body_pose

LAPTOP, LID, HINGE, DISTRACTOR = "laptop", "laptop/lid", "laptop/hinge", "laptop_distractor"
BASE_HALF = (0.11, 0.16, 0.01)  # x: hinge -> front edge, y: along the hinge, z: thickness
LID_HALF = (0.11, 0.16, 0.006)
PUSH_ANGLE, CLOSED_ANGLE = np.deg2rad(75.0), np.deg2rad(6.0)
PAD_TIP_OFFSET = {Embodiment.ROBOT: 0.01875, Embodiment.HUMAN: 0.0065}  # TCP -> fingertip surface along z
PRESS_DEPTH = 0.006
APPROACH_DOWN_BLEND = 0.8


class CloseLidTask(TabletopTask):
    name = "close_lid"
    description = "Close the laptop lid."
    stage_names = ("push", "close")
    max_episode_steps = 160
    interaction_bodies = (LID,)
    colors = {
        LID: ObjectColor(training=(0.8, 0.2, 0.15), novel=(0.2, 0.72, 0.3)),
        LAPTOP: ObjectColor(training=(0.55, 0.56, 0.6)),
        DISTRACTOR: ObjectColor(training=(0.8, 0.2, 0.15)),
    }

    def build(self, spec: mujoco.MjSpec) -> None:
        laptop = spec.worldbody.add_body(name=LAPTOP, pos=[0.5, 0.0, 0.0])
        laptop.add_geom(
            name=f"{LAPTOP}/geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=BASE_HALF,
            pos=[BASE_HALF[0], 0, BASE_HALF[2]],
            rgba=[*self.colors[LAPTOP].training, 1],
        )
        lid = laptop.add_body(name=LID, pos=[0, 0, 2 * BASE_HALF[2]])
        lid.add_joint(
            name=HINGE,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, -1, 0],
            range=[0.0, np.deg2rad(125.0)],
            frictionloss=0.35,
            damping=[0.05, 0.0, 0.0],
            armature=0.002,
        )
        lid.add_geom(
            name=f"{LID}/geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=LID_HALF,
            pos=[LID_HALF[0], 0, LID_HALF[2]],
            mass=0.25,
            rgba=[*self.colors[LID].training, 1],
            friction=[0.6, 0.01, 0.001],
        )
        add_box_body(
            spec, DISTRACTOR, (0.08, 0.11, 0.014), mass=0.5, rgba=[*self.colors[DISTRACTOR].training, 1]
        )

    def bind(self, model: mujoco.MjModel) -> None:
        super().bind(model)
        self._laptop = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, LAPTOP)
        self._hinge_qpos = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, HINGE)]

    def lid_angle(self, sim) -> float:
        return float(sim.data.qpos[self._hinge_qpos])

    def reset(self, sim, rng: np.random.Generator, ood: bool) -> None:
        yaw = rng.uniform(-np.deg2rad(20), np.deg2rad(20))
        hinge_xy = np.array([rng.uniform(0.5, 0.55), rng.uniform(-0.14, 0.08)])
        sim.model.body_pos[self._laptop] = [*hinge_xy, 0.0]
        sim.model.body_quat[self._laptop] = Rotation.from_euler("z", yaw).as_quat(scalar_first=True)
        sim.data.qpos[self._hinge_qpos] = rng.uniform(np.deg2rad(95), np.deg2rad(115))
        if ood:
            side = 1.0 if hinge_xy[1] < -0.03 else -1.0
            set_free_body_pose(
                sim, DISTRACTOR, [0.55, hinge_xy[1] + side * 0.3, 0.014], rng.uniform(-0.4, 0.4)
            )
        else:
            park_free_body(sim, DISTRACTOR)
        geoms = {
            name: [mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, f"{name}/geom")]
            for name in self.colors
        }
        self.set_colors(rng, ood, geoms)

    def stage_conditions(self, sim) -> list[bool]:
        angle = self.lid_angle(sim)
        return [angle < PUSH_ANGLE, angle < CLOSED_ANGLE]

    def _contact_pose(
        self, sim, angle: float, radius: float, across: float, style: MotionStyle, standoff: float
    ):
        """TCP pose whose fingertips are ``standoff`` off the lid's outer face, ``radius`` from the hinge."""
        R_laptop = sim.data.xmat[self._laptop].reshape(3, 3)
        hinge = sim.data.xpos[self._laptop] + R_laptop @ [0, 0, 2 * BASE_HALF[2]]
        R_lid = R_laptop @ Rotation.from_rotvec([0.0, -angle, 0.0]).as_matrix()  # opened about -y
        normal = R_lid @ [0, 0, 1]  # the outer face's normal (faces the robot when open)
        surface = hinge + R_lid @ [radius, across, 2 * LID_HALF[2]]
        # Fingers point into the face, tilted down towards the table (a natural, reachable push).
        z = -normal - APPROACH_DOWN_BLEND * np.array([0.0, 0.0, 1.0])
        z /= np.linalg.norm(z)
        # Closing axis along the hinge, in whichever direction the demonstrator's wrist prefers.
        hinge_yaw = np.arctan2(R_laptop[1, 1], R_laptop[0, 1])
        yaw = style.closing_yaw([hinge_yaw, hinge_yaw + np.pi])
        y = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        y = y - y.dot(z) * z
        y /= np.linalg.norm(y)
        R = np.stack([np.cross(y, z), y, z], axis=1)
        return pose(R, surface - z * PAD_TIP_OFFSET[style.embodiment] + normal * standoff)

    def expert_waypoints(self, sim, style: MotionStyle) -> Iterator[Waypoint]:
        radius = style.rng.uniform(0.12, 0.15)
        across = style.rng.uniform(-0.05, 0.05)
        angle = self.lid_angle(sim)
        pre_push = self._contact_pose(sim, angle, radius, across, style, 0.05)
        # Come over the top of the open lid (the arm may start on the screen side).
        over_the_top = pre_push.copy()
        over_the_top[2, 3] = max(pre_push[2, 3], sim.data.xpos[self._laptop][2] + LID_HALF[0] * 2) + 0.08
        yield Waypoint(over_the_top, 0.0, style.duration(1.4))
        yield Waypoint(pre_push, 0.0, style.duration(0.9))
        yield Waypoint(self._contact_pose(sim, angle, radius, across, style, 0.01), 0.0, style.duration(0.8))
        # Sweep along the hinge arc, re-reading the lid angle: each waypoint pushes 20 deg past where it is.
        target = angle
        while target > 0.0:
            target = max(0.0, min(target, self.lid_angle(sim)) - np.deg2rad(20))
            yield Waypoint(
                self._contact_pose(sim, target, radius, across, style, -PRESS_DEPTH),
                0.0,
                style.duration(0.55),
            )
        yield Waypoint(self._contact_pose(sim, 0.0, radius, across, style, -PRESS_DEPTH), 0.0, 0.3, hold=0.3)
        yield Waypoint(
            self._contact_pose(sim, 0.0, radius, across, style, 0.08), 0.0, style.duration(0.8), hold=0.4
        )
