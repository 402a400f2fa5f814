"""The pinhole camera: intrinsics ``K`` (with skew) and extrinsics ``T_base_cam``; project, unproject,
rescale, crop and subsample, in one pixel convention.

Pixel convention (OpenCV, RealSense, and MuJoCo renders through :func:`add_camera_to_spec`): pixel (u, v) =
(column, row) is the unit square centred on the integer coordinates (u, v), so an image of W x H pixels spans
[-0.5, W - 0.5] x [-0.5, H - 0.5]. Coordinates measured from the image's corner instead (OpenGL and MuJoCo,
``cv2.resize``, torch's ``align_corners=False`` resampling) are u + ``PIXEL_CENTRE_OFFSET``.

``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (pixels) maps a camera-frame point (x, y, z) (OpenCV axes: x
right, y down, z forward, metres) to u = (fx x + s y) / z + cx, v = fy y / z + cy; ``T_base_cam`` maps camera
to base coordinates. ``pixel_rays``, ``unproject_pixels`` and ``subsample_intrinsics`` take NumPy arrays or
torch tensors alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from lerobot_lidea.geometry.validation import ArrayLike

if TYPE_CHECKING:
    import mujoco

# The corner-origin coordinate of pixel 0's centre.
PIXEL_CENTRE_OFFSET = 0.5
# OpenCV camera axes (x right, y down, z forward) -> OpenGL / MuJoCo camera axes (x right, y up, z backward).
GL_FROM_CV = np.diag([1.0, -1.0, -1.0])


def pixel_rays(u: ArrayLike, v: ArrayLike, K: ArrayLike) -> tuple[ArrayLike, ArrayLike]:
    """Camera-frame ray (x, y, 1) through pixel coordinates (u, v): returns (x, y).

    ``K`` is (..., 3, 3); u and v broadcast against its leading dimensions (pass ``K[:, None, None]`` for a
    (B, H, W) grid of B cameras).
    """
    y = (v - K[..., 1, 2]) / K[..., 1, 1]
    x = (u - K[..., 0, 2] - K[..., 0, 1] * y) / K[..., 0, 0]
    return x, y


def unproject_pixels(u: ArrayLike, v: ArrayLike, depth: ArrayLike, K: ArrayLike) -> ArrayLike:
    """(..., 3) camera-frame points at pixel coordinates (u, v) with z-depth ``depth`` (metres); ``depth`` has
    the shape of the rays (see :func:`pixel_rays`)."""
    x, y = pixel_rays(u, v, K)
    stack = torch.stack if isinstance(depth, torch.Tensor) else np.stack
    return stack([x * depth, y * depth, depth], -1)


def project_points(points_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points -> (N, 2) pixel coordinates (u = column, v = row)."""
    uvw = points_cam @ np.asarray(K, dtype=np.float64).T
    return uvw[:, :2] / uvw[:, 2:3]


def rescale_pixels(uv: np.ndarray, size_hw: tuple[int, int], new_size_hw: tuple[int, int]) -> np.ndarray:
    """(..., 2) pixel coordinates (u, v) of an image resampled from ``size_hw`` to ``new_size_hw`` (H, W): the
    image's extent maps onto the new one, u' + 0.5 = (W' / W) (u + 0.5)."""
    scale = np.array([new_size_hw[1] / size_hw[1], new_size_hw[0] / size_hw[0]])
    return (np.asarray(uv, dtype=np.float64) + PIXEL_CENTRE_OFFSET) * scale - PIXEL_CENTRE_OFFSET


def rescale_intrinsics(K: np.ndarray, size_hw: tuple[int, int], new_size_hw: tuple[int, int]) -> np.ndarray:
    """K of the image resampled from ``size_hw`` to ``new_size_hw`` (H, W), as :func:`rescale_pixels`."""
    K = np.array(K, dtype=np.float64)
    principal_point = rescale_pixels(K[:2, 2], size_hw, new_size_hw)
    K[0] *= new_size_hw[1] / size_hw[1]
    K[1] *= new_size_hw[0] / size_hw[0]
    K[:2, 2] = principal_point
    return K


