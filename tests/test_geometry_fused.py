"""Fused depth -> crop -> voxel means (numba kernel, torch batched) against the unfused NumPy stages."""

import ast
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

import lerobot_lidea.geometry.voxel as voxel_module
from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry import FilterAndFillParams, GripperTemplate, dilate_mask, filter_and_fill
from lerobot_lidea.geometry.unproject import depth_to_points, workspace_mask
from lerobot_lidea.geometry.voxel import depth_to_voxels, depth_to_voxels_batched, voxel_downsample

K = np.array([[60.0, 0.3, 24.2], [0.0, 55.0, 17.6], [0.0, 0.0, 1.0]])
LO, HI = (-0.4, -0.5, -0.3), (0.5, 0.4, 1.1)


def _pose(seed: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = np.random.default_rng(seed).uniform(-0.2, 0.2, 3)
    return T


def _frame(seed: int, shape=(36, 48), depth_dtype=np.float32, rgb_dtype=np.uint8):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.2, 1.2, shape).astype(depth_dtype)
    holes = rng.random(shape)
    depth[holes < 0.05], depth[(holes >= 0.05) & (holes < 0.08)], depth[holes > 0.97] = 0.0, np.nan, np.inf
    if rgb_dtype == np.uint8:
        rgb = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    else:
        rgb = rng.random((*shape, 3)).astype(rgb_dtype)
    excluded = np.zeros(shape, dtype=bool)
    excluded[5:15, 10:30] = True
    return depth, rgb, excluded


def _reference(depth, T_base_cam, voxel_size, rgb=None, excluded=None, stride=1, lo=LO, hi=HI):
    """The unfused stages: depth_to_points -> drop excluded -> workspace_mask -> voxel_downsample."""
    K_strided = K.copy()
    K_strided[:2] /= stride
    depth = depth[::stride, ::stride]
    rgb = None if rgb is None else rgb[::stride, ::stride]
    out = depth_to_points(depth, K_strided, T_base_cam, rgb=rgb, return_pixel_indices=True)
    points, colors, pixels = out if rgb is not None else (out[0], None, out[1])
    keep = workspace_mask(points, lo, hi)
    num_excluded = 0
    if excluded is not None:
        hit = excluded[::stride, ::stride].reshape(-1)[pixels]
        num_excluded = int(hit.sum())
        keep &= ~hit
    rows = np.flatnonzero(keep)
    points = points[rows]
    colors = None if colors is None else colors[rows]
    means = voxel_downsample(points, voxel_size, colors)
    means, mean_colors = means if colors is not None else (means, None)
    return means, mean_colors, len(pixels), num_excluded, len(rows)


def _assert_same(fused, reference):
    points, colors, num_valid, num_excluded, num_cropped = reference
    assert (fused.num_valid, fused.num_excluded, fused.num_cropped) == (num_valid, num_excluded, num_cropped)
    assert fused.points.dtype == np.float32 and fused.points.shape == points.shape
    np.testing.assert_array_equal(fused.points, points)  # same voxels, same order, bit for bit
    if colors is None:
        assert fused.colors is None
    else:
        np.testing.assert_array_equal(fused.colors, colors)


@pytest.mark.parametrize(
    ("seed", "depth_dtype", "rgb_dtype", "stride", "voxel_size", "masked"),
    [
        (0, np.float32, np.uint8, 1, 0.05, True),
        (1, np.float64, np.float32, 1, 0.02, False),  # (float32, uint8) and (float64, float32): 2 kernels
        (2, np.float64, np.float64, 2, 0.1, True),  # float64 rgb runs as float32
        (3, np.float32, None, 3, 0.03, True),
        (4, np.float16, np.uint8, 1, 1e-4, False),  # every point its own voxel
    ],
)
def test_fused_equals_the_unfused_stages(seed, depth_dtype, rgb_dtype, stride, voxel_size, masked):
    depth, rgb, excluded = _frame(seed, depth_dtype=depth_dtype, rgb_dtype=rgb_dtype or np.uint8)
    rgb = None if rgb_dtype is None else rgb
    excluded = excluded if masked else None
    T = _pose(seed)
    fused = depth_to_voxels(
        depth, K, T, LO, HI, voxel_size, rgb=rgb, excluded_pixels=excluded, pixel_stride=stride
    )
    reference = _reference(depth, T, voxel_size, rgb, excluded, stride)
    assert len(reference[0]) > 10 and reference[4] < reference[2]  # the crop and the grid both act
    _assert_same(fused, reference)


