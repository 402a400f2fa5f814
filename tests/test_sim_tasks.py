"""Staged success logic of the tasks (object states set directly), OOD scenes, and the hand model."""

import mujoco
import numpy as np
import pytest

from lerobot_lidea.geometry import fit_gripper_to_hand
from lerobot_lidea.sim.camera import D415Config
from lerobot_lidea.sim.scene import SimConfig, TabletopSim, default_hand_skeleton
from lerobot_lidea.sim.tasks import StageTracker, make_task
from lerobot_lidea.sim.tasks.base import set_free_body_pose
from lerobot_lidea.sim.tasks.close_lid import HINGE
from lerobot_lidea.sim.tasks.prepare_bread import BUTTON, PLATE, TOAST
from lerobot_lidea.sim.tasks.stack import BASE, BASE_HALF, DISTRACTOR, PICK, PICK_HALF

SMALL = SimConfig(camera=D415Config(width=64, height=48))


def _sim(task: str, embodiment: str = "robot", seed: int = 0, ood: bool = False) -> TabletopSim:
    sim = TabletopSim(make_task(task), SMALL)
    sim.reset(embodiment, np.random.default_rng(seed), ood=ood)
    return sim


def _settle(sim: TabletopSim, steps: int = 300) -> None:
    for _ in range(steps):
        mujoco.mj_step(sim.model, sim.data)


def test_stage_tracker_is_progressive():
    tracker = StageTracker(("a", "b", "c"))
    assert tracker.update([False, True, True]) == [False, False, False]  # later stages need earlier ones
    assert tracker.update([True, False, False]) == [True, False, False]
    assert tracker.update([False, True, False]) == [True, True, False]  # reached stages stay reached
    assert tracker.update([False, False, True]) == [True, True, True]
    with pytest.raises(ValueError, match="expected 3"):
        tracker.update([True])


def test_stack_stages_from_object_states():
    sim = _sim("stack")
    assert sim.task.stage_conditions(sim) == [False, False]
    base = sim.data.xpos[sim.body_id(BASE)].copy()
    set_free_body_pose(sim, PICK, base + [0, 0, BASE_HALF + PICK_HALF + 0.001], 0.3)
    _settle(sim)
    assert sim.task.stage_conditions(sim) == [False, True]  # stacked and released
    set_free_body_pose(sim, PICK, base + [0.06, 0.06, PICK_HALF - BASE_HALF], 0.0)  # next to it, on the table
    _settle(sim)
    assert sim.task.stage_conditions(sim) == [False, False]


def test_close_lid_stages_from_the_hinge_angle():
    sim = _sim("close_lid")
    hinge = sim.model.jnt_qposadr[sim.model.joint(HINGE).id]
    for angle_deg, expected in ((105, [False, False]), (50, [True, False]), (2, [True, True])):
        sim.data.qpos[hinge] = np.deg2rad(angle_deg)
        mujoco.mj_forward(sim.model, sim.data)
        assert sim.task.stage_conditions(sim) == expected, angle_deg
    sim.data.qpos[hinge] = np.deg2rad(100)
    _settle(sim, 200)
    assert np.rad2deg(sim.data.qpos[hinge]) > 95  # hinge friction holds the open lid


def test_prepare_bread_stages_from_object_states():
    sim = _sim("prepare_bread")
    assert sim.task.stage_conditions(sim) == [False, False, False]  # toast still in the toaster
    plate = sim.data.xpos[sim.body_id(PLATE)].copy()
    set_free_body_pose(sim, TOAST, plate + [0, 0, 0.03], 0.0)
    _settle(sim)
    assert sim.task.stage_conditions(sim)[1]  # fell over onto the plate, at rest
    button = sim.model.jnt_qposadr[sim.model.body(BUTTON).jntadr[0]]
    sim.data.qpos[button] = -0.007
    mujoco.mj_forward(sim.model, sim.data)
    assert sim.task.stage_conditions(sim)[2]


def test_ood_adds_a_training_colour_distractor_and_recolours_the_target():
    normal, ood = _sim("stack", seed=3), _sim("stack", seed=3, ood=True)
    assert normal.data.xpos[normal.body_id(DISTRACTOR)][2] < -0.5  # parked under the table
    assert ood.data.xpos[ood.body_id(DISTRACTOR)][2] == pytest.approx(PICK_HALF, abs=0.003)
    rgb = {s: s.model.geom_rgba[s.model.geom(f"{PICK}/geom").id, :3] for s in (normal, ood)}
    distractor = ood.model.geom_rgba[ood.model.geom(f"{DISTRACTOR}/geom").id, :3]
    assert rgb[normal][2] > rgb[normal][0]  # training: blue
    assert rgb[ood][0] > rgb[ood][2]  # novel: pink
    assert distractor[2] > distractor[0]  # distractor: the training blue


def test_randomisation_changes_object_poses_and_lighting():
    a, b = _sim("stack", seed=0), _sim("stack", seed=1)
    assert not np.allclose(a.data.xpos[a.body_id(PICK)], b.data.xpos[b.body_id(PICK)])
    assert not np.allclose(a.model.light_dir, b.model.light_dir)


@pytest.mark.parametrize("width", [0.0, 0.03, 0.085])
def test_hand_keypoints_realise_the_commanded_virtual_gripper(width):
    skeleton = default_hand_skeleton()
    T = np.eye(4)
    T[:3, :3] = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
    T[:3, 3] = [0.5, -0.1, 0.05]
    keypoints, _ = skeleton.keypoints_for_gripper(T, width)
    T_fit, width_fit = fit_gripper_to_hand(keypoints)
    np.testing.assert_allclose(T_fit, T, atol=2e-5)
    assert width_fit == pytest.approx(width, abs=1e-5)
    bones = np.linalg.norm(
        keypoints[1:] - keypoints[[0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19]],
        axis=1,
    )
    assert bones.min() > 0.015 and bones.max() < 0.11  # a human-sized hand (metres)
