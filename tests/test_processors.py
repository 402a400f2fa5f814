"""lidea_filter_and_fill: output format, save/load round trip, features, (un)batched, robot/human frames."""

import numpy as np
import pytest
import torch
from contract_fixtures import fixture_intrinsics, make_demo_dataset
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.configs.types import FeatureType
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.processor import DataProcessorPipeline, ProcessorStepRegistry
from lerobot.processor.converters import batch_to_transition, transition_to_batch

from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry import GripperTemplate, dilate_mask, tcp_vector_to_pose
from lerobot_lidea.processors import FilterAndFillProcessorStep

CONFIG = {"voxel_size": 0.01, "max_points": 3000, "hand_dilation_px": 2, "gripper_point_spacing": 0.01}


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> dict:
    """One robot frame (index 1) and one human frame (index 4) of the contract fixture, collated."""
    root = tmp_path_factory.mktemp("fixture") / "demo"
    make_demo_dataset(root)
    dataset = LeRobotDataset("local/lidea_fixture", root=root)
    return torch.utils.data.default_collate([dataset[1], dataset[4]])


def _run(step_or_pipeline, batch: dict) -> dict:
    if isinstance(step_or_pipeline, DataProcessorPipeline):
        return step_or_pipeline(batch)
    return transition_to_batch(step_or_pipeline(batch_to_transition(batch)))


def test_registered_and_output_format(batch):
    assert ProcessorStepRegistry.get("lidea_filter_and_fill") is FilterAndFillProcessorStep
    out = _run(FilterAndFillProcessorStep(**CONFIG), batch)
    cloud, mask = out[contract.POINTCLOUD_KEY], out[contract.POINTCLOUD_MASK_KEY]
    assert cloud.shape == (2, 3000, 6) and cloud.dtype == torch.float32
    assert mask.shape == (2, 3000) and mask.dtype == torch.bool
    template = GripperTemplate(spacing=0.01)
    for b in range(2):
        n = int(mask[b].sum())
        assert mask[b, :n].all() and not mask[b, n:].any() and (cloud[b, n:] == 0).all()
        assert n > len(template)
        # The virtual gripper is the last block of valid points, at the state's TCP pose and width.
        T, width = tcp_vector_to_pose(batch[contract.STATE_KEY][b].double().numpy())
        expected = template.points(float(width)) @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(cloud[b, n - len(template) : n, :3].numpy(), expected, atol=1e-5)
        colors = cloud[b, :n, 3:]
        assert (colors >= 0).all() and (colors <= 1).all()


def test_save_load_round_trip_gives_identical_output(batch, tmp_path):
    pipeline = DataProcessorPipeline([FilterAndFillProcessorStep(**CONFIG, filter_robot=False)], name="pre")
    pipeline.save_pretrained(tmp_path)
    loaded = DataProcessorPipeline.from_pretrained(tmp_path, config_filename="pre.json")
    assert loaded.steps[0].get_config() == pipeline.steps[0].get_config()
    expected, actual = pipeline(dict(batch)), loaded(dict(batch))
    for key in (contract.POINTCLOUD_KEY, contract.POINTCLOUD_MASK_KEY):
        assert torch.equal(expected[key], actual[key])
    # A different configuration gives a different cloud, so the comparison above is meaningful.
    other = _run(FilterAndFillProcessorStep(max_points=3000, filter_robot=False), dict(batch))
    assert not torch.equal(other[contract.POINTCLOUD_KEY], expected[contract.POINTCLOUD_KEY])


def test_transform_features_adds_the_pointcloud():
    features = {
        PipelineFeatureType.OBSERVATION: {"observation.state": PolicyFeature(FeatureType.STATE, (10,))}
    }
    out = FilterAndFillProcessorStep(**CONFIG).transform_features(features)
    observation = out[PipelineFeatureType.OBSERVATION]
    assert observation["observation.state"].shape == (10,)
    assert observation[contract.POINTCLOUD_KEY] == PolicyFeature(FeatureType.ENV, (3000, 6))
    assert observation[contract.POINTCLOUD_MASK_KEY] == PolicyFeature(FeatureType.ENV, (3000,))


