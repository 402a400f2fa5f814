"""RobotFilter: FK against MuJoCo's kinematics, masks against MuJoCo-rendered segmentation, analytic shapes,
mesh geometry (URDF and MJCF) and argument checks."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry import RobotDescription, RobotFilter
from lerobot_lidea.geometry.unproject import depth_to_points

MARGIN = 0.015
HOME_Q = np.r_[np.deg2rad([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0]), 0.02]
CAMERA_EYES = ((1.5, -0.6, 0.9), (1.1, 0.9, 1.2), (-0.5, -1.1, 1.0))
WORKSPACE_CENTRE = (0.45, 0.0, 0.25)


# --- MuJoCo scene: robot + table + boxes + cameras; renders give ground-truth robot pixels -----------------


def _urdf_in_mujoco(urdf_path: Path, out_dir: Path) -> Path:
    """Copy of ``urdf_path`` that MuJoCo compiles with every link kept as a body (fixed links too)."""
    text = re.sub(
        r"(<robot\b[^>]*>)",
        r'\1<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>',
        urdf_path.read_text(),
        count=1,
    )
    out = out_dir / f"mujoco_{urdf_path.name}"
    out.write_text(text)
    return out


def _look_at_quat(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MuJoCo camera quaternion (camera looks along its -z with +y up) looking from ``eye`` at ``target``."""
    z = (eye - target) / np.linalg.norm(eye - target)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.stack([x, np.cross(z, x), z], axis=1).flatten())
    return quat


def _scene(robot_file: Path) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(robot_file))
    world = spec.worldbody
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.5, 1.5, 0.01])
    for i, (pos, size) in enumerate(
        [
            ((0.45, 0.4, 0.04), (0.04, 0.03, 0.04)),
            ((0.3, -0.45, 0.05), (0.05, 0.05, 0.05)),
            ((0.9, 0.3, 0.03), (0.03, 0.06, 0.03)),
        ]
    ):
        world.add_geom(name=f"box{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size)
    world.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0])
    for i, eye in enumerate(CAMERA_EYES):
        world.add_camera(
            name=f"cam{i}", pos=eye, quat=_look_at_quat(np.array(eye), np.array(WORKSPACE_CENTRE)), fovy=55.0
        )
    return spec.compile()


def _set_joints(model: mujoco.MjModel, data: mujoco.MjData, positions: dict[str, float]) -> None:
    data.qpos[:] = model.qpos0
    for name, value in positions.items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_forward(model, data)


def _render_labelled_clouds(model, data, height=240, width=320):
    """Per camera: base-frame points (world = robot base) and whether each one is a robot pixel."""
    fovy = np.deg2rad(model.cam_fovy[0])
    f = height / 2 / np.tan(fovy / 2)
    K = np.array([[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]])
    robot_geom = model.geom_bodyid != 0
    clouds = []
    with mujoco.Renderer(model, height, width) as renderer:
        for cam in range(model.ncam):
            renderer.update_scene(data, camera=cam)
            renderer.enable_depth_rendering()
            depth = renderer.render().copy()
            renderer.disable_depth_rendering()
            renderer.enable_segmentation_rendering()
            segmentation = renderer.render().copy()
            renderer.disable_segmentation_rendering()
            is_geom = segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
            depth[~is_geom] = 0.0
            is_robot = is_geom & robot_geom[np.maximum(segmentation[..., 0], 0)]
            T_base_cam = np.eye(4)
            T_base_cam[:3, :3] = data.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
            T_base_cam[:3, 3] = data.cam_xpos[cam]
            points, pixels = depth_to_points(depth, K, T_base_cam, return_pixel_indices=True)
            clouds.append((points, is_robot.ravel()[pixels]))
    return clouds


def _random_joint_positions(
    robot_filter: RobotFilter, rng: np.random.Generator, centre: np.ndarray, spread: float
):
    limits = robot_filter.description.joint_limits
    return np.clip(centre + rng.uniform(-spread, spread, len(centre)), limits[:, 0], limits[:, 1])


def _rates(robot_filter: RobotFilter, clouds, q) -> list[tuple[float, float]]:
    """(fraction of robot points removed, fraction of scene points removed) per camera."""
    rates = []
    for points, is_robot in clouds:
        assert is_robot.sum() > 500 and (~is_robot).sum() > 500, "camera must see both robot and scene"
        mask = robot_filter.robot_mask(points, q)
        rates.append((mask[is_robot].mean(), mask[~is_robot].mean()))
    return rates


