"""The camera model (geometry/camera.py): projection, unprojection, rescale, crop and subsample in one pixel
convention (pixel centres at integer coordinates), checked against OpenCV, MuJoCo renders and the aligner."""

import cv2
import mujoco
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry.camera import (
    PinholeCamera,
    add_camera_to_spec,
    pixel_rays,
    rescale_pixels,
    subsample_intrinsics,
    unproject_pixels,
)
from lerobot_lidea.policy.spatial_aligner import patch_centres

K_SKEW = np.array([[70.3, 1.7, 31.2], [0.0, 69.1, 23.9], [0.0, 0.0, 1.0]])


def _pose(rotvec: tuple[float, float, float], position: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = position
    return T


def _pixels_in_view(
    camera: PinholeCamera, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel coordinates (u, v) spread over the image and depths of 0.3-2 m, (count,) each."""
    u = rng.uniform(-0.5, camera.width - 0.5, count)
    v = rng.uniform(-0.5, camera.height - 0.5, count)
    depth = rng.uniform(0.3, 2.0, count)
    return u, v, depth


def test_projection_follows_k_with_skew_and_unprojection_inverts_it():
    camera = PinholeCamera(K_SKEW, _pose((0.3, -0.2, 0.5), (0.4, -0.1, 0.8)), 64, 48)
    rng = np.random.default_rng(0)
    points_cam = np.column_stack([rng.uniform(-0.5, 0.5, (50, 2)), rng.uniform(0.3, 2.0, 50)])
    points_base = points_cam @ camera.T_base_cam[:3, :3].T + camera.T_base_cam[:3, 3]
    uv = camera.project(points_base)
    (fx, s, cx), (fy, cy) = K_SKEW[0], K_SKEW[1, 1:]
    x, y, z = points_cam.T
    np.testing.assert_allclose(uv, np.column_stack([(fx * x + s * y) / z + cx, fy * y / z + cy]), rtol=1e-12)
    np.testing.assert_allclose(camera.unproject(uv[:, 0], uv[:, 1], z), points_base, atol=1e-12)
    as_torch = unproject_pixels(*(torch.from_numpy(a) for a in (uv[:, 0], uv[:, 1], z, K_SKEW)))
    np.testing.assert_allclose(as_torch.numpy(), points_cam, atol=1e-12)


def test_projection_agrees_with_opencv():
    K = K_SKEW.copy()
    K[0, 1] = 0.0  # cv2.projectPoints has no skew
    rng = np.random.default_rng(1)
    points_cam = np.column_stack([rng.uniform(-0.5, 0.5, (20, 2)), rng.uniform(0.3, 2.0, 20)])
    expected, _ = cv2.projectPoints(points_cam, np.zeros(3), np.zeros(3), K, None)
    np.testing.assert_allclose(
        PinholeCamera(K, np.eye(4), 64, 48).project(points_cam), expected[:, 0], atol=1e-9
    )


@pytest.mark.parametrize("size_hw", [(120, 160), (30, 40), (48, 96), (17, 23)])
def test_rescaled_camera_gives_the_same_rays_at_corresponding_pixel_centres(size_hw):
    camera = PinholeCamera(K_SKEW, np.eye(4), 64, 48)
    rescaled = camera.rescaled(size_hw[1], size_hw[0])
    v, u = np.mgrid[: size_hw[0], : size_hw[1]].reshape(2, -1).astype(float)
    uv_full = rescale_pixels(np.column_stack([u, v]), size_hw, (camera.height, camera.width))
    np.testing.assert_allclose(
        np.column_stack(pixel_rays(u, v, rescaled.K)),
        np.column_stack(pixel_rays(uv_full[:, 0], uv_full[:, 1], camera.K)),
        atol=1e-12,
    )
    # The image's extent maps onto the new extent: the outer pixel edges stay put.
    corners = rescale_pixels(np.array([[-0.5, -0.5], [63.5, 47.5]]), (48, 64), size_hw)
    np.testing.assert_allclose(corners, [[-0.5, -0.5], [size_hw[1] - 0.5, size_hw[0] - 0.5]], atol=1e-12)


def _blob_centroid(image: np.ndarray) -> np.ndarray:
    v, u = np.mgrid[: image.shape[0], : image.shape[1]]
    return np.array([(u * image).sum(), (v * image).sum()]) / image.sum()


@pytest.mark.parametrize("size_hw", [(24, 32), (120, 160), (48, 80)])
def test_rescale_convention_is_that_of_opencv_and_torch_resampling(size_hw):
    """A blob's centroid moves as ``rescale_pixels`` says under cv2.resize and torch's resampling."""
    v, u = np.mgrid[:48, :64]
    image = np.exp(-((u - 37.3) ** 2 + (v - 20.6) ** 2) / (2 * 4.0**2))
    expected = rescale_pixels(_blob_centroid(image), (48, 64), size_hw)
    interpolation = cv2.INTER_AREA if size_hw[0] < 48 else cv2.INTER_LINEAR
    resized_cv = cv2.resize(image, size_hw[::-1], interpolation=interpolation)
    resized_torch = torch.nn.functional.interpolate(
        torch.from_numpy(image)[None, None],
        size=size_hw,
        mode="bilinear",
        align_corners=False,
        antialias=True,
    )[0, 0].numpy()
    np.testing.assert_allclose(_blob_centroid(resized_cv), expected, atol=0.03)
    np.testing.assert_allclose(_blob_centroid(resized_torch), expected, atol=0.03)


def test_cropped_and_subsampled_cameras_see_the_same_rays():
    camera = PinholeCamera(K_SKEW, _pose((0.1, 0.2, -0.3), (0.5, 0.0, 0.6)), 64, 48)
    cropped = camera.cropped(10, 7, 30, 20)
    assert (cropped.width, cropped.height) == (30, 20)
    rng = np.random.default_rng(2)
    u, v, depth = _pixels_in_view(cropped, 30, rng)
    np.testing.assert_allclose(
        cropped.unproject(u, v, depth), camera.unproject(u + 10, v + 7, depth), atol=1e-12
    )
    point = camera.unproject(np.array([25.0]), np.array([18.0]), np.array([1.0]))
    np.testing.assert_allclose(cropped.project(point), [[15.0, 11.0]], atol=1e-9)
    with pytest.raises(ValueError, match="exceeds"):
        camera.cropped(40, 0, 30, 20)
    strided = subsample_intrinsics(K_SKEW, 3)  # pixel (u, v) of image[::3, ::3] is pixel (3u, 3v)
    np.testing.assert_allclose(
        np.column_stack(pixel_rays(u, v, strided)),
        np.column_stack(pixel_rays(3 * u, 3 * v, K_SKEW)),
        atol=1e-12,
    )
    np.testing.assert_array_equal(subsample_intrinsics(torch.from_numpy(K_SKEW), 3).numpy(), strided)


def _render(camera: PinholeCamera, add_geoms) -> dict[str, np.ndarray]:
    """Depth and geom-id images of a scene built by ``add_geoms(worldbody)``, seen by ``camera``."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = camera.width, camera.height
    add_geoms(spec.worldbody)
    add_camera_to_spec(spec, camera, "cam")
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, camera.height, camera.width) as renderer:
        renderer.update_scene(data, camera="cam")
        renderer.enable_depth_rendering()
        depth = renderer.render().copy()
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        geom_id = renderer.render()[..., 0].copy()
    return {"depth": depth, "geom_id": geom_id}


# Off-centre principal point, fx != fy and a tilted pose: a half-pixel or sign error shows in every check.
MUJOCO_CAMERA = PinholeCamera(
    np.array([[90.0, 0.0, 41.3], [0.0, 84.0, 27.8], [0.0, 0.0, 1.0]]),
    _pose((2.6, 0.0, 0.0), (0.0, -0.3, 0.9)),
    96,
    64,
)


def test_mujoco_renders_spheres_on_the_pixels_whose_centre_rays_hit_them():
    """Six ~4 px spheres: the rendered pixels are those whose ray through (u, v) (integer centres) meets the
    sphere, up to the tessellation of MuJoCo's sphere mesh; rays through (u + 0.5, v + 0.5) are 0.5 px off."""
    u, v = (grid.ravel() for grid in np.meshgrid([20.0, 48.0, 76.0], [18.0, 46.0]))
    depth = np.random.default_rng(3).uniform(0.4, 1.5, len(u))
    centres = MUJOCO_CAMERA.unproject(u, v, depth)
    radii = 4.0 * depth / MUJOCO_CAMERA.K[0, 0]

    def spheres(worldbody):
        for centre, radius in zip(centres, radii, strict=True):
            worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], pos=centre)

    geom_id = _render(MUJOCO_CAMERA, spheres)["geom_id"]
    pixel_v, pixel_u = np.mgrid[: MUJOCO_CAMERA.height, : MUJOCO_CAMERA.width].astype(float)
    T_cam_base = np.linalg.inv(MUJOCO_CAMERA.T_base_cam)

    def hit(index: int, offset: float) -> np.ndarray:
        x, y = pixel_rays(pixel_u + offset, pixel_v + offset, MUJOCO_CAMERA.K)
        rays = np.stack([x, y, np.ones_like(x)], axis=-1)
        centre_cam = T_cam_base[:3, :3] @ centres[index] + T_cam_base[:3, 3]
        along = rays @ centre_cam
        return (along > 0) & (along**2 / (rays**2).sum(-1) > centre_cam @ centre_cam - radii[index] ** 2)

    for index in range(len(centres)):
        rendered = geom_id == index
        assert (rendered != hit(index, 0.0)).sum() <= 2
        np.testing.assert_allclose(_blob_centroid(rendered), _blob_centroid(hit(index, 0.0)), atol=0.1)
        assert np.abs(_blob_centroid(rendered) - _blob_centroid(hit(index, 0.5))).min() > 0.3


