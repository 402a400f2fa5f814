"""Prepare Bread (the paper's long-horizon task): toast out of the toaster, onto the plate, then the stove on.

The toaster (a slot the toast stands in), the plate and the stove (with a spring-loaded push button) are
placed at random non-overlapping poses each episode, like the paper's varying toaster / plate / stove
positions.
Stages: I "take" = the toast is held and lifted clear of the toaster; II "plate" = it rests on the plate,
released; III "stove" = the stove's button is pressed.
OOD: dark rye toast instead of white bread, with a white-bread slice lying on the table as a distractor.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.sim.appearance import ObjectColor
from lerobot_lidea.sim.motion import MotionStyle, Waypoint, pose, top_down_rotation
from lerobot_lidea.sim.tasks.base import (
    TabletopTask,
    add_box_body,
    body_yaw,
    park_free_body,
    sample_separated_xy,
    set_free_body_pose,
)

TOAST, TOASTER, PLATE, STOVE, BUTTON, DISTRACTOR = (
    "toast",
    "toaster",
    "plate",
    "stove",
    "stove/button",
    "toast_distractor",
)
TOAST_HALF = (0.045, 0.008, 0.0475)  # x: width, y: thickness, z: height (standing in the slot)
TOASTER_HALF = (0.075, 0.05, 0.06)
SLOT_HALF = (0.055, 0.016)  # slot half length (x) and half width (y)
SLOT_FLOOR_Z = 0.075
PLATE_RADIUS, PLATE_HALF_HEIGHT = 0.08, 0.006
STOVE_HALF = (0.08, 0.08, 0.0075)
BUTTON_RADIUS, BUTTON_HALF_HEIGHT, BUTTON_TRAVEL = 0.018, 0.006, 0.008
PAD_TIP_OFFSET = {Embodiment.ROBOT: 0.01875, Embodiment.HUMAN: 0.0065}
WORKSPACE_LOW, WORKSPACE_HIGH = (0.38, -0.32), (0.66, 0.22)


class PrepareBreadTask(TabletopTask):
    name = "prepare_bread"
    description = "Take the toast out of the toaster, put it on the plate, then switch the stove on."
    stage_names = ("take", "plate", "stove")
    max_episode_steps = 240
    graspable_bodies = (TOAST,)
    interaction_bodies = (TOAST, BUTTON)
    colors = {
        TOAST: ObjectColor(training=(0.9, 0.72, 0.42), novel=(0.42, 0.24, 0.12)),
        DISTRACTOR: ObjectColor(training=(0.9, 0.72, 0.42)),
        TOASTER: ObjectColor(training=(0.78, 0.8, 0.82)),
        PLATE: ObjectColor(training=(0.95, 0.95, 0.93)),
        STOVE: ObjectColor(training=(0.12, 0.12, 0.13)),
    }

    def build(self, spec: mujoco.MjSpec) -> None:
        add_box_body(
            spec,
            TOAST,
            TOAST_HALF,
            mass=0.03,
            rgba=[*self.colors[TOAST].training, 1],
            friction=(1.2, 0.01, 0.001),
        )
        add_box_body(
            spec, DISTRACTOR, (0.045, 0.045, 0.008), mass=0.03, rgba=[*self.colors[DISTRACTOR].training, 1]
        )
        toaster = spec.worldbody.add_body(name=TOASTER)
        hx, hy, hz = TOASTER_HALF
        sx, sy = SLOT_HALF
        wall_rgba = [*self.colors[TOASTER].training, 1]
        walls = [  # (half size, centre): two long walls, two end walls, the slot floor block
            ((hx, (hy - sy) / 2, hz), (0, (hy + sy) / 2, hz)),
            ((hx, (hy - sy) / 2, hz), (0, -(hy + sy) / 2, hz)),
            (((hx - sx) / 2, sy, hz), ((hx + sx) / 2, 0, hz)),
            (((hx - sx) / 2, sy, hz), (-(hx + sx) / 2, 0, hz)),
            ((sx, sy, SLOT_FLOOR_Z / 2), (0, 0, SLOT_FLOOR_Z / 2)),
        ]
        for i, (half, center) in enumerate(walls):
            toaster.add_geom(
                name=f"{TOASTER}/geom{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=half,
                pos=center,
                rgba=wall_rgba,
            )
        plate = spec.worldbody.add_body(name=PLATE)
        plate.add_geom(
            name=f"{PLATE}/geom",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[PLATE_RADIUS, PLATE_HALF_HEIGHT, 0],
            pos=[0, 0, PLATE_HALF_HEIGHT],
            rgba=[*self.colors[PLATE].training, 1],
        )
        stove = spec.worldbody.add_body(name=STOVE)
        stove.add_geom(
            name=f"{STOVE}/geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=STOVE_HALF,
            pos=[0, 0, STOVE_HALF[2]],
            rgba=[*self.colors[STOVE].training, 1],
        )
        stove.add_geom(  # the hob ring
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.045, 0.001, 0],
            pos=[-0.015, 0, 2 * STOVE_HALF[2]],
            rgba=[0.55, 0.1, 0.05, 1],
            contype=0,
            conaffinity=0,
        )
        button = stove.add_body(name=BUTTON, pos=[0.05, 0.05, 2 * STOVE_HALF[2] + BUTTON_HALF_HEIGHT])
        button.add_joint(
            name=f"{BUTTON}/joint",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, 0, 1],
            range=[-BUTTON_TRAVEL, 0.0],
            stiffness=[40.0, 0.0, 0.0],
            damping=[2.0, 0.0, 0.0],
        )
        # The stove is static (welded to the world), so MuJoCo's parent-child filter does not apply.
        spec.add_exclude(bodyname1=STOVE, bodyname2=BUTTON)
        button.add_geom(
            name=f"{BUTTON}/geom",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[BUTTON_RADIUS, BUTTON_HALF_HEIGHT, 0],
            mass=0.01,
            rgba=[0.85, 0.15, 0.1, 1],
        )

    def bind(self, model: mujoco.MjModel) -> None:
        super().bind(model)
        self._static = {
            name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in (TOASTER, PLATE, STOVE)
        }
        self._button_qpos = model.jnt_qposadr[
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{BUTTON}/joint")
        ]

    def reset(self, sim, rng: np.random.Generator, ood: bool) -> None:
        xy = sample_separated_xy(rng, WORKSPACE_LOW, WORKSPACE_HIGH, 4 if ood else 3, min_distance=0.2)
        for body, position in zip(self._static.values(), xy, strict=False):
            yaw = rng.uniform(-np.deg2rad(20), np.deg2rad(20))
            sim.model.body_pos[body] = [*position, 0.0]
            sim.model.body_quat[body] = Rotation.from_euler("z", yaw).as_quat(scalar_first=True)
        mujoco.mj_kinematics(sim.model, sim.data)
        toaster_yaw = body_yaw(sim, TOASTER)
        toast_center = sim.data.xpos[self._static[TOASTER]] + [0, 0, SLOT_FLOOR_Z + TOAST_HALF[2] + 0.001]
        set_free_body_pose(sim, TOAST, toast_center, toaster_yaw)
        if ood:
            set_free_body_pose(sim, DISTRACTOR, [*xy[3], 0.008], rng.uniform(-np.pi, np.pi))
        else:
            park_free_body(sim, DISTRACTOR)
        geoms = {
            name: list(np.flatnonzero(sim.model.geom_bodyid == sim.body_id(name))) for name in self.colors
        }
        self.set_colors(rng, ood, geoms)

    def stage_conditions(self, sim) -> list[bool]:
        toast_id = sim.body_id(TOAST)
        toast = sim.data.xpos[toast_id]
        grasped = sim.is_grasping(TOAST)
        toaster_top = 2 * TOASTER_HALF[2]
        # Lowest point of the toast (it may be tilted): its centre minus the half extents along z.
        R = sim.data.xmat[toast_id].reshape(3, 3)
        toast_bottom = toast[2] - np.abs(R[2]) @ TOAST_HALF
        taken = grasped and toast_bottom > toaster_top + 0.01
        plate = sim.data.xpos[self._static[PLATE]]
        joint = sim.model.body_jntadr[toast_id]
        speed = np.linalg.norm(sim.data.qvel[sim.model.jnt_dofadr[joint] : sim.model.jnt_dofadr[joint] + 3])
        on_plate = (
            np.linalg.norm(toast[:2] - plate[:2]) < PLATE_RADIUS
            and bool(
                sim.contacts_between(np.flatnonzero(sim.model.geom_bodyid == toast_id), self._static[PLATE])
            )
            and not grasped
            and speed < 0.05
        )
        pressed = sim.data.qpos[self._button_qpos] < -0.5 * BUTTON_TRAVEL
        return [bool(taken), bool(on_plate), bool(pressed)]

    def expert_waypoints(self, sim, style: MotionStyle) -> Iterator[Waypoint]:
        open_width = style.rng.uniform(0.05, 0.06)
        toast = sim.data.xpos[sim.body_id(TOAST)].copy()
        toaster_yaw = body_yaw(sim, TOASTER)
        yaw = style.closing_yaw([toaster_yaw + np.pi / 2, toaster_yaw - np.pi / 2])
        R = style.tilt(top_down_rotation(yaw))
        # Pads 2 cm below the crust; a hand pinches higher so that its curled fingers stay above the toast.
        below_top = 0.012 if style.embodiment is Embodiment.HUMAN else 0.02
        grasp = toast + [0, 0, TOAST_HALF[2] - below_top] + style.jitter() * [1, 0.3, 0]
        yield Waypoint(
            pose(R, grasp + [0, 0, style.rng.uniform(0.08, 0.11)]), open_width, style.duration(1.8)
        )
        yield Waypoint(pose(R, grasp), open_width, style.duration(0.9), hold=0.2)
        yield Waypoint(pose(R, grasp), 0.0, style.duration(0.6), hold=0.3)
        lifted = grasp + [0, 0, 0.13]
        yield Waypoint(pose(R, lifted), 0.0, style.duration(1.0))

        T_tcp = sim.agent_tcp_pose()
        toast_in_tcp = np.linalg.inv(T_tcp) @ np.r_[sim.data.xpos[sim.body_id(TOAST)], 1.0]
        plate = sim.data.xpos[self._static[PLATE]]
        toast_target = plate + [0, 0, 2 * PLATE_HALF_HEIGHT + TOAST_HALF[2] + 0.003]
        place = toast_target - T_tcp[:3, :3] @ toast_in_tcp[:3] + style.jitter() * [1, 1, 0]
        yield Waypoint(pose(T_tcp[:3, :3], place + [0, 0, 0.06]), 0.0, style.duration(1.6))
        yield Waypoint(pose(T_tcp[:3, :3], place), 0.0, style.duration(0.8), hold=0.2)
        yield Waypoint(pose(T_tcp[:3, :3], place), open_width, style.duration(0.5), hold=0.2)
        yield Waypoint(pose(T_tcp[:3, :3], place + [0, 0, 0.08]), open_width, style.duration(0.7))

        button = sim.data.xpos[sim.body_id(BUTTON)] + [0, 0, BUTTON_HALF_HEIGHT]
        R_press = style.tilt(top_down_rotation(style.preferred_closing_yaw))
        press = button + [0, 0, PAD_TIP_OFFSET[style.embodiment] - BUTTON_TRAVEL - 0.002]
        # Travel high enough to clear the toaster, then come down onto the button.
        yield Waypoint(pose(R_press, press + [0, 0, 0.22]), 0.0, style.duration(1.3))
        yield Waypoint(pose(R_press, press + [0, 0, 0.07]), 0.0, style.duration(0.7))
        yield Waypoint(pose(R_press, press), 0.0, style.duration(0.7), hold=0.3)
        yield Waypoint(pose(R_press, press + [0, 0, 0.08]), 0.0, style.duration(0.7), hold=0.3)