# --- Rizon 4 URDF (primitive geometry) --------------------------------------------------------------------


@pytest.fixture(scope="module")
def rizon_filter() -> RobotFilter:
    return RobotFilter.from_urdf(
        Path(__file__).parents[1] / "lerobot_lidea/assets/rizon4_2f85.urdf", margin=MARGIN
    )


def test_urdf_fk_matches_mujoco(rizon_filter, rizon_urdf_path, tmp_path):
    model = mujoco.MjModel.from_xml_path(str(_urdf_in_mujoco(Path(rizon_urdf_path), tmp_path)))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    limits = rizon_filter.description.joint_limits
    assert rizon_filter.joint_names == (*(f"joint{i}" for i in range(1, 8)), "finger_joint")
    for _ in range(10):
        q = rng.uniform(limits[:, 0], limits[:, 1])
        positions = dict(zip(rizon_filter.joint_names, q, strict=True))
        _set_joints(model, data, {**positions, "right_finger_joint": positions["finger_joint"]})
        poses = rizon_filter.link_poses(q)
        for link in rizon_filter.link_names:
            body = model.body(link).id
            np.testing.assert_allclose(poses[link][:3, 3], data.xpos[body], atol=1e-5, err_msg=link)
            np.testing.assert_allclose(
                poses[link][:3, :3], data.xmat[body].reshape(3, 3), atol=1e-5, err_msg=link
            )


def test_home_tcp_and_batched_link_poses(rizon_filter):
    T_base_tcp = rizon_filter.tcp_pose(HOME_Q)
    np.testing.assert_allclose(
        rizon_filter.link_poses(HOME_Q)["flange"][:3, 3], (0.687, -0.113, 0.327), atol=1e-3
    )
    np.testing.assert_allclose(T_base_tcp[:3, 2], (0.0, 0.0, -1.0), atol=1e-6)  # approach axis points down
    batch = np.stack([HOME_Q, np.zeros(8)])
    batched = rizon_filter.tcp_pose(batch)
    assert batched.shape == (2, 4, 4)
    np.testing.assert_allclose(batched[0], T_base_tcp, atol=1e-12)
    np.testing.assert_allclose(batched[1], rizon_filter.tcp_pose(np.zeros(8)), atol=1e-12)