def test_unbatched_observation_matches_its_batched_row(batch):
    step = FilterAndFillProcessorStep(**CONFIG)
    batched = _run(step, dict(batch))
    single = {k: v[1] if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
    out = _run(step, single)
    assert out[contract.POINTCLOUD_KEY].shape == (3000, 6)
    assert torch.equal(out[contract.POINTCLOUD_KEY], batched[contract.POINTCLOUD_KEY][1])
    assert torch.equal(out[contract.POINTCLOUD_MASK_KEY], batched[contract.POINTCLOUD_MASK_KEY][1])


def test_human_frame_drops_the_masked_pixels_and_ablation_keeps_them(batch):
    human = {k: v[1:] for k, v in batch.items() if isinstance(v, torch.Tensor)}
    config = {**CONFIG, "fill_gripper": False, "voxel_size": 1e-4, "max_points": 4000}  # one point per pixel
    cloud = _run(FilterAndFillProcessorStep(**config), human)
    points = cloud[contract.POINTCLOUD_KEY][0][cloud[contract.POINTCLOUD_MASK_KEY][0], :3].double().numpy()
    T_base_cam = human[contract.extrinsics_key()][0].double().numpy().reshape(4, 4)
    p_cam = (points - T_base_cam[:3, 3]) @ T_base_cam[:3, :3]
    uv = p_cam[:, :2] / p_cam[:, 2:] * fixture_intrinsics()[0, 0] + fixture_intrinsics()[:2, 2]
    pixels = np.round(uv).astype(int)
    mask = human[contract.hand_mask_key()][0, 0].numpy() > 0.5
    assert mask.any()
    assert not dilate_mask(mask, 2)[pixels[:, 1], pixels[:, 0]].any()
    unfiltered = _run(FilterAndFillProcessorStep(**config, filter_human=False), human)
    removed = int(unfiltered[contract.POINTCLOUD_MASK_KEY].sum() - cloud[contract.POINTCLOUD_MASK_KEY].sum())
    assert removed == dilate_mask(mask, 2).sum()


def test_robot_frame_removes_the_arm_in_view(batch):
    robot = {k: v[:1].clone() for k, v in batch.items() if isinstance(v, torch.Tensor)}
    # Look straight down at the robot base from 1 m: the table plane at z = 0.1 cuts the base link.
    T_base_cam = torch.tensor([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1.0], [0, 0, 0, 1]])
    robot[contract.extrinsics_key()] = T_base_cam.reshape(1, 16)
    robot[contract.depth_key()] = torch.full_like(robot[contract.depth_key()], 900.0)
    config = {**CONFIG, "fill_gripper": False, "voxel_size": 0.002, "workspace_min": [-1.0, -1.0, -1.0]}
    kept = _run(FilterAndFillProcessorStep(**config), robot)
    everything = _run(FilterAndFillProcessorStep(**config, filter_robot=False), robot)
    n_kept, n_all = (
        int(kept[contract.POINTCLOUD_MASK_KEY].sum()),
        int(everything[contract.POINTCLOUD_MASK_KEY].sum()),
    )
    assert 0 < n_kept < n_all
    points = kept[contract.POINTCLOUD_KEY][0, :n_kept, :3]
    # The base link is a cylinder of radius 0.075 m around z: no point within it (+ the 1 cm margin) survives.
    assert torch.linalg.norm(points[:, :2], dim=1).min() > 0.075 + 0.01 - 1e-3


def test_missing_keys_and_bad_config_are_clear_errors(batch):
    human = {k: v[1:] for k, v in batch.items() if isinstance(v, torch.Tensor)}
    del human[contract.hand_mask_key()]
    with pytest.raises(KeyError, match="observation.images.front_hand_mask"):
        _run(FilterAndFillProcessorStep(**CONFIG), human)
    with pytest.raises(ValueError, match="depth_unit must be one of"):
        FilterAndFillProcessorStep(depth_unit="cm")
    with pytest.raises(FileNotFoundError, match="robot_description 'missing.urdf'"):
        FilterAndFillProcessorStep(robot_description="missing.urdf")
    with pytest.raises(ValueError, match="max_points"):
        FilterAndFillProcessorStep(max_points=100)