def test_mujoco_depth_unprojects_onto_the_rendered_plane():
    """A plane tilted 35 deg from the image plane: a half-pixel error in the rays moves points mm off it."""
    # The plane's normal faces the camera (-z of the camera), turned 35 deg about the camera's (1, -1, 0).
    R_cam_plane = Rotation.from_rotvec(
        np.radians(35) * np.array([1, -1, 0]) / np.sqrt(2)
    ).as_matrix() @ np.diag([1.0, -1.0, -1.0])
    R_base_plane = MUJOCO_CAMERA.T_base_cam[:3, :3] @ R_cam_plane
    normal = R_base_plane[:, 2]
    point_on_plane = MUJOCO_CAMERA.unproject(np.array([48.0]), np.array([32.0]), np.array([0.8]))[0]

    def plane(worldbody):
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R_base_plane.flatten())
        # A thin box whose top face (its +z side, towards the camera) passes through point_on_plane.
        worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX, size=[2, 2, 0.001], pos=point_on_plane - 0.001 * normal, quat=quat
        )

    render = _render(MUJOCO_CAMERA, plane)
    on_plane = render["geom_id"] == 0
    assert on_plane.mean() > 0.9
    v, u = np.nonzero(on_plane)

    def off_plane(offset: float) -> float:
        points = MUJOCO_CAMERA.unproject(u + offset, v + offset, render["depth"][on_plane])
        return float(np.abs((points - point_on_plane) @ normal).max())

    assert off_plane(0.0) < 1e-5  # float32 depth: ~2e-7 m
    assert off_plane(0.5) > 2e-3  # the other convention is visibly wrong


