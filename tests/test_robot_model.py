"""The one robot model: FK to ``tcp``, the gripper's width -> joints mapping, the URDF -> MuJoCo spec, IK."""

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest

import lerobot_lidea
from lerobot_lidea.convert.ik import ArmIK
from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, HOME_JOINTS_RAD, JOINT_NAMES
from lerobot_lidea.geometry.robot_filter import RobotFilter
from lerobot_lidea.geometry.robot_model import (
    FINGER_JOINT,
    RobotModel,
    default_urdf_path,
    resolve_mesh_path,
    robot_model,
    robotiq_knuckle_angle,
    urdf_mjspec,
)
from lerobot_lidea.sim.robot import RobotIndices, TcpController, robot_spec


@pytest.fixture(scope="module")
def rizon():
    return robot_model()


def _random_joints(model: RobotModel, count: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(model.joint_lower, model.joint_upper, size=(count, 7))


def test_model_is_built_once_per_urdf_and_names_its_joints(rizon):
    assert default_urdf_path().is_file()
    assert robot_model(default_urdf_path()) is rizon and robot_model(str(default_urdf_path())) is rizon
    assert rizon.joint_names == JOINT_NAMES and rizon.gripper_joints == (FINGER_JOINT, "right_finger_joint")
    assert (rizon.joint_lower < rizon.joint_upper).all()


def test_fk_agrees_with_the_robot_filter_and_with_mujoco(rizon):
    robot_filter = RobotFilter.from_urdf(default_urdf_path())
    model = urdf_mjspec(default_urdf_path(), visual=False).compile()
    data = mujoco.MjData(model)
    tcp = model.body("tcp").id
    for q in _random_joints(rizon, 10):
        T_base_tcp = rizon.tcp_pose(q)
        np.testing.assert_allclose(T_base_tcp, robot_filter.tcp_pose(np.r_[q, 0.02]), atol=1e-12)
        rizon.pose(model, data, q, 0.04)
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[tcp], T_base_tcp[:3, 3], atol=1e-6)  # MuJoCo: float rpy
        np.testing.assert_allclose(data.xmat[tcp].reshape(3, 3), T_base_tcp[:3, :3], atol=1e-6)
        np.testing.assert_array_equal(rizon.tcp_position(q), T_base_tcp[:3, 3])


def test_width_to_finger_joints(rizon, tmp_path):
    assert rizon.configuration(HOME_JOINTS_RAD, 0.06)[FINGER_JOINT] == 0.03
    assert rizon.finger_target(-0.01) == 0.0 and rizon.finger_target(1.0) == GRIPPER_STROKE_M / 2
    assert rizon.configuration(HOME_JOINTS_RAD, 0.05)["right_finger_joint"] == 0.025
    # A revolute finger joint is the 2F-85 knuckle angle; its mimic joints follow multiplier and offset.
    text = default_urdf_path().read_text()
    text = text.replace(
        '<joint name="finger_joint" type="prismatic">', '<joint name="finger_joint" type="revolute">'
    )
    text = text.replace('multiplier="1" offset="0"', 'multiplier="-1" offset="0.1"')
    revolute = tmp_path / "revolute.urdf"
    revolute.write_text(text)
    values = RobotModel(revolute).configuration(HOME_JOINTS_RAD, 0.04)
    assert values[FINGER_JOINT] == robotiq_knuckle_angle(0.04)
    assert values["right_finger_joint"] == pytest.approx(0.1 - robotiq_knuckle_angle(0.04))
    assert robotiq_knuckle_angle(0.085) < 0.05 and robotiq_knuckle_angle(0.0) == pytest.approx(0.8)


