"""fill_gripper and the one-frame filter_and_fill pipeline (without a robot in view; see test_processors)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry import (
    FilterAndFillParams,
    GripperTemplate,
    depth_to_points,
    dilate_mask,
    fill_gripper,
    filter_and_fill,
)

H, W = 60, 80
K = np.array([[70.0, 0.0, 39.5], [0.0, 70.0, 29.5], [0.0, 0.0, 1.0]])
T_BASE_CAM = np.array([[1.0, 0, 0, 0.5], [0, -1, 0, 0], [0, 0, -1, 0.8], [0, 0, 0, 1]])  # looking down


def _tcp(seed: int = 0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = [0.5, 0.05, 0.2]
    return T


def _frame():
    rows = np.arange(H)[:, None]
    depth = np.broadcast_to(0.78 + 0.001 * rows, (H, W)).astype(np.float32).copy()
    depth[5, 5] = np.nan
    rgb = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    mask = np.zeros((H, W), dtype=bool)
    mask[20:30, 30:45] = True
    return depth, rgb, mask


def test_fill_gripper_appends_the_posed_template_in_its_colour():
    template = GripperTemplate(spacing=0.01)
    background = np.random.default_rng(1).random((50, 3)).astype(np.float32)
    colors = np.random.default_rng(2).random((50, 3)).astype(np.float32)
    T = _tcp()
    points, out_colors = fill_gripper(background, T, 0.04, template, colors, gripper_color=(0.1, 0.2, 0.3))
    np.testing.assert_array_equal(points[:50], background)
    np.testing.assert_allclose(points[50:], template.points(0.04) @ T[:3, :3].T + T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(out_colors[50:], np.broadcast_to([0.1, 0.2, 0.3], (len(template), 3)))
    assert fill_gripper(background, T, 0.0, template).shape == (50 + len(template), 3)
    with pytest.raises(ValueError, match="T_base_tcp rotation block must be orthonormal"):
        fill_gripper(background, np.diag([2.0, 1, 1, 1]), 0.04, template)
    with pytest.raises(ValueError, match=r"gripper width must be in \[0, 0.085\]"):
        fill_gripper(background, T, 0.09, template)


def test_human_frame_stages_and_ablations():
    depth, rgb, mask = _frame()
    params = FilterAndFillParams(voxel_size=1e-4, hand_dilation_px=2)
    args = (depth, K, T_BASE_CAM, _tcp(), 0.05, Embodiment.HUMAN)
    cloud = filter_and_fill(*args, rgb=rgb, hand_mask=mask, template=GripperTemplate(0.01), params=params)
    valid = H * W - 1
    removed = int(dilate_mask(mask, 2).sum())
    counts = cloud.stage_counts
    assert counts["unprojected"] == valid and counts["human_filtered"] == valid - removed
    assert counts["cropped"] == counts["voxelized"] == valid - removed  # all inside the default workspace
    assert counts["hybrid"] == valid - removed + len(GripperTemplate(0.01))
    assert cloud.is_gripper.sum() == len(GripperTemplate(0.01)) and cloud.is_gripper[-1]
    assert cloud.colors.shape == cloud.points.shape

    no_filter = FilterAndFillParams(voxel_size=1e-4, filter_human=False, fill=False)
    raw = filter_and_fill(*args, rgb=rgb, params=no_filter)  # no mask needed when the filter is off
    assert len(raw.points) == valid and not raw.is_gripper.any()
    with pytest.raises(ValueError, match="hand_mask is required"):
        filter_and_fill(*args, rgb=rgb, params=params)
    with pytest.raises(ValueError, match=r"hand_mask must have the depth image's size \(H, W\) = \(60, 80\)"):
        filter_and_fill(*args, rgb=rgb, hand_mask=mask[:-1], params=params)


def test_robot_frame_needs_the_robot_filter_and_joints():
    depth, rgb, _ = _frame()
    with pytest.raises(ValueError, match="robot_filter and joint_positions are required"):
        filter_and_fill(depth, K, T_BASE_CAM, _tcp(), 0.05, Embodiment.ROBOT, rgb=rgb)
    cloud = filter_and_fill(
        depth, K, T_BASE_CAM, _tcp(), 0.05, Embodiment.ROBOT, params=FilterAndFillParams(filter_robot=False)
    )
    assert cloud.colors is None and "robot_filtered" not in cloud.stage_counts


def test_pixel_stride_unprojects_exactly_the_strided_pixels():
    depth, rgb, mask = _frame()
    full = depth_to_points(depth, K, T_BASE_CAM, return_pixel_indices=True)
    even = np.isin(full[1], [v * W + u for v in range(0, H, 2) for u in range(0, W, 2)])
    params = FilterAndFillParams(voxel_size=1e-4, pixel_stride=2, fill=False)
    strided = filter_and_fill(
        depth, K, T_BASE_CAM, _tcp(), 0.05, Embodiment.HUMAN, hand_mask=mask, params=params
    )
    full_points = full[0][even & ~dilate_mask(mask, params.hand_dilation_px).reshape(-1)[full[1]]]
    sort = np.lexsort(strided.points.T)
    np.testing.assert_allclose(strided.points[sort], full_points[np.lexsort(full_points.T)], atol=1e-5)
    with pytest.raises(ValueError, match="pixel_stride must be >= 1"):
        FilterAndFillParams(pixel_stride=0)