def test_aligner_patch_centres_lie_on_the_rays_through_the_patch_centres():
    """Fronto-parallel patches: each centre is the point at the patch's depth on the ray through the centre
    of patch (i, j) of the dense encoder's resized image, ((j + 0.5) p - 0.5, (i + 0.5) p - 0.5)."""
    grid_hw, patch = (6, 10), 8
    K = np.array([[44.0, 1.1, 19.6], [0.0, 34.5, 11.9], [0.0, 0.0, 1.0]])
    camera = PinholeCamera(K, _pose((0.3, -0.2, 0.5), (0.4, -0.1, 0.8)), 40, 24)
    resized = camera.rescaled(grid_hw[1] * patch, grid_hw[0] * patch)
    patch_depth = np.random.default_rng(4).uniform(0.4, 1.5, grid_hw)
    depth = np.kron(patch_depth, np.ones((camera.height // grid_hw[0], camera.width // grid_hw[1])))
    centres, valid = patch_centres(
        torch.from_numpy(depth)[None, None],
        torch.from_numpy(camera.K)[None],
        torch.from_numpy(camera.T_base_cam)[None],
        grid_hw,
    )
    i, j = np.mgrid[: grid_hw[0], : grid_hw[1]].reshape(2, -1)
    expected = resized.unproject((j + 0.5) * patch - 0.5, (i + 0.5) * patch - 0.5, patch_depth.reshape(-1))
    assert valid.all()
    np.testing.assert_allclose(centres[0].numpy(), expected, atol=1e-9)