def test_mimic_finger_follows_master(rizon_filter):
    poses = rizon_filter.link_poses(HOME_Q)
    T_gripper_left = np.linalg.inv(poses["gripper_base"]) @ poses["left_finger"]
    T_gripper_right = np.linalg.inv(poses["gripper_base"]) @ poses["right_finger"]
    np.testing.assert_allclose(T_gripper_left[:3, 3], (HOME_Q[7], 0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(T_gripper_right[:3, 3], (-HOME_Q[7], 0.0, 0.0), atol=1e-9)


def test_filter_removes_rendered_robot_points(rizon_filter, rizon_urdf_path, tmp_path):
    model = _scene(_urdf_in_mujoco(Path(rizon_urdf_path), tmp_path))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    rates = []
    while len(rates) < 3 * len(CAMERA_EYES):
        q = _random_joint_positions(rizon_filter, rng, HOME_Q, spread=0.6)
        poses = rizon_filter.link_poses(q)
        if min(poses[link][2, 3] for link in rizon_filter.link_names[2:]) < 0.12:
            continue  # keep the arm clear of the table
        _set_joints(
            model, data, {**dict(zip(rizon_filter.joint_names, q, strict=True)), "right_finger_joint": q[7]}
        )
        rates += _rates(rizon_filter, _render_labelled_clouds(model, data), q)
    robot_removed, scene_removed = np.array(rates).T
    print(f"robot points removed >= {robot_removed.min():.4f}, scene points <= {scene_removed.max():.4f}")
    assert robot_removed.min() >= 0.99
    assert scene_removed.max() <= 0.01


def test_margin_scales_what_is_removed(rizon_urdf_path):
    """Points at known distances from the TCP-side gripper box: inside margin -> robot, beyond -> scene."""
    tight = RobotFilter.from_urdf(rizon_urdf_path, margin=0.0)
    loose = RobotFilter.from_urdf(rizon_urdf_path, margin=0.05)
    T_base_gripper = tight.link_poses(HOME_Q)["gripper_base"]
    # gripper_base box: 0.085 x 0.075 x 0.09 at z = 0.045; probe along the box's +y face normal.
    probes_gripper = np.array([[0.0, 0.0375 + d, 0.045] for d in (-0.01, 0.005, 0.03, 0.06)])
    probes = probes_gripper @ T_base_gripper[:3, :3].T + T_base_gripper[:3, 3]
    assert tight.robot_mask(probes, HOME_Q).tolist() == [True, False, False, False]
    assert loose.robot_mask(probes, HOME_Q).tolist() == [True, True, True, False]


# --- analytic primitives (MJCF) ----------------------------------------------------------------------------

PRIMITIVES = {
    "sphere": ('type="sphere" size="0.05"', trimesh.creation.icosphere(subdivisions=5, radius=0.05)),
    "box": ('type="box" size="0.03 0.05 0.08"', trimesh.creation.box(extents=(0.06, 0.1, 0.16))),
    "cylinder": ('type="cylinder" size="0.04 0.07"', trimesh.creation.cylinder(0.04, 0.14, sections=256)),
    "capsule": ('type="capsule" size="0.03 0.06"', trimesh.creation.capsule(0.12, 0.03, count=[128, 128])),
}


@pytest.mark.parametrize("kind", sorted(PRIMITIVES))
def test_primitive_distance_is_exact(kind, tmp_path):
    """Points at signed distance d along the outward normal of a convex primitive (posed in a moving link)."""
    geom, surface_mesh = PRIMITIVES[kind]
    (tmp_path / "one.xml").write_text(
        f"""<mujoco><worldbody><body name="link" pos="0.1 -0.2 0.3" quat="0.9 0.1 0.3 0.2">
        <joint name="hinge" axis="0 1 0"/><geom {geom} pos="0.02 0.01 -0.03" euler="20 -30 45"/></body>
        </worldbody></mujoco>"""
    )
    robot_filter = RobotFilter.from_mjcf(tmp_path / "one.xml", margin=0.01)
    assert robot_filter.joint_names == ("hinge",)
    q = np.array([0.7])
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "one.xml"))
    data = mujoco.MjData(model)
    _set_joints(model, data, {"hinge": 0.7})
    surface, faces = trimesh.sample.sample_surface(surface_mesh, 2000, seed=0)
    normals = surface_mesh.face_normals[faces]
    R_world_geom = data.geom_xmat[0].reshape(3, 3)
    for distance, expected in ((-0.02, True), (0.0, True), (0.008, True), (0.012, False), (0.05, False)):
        if kind == "box" and distance < -0.01:
            continue  # the box is only 6 cm thick
        points = (surface + distance * normals) @ R_world_geom.T + data.geom_xpos[0]
        mask = robot_filter.robot_mask(points, q)
        assert (mask == expected).all(), f"{kind} at d={distance}: {mask.mean():.3f} masked"


# --- meshes: URDF with an STL, MJCF with capsules + a mesh + a mimic finger ---------------------------------


def _tube_stl(path: Path) -> Path:
    """A non-convex mesh: an open tube (inner radius 0.04, outer 0.06, height 0.12)."""
    trimesh.creation.annulus(r_min=0.04, r_max=0.06, height=0.12, sections=96).export(path)
    return path


