"""This arm's teleoperators: discovery, the shared TCP target, key/SpaceMouse mappings, the waypoint loop."""

from types import SimpleNamespace

import numpy as np
import pytest
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.utils import make_teleoperator_from_config

import lerobot_policy_lidea  # noqa: F401  (registers the plugin)
from lerobot_lidea.geometry.rotations import tcp_vector_to_pose
from lerobot_lidea.robot.features import TCP_ACTION_NAMES
from lerobot_lidea.robot.safety import WorkspaceBox
from lerobot_lidea.robot.teleop.config_flexiv_spacemouse import FlexivSpaceMouseConfig
from lerobot_lidea.robot.teleop.config_flexiv_waypoints import FlexivWaypointsConfig
from lerobot_lidea.robot.teleop.ee_target import EndEffectorTarget, home_tcp_pose
from lerobot_lidea.robot.teleop.flexiv_keyboard import keys_to_velocities
from lerobot_lidea.robot.teleop.flexiv_spacemouse import FlexivSpaceMouse, state_to_velocities
from lerobot_lidea.robot.teleop.flexiv_waypoints import FlexivWaypoints

HOME = home_tcp_pose((0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0))
BOX = WorkspaceBox((0.35, -0.40, 0.02), (0.80, 0.30, 0.45))


def pose_of(action: dict) -> tuple[np.ndarray, float]:
    return tcp_vector_to_pose(np.array([action[name] for name in TCP_ACTION_NAMES]))


@pytest.mark.parametrize("name", ["flexiv_keyboard", "flexiv_spacemouse", "flexiv_waypoints"])
def test_teleoperators_are_registered_and_resolve_to_their_class(name):
    config = TeleoperatorConfig.get_choice_class(name)(calibration_dir=None)
    assert config.type == name
    if name == "flexiv_waypoints":
        assert isinstance(make_teleoperator_from_config(config), FlexivWaypoints)


def test_the_target_starts_at_the_home_tcp_and_stays_in_the_box():
    target = EndEffectorTarget(HOME, 0.085, BOX)
    assert np.allclose(target.T_base_tcp, HOME)
    target.step(np.array([0.0, 0.0, -1.0]), np.zeros(3), -1.0, dt=1.0)  # 1 m down, close fully
    T, width = pose_of(target.action())
    assert T[2, 3] == pytest.approx(BOX.low[2]) and width == 0.0
    target.step(np.zeros(3), np.array([0.0, 0.0, np.pi / 2]), 0.0, dt=1.0)  # yaw about the TCP z
    T_rotated, _ = pose_of(target.action())
    assert np.allclose(T_rotated[:3, 2], T[:3, 2]) and np.allclose(T_rotated[:3, 0], T[:3, 1], atol=1e-6)


def test_keys_map_to_base_frame_translation_tcp_rotation_and_width():
    linear, angular, width_velocity = keys_to_velocities({"w", "d", "r", "u", "c"}, 0.1, 0.5, 0.08)
    assert np.allclose(linear, [0.1, -0.1, 0.1]) and np.allclose(angular, [0.0, 0.0, 0.5])
    assert width_velocity == -0.08
    linear, _, _ = keys_to_velocities({"w", "s", "x", "left"}, 0.1, 0.5, 0.08)  # opposite keys cancel
    assert np.allclose(linear, 0.0)


def test_spacemouse_deadzone_signs_and_buttons():
    config = FlexivSpaceMouseConfig(axis_signs=(1, -1, 1, 1, 1, 1), deadzone=0.1)
    state = SimpleNamespace(x=0.05, y=0.5, z=-1.5, roll=0.0, pitch=0.0, yaw=0.2, buttons=[0, 1])
    linear, angular, width_velocity = state_to_velocities(state, config)
    assert np.allclose(linear, [0.0, -0.05, -0.1]) and np.allclose(angular, [0.0, 0.0, 0.12])
    assert width_velocity == pytest.approx(config.width_speed_mps)


def test_spacemouse_reports_a_missing_driver(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "pyspacemouse", None)
    with pytest.raises(ImportError, match="pip install pyspacemouse"):
        FlexivSpaceMouse(FlexivSpaceMouseConfig()).connect()


def test_waypoint_teleop_moves_at_its_speed_through_the_loop():
    below_home = [*(HOME[:3, 3] - [0.0, 0.0, 0.04])]
    waypoints = [[*below_home, 0.085], [*below_home, 0.0]]
    teleop = FlexivWaypoints(FlexivWaypointsConfig(waypoints=waypoints, linear_speed_mps=0.1, fps=10))
    teleop.connect()
    heights = [pose_of(teleop.get_action())[0][2, 3] for _ in range(4)]
    assert np.allclose(np.diff([HOME[2, 3], *heights]), -0.01)  # 0.1 m/s at 10 Hz
    widths = [pose_of(teleop.get_action())[1] for _ in range(3)]
    assert widths[0] == pytest.approx(0.085 - 0.008) and widths[-1] < widths[0]
    with pytest.raises(ValueError, match=r"\[x, y, z, width\]"):
        FlexivWaypoints(FlexivWaypointsConfig(waypoints=[[0.5, 0.0, 0.2]]))
