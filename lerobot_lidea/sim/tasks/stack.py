"""Stack (the paper's 6-DoF pick-and-place): pick the small block and place it on the large one.

Stages: I "pick" = the small block is held by both fingers and lifted 2 cm off the table;
II "place" = it rests on top of the large block (centred within 2.5 cm, released, at rest).
OOD: the small block is pink instead of blue and a blue block of the same size stands by as a distractor.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.sim.appearance import ObjectColor
from lerobot_lidea.sim.motion import (
    MotionStyle,
    Waypoint,
    pose,
    top_down_rotation,
    wrap_angle,
)
from lerobot_lidea.sim.tasks.base import (
    TabletopTask,
    add_box_body,
    body_yaw,
    park_free_body,
    sample_separated_xy,
    set_free_body_pose,
)

PICK, BASE, DISTRACTOR = "cube_pick", "cube_base", "cube_distractor"
PICK_HALF, BASE_HALF = 0.0225, 0.03
WORKSPACE_LOW, WORKSPACE_HIGH = (0.42, -0.22), (0.64, 0.16)
LIFT_HEIGHT = 0.02
PLACE_TOLERANCE_XY = 0.025


class StackTask(TabletopTask):
    name = "stack"
    description = "Pick up the blue block and stack it on the yellow block."
    stage_names = ("pick", "place")
    max_episode_steps = 160
    graspable_bodies = (PICK,)
    interaction_bodies = (PICK, BASE)
    colors = {
        PICK: ObjectColor(training=(0.15, 0.35, 0.85), novel=(0.95, 0.42, 0.72)),
        BASE: ObjectColor(training=(0.92, 0.72, 0.15)),
        DISTRACTOR: ObjectColor(training=(0.15, 0.35, 0.85)),
    }

    def build(self, spec: mujoco.MjSpec) -> None:
        add_box_body(spec, PICK, [PICK_HALF] * 3, mass=0.08, rgba=[*self.colors[PICK].training, 1])
        add_box_body(spec, BASE, [BASE_HALF] * 3, mass=0.4, rgba=[*self.colors[BASE].training, 1])
        add_box_body(
            spec, DISTRACTOR, [PICK_HALF] * 3, mass=0.08, rgba=[*self.colors[DISTRACTOR].training, 1]
        )

    def reset(self, sim, rng: np.random.Generator, ood: bool) -> None:
        n_objects = 3 if ood else 2
        xy = sample_separated_xy(rng, WORKSPACE_LOW, WORKSPACE_HIGH, n_objects, min_distance=0.12)
        set_free_body_pose(sim, PICK, [*xy[0], PICK_HALF], rng.uniform(-np.pi / 4, np.pi / 4))
        set_free_body_pose(sim, BASE, [*xy[1], BASE_HALF], rng.uniform(-np.pi / 4, np.pi / 4))
        if ood:
            set_free_body_pose(sim, DISTRACTOR, [*xy[2], PICK_HALF], rng.uniform(-np.pi / 4, np.pi / 4))
        else:
            park_free_body(sim, DISTRACTOR)
        geoms = {
            name: [mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, f"{name}/geom")]
            for name in self.colors
        }
        self.set_colors(rng, ood, geoms)

    def stage_conditions(self, sim) -> list[bool]:
        pick = sim.data.xpos[sim.body_id(PICK)]
        base = sim.data.xpos[sim.body_id(BASE)]
        grasped = sim.is_grasping(PICK)
        lifted = grasped and pick[2] - PICK_HALF > LIFT_HEIGHT
        on_top = (
            np.linalg.norm(pick[:2] - base[:2]) < PLACE_TOLERANCE_XY
            and abs(pick[2] - (base[2] + BASE_HALF + PICK_HALF)) < 0.01
        )
        body = sim.body_id(PICK)
        joint = sim.model.body_jntadr[body]
        speed = np.linalg.norm(sim.data.qvel[sim.model.jnt_dofadr[joint] : sim.model.jnt_dofadr[joint] + 3])
        placed = (
            on_top and not grasped and not sim.contacts_between(sim.agent_geom_ids(), body) and speed < 0.05
        )
        return [bool(lifted), bool(placed)]

    def expert_waypoints(self, sim, style: MotionStyle) -> Iterator[Waypoint]:
        human = style.embodiment is Embodiment.HUMAN
        open_width = style.rng.uniform(0.07, 0.08) if human else 0.085
        pick = sim.data.xpos[sim.body_id(PICK)].copy()
        yaw = style.closing_yaw([body_yaw(sim, PICK) + k * np.pi / 2 for k in range(4)])
        R = style.tilt(top_down_rotation(yaw))
        hover = style.rng.uniform(0.08, 0.12)
        # A hand pinches the upper half of the faces, so that its curled fingers stay above the block.
        grasp = pick + np.r_[style.jitter()[:2], 0.007 if human else 0.002]
        yield Waypoint(pose(R, grasp + [0, 0, hover]), open_width, style.duration(1.8))
        yield Waypoint(pose(R, grasp), open_width, style.duration(1.0), hold=0.2)
        yield Waypoint(pose(R, grasp), 0.0, style.duration(0.6), hold=0.3)
        yield Waypoint(pose(R, grasp + [0, 0, 0.12]), 0.0, style.duration(1.0))

        # Re-plan the placement from the live scene: the block may have shifted in the grasp.
        T_tcp = sim.agent_tcp_pose()
        pick_in_tcp = np.linalg.inv(T_tcp) @ np.r_[sim.data.xpos[sim.body_id(PICK)], 1.0]
        base = sim.data.xpos[sim.body_id(BASE)].copy()
        relative_yaw = wrap_angle(body_yaw(sim, BASE) - body_yaw(sim, PICK))
        relative_yaw = (relative_yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4  # cubes: align modulo 90 deg
        R_place = Rotation.from_euler("z", relative_yaw).as_matrix() @ T_tcp[:3, :3]
        block_target = base + [0, 0, BASE_HALF + PICK_HALF + 0.004]
        tcp_target = block_target - R_place @ pick_in_tcp[:3] + style.jitter() * [1, 1, 0]
        yield Waypoint(pose(R_place, tcp_target + [0, 0, 0.06]), 0.0, style.duration(1.5))
        yield Waypoint(pose(R_place, tcp_target), 0.0, style.duration(0.9), hold=0.2)
        yield Waypoint(pose(R_place, tcp_target), open_width, style.duration(0.5), hold=0.3)
        yield Waypoint(pose(R_place, tcp_target + [0, 0, 0.1]), open_width, style.duration(0.8), hold=0.5)