INERTIAL = (
    '<inertial><mass value="1"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
)
MESH_URDF = f"""<?xml version="1.0"?>
<robot name="tube_arm">
  <link name="base">{INERTIAL}
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="arm">{INERTIAL}
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="tube">{INERTIAL}
    <collision><origin xyz="0 0 0.1" rpy="0 1.5708 0"/>
      <geometry><mesh filename="meshes/tube.stl" scale="1.5 1.5 1.5"/></geometry></collision></link>
  <joint name="wrist" type="continuous"><parent link="arm"/><child link="tube"/><origin xyz="0 0 0.35"/>
    <axis xyz="0 0 1"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def tube_urdf(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("tube_urdf")
    (folder / "meshes").mkdir()
    _tube_stl(folder / "meshes" / "tube.stl")
    (folder / "tube_arm.urdf").write_text(MESH_URDF)
    return folder / "tube_arm.urdf"


@pytest.fixture(scope="module")
def tube_filter(tube_urdf) -> RobotFilter:
    return RobotFilter.from_urdf(tube_urdf, margin=MARGIN)


def test_urdf_mesh_geometry_is_not_a_convex_hull(tube_filter, tube_urdf):
    robot_filter = tube_filter
    q = np.array([0.4, 1.0])
    T_base_tube = robot_filter.link_poses(q)["tube"]
    # Tube (scaled x1.5: inner radius 0.06, outer 0.09, half-height 0.09); its axis is the tube link's x.
    probes_tube = np.array(
        [
            [0.0, 0.0, 0.1],  # on the axis, 6 cm from the inner wall: the hole is free
            [0.0, 0.053, 0.1],  # 7 mm from the inner wall
            [0.0, 0.075, 0.1],  # inside the material
            [0.05, 0.0, 0.1 + 0.075],  # inside the material, another side
            [0.0, 0.0, 0.1 + 0.115],  # 25 mm beyond the outer wall
        ]
    )
    probes = probes_tube @ T_base_tube[:3, :3].T + T_base_tube[:3, 3]
    assert robot_filter.robot_mask(probes, q).tolist() == [False, True, True, True, False]
    tight = RobotFilter.from_urdf(tube_urdf, margin=0.0)
    assert tight.robot_mask(probes, q).tolist() == [False, False, True, True, False]  # sign inside the mesh


def test_urdf_mesh_filter_on_rendered_frames(tube_filter, tube_urdf):
    robot_filter = tube_filter
    model = _scene(_urdf_in_mujoco(tube_urdf, tube_urdf.parent))
    data = mujoco.MjData(model)
    rates = []
    for q in ([0.3, 0.5], [-0.6, 2.0]):
        _set_joints(model, data, dict(zip(robot_filter.joint_names, q, strict=True)))
        for link in robot_filter.link_names:
            np.testing.assert_allclose(
                robot_filter.link_poses(q)[link][:3, 3], data.xpos[model.body(link).id], atol=1e-5
            )
        rates += _rates(robot_filter, _render_labelled_clouds(model, data), np.array(q))
    robot_removed, scene_removed = np.array(rates).T
    assert robot_removed.min() >= 0.99
    assert scene_removed.max() <= 0.01


ARM_MJCF = """<mujoco model="two_link">
  <compiler angle="radian" meshdir="assets"/>
  <asset><mesh name="tube" file="tube.stl"/></asset>
  <worldbody>
    <body name="base" pos="0 0 0.05">
      <geom type="cylinder" size="0.06 0.05"/>
      <geom type="box" size="0.02 0.02 0.02" pos="0 0 0.07" contype="0" conaffinity="0"/>
      <body name="upper" pos="0 0 0.05">
        <joint name="shoulder" axis="0 1 0" pos="0 0 0.02" range="-1.2 1.2"/>
        <geom type="capsule" fromto="0 0 0.02 0 0 0.32" size="0.035"/>
        <body name="fore" pos="0 0 0.35" euler="0 1.0 0">
          <joint name="elbow" axis="0 1 0" range="-2 2" ref="0.3"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.03"/>
          <geom type="mesh" mesh="tube" pos="0 0 0.28" euler="1.5708 0 0"/>
          <body name="finger_a" pos="0 0 0.2"><joint name="finger" type="slide" axis="1 0 0" range="0 0.04"/>
            <geom type="box" size="0.01 0.01 0.03" pos="0.02 0 0.03"/></body>
          <body name="finger_b" pos="0 0 0.2">
            <joint name="finger_mirror" type="slide" axis="-1 0 0" range="0 0.04"/>
            <geom type="box" size="0.01 0.01 0.03" pos="-0.02 0 0.03"/></body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality><joint joint1="finger_mirror" joint2="finger" polycoef="0 1 0 0 0"/></equality>