def test_fused_edge_cases():
    T = _pose(5)
    depth, rgb, excluded = _frame(5)
    holes = np.full_like(depth, np.nan)
    empty = depth_to_voxels(holes, K, T, LO, HI, 0.01, rgb=rgb)
    assert empty.points.shape == empty.colors.shape == (0, 3) and empty[2:] == (0, 0, 0)
    all_masked = depth_to_voxels(depth, K, T, LO, HI, 0.01, excluded_pixels=np.ones_like(excluded))
    assert len(all_masked.points) == 0 and all_masked.num_excluded == all_masked.num_valid > 0
    outside = depth_to_voxels(depth, K, T, (5.0, 5.0, 5.0), (6.0, 6.0, 6.0), 0.01)
    assert len(outside.points) == 0 and outside.num_cropped == 0
    one = np.array([[0.8]], dtype=np.float32)
    K_one = np.array([[50.0, 0.0, 0.0], [0.0, 50.0, 0.0], [0.0, 0.0, 1.0]])
    single = depth_to_voxels(one, K_one, np.eye(4), LO, HI, 0.01, rgb=np.array([[[255, 0, 51]]], np.uint8))
    np.testing.assert_array_equal(single.points, np.array([[0.0, 0.0, 0.8]], np.float32))
    np.testing.assert_allclose(single.colors, [[1.0, 0.0, 0.2]], atol=1e-7)
    # An (H, W, 1) depth, a stride larger than the image, and a box edge exactly on a point.
    _assert_same(
        depth_to_voxels(depth[..., None], K, T, LO, HI, 0.04, pixel_stride=50),
        _reference(depth, T, 0.04, stride=50),
    )
    on_edge = depth_to_voxels(one, K_one, np.eye(4), (0.0, 0.0, 0.8), (0.0, 0.0, 0.8), 0.01)
    assert len(on_edge.points) == 1
    with pytest.raises(ValueError, match=r"depth must be >= 0 .*\(min -0.5\)"):
        depth_to_voxels(np.where(depth == depth.flat[7], -0.5, depth), K, T, LO, HI, 0.01)
    with pytest.raises(ValueError, match="excluded_pixels must have the depth image's size"):
        depth_to_voxels(depth, K, T, LO, HI, 0.01, excluded_pixels=excluded[:-1])
    with pytest.raises(ValueError, match="workspace lo must be <= hi"):
        depth_to_voxels(depth, K, T, HI, LO, 0.01)
    with pytest.raises(ValueError, match="pixel_stride must be >= 1"):
        depth_to_voxels(depth, K, T, LO, HI, 0.01, pixel_stride=0)


def test_fused_hash_table_growth_and_size_hint_do_not_change_the_result():
    depth, rgb, _ = _frame(6, shape=(90, 120))
    T = _pose(6)
    lo, hi = (-5.0, -5.0, -5.0), (5.0, 5.0, 5.0)
    reference = _reference(depth, T, 1e-3, rgb, lo=lo, hi=hi)
    assert len(reference[0]) > 8000  # the smallest table (4096 slots) is rehashed twice
    for hint in (1 << 12, 1 << 20):
        voxel_module._table_size_hint[0] = hint
        _assert_same(depth_to_voxels(depth, K, T, lo, hi, 1e-3, rgb=rgb), reference)


def test_filter_and_fill_matches_the_unfused_pipeline():
    depth, rgb, hand = _frame(7)
    T_base_cam, T_base_tcp = _pose(7), _pose(8)
    template = GripperTemplate(0.01)
    for stride in (1, 2):
        params = FilterAndFillParams(
            workspace_min=LO, workspace_max=HI, voxel_size=0.04, hand_dilation_px=2, pixel_stride=stride
        )
        cloud = filter_and_fill(
            depth,
            K,
            T_base_cam,
            T_base_tcp,
            0.04,
            Embodiment.HUMAN,
            rgb=rgb,
            hand_mask=hand,
            template=template,
            params=params,
        )
        points, colors, num_valid, num_excluded, num_cropped = _reference(
            depth, T_base_cam, 0.04, rgb, dilate_mask(hand, 2), stride
        )
        assert cloud.stage_counts == {
            "unprojected": num_valid,
            "human_filtered": num_valid - num_excluded,
            "cropped": num_cropped,
            "voxelized": len(points),
            "hybrid": len(points) + len(template),
        }
        np.testing.assert_array_equal(cloud.points[: len(points)], points)
        np.testing.assert_array_equal(cloud.colors[: len(points)], colors)
        assert cloud.is_gripper.sum() == len(template) and not cloud.is_gripper[: len(points)].any()


