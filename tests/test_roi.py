"""The one RoInt box definition (``geometry/roi.py``) of the simulator's pairs and the converters."""

import numpy as np

from lerobot_lidea.geometry.camera import PinholeCamera, project_points
from lerobot_lidea.geometry.roi import (
    ROI_MARGIN_PX,
    gripper_pad_corners,
    nearest_object_corners,
    roi_box,
)

K = np.array([[100.0, 0.0, 31.5], [0.0, 100.0, 23.5], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT = 64, 48


def _pose(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


def test_box_frames_the_pads_with_the_margin():
    T_cam_tcp = _pose(0.0, 0.0, 0.5)
    box = roi_box(PinholeCamera(K, np.eye(4), WIDTH, HEIGHT), T_cam_tcp, 0.04)
    uv = project_points(gripper_pad_corners(T_cam_tcp, 0.04), K)
    np.testing.assert_allclose(box[:2], uv.min(axis=0) - ROI_MARGIN_PX, atol=1e-4)
    np.testing.assert_allclose(box[2:], uv.max(axis=0) + ROI_MARGIN_PX, atol=1e-4)
    assert box.dtype == np.float32


def test_base_frame_and_camera_frame_poses_give_the_same_box():
    T_base_cam = _pose(0.3, -0.1, 0.8)
    T_base_cam[:3, :3] = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    T_cam_tcp = _pose(0.02, -0.01, 0.6)
    in_camera = roi_box(PinholeCamera(K, np.eye(4), WIDTH, HEIGHT), T_cam_tcp, 0.06)
    in_base = roi_box(PinholeCamera(K, T_base_cam, WIDTH, HEIGHT), T_base_cam @ T_cam_tcp, 0.06)
    np.testing.assert_allclose(in_base, in_camera, atol=1e-4)


def test_clipped_to_the_image_and_whole_image_behind_the_camera():
    camera = PinholeCamera(K, np.eye(4), WIDTH, HEIGHT)
    x_min, y_min, x_max, y_max = roi_box(camera, _pose(0.0, 0.0, 0.05), 0.085)  # fills the view
    assert (x_min, y_min, x_max, y_max) == (0, 0, WIDTH - 1, HEIGHT - 1)
    np.testing.assert_array_equal(roi_box(camera, _pose(0.0, 0.0, -0.5), 0.04), [0, 0, WIDTH - 1, HEIGHT - 1])


def test_nearest_object_within_reach_joins_the_box():
    T_cam_tcp = _pose(0.0, 0.0, 0.5)
    near = np.array([[0.05, 0.0, 0.5], [0.06, 0.01, 0.5]])
    far = np.array([[0.5, 0.0, 0.5]])
    assert nearest_object_corners([far], T_cam_tcp[:3, 3]) is None
    assert nearest_object_corners([far, near], T_cam_tcp[:3, 3]) is near
    camera = PinholeCamera(K, np.eye(4), WIDTH, HEIGHT)
    alone, with_object = roi_box(camera, T_cam_tcp, 0.02), roi_box(camera, T_cam_tcp, 0.02, near)
    assert with_object[2] > alone[2] and with_object[0] == alone[0]
