"""Names of the Flexiv robot's raw LeRobot features, and their mapping onto the LIDEA data contract.

LeRobot robots expose flat scalar features; ``lerobot-record`` concatenates every scalar observation into one
``observation.state`` in insertion order, and ``lerobot-rollout`` (0.6.1) only passes scalar observations and
actions whose names end in ``.pos`` or ``.vel`` to the policy. Every scalar of this robot therefore ends in
``.pos`` and the raw state is, in this order (42 values for the one ``front`` camera):

* ``tcp.x.pos tcp.y.pos tcp.z.pos tcp.r6_0.pos … tcp.r6_5.pos gripper.width.pos`` — the contract's 10-D TCP
  vector (metres, base frame, rot6d = first two rows of R);
* ``joint1.pos … joint7.pos`` — joint positions (rad);
* per camera ``<cam>.K0.pos … <cam>.K8.pos`` — row-major colour intrinsics (pixels), and
  ``<cam>.T_base_cam0.pos … <cam>.T_base_cam15.pos`` — row-major camera→base extrinsics.

Actions: ``tcp.x.pos … gripper.width.pos`` (the policy's 10-D action, same order), or in joint mode
``joint1.pos … joint7.pos gripper.width.pos``. :func:`split_raw_state` turns the raw state into the contract
keys (used by ``lidea-convert robot`` and by :mod:`lerobot_lidea.robot.processor_raw_observation` at rollout).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from lerobot_lidea.dataset import contract

POS_SUFFIX = ".pos"
TCP_NAMES: list[str] = [f"{name}{POS_SUFFIX}" for name in contract.STATE_NAMES]
GRIPPER_WIDTH_NAME: str = TCP_NAMES[-1]
JOINT_POSITION_NAMES: list[str] = [f"{name}{POS_SUFFIX}" for name in contract.JOINT_NAMES]

TCP_ACTION_NAMES: list[str] = TCP_NAMES
JOINT_ACTION_NAMES: list[str] = [*JOINT_POSITION_NAMES, GRIPPER_WIDTH_NAME]


def intrinsics_names(camera: str) -> list[str]:
    return [f"{camera}.K{i}{POS_SUFFIX}" for i in range(9)]


def extrinsics_names(camera: str) -> list[str]:
    return [f"{camera}.T_base_cam{i}{POS_SUFFIX}" for i in range(16)]


def raw_state_names(cameras: Sequence[str]) -> list[str]:
    """Scalar observation names in the order the robot reports them (= ``observation.state`` names)."""
    names = [*TCP_NAMES, *JOINT_POSITION_NAMES]
    for camera in cameras:
        names += intrinsics_names(camera) + extrinsics_names(camera)
    return names


RAW_STATE_NAMES: list[str] = raw_state_names([contract.DEFAULT_CAMERA])


def split_raw_state(
    state: np.ndarray | torch.Tensor,
    names: Sequence[str] = RAW_STATE_NAMES,
    camera: str = contract.DEFAULT_CAMERA,
) -> dict[str, np.ndarray | torch.Tensor]:
    """Raw ``(..., len(names))`` state → contract arrays ``observation.state`` (10), ``observation.joints``
    (7),
    ``observation.camera.<camera>.K`` (9) and ``observation.camera.<camera>.T_base_cam`` (16)."""
    names = list(names)
    if state.shape[-1] != len(names):
        raise ValueError(f"raw state has {state.shape[-1]} values but {len(names)} names were given")
    groups = {
        contract.STATE_KEY: TCP_NAMES,
        contract.JOINTS_KEY: JOINT_POSITION_NAMES,
        contract.intrinsics_key(camera): intrinsics_names(camera),
        contract.extrinsics_key(camera): extrinsics_names(camera),
    }
    out = {}
    for key, wanted in groups.items():
        missing = [name for name in wanted if name not in names]
        if missing:
            raise ValueError(f"raw state names lack {missing[:3]}… needed for {key!r}")
        index = [names.index(name) for name in wanted]
        out[key] = (
            state[..., torch.as_tensor(index, device=state.device)]
            if isinstance(state, torch.Tensor)
            else state[..., index]
        )
    return out