</mujoco>
"""


@pytest.fixture(scope="module")
def arm_mjcf(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("arm_mjcf")
    (folder / "assets").mkdir()
    _tube_stl(folder / "assets" / "tube.stl")
    (folder / "arm.xml").write_text(ARM_MJCF)
    return folder / "arm.xml"


@pytest.fixture(scope="module")
def arm_filter(arm_mjcf) -> RobotFilter:
    return RobotFilter.from_mjcf(arm_mjcf, margin=MARGIN)


def test_mjcf_fk_mimic_and_filter_on_rendered_frames(arm_filter, arm_mjcf):
    robot_filter = arm_filter
    assert robot_filter.joint_names == ("shoulder", "elbow", "finger")
    assert len(robot_filter.description.shapes) == 6  # the contype=0 box is visual only
    model = _scene(arm_mjcf)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(2)
    rates = []
    for _ in range(3):
        q = _random_joint_positions(robot_filter, rng, np.array([0.0, 0.3, 0.02]), spread=0.8)
        _set_joints(
            model, data, {**dict(zip(robot_filter.joint_names, q, strict=True)), "finger_mirror": q[2]}
        )
        poses = robot_filter.link_poses(q)
        for link in robot_filter.link_names:
            body = model.body(link).id
            np.testing.assert_allclose(poses[link][:3, 3], data.xpos[body], atol=1e-5, err_msg=link)
            np.testing.assert_allclose(
                poses[link][:3, :3], data.xmat[body].reshape(3, 3), atol=1e-5, err_msg=link
            )
        rates += _rates(robot_filter, _render_labelled_clouds(model, data), q)
    robot_removed, scene_removed = np.array(rates).T
    assert robot_removed.min() >= 0.99
    assert scene_removed.max() <= 0.01


def test_left_out_joints_take_defaults(arm_filter):
    robot_filter = arm_filter
    np.testing.assert_allclose(robot_filter.description.default_positions, [0.0, 0.3, 0.0])
    partial = robot_filter.link_poses({"shoulder": 0.5})
    full = robot_filter.link_poses(np.array([0.5, 0.3, 0.0]))
    for link in robot_filter.link_names:
        np.testing.assert_allclose(partial[link], full[link], atol=1e-12)


# --- the culled numba path against brute force --------------------------------------------------------------

ROUNDING_BAND = 1e-5  # m: points this close to the margin may fall either way (float32 vs float64 distances)


def _reference_distance(kind: str, size: tuple[float, ...], p: np.ndarray) -> np.ndarray:
    """Float64 signed distance of a centred primitive (axis z) at (m, 3) shape-frame points."""
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - size[0]
    if kind == "box":
        q = np.abs(p) - size
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    if kind == "cylinder":
        radial, axial = np.hypot(p[:, 0], p[:, 1]) - size[0], np.abs(p[:, 2]) - size[1]
        return np.hypot(np.maximum(radial, 0.0), np.maximum(axial, 0.0)) + np.minimum(
            np.maximum(radial, axial), 0
        )
    axial = p[:, 2] - np.clip(p[:, 2], -size[1], size[1])  # capsule
    return np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2 + axial**2) - size[0]


def _shape_box(kind: str, size: tuple[float, ...], mesh: trimesh.Trimesh | None) -> tuple[np.ndarray, ...]:
    """(lower, upper) corners of a shape's box in its frame."""
    if kind == "mesh":
        return mesh.bounds[0], mesh.bounds[1]
    if kind in ("sphere", "box"):
        half = np.broadcast_to(size, 3)
    else:  # cylinder, capsule
        half = np.array([size[0], size[0], size[1] + (size[0] if kind == "capsule" else 0.0)])
    return -half, half


def _brute_force_mask(robot_filter: RobotFilter, points_base: np.ndarray, q: np.ndarray):
    """(mask, ambiguous): every point against every posed shape with no cull grid, and the points within
    ``ROUNDING_BAND`` of the margin. Primitives: float64 analytic distances; meshes: the distance grid.
    Like ``robot_mask``, only points in the box around all shapes + margin can be robot points."""
    margin, shapes = robot_filter.margin, robot_filter.description.shapes
    poses = robot_filter.link_poses(q)
    T_base_shape = np.stack([poses[shape.link] @ shape.T_link_shape for shape in shapes])
    reach = robot_filter._reach(T_base_shape, np.full(len(shapes), margin))
    lo, hi = (T_base_shape[:, :3, 3] - reach).min(axis=0), (T_base_shape[:, :3, 3] + reach).max(axis=0)
    distance = np.full(len(points_base), np.inf)
    for shape, T, grid in zip(shapes, T_base_shape, robot_filter._distances, strict=True):
        p_shape = (points_base - T[:3, 3]) @ T[:3, :3]
        if shape.kind == "mesh":
            d = grid.signed_distance(np.ascontiguousarray(p_shape.T, dtype=np.float32))
        else:
            d = _reference_distance(shape.kind, shape.size, p_shape)
        distance = np.minimum(distance, d)
    distance[~((points_base >= lo) & (points_base <= hi)).all(axis=1)] = np.inf
    return distance <= margin, np.abs(distance - margin) <= ROUNDING_BAND