def _sorted_by_cell(points: np.ndarray, colors: np.ndarray, voxel_size: float):
    order = np.lexsort(np.floor(points * np.float32(1.0 / voxel_size)).T)
    return points[order], colors[order]


@pytest.mark.parametrize(
    "device",
    [
        "cpu",
        pytest.param(
            "cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
        ),
    ],
)
def test_torch_batched_equals_numpy_per_item(device):
    frames = [_frame(seed) for seed in (10, 11, 12)]
    depth = torch.from_numpy(np.stack([f[0] for f in frames]))
    depth[2] = torch.nan  # an item with no valid pixel
    rgb = torch.from_numpy(np.stack([f[1] for f in frames]))
    excluded = torch.from_numpy(np.stack([f[2] for f in frames]))
    T = np.stack([_pose(seed) for seed in (10, 11, 12)])
    Ks = np.stack([K, K * [[1.1], [0.9], [1.0]], K])
    voxel_size, stride = 0.05, 2
    out = depth_to_voxels_batched(
        depth.to(device),
        Ks,
        T,
        LO,
        HI,
        voxel_size,
        rgb=rgb.to(device),
        excluded_pixels=excluded.to(device),
        pixel_stride=stride,
    )
    assert out.points.device.type == device and out.batch_index.dtype == torch.int64
    assert torch.equal(out.batch_index, out.batch_index.sort().values)
    for item in range(3):
        expected = depth_to_voxels(
            depth[item],
            Ks[item],
            T[item],
            LO,
            HI,
            voxel_size,
            rgb=rgb[item],
            excluded_pixels=excluded[item],
            pixel_stride=stride,
        )
        rows = (out.batch_index == item).cpu().numpy()
        assert rows.sum() == len(expected.points) and (len(expected.points) == 0) == (item == 2)
        points, colors = _sorted_by_cell(
            out.points.cpu().numpy()[rows], out.colors.cpu().numpy()[rows], voxel_size
        )
        ref_points, ref_colors = _sorted_by_cell(expected.points, expected.colors, voxel_size)
        np.testing.assert_allclose(points, ref_points, atol=1e-6, rtol=0)
        np.testing.assert_allclose(colors, ref_colors, atol=1e-6, rtol=0)
    shared = depth_to_voxels_batched(depth[:1].to(device), K, T[0], LO, HI, voxel_size)  # shared K and T
    expected = depth_to_voxels(depth[0], K, T[0], LO, HI, voxel_size)
    assert shared.colors is None and len(shared.points) == len(expected.points)
    with pytest.raises(ValueError, match="depth must be >= 0"):
        depth_to_voxels_batched(-depth[:1].nan_to_num(0.1).to(device), K, T[0], LO, HI, voxel_size)
    with pytest.raises(ValueError, match=r"float rgb must be in \[0, 1\]"):
        depth_to_voxels_batched(
            depth[:1].to(device),
            K,
            T[0],
            LO,
            HI,
            voxel_size,
            rgb=torch.full((1, 36, 48, 3), 2.0, device=device),
        )


def test_numba_is_imported_lazily():
    """``import lerobot_lidea`` must not load numba: only voxel_kernel imports it, and only inside functions
    (this test runs in-process, so it checks the modules' top-level imports)."""
    geometry = Path(voxel_module.__file__).parent
    for path in geometry.glob("*.py"):
        tree = ast.parse(path.read_text())
        top_level = [node for node in tree.body if isinstance(node, ast.Import | ast.ImportFrom)]
        names = {alias.name for node in top_level for alias in node.names}
        names |= {node.module for node in top_level if isinstance(node, ast.ImportFrom)}
        if path.name != "voxel_kernel.py":
            assert not names & {"numba", "lerobot_lidea.geometry.voxel_kernel"}, path.name
