"""The policy serves an arm that is not the Rizon 4: a generic 6-DoF arm with a parallel gripper.

The arm's URDF (``lerobot_lidea/assets/generic6_parallel_gripper.urdf``) has other joint names, another DoF
count and other link geometry. Its synthetic scene (the arm above a table, seen from above) is rendered into a
depth image from the URDF's collision geometry posed by yourdfpy, independently of the robot filter's
pytorch-kinematics chain.
"""

import json
from pathlib import Path

import draccus
import numpy as np
import pytest
import torch
import yourdfpy
from lerobot.configs.train import TrainPipelineConfig
from lerobot.policies.factory import make_pre_post_processors
from lerobot.processor import PolicyProcessorPipeline
from scipy.spatial import cKDTree

import lerobot_policy_lidea  # noqa: F401  (registers the plugin)
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.raw_arm_layout import (
    TCP_NAMES,
    extrinsics_names,
    intrinsics_names,
    position_names,
    raw_state_names,
)
from lerobot_lidea.geometry.fill import robot_joint_vector
from lerobot_lidea.geometry.gripper_template import GripperTemplate
from lerobot_lidea.geometry.robot_filter import RobotFilter
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector
from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.processors.raw_arm_observation import RawArmObservationStep

ROOT = Path(__file__).resolve().parents[1]
ARM_URDF = ROOT / "lerobot_lidea" / "assets" / "generic6_parallel_gripper.urdf"
TINY_PRESET = ROOT / "configs" / "lidea_tiny.yaml"
ARM_JOINTS = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
Q = np.array(
    [0.3, 0.6, 1.2, 0.9, 0.4, -0.5]
)  # reaching forward and down: the gripper ~0.25 m above the table
WIDTH = 0.05  # m
MARGIN = 0.01  # m, the robot filter's margin
# Top-down camera 1.6 m above the table (z = 0): optical axis = -z of the base, image x = base x.
HEIGHT, IMAGE_WIDTH = 120, 160
K = np.array([[200.0, 0.0, 79.5], [0.0, 200.0, 59.5], [0.0, 0.0, 1.0]])
T_BASE_CAM = np.array([[1.0, 0, 0, 0.45], [0, -1.0, 0, 0.0], [0, 0, -1.0, 1.6], [0, 0, 0, 1.0]])


def arm_surface(q: np.ndarray, width: float, spacing: float = 0.003) -> np.ndarray:
    """(N, 3) base-frame points sampled on the arm's collision surfaces at joints ``q``, gripper ``width``."""
    urdf = yourdfpy.URDF.load(str(ARM_URDF), build_collision_scene_graph=True, load_collision_meshes=True)
    urdf.update_cfg(dict(zip(ARM_JOINTS, q, strict=True)) | {"finger_joint": width / 2})
    mesh = urdf.collision_scene.to_geometry()
    points, _ = mesh.sample(int(mesh.area / spacing**2), return_index=True, seed=0)
    return np.asarray(points)


def render_depth_mm(arm: np.ndarray) -> np.ndarray:
    """(H, W) uint16 depth (mm) of the table plane with the arm's surface points z-buffered in front."""
    depth = np.full((HEIGHT, IMAGE_WIDTH), 1.6)
    p_cam = (arm - T_BASE_CAM[:3, 3]) @ T_BASE_CAM[:3, :3]
    uv = np.rint(p_cam[:, :2] / p_cam[:, 2:] * K[[0, 1], [0, 1]] + K[:2, 2]).astype(int)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < IMAGE_WIDTH) & (uv[:, 1] >= 0) & (uv[:, 1] < HEIGHT)
    np.minimum.at(depth, (uv[inside, 1], uv[inside, 0]), p_cam[inside, 2])
    return np.rint(depth * 1000).astype(np.uint16)


@pytest.fixture(scope="module")
def robot_filter() -> RobotFilter:
    return RobotFilter.from_urdf(ARM_URDF, margin=MARGIN)


@pytest.fixture(scope="module")
def arm() -> np.ndarray:
    return arm_surface(Q, WIDTH)


def test_robot_filter_removes_the_second_arm_and_keeps_the_table(robot_filter, arm):
    assert robot_filter.joint_names == (*ARM_JOINTS, "finger_joint")
    x, y = np.meshgrid(np.arange(0.0, 1.2, 0.01), np.arange(-0.6, 0.6, 0.01))
    table = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    table = table[cKDTree(arm).query(table)[0] > 2 * MARGIN]
    q = robot_joint_vector(robot_filter, Q, WIDTH)
    mask = robot_filter.robot_mask(np.concatenate([arm, table]), q)
    assert mask[: len(arm)].all(), f"{(~mask[: len(arm)]).sum()} of {len(arm)} arm points kept"
    assert not mask[len(arm) :].any(), f"{mask[len(arm) :].sum()} table points removed"
    # The mask follows the joints: the same points are mostly free with the arm elsewhere.
    moved = robot_joint_vector(robot_filter, Q + np.array([1.5, -0.6, 0, 0, 0, 0]), WIDTH)
    assert robot_filter.robot_mask(arm, moved).mean() < 0.5
    with pytest.raises(ValueError, match="must be 6 finite positions of the arm joints"):
        robot_joint_vector(robot_filter, np.zeros(contract.NUM_JOINTS), WIDTH)