def _points_near_shapes(robot_filter: RobotFilter, q: np.ndarray, rng: np.random.Generator, per_shape: int):
    """Float32 base-frame points uniform in each posed shape's box grown by 3 margins (most lie within a
    few margins of a surface), plus uniform points in the box around the whole robot."""
    poses, margin = robot_filter.link_poses(q), robot_filter.margin
    points = []
    for shape in robot_filter.description.shapes:
        lower, upper = _shape_box(shape.kind, shape.size, shape.mesh)
        p_shape = rng.uniform(lower - 3 * margin, upper + 3 * margin, (per_shape, 3))
        T_base_shape = poses[shape.link] @ shape.T_link_shape
        points.append(p_shape @ T_base_shape[:3, :3].T + T_base_shape[:3, 3])
    points = np.concatenate(points)
    everywhere = rng.uniform(points.min(axis=0), points.max(axis=0), (len(points), 3))
    return np.concatenate([points, everywhere]).astype(np.float32)


MANY_SHAPES_MJCF = """<mujoco model="many_shapes"><worldbody>
  <body name="arm" pos="0 0 0.05"><joint name="hinge" axis="0 0 1" range="-2 2"/>{geoms}</body>
</worldbody></mujoco>"""


def test_culled_path_matches_brute_force(rizon_filter, tube_filter, arm_filter, tmp_path):
    """Random configurations, points near every shape: the same mask as the brute-force distances, except
    where the distance is within ``ROUNDING_BAND`` of the margin. The 70-shape robot has more shapes than
    cull bits (shapes share bits) and all four primitive kinds; the others bring URDF / MJCF meshes."""
    rng = np.random.default_rng(7)
    geoms = "".join(
        f'<geom type="{("sphere", "box", "cylinder", "capsule")[i % 4]}" '
        f'size="{0.01 + 0.002 * (i % 5)} {0.02 + 0.003 * (i % 3)} 0.015" '
        f'pos="{0.05 * (i % 7)} {0.04 * (i % 5)} {0.03 * (i % 4)}" euler="{17 * i} {31 * i} {7 * i}"/>'
        for i in range(70)
    )
    (tmp_path / "many.xml").write_text(MANY_SHAPES_MJCF.format(geoms=geoms))
    many_filter = RobotFilter.from_mjcf(tmp_path / "many.xml", margin=0.01)
    assert len(many_filter.description.shapes) == 70
    checked = ambiguous_total = 0
    for robot_filter, per_shape in (
        (rizon_filter, 800),
        (tube_filter, 4000),
        (arm_filter, 2000),
        (many_filter, 300),
    ):
        limits = np.clip(robot_filter.description.joint_limits, -2.0, 2.0)
        for _ in range(4):
            q = rng.uniform(limits[:, 0], limits[:, 1])
            points = _points_near_shapes(robot_filter, q, rng, per_shape)
            expected, ambiguous = _brute_force_mask(robot_filter, points, q)
            mask = robot_filter.robot_mask(points, q)
            assert expected.mean() > 0.05 and (~expected).mean() > 0.05
            np.testing.assert_array_equal(mask[~ambiguous], expected[~ambiguous])
            checked += len(points)
            ambiguous_total += ambiguous.sum()
    assert ambiguous_total <= 1e-3 * checked


# --- argument checks ---------------------------------------------------------------------------------------


def test_bad_joint_positions_are_rejected(rizon_filter):
    points = np.zeros((4, 3), dtype=np.float32)
    with pytest.raises(ValueError, match=r"joint_positions must have shape \(8,\)"):
        rizon_filter.robot_mask(points, np.zeros(7))
    with pytest.raises(ValueError, match="unknown joints \\['joint8'\\]"):
        rizon_filter.robot_mask(points, {"joint8": 0.0})
    with pytest.raises(ValueError, match="joint_positions must be finite"):
        rizon_filter.robot_mask(points, np.r_[np.zeros(7), np.nan])
    with pytest.raises(ValueError, match="one configuration"):
        rizon_filter.robot_mask(points, np.zeros((2, 8)))


