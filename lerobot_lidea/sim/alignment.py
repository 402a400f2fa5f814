"""3D alignment evidence: hybrid clouds of a human frame and of the robot at the equivalent gripper pose.

For one simulated state, the human frame (hand visible, arm absent) and the robot frame (hand removed, arm
posed by IK at the virtual gripper fitted to the hand) are unprojected and passed through the foundation's
filter-and-fill (hand pixels / arm links removed, the canonical gripper filled in at the same TCP pose). The
symmetric Chamfer distance between the two hybrid clouds measures how embodiment-agnostic they are; the same
distance between the raw (unfiltered) clouds is the baseline.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.spatial import cKDTree

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry import FilterAndFillParams, RobotFilter, filter_and_fill, fit_gripper_to_hand
from lerobot_lidea.sim.pairs import pseudo_robot
from lerobot_lidea.sim.scene import TabletopSim


def chamfer_distance(points_a: np.ndarray, points_b: np.ndarray) -> float:
    """Symmetric Chamfer distance (m): mean nearest-neighbour distance a->b plus b->a, halved."""
    if len(points_a) == 0 or len(points_b) == 0:
        raise ValueError(
            f"chamfer_distance needs non-empty clouds, got {len(points_a)} and {len(points_b)} points"
        )
    a_to_b, _ = cKDTree(points_b).query(points_a)
    b_to_a, _ = cKDTree(points_a).query(points_b)
    return float((a_to_b.mean() + b_to_a.mean()) / 2)


@cache
def _robot_filter(urdf_path: str, margin: float) -> RobotFilter:
    return RobotFilter.from_urdf(urdf_path, margin=margin)


@dataclass
class AlignmentResult:
    hybrid_chamfer_m: float  # filter-and-fill clouds of the two embodiments
    raw_chamfer_m: float  # the unfiltered clouds (the embodiment-specific geometry left in)
    num_points_human: int
    num_points_robot: int


def cross_embodiment_alignment(
    sim: TabletopSim, params: FilterAndFillParams | None = None, robot_margin: float = 0.01
) -> AlignmentResult:
    """Compare the human frame in ``sim`` (human embodiment) with the robot at the fitted gripper pose."""
    if sim.embodiment is not Embodiment.HUMAN:
        raise ValueError("cross_embodiment_alignment needs a scene in the human embodiment")
    params = params or FilterAndFillParams()
    raw_params = FilterAndFillParams(
        workspace_min=params.workspace_min,
        workspace_max=params.workspace_max,
        voxel_size=params.voxel_size,
        filter_robot=False,
        filter_human=False,
        fill=False,
    )
    K, T_base_cam = sim.camera.K, sim.camera.T_base_cam
    human_frame = sim.render(depth=True, hand_mask=True)
    T_base_tcp, width = fit_gripper_to_hand(sim.hand_keypoints())
    with pseudo_robot(sim, T_base_tcp, width) as posed:
        robot_depth = sim.render(depth=True, hand_mask=False)["depth"]
    robot_filter = _robot_filter(sim.config.urdf_path, robot_margin)

    def clouds(depth, embodiment, **kwargs):
        common = dict(depth=depth, K=K, T_base_cam=T_base_cam, T_base_tcp=T_base_tcp, width=width)
        hybrid = filter_and_fill(**common, embodiment=embodiment, params=params, **kwargs)
        raw = filter_and_fill(**common, embodiment=embodiment, params=raw_params, **kwargs)
        return hybrid.points, raw.points

    human_hybrid, human_raw = clouds(
        human_frame["depth"], Embodiment.HUMAN, hand_mask=human_frame["hand_mask"]
    )
    robot_hybrid, robot_raw = clouds(
        robot_depth, Embodiment.ROBOT, joint_positions=posed.joints, robot_filter=robot_filter
    )
    return AlignmentResult(
        hybrid_chamfer_m=chamfer_distance(human_hybrid, robot_hybrid),
        raw_chamfer_m=chamfer_distance(human_raw, robot_raw),
        num_points_human=len(human_hybrid),
        num_points_robot=len(robot_hybrid),
    )