def _preprocessor(*args: str) -> tuple[LideaConfig, PolicyProcessorPipeline]:
    """The policy pre-processor of the tiny preset for the second arm (CLI flags ``args`` on top)."""
    config = draccus.parse(
        TrainPipelineConfig,
        str(TINY_PRESET),
        args=[
            "--dataset.repo_id=local/unused",
            "--policy.device=cpu",
            f"--policy.robot_description={ARM_URDF}",
            f"--policy.robot_filter_margin={MARGIN}",
            "--policy.max_points=20000",
            *args,
        ],
    ).policy
    preprocessor, _ = make_pre_post_processors(config)
    return config, preprocessor


def test_policy_preprocessor_derives_the_raw_layout_from_the_robot_description():
    _, preprocessor = _preprocessor()
    (step,) = [s for s in preprocessor.steps if isinstance(s, RawArmObservationStep)]
    assert step.joint_names == ARM_JOINTS
    layout = [*TCP_NAMES, *position_names(ARM_JOINTS), *intrinsics_names("front"), *extrinsics_names("front")]
    assert step.raw_state_names == layout


def test_policy_preprocessor_filters_and_fills_a_raw_observation_of_the_second_arm(robot_filter, arm):
    # A LeRobot arm records its joints first: a layout unlike the default one, given as configuration.
    names = [*position_names(ARM_JOINTS), *TCP_NAMES, *extrinsics_names("front"), *intrinsics_names("front")]
    assert names != raw_state_names(ARM_JOINTS, ["front"])
    T_base_tcp = robot_filter.tcp_pose(robot_joint_vector(robot_filter, Q, WIDTH))
    values = dict(zip(position_names(ARM_JOINTS), Q, strict=True))
    values |= dict(zip(TCP_NAMES, pose_to_tcp_vector(T_base_tcp, WIDTH), strict=True))
    values |= dict(zip(intrinsics_names("front"), K.ravel(), strict=True))
    values |= dict(zip(extrinsics_names("front"), T_BASE_CAM.ravel(), strict=True))
    observation = {
        contract.STATE_KEY: torch.tensor([values[name] for name in names], dtype=torch.float32),
        contract.rgb_key(): torch.full((3, HEIGHT, IMAGE_WIDTH), 0.5),
        contract.depth_key(): torch.from_numpy(render_depth_mm(arm)[None].astype(np.int32)).to(torch.uint16),
    }

    clouds = {}
    for filter_robot in (True, False):
        config, preprocessor = _preprocessor(
            f"--policy.raw_state_names={json.dumps(names)}", f"--policy.filter_robot={filter_robot}"
        )
        out = preprocessor({k: v.clone() for k, v in observation.items()})
        cloud = out[contract.POINTCLOUD_KEY][0][out[contract.POINTCLOUD_MASK_KEY][0]][:, :3].double().numpy()
        clouds[filter_robot] = cloud
    torch.testing.assert_close(out[contract.JOINTS_KEY][0].double(), torch.from_numpy(Q), atol=1e-6, rtol=0)
    torch.testing.assert_close(
        out[contract.extrinsics_key()][0].double(), torch.from_numpy(T_BASE_CAM.ravel())
    )

    # The virtual gripper: the template at the arm's TCP (forward kinematics of its URDF), the last points.
    template = GripperTemplate(config.gripper_point_spacing or config.voxel_size).points(WIDTH)
    expected = template @ T_base_tcp[:3, :3].T + T_base_tcp[:3, 3]
    for cloud in clouds.values():
        np.testing.assert_allclose(cloud[-len(template) :], expected, atol=1e-5)
    filtered, unfiltered = (clouds[f][: -len(template)] for f in (True, False))

    # The arm's points: above the table and on its surface. Seen without the filter, gone with it.
    above_table = [int((c[:, 2] > 0.02).sum()) for c in (filtered, unfiltered)]
    on_arm = [int((cKDTree(arm).query(c)[0] < 0.005).sum()) for c in (filtered, unfiltered)]
    assert above_table[1] > 100 and on_arm[1] > 100, (above_table, on_arm)
    assert above_table[0] == 0 and on_arm[0] == 0, (above_table, on_arm)
    # The table away from the arm is kept, point for point.
    table = [
        c[(np.abs(c[:, 2]) < 1e-3) & (cKDTree(arm).query(c)[0] > 3 * MARGIN)] for c in (filtered, unfiltered)
    ]
    assert len(table[1]) > 1000
    np.testing.assert_array_equal(table[0], table[1])