def test_bad_points_are_rejected(rizon_filter):
    with pytest.raises(ValueError, match=r"points_base must have shape \(N, 3\)"):
        rizon_filter.robot_mask(np.zeros((4, 2)), HOME_Q)
    with pytest.raises(ValueError, match="points_base must be finite"):
        rizon_filter.robot_mask(np.array([[0.0, 0.0, np.inf]]), HOME_Q)
    with pytest.raises(TypeError, match="points_base must be a numpy array or torch tensor"):
        rizon_filter.robot_mask([[0.0, 0.0, 0.0]], HOME_Q)


def test_torch_points_and_empty_clouds(rizon_filter):
    points = np.random.default_rng(3).uniform(-1, 1, (2000, 3)).astype(np.float32)
    expected = rizon_filter.robot_mask(points, HOME_Q)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(
        rizon_filter.robot_mask(torch.from_numpy(points), torch.tensor(HOME_Q)), expected
    )
    assert rizon_filter.robot_mask(np.zeros((0, 3)), HOME_Q).shape == (0,)


def test_bad_descriptions_and_parameters_are_rejected(rizon_urdf_path, tube_filter, tmp_path):
    with pytest.raises(ValueError, match="margin must be a finite length >= 0"):
        RobotFilter.from_urdf(rizon_urdf_path, margin=-0.01)
    with pytest.raises(FileNotFoundError, match="URDF file not found"):
        RobotFilter.from_urdf(tmp_path / "missing.urdf")
    (tmp_path / "no_mesh.urdf").write_text(MESH_URDF)
    with pytest.raises(FileNotFoundError, match="collision mesh 'meshes/tube.stl' of link 'tube' not found"):
        RobotFilter.from_urdf(tmp_path / "no_mesh.urdf")
    (tmp_path / "free.xml").write_text(
        '<mujoco><worldbody><body name="object"><freejoint name="float"/><geom size="0.1"/></body>'
        "</worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="only hinge and slide joints"):
        RobotFilter.from_mjcf(tmp_path / "free.xml")
    with pytest.raises(ValueError, match="has no link 'tcp'"):
        tube_filter.tcp_pose(np.zeros(2))


def test_mesh_dir_resolves_meshes_elsewhere(tube_urdf, tmp_path):
    (tmp_path / "tube_arm.urdf").write_text(MESH_URDF)
    description = RobotDescription.from_urdf(tmp_path / "tube_arm.urdf", mesh_dir=tube_urdf.parent)
    assert [shape.kind for shape in description.shapes] == ["box", "cylinder", "mesh"]
    tube = description.shapes[2]
    rotation = Rotation.from_euler("y", 90, degrees=True).as_matrix()
    np.testing.assert_allclose(tube.T_link_shape[:3, :3], rotation, atol=1e-4)
    np.testing.assert_allclose(tube.mesh.extents, (0.18, 0.18, 0.18), atol=1e-6)  # scale 1.5 applied


_REVOLUTE = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('<robot name="r"><link name="a"></robot>', "not valid XML"),
        ("<foo/>", "the root element must be <robot>"),
        ('<robot name="r"></robot>', "needs at least one <link>"),
        (
            '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="fixed">'
            '<parent link="a"/><child link="b"/></joint></robot>',
            "no movable joint",
        ),
        (
            f'<robot name="r"><link name="a"/><link name="b"/><joint name="j1" type="revolute">'
            f'<parent link="a"/><child link="b"/>{_REVOLUTE}</joint><joint name="j2" type="revolute">'
            f'<parent link="b"/><child link="a"/>{_REVOLUTE}</joint></robot>',
            "cycle through link",
        ),
        (
            f'<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
            f'<child link="ghost"/>{_REVOLUTE}</joint></robot>',
            "refers to link 'ghost'",
        ),
    ],
    ids=["bad_xml", "not_robot", "no_links", "only_fixed", "cycle", "undefined_link"],
)
def test_malformed_urdf_fails_with_one_error_naming_the_file(tmp_path, text, message):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"bad\.urdf: .*{message}"):
        RobotFilter.from_urdf(path)
