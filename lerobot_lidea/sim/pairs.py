"""Strictly paired images for the two distillation stages, rendered from one simulator state each.

Stage 1 (human -> pseudo-robot): a human demonstration frame, and the same state with the hand hidden and the
Rizon 4 + 2F-85 posed by IK at the virtual gripper fitted to the hand (``fit_gripper_to_hand``), gripper open
to the fitted width. Only the arm's configuration is changed for the second render (kinematics, no physics
step), and the state is restored afterwards, so both images show exactly the same scene.

Stage 2 (pseudo-robot -> robot): a robot demonstration frame rendered in the simulator's ``rendered`` style
and in the ``real_like`` style (materials, lights and a camera response standing in for the sim-to-real gap).

Every frame carries the Region-of-Interaction box: the projected bounding box of the gripper pads and of the
nearest task object within reach, padded by a margin.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry import fit_gripper_to_hand, roi
from lerobot_lidea.sim.appearance import RenderStyle, real_camera_response
from lerobot_lidea.sim.scene import ROBOT_PREFIX, TabletopSim


@dataclass
class PseudoRobotPose:
    """Where the pseudo-robot was posed: the fitted gripper, the arm's IK solution and its TCP error."""

    T_base_tcp: np.ndarray
    width: float
    joints: np.ndarray
    ik_position_error_m: float
    ik_rotation_error_rad: float


@contextlib.contextmanager
def pseudo_robot(
    sim: TabletopSim, T_base_tcp: np.ndarray, width: float, q_start=None
) -> Iterator[PseudoRobotPose]:
    """Temporarily replace the hand by the arm posed (IK) at ``T_base_tcp``, the gripper at ``width``."""
    saved_state = sim.get_state()
    saved_embodiment = sim.embodiment
    q_start = sim.joint_positions() if q_start is None else q_start
    ik = sim.controller.solve(T_base_tcp, q_start)
    try:
        sim.robot_model.pose(sim.model, sim.data, ik.joints, width, prefix=ROBOT_PREFIX)
        mujoco.mj_forward(sim.model, sim.data)
        sim.set_visible(robot=True, hand=False)
        yield PseudoRobotPose(T_base_tcp, width, ik.joints, ik.position_error_m, ik.rotation_error_rad)
    finally:
        sim.set_state(saved_state)
        sim.set_embodiment(saved_embodiment)


def roi_box(sim: TabletopSim, T_base_tcp: np.ndarray, width: float) -> np.ndarray:
    """The RoInt box (:func:`lerobot_lidea.geometry.roi.roi_box`) of the gripper pads at ``T_base_tcp`` and
    the nearest interacted object within reach."""
    objects = (_body_box_corners(sim, sim.body_id(name)) for name in sim.task.interaction_bodies)
    nearest = roi.nearest_object_corners(objects, T_base_tcp[:3, 3])
    return roi.roi_box(sim.camera, T_base_tcp, width, nearest)


def _body_box_corners(sim: TabletopSim, body_id: int) -> np.ndarray:
    """World-frame corners of the bounding boxes of a body's geoms."""
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for geom in np.flatnonzero(sim.model.geom_bodyid == body_id):
        center, half = sim.model.geom_aabb[geom, :3], sim.model.geom_aabb[geom, 3:]
        local = center + signs * half
        R = sim.data.geom_xmat[geom].reshape(3, 3)
        corners.append(local @ R.T + sim.data.geom_xpos[geom])
    return np.concatenate(corners)


@dataclass
class PairFrame:
    first: np.ndarray  # stage 1: human image; stage 2: pseudo-robot (rendered style) image
    second: np.ndarray  # stage 1: pseudo-robot image; stage 2: robot (real-like style) image
    roi_box: np.ndarray
    pseudo_robot: PseudoRobotPose | None = None
    # Stage 1 with ``real_like_rng``: the pseudo-robot state in the real-like style (a transitive triplet).
    real_like_robot: np.ndarray | None = None


def render_real_like(sim: TabletopSim, rng: np.random.Generator) -> np.ndarray:
    """The current state in the real-like style, through the simulated camera response."""
    with sim.appearance.styled(RenderStyle.REAL_LIKE):
        return real_camera_response(sim.render(depth=False, hand_mask=False)["rgb"], rng)


def render_stage1_pair(
    sim: TabletopSim, q_start=None, real_like_rng: np.random.Generator | None = None
) -> PairFrame:
    """Human frame + pseudo-robot at the fitted virtual gripper (``sim`` must be in the human embodiment);
    with ``real_like_rng`` also that pseudo-robot state in the real-like style."""
    if sim.embodiment is not Embodiment.HUMAN:
        raise ValueError("stage-1 pairs are rendered from a human-embodiment scene")
    human = sim.render(depth=False, hand_mask=False)["rgb"]
    T_base_tcp, width = fit_gripper_to_hand(sim.hand_keypoints())
    with pseudo_robot(sim, T_base_tcp, width, q_start) as posed:
        robot = sim.render(depth=False, hand_mask=False)["rgb"]
        real_like = render_real_like(sim, real_like_rng) if real_like_rng is not None else None
    return PairFrame(human, robot, roi_box(sim, T_base_tcp, width), posed, real_like)


def render_stage2_pair(sim: TabletopSim, rng: np.random.Generator) -> PairFrame:
    """The robot's current configuration in the rendered style and in the real-like style."""
    if sim.embodiment is not Embodiment.ROBOT:
        raise ValueError("stage-2 pairs are rendered from a robot-embodiment scene")
    rendered = sim.render(depth=False, hand_mask=False)["rgb"]
    return PairFrame(rendered, render_real_like(sim, rng), roi_box(sim, sim.tcp_pose(), sim.gripper_width()))