def crop_intrinsics(K: np.ndarray, x_min: int, y_min: int) -> np.ndarray:
    """K of ``image[y_min:, x_min:]`` (pixel (u, v) of the crop is pixel (u + x_min, v + y_min))."""
    K = np.array(K, dtype=np.float64)
    K[0, 2] -= x_min
    K[1, 2] -= y_min
    return K


def subsample_intrinsics(K: ArrayLike, stride: int) -> ArrayLike:
    """K (..., 3, 3) of ``image[::stride, ::stride]`` (pixel (u, v) of it is pixel (stride u, stride v))."""
    K = K.clone() if isinstance(K, torch.Tensor) else np.array(K, dtype=np.float64)
    K[..., :2, :] /= stride
    return K


@dataclass
class PinholeCamera:
    """A W x H pinhole camera: ``K`` (3x3, pixels) and ``T_base_cam`` (4x4, camera -> base, metres)."""

    K: np.ndarray
    T_base_cam: np.ndarray
    width: int
    height: int

    def project(self, points_base: np.ndarray) -> np.ndarray:
        """(N, 3) base-frame points -> (N, 2) pixel coordinates (u, v)."""
        T_cam_base = np.linalg.inv(self.T_base_cam)
        return project_points(points_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3], self.K)

    def unproject(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(..., 3) base-frame points at pixel coordinates (u, v) with z-depth ``depth`` (metres)."""
        points_cam = unproject_pixels(u, v, depth, self.K)
        return points_cam @ self.T_base_cam[:3, :3].T + self.T_base_cam[:3, 3]

    def rescaled(self, width: int, height: int) -> PinholeCamera:
        """This camera with its image resampled to width x height (the same field of view)."""
        K = rescale_intrinsics(self.K, (self.height, self.width), (height, width))
        return PinholeCamera(K, self.T_base_cam, width, height)

    def cropped(self, x_min: int, y_min: int, width: int, height: int) -> PinholeCamera:
        """This camera seeing only ``image[y_min:y_min + height, x_min:x_min + width]``."""
        if x_min < 0 or y_min < 0 or x_min + width > self.width or y_min + height > self.height:
            raise ValueError(
                f"crop {width}x{height} at ({x_min}, {y_min}) exceeds the {self.width}x{self.height} image"
            )
        return PinholeCamera(crop_intrinsics(self.K, x_min, y_min), self.T_base_cam, width, height)


def mujoco_camera_quat(T_base_cam: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) orientation of a camera whose OpenCV frame has the pose ``T_base_cam``."""
    import mujoco  # not at module level: the policy imports this module without needing MuJoCo

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (np.asarray(T_base_cam)[:3, :3] @ GL_FROM_CV).flatten())
    return quat


def add_camera_to_spec(spec: mujoco.MjSpec, camera: PinholeCamera, name: str) -> None:
    """Add ``camera`` to ``spec`` with MuJoCo's pixel intrinsics so renders follow ``camera.K`` exactly."""
    if camera.K[0, 1] != 0.0:
        raise ValueError(f"MuJoCo cameras have no skew, got K[0, 1] = {camera.K[0, 1]}")
    fx, fy, cx, cy = camera.K[0, 0], camera.K[1, 1], camera.K[0, 2], camera.K[1, 2]
    cam = spec.worldbody.add_camera(
        name=name, pos=camera.T_base_cam[:3, 3], quat=mujoco_camera_quat(camera.T_base_cam)
    )
    cam.resolution = [camera.width, camera.height]
    cam.sensor_size = [camera.width * 1e-5, camera.height * 1e-5]  # any size: only pixel ratios matter
    cam.focal_pixel = [fx, fy]
    # MuJoCo's principal offset is in corner-origin coordinates, from the image centre, positive towards -u
    # and -v (checked by rendering points in tests/test_camera_model.py).
    cam.principal_pixel = [
        camera.width / 2 - PIXEL_CENTRE_OFFSET - cx,
        camera.height / 2 - PIXEL_CENTRE_OFFSET - cy,
    ]
