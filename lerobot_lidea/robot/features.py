"""Names of the Flexiv robot's raw LeRobot features: the arm layout of
:mod:`lerobot_lidea.dataset.raw_arm_layout` with the Rizon 4's joints ``joint1`` … ``joint7``.

The raw state is, in this order (42 values for the one ``front`` camera): the TCP vector ``tcp.x.pos`` …
``gripper.width.pos``, ``joint1.pos … joint7.pos`` (rad), then per camera ``<cam>.K0.pos … <cam>.K8.pos`` and
``<cam>.T_base_cam0.pos … <cam>.T_base_cam15.pos``. Actions: ``tcp.x.pos … gripper.width.pos`` (the policy's
10-D action, same order), or in joint mode ``joint1.pos … joint7.pos gripper.width.pos``. The policy's
``lidea_raw_arm_observation`` step and ``lidea-convert robot`` split this layout into the contract keys.
"""

from __future__ import annotations

from collections.abc import Sequence

from lerobot_lidea.dataset import contract, raw_arm_layout

JOINT_POSITION_NAMES: list[str] = raw_arm_layout.position_names(contract.JOINT_NAMES)
TCP_ACTION_NAMES: list[str] = raw_arm_layout.TCP_NAMES
JOINT_ACTION_NAMES: list[str] = raw_arm_layout.joint_action_names(contract.JOINT_NAMES)


def raw_state_names(cameras: Sequence[str]) -> list[str]:
    """Scalar observation names in the order the robot reports them (= ``observation.state`` names)."""
    return raw_arm_layout.raw_state_names(contract.JOINT_NAMES, cameras)


RAW_STATE_NAMES: list[str] = raw_state_names([contract.DEFAULT_CAMERA])
