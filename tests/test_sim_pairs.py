"""Paired renders are strictly aligned: the pseudo-robot gripper lands on the hand's fingertips."""

import numpy as np
import pytest

from lerobot_lidea.sim.alignment import chamfer_distance, cross_embodiment_alignment
from lerobot_lidea.sim.camera import D415Config
from lerobot_lidea.sim.experts import ScriptedExpert
from lerobot_lidea.sim.pairs import pseudo_robot, render_stage1_pair, render_stage2_pair
from lerobot_lidea.sim.scene import SimConfig, TabletopSim
from lerobot_lidea.sim.tasks import make_task

WIDTH, HEIGHT = 160, 120


@pytest.fixture(scope="module")
def human_sim_at_grasp():
    """A human stack demo stopped while the fingers hold the block."""
    sim = TabletopSim(make_task("stack"), SimConfig(camera=D415Config(width=WIDTH, height=HEIGHT)))
    rng = np.random.default_rng(5)
    sim.reset("human", rng)
    expert = ScriptedExpert(sim, rng)
    for _ in range(80):
        sim.apply_action(expert.act())
        if sim.grasped_body is not None:
            break
    assert sim.grasped_body is not None
    yield sim
    sim.close()


def test_pseudo_robot_gripper_lands_on_the_fingertips(human_sim_at_grasp):
    sim = human_sim_at_grasp
    keypoints = sim.hand_keypoints()
    tip_midpoint = (keypoints[4] + keypoints[8]) / 2
    state_before = sim.get_state()
    pair = render_stage1_pair(sim, real_like_rng=np.random.default_rng(0))
    np.testing.assert_array_equal(sim.get_state(), state_before)  # the human scene is restored
    # The triplet's third image: the same pseudo-robot state in the real-like style.
    assert pair.real_like_robot.shape == pair.second.shape
    assert np.abs(pair.real_like_robot.astype(float) - pair.second.astype(float)).mean() > 5.0
    np.testing.assert_array_equal(render_stage1_pair(sim).second, pair.second)
    assert pair.pseudo_robot.ik_position_error_m < 1e-3 and pair.pseudo_robot.ik_rotation_error_rad < 5e-3
    with pseudo_robot(sim, pair.pseudo_robot.T_base_tcp, pair.pseudo_robot.width) as posed:
        tcp = sim.tcp_pose()
        left = sim.data.xpos[sim.model.body("robot/left_finger").id]
        right = sim.data.xpos[sim.model.body("robot/right_finger").id]
        width = sim.gripper_width()
    assert np.linalg.norm(tcp[:3, 3] - tip_midpoint) < 0.002  # 3D, metres
    pixel_error = np.linalg.norm(
        sim.camera.project(tcp[None, :3, 3]) - sim.camera.project(tip_midpoint[None])
    )
    assert pixel_error < 1.0
    # The closing axis runs thumb tip -> index tip, and the pads open to the fitted width.
    closing = (keypoints[8] - keypoints[4]) / np.linalg.norm(keypoints[8] - keypoints[4])
    assert tcp[:3, 1] @ closing > 0.999
    assert width == pytest.approx(posed.width, abs=1e-6)
    assert np.linalg.norm(left - right) > 0  # two distinct finger bodies straddle the TCP
    # The images differ only around the agent; the ROI contains the gripper.
    u, v = sim.camera.project(tcp[None, :3, 3])[0]
    x_min, y_min, x_max, y_max = pair.roi_box
    assert x_min <= u <= x_max and y_min <= v <= y_max
    assert not np.array_equal(pair.first, pair.second)


def test_stage2_styles_share_the_geometry():
    sim = TabletopSim(make_task("close_lid"), SimConfig(camera=D415Config(width=WIDTH, height=HEIGHT)))
    try:
        rng = np.random.default_rng(0)
        sim.reset("robot", rng)
        robot_pixels = sim.render_geom_mask(sim.robot.geom_ids)
        rgba_before = sim.model.geom_rgba.copy()
        pair = render_stage2_pair(sim, rng)
        np.testing.assert_array_equal(sim.model.geom_rgba, rgba_before)  # style change undone
        np.testing.assert_array_equal(sim.render_geom_mask(sim.robot.geom_ids), robot_pixels)
        rendered, real_like = pair.first.astype(float), pair.second.astype(float)
        assert np.abs(rendered - real_like).mean() > 3  # a visible photometric gap
        # ... but the same picture: strongly correlated intensities.
        assert np.corrcoef(rendered.mean(-1).ravel(), real_like.mean(-1).ravel())[0, 1] > 0.8
    finally:
        sim.close()


def test_chamfer_distance_basics():
    points = np.random.default_rng(0).uniform(size=(200, 3))
    assert chamfer_distance(points, points) == 0.0
    assert chamfer_distance(points, points + [0.01, 0, 0]) == pytest.approx(0.01, rel=0.05)
    with pytest.raises(ValueError, match="non-empty"):
        chamfer_distance(points, np.zeros((0, 3)))


def test_filter_and_fill_aligns_the_two_embodiments(human_sim_at_grasp):
    result = cross_embodiment_alignment(human_sim_at_grasp)
    assert result.hybrid_chamfer_m < 0.012
    assert result.hybrid_chamfer_m < 0.6 * result.raw_chamfer_m
