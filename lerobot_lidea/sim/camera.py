"""The simulated global RGB-D camera, modelled on an Intel RealSense D415 (colour, with depth aligned to it).

Intrinsics are those of a typical D415 colour sensor at 640x480 (scaled for other resolutions); the pose is a
fixed look-at placement in front of the workspace. Depth is z-depth in metres; :func:`d415_depth_artifacts`
adds the sensor's range-dependent noise, its invalid band at depth discontinuities and random dropout holes
(0 = no measurement, as the real camera reports).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_lidea.geometry.camera import PinholeCamera, rescale_intrinsics

# Typical D415 colour intrinsics at 640x480 (pixels).
D415_FX, D415_FY, D415_CX, D415_CY = 615.3, 615.5, 322.4, 244.1
D415_REF_WIDTH, D415_REF_HEIGHT = 640, 480
D415_MIN_DEPTH_M, D415_MAX_DEPTH_M = 0.3, 4.0
# Stereo depth RMS error ~ z^2 * subpixel / (focal_px * baseline): 0.08 px, 55 mm baseline, ~615 px focal.
D415_DEPTH_NOISE_COEFF = 0.08 / (615.0 * 0.055)  # metres of sigma per metre^2 of depth


@dataclass
class D415Config:
    """Resolution, placement and artefacts of the simulated D415 (poses in the robot base frame, metres)."""

    width: int = 640
    height: int = 480
    position: tuple[float, float, float] = (1.3, -0.5, 0.82)
    look_at: tuple[float, float, float] = (0.45, -0.03, 0.02)
    depth_noise: bool = False
    hole_fraction: float = 0.01
    edge_hole_probability: float = 0.6

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError(f"camera width/height must be >= 16 px, got {self.width}x{self.height}")


def d415_camera(config: D415Config) -> PinholeCamera:
    """The D415 pinhole model at ``config``'s resolution and look-at pose."""
    K_ref = np.array([[D415_FX, 0.0, D415_CX], [0.0, D415_FY, D415_CY], [0.0, 0.0, 1.0]])
    K = rescale_intrinsics(K_ref, (D415_REF_HEIGHT, D415_REF_WIDTH), (config.height, config.width))
    position = np.asarray(config.position, dtype=float)
    forward = np.asarray(config.look_at, dtype=float) - position
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    T_base_cam = np.eye(4)
    T_base_cam[:3, :3] = np.stack([right, down, forward], axis=1)
    T_base_cam[:3, 3] = position
    return PinholeCamera(K=K, T_base_cam=T_base_cam, width=config.width, height=config.height)


def d415_depth_artifacts(
    depth_m: np.ndarray, rng: np.random.Generator, hole_fraction: float, edge_hole_probability: float
) -> np.ndarray:
    """A perfect z-depth map made to look like a D415's: z^2 noise, invalid edges, dropout, range limits."""
    depth = depth_m + rng.normal(size=depth_m.shape) * D415_DEPTH_NOISE_COEFF * depth_m**2
    # Stereo matching fails at depth discontinuities (occlusion shadows): drop pixels next to large jumps
    # (2 cm between neighbours at 640 px wide; coarser images have proportionally larger pixel footprints).
    threshold = 0.02 * D415_REF_WIDTH / depth_m.shape[1]
    jump = np.zeros_like(depth_m, dtype=bool)
    jump[:, 1:] |= np.abs(np.diff(depth_m, axis=1)) > threshold
    jump[1:, :] |= np.abs(np.diff(depth_m, axis=0)) > threshold
    edge_holes = jump & (rng.random(depth_m.shape) < edge_hole_probability)
    dropout = rng.random(depth_m.shape) < hole_fraction
    out_of_range = (depth_m < D415_MIN_DEPTH_M) | (depth_m > D415_MAX_DEPTH_M)
    depth[edge_holes | dropout | out_of_range] = 0.0
    return depth.astype(np.float32)