def test_wrong_urdfs_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.urdf"):
        RobotModel(tmp_path / "missing.urdf")
    renamed = tmp_path / "renamed.urdf"
    renamed.write_text(default_urdf_path().read_text().replace('"joint7"', '"wrist"'))
    renamed_model = RobotModel(renamed)  # any chain to tcp: the joint names are the URDF's
    assert renamed_model.joint_names == [*JOINT_NAMES[:6], "wrist"] and renamed_model.num_joints == 7
    with pytest.raises(ValueError, match=r"renamed.urdf: joint positions must have shape \(7,\).*'wrist'"):
        renamed_model.tcp_pose(np.zeros(6))
    arm_only = tmp_path / "arm_only.urdf"
    arm_only.write_text(default_urdf_path().read_text().replace('"finger_joint"', '"left_finger_joint"'))
    with pytest.raises(ValueError, match="arm_only.urdf has no 'finger_joint'"):
        RobotModel(arm_only).finger_target(0.04)


def test_urdf_mjspec_keeps_visual_geoms_on_request_and_resolves_meshes(tmp_path):
    collision = urdf_mjspec(default_urdf_path(), visual=False).compile()
    visual = urdf_mjspec(default_urdf_path(), visual=True).compile()
    assert set(collision.geom_group) == {0} and set(visual.geom_group) == {0, 1}
    assert collision.body("tcp").id > 0 and collision.body("flange").id > 0  # static links kept
    mesh = tmp_path / "description" / "meshes" / "link.stl"
    mesh.parent.mkdir(parents=True)
    mesh.touch()
    urdf_dir = tmp_path / "description" / "urdf"
    urdf_dir.mkdir()
    assert resolve_mesh_path("package://description/meshes/link.stl", urdf_dir, {}) == str(mesh)
    assert resolve_mesh_path("package://x/a.stl", urdf_dir, {"x": tmp_path}) == str(tmp_path / "a.stl")
    assert resolve_mesh_path("../meshes/link.stl", urdf_dir, {}) == str(urdf_dir / "../meshes/link.stl")
    with pytest.raises(FileNotFoundError, match="package 'absent' not found"):
        resolve_mesh_path("package://absent/a.stl", urdf_dir, {})


def test_both_ik_solvers_reach_a_pose_of_the_model(rizon):
    spec = mujoco.MjSpec()
    spec.attach(robot_spec(rizon, group=1, contype=2), prefix="robot/", frame=spec.worldbody.add_frame())
    model = spec.compile()
    q_target = HOME_JOINTS_RAD + np.random.default_rng(1).uniform(-0.2, 0.2, 7)
    T_base_tcp = rizon.tcp_pose(q_target)
    for solver in (ArmIK(), TcpController(model, RobotIndices.from_model(model, "robot/", rizon))):
        result = solver.solve(T_base_tcp, HOME_JOINTS_RAD)
        assert result.within(1e-3, 1e-2), (type(solver).__name__, result)
        np.testing.assert_allclose(rizon.tcp_pose(result.joints)[:3, 3], T_base_tcp[:3, 3], atol=1e-3)


def _project_imports(package: str) -> dict[str, set[str]]:
    """{module file: the ``lerobot_lidea.*`` modules it imports} for every file of ``package``."""
    root = Path(lerobot_lidea.__file__).parent
    imports = {}
    for path in (root / package).rglob("*.py"):
        tree = ast.parse(path.read_text())
        nodes = list(ast.walk(tree))
        names = {alias.name for node in nodes if isinstance(node, ast.Import) for alias in node.names}
        names |= {node.module for node in nodes if isinstance(node, ast.ImportFrom) and node.module}
        imports[str(path.relative_to(root))] = {n for n in names if n.startswith("lerobot_lidea.")}
    return imports


def test_layers_below_the_robot_drivers_do_not_import_them():
    for module, names in _project_imports("convert").items():
        assert not [n for n in names if n.startswith("lerobot_lidea.robot")], module
    allowed = ("lerobot_lidea.geometry", "lerobot_lidea.dataset")
    for module, names in _project_imports("geometry").items():
        assert all(n.startswith(allowed) for n in names), (module, names)
