"""Raw scalar features of an arm recorded by LeRobot, and their mapping onto the LIDEA data contract.

LeRobot robots expose flat scalar features; ``lerobot-record`` concatenates every scalar observation into one
``observation.state`` in insertion order, and ``lerobot-rollout`` (0.6.1) only passes scalar observations and
actions whose names end in ``.pos`` or ``.vel`` to the policy. An arm with a parallel gripper therefore
serves LIDEA when its scalars are named (any order; :func:`raw_state_names` gives the default order):

* ``tcp.x.pos tcp.y.pos tcp.z.pos tcp.r6_0.pos … tcp.r6_5.pos gripper.width.pos`` — the contract's 10-D TCP
  vector (metres, base frame, rot6d = first two rows of R);
* ``<joint>.pos`` per arm joint (rad or m), ``<joint>`` the robot description's joint name;
* per camera ``<cam>.K0.pos … <cam>.K8.pos`` — row-major colour intrinsics (pixels), and
  ``<cam>.T_base_cam0.pos … <cam>.T_base_cam15.pos`` — row-major camera→base extrinsics.

Joint-mode actions are ``<joint>.pos …`` then ``gripper.width.pos`` (:func:`joint_action_names`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from lerobot_lidea.dataset import contract

POS_SUFFIX = ".pos"


def position_names(names: Sequence[str]) -> list[str]:
    """``name`` → ``name.pos``, the suffix LeRobot passes to policies."""
    return [f"{name}{POS_SUFFIX}" for name in names]


TCP_NAMES: list[str] = position_names(contract.STATE_NAMES)
GRIPPER_WIDTH_NAME: str = TCP_NAMES[-1]


def intrinsics_names(camera: str) -> list[str]:
    return [f"{camera}.K{i}{POS_SUFFIX}" for i in range(9)]


def extrinsics_names(camera: str) -> list[str]:
    return [f"{camera}.T_base_cam{i}{POS_SUFFIX}" for i in range(16)]


def joint_action_names(joint_names: Sequence[str]) -> list[str]:
    """Joint-mode action: arm joint targets, then the gripper width."""
    return [*position_names(joint_names), GRIPPER_WIDTH_NAME]


def raw_state_names(joint_names: Sequence[str], cameras: Sequence[str]) -> list[str]:
    """Default raw ``observation.state`` order: TCP vector, arm joints, each camera's K and T_base_cam."""
    names = [*TCP_NAMES, *position_names(joint_names)]
    for camera in cameras:
        names += intrinsics_names(camera) + extrinsics_names(camera)
    return names


def split_raw_state(
    state: np.ndarray | torch.Tensor,
    names: Sequence[str],
    joint_names: Sequence[str],
    camera: str = contract.DEFAULT_CAMERA,
) -> dict[str, np.ndarray | torch.Tensor]:
    """Raw ``(..., len(names))`` state → contract arrays ``observation.state`` (10), ``observation.joints``
    (``len(joint_names)``, in that order), ``observation.camera.<camera>.K`` (9) and ``.T_base_cam`` (16)."""
    names = list(names)
    if state.shape[-1] != len(names):
        raise ValueError(f"raw state has {state.shape[-1]} values but {len(names)} names were given")
    groups = {
        contract.STATE_KEY: TCP_NAMES,
        contract.JOINTS_KEY: position_names(joint_names),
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
