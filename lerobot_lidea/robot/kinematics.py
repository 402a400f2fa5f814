"""Forward kinematics of the project URDF to the ``tcp`` link (pytorch-kinematics), for joint-space safety
checks."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
import pytorch_kinematics as pk
import torch

from lerobot_lidea.dataset.contract import JOINT_NAMES

TCP_LINK = "tcp"


def default_urdf_path() -> Path:
    return Path(str(resources.files("lerobot_lidea") / "assets" / "rizon4_2f85.urdf"))


@cache
def _tcp_chain(urdf_path: Path) -> pk.SerialChain:
    return pk.build_serial_chain_from_urdf(urdf_path.read_text(), TCP_LINK).to(dtype=torch.float64)


class TcpForwardKinematics:
    """``q (7,) -> T_base_tcp (4, 4)``, the serial chain to ``tcp`` and the limits of ``joint1..joint7``."""

    def __init__(self, urdf_path: Path | None = None) -> None:
        path = urdf_path or default_urdf_path()
        chain = _tcp_chain(path)
        names = chain.get_joint_parameter_names()
        if names != JOINT_NAMES:
            raise ValueError(f"{path}: the chain to {TCP_LINK!r} has joints {names}, expected {JOINT_NAMES}")
        self.chain = chain
        lower, upper = chain.get_joint_limits()
        self.joint_lower = np.asarray(lower, dtype=np.float64)
        self.joint_upper = np.asarray(upper, dtype=np.float64)

    def tcp_pose(self, joint_positions: np.ndarray) -> np.ndarray:
        q = torch.as_tensor(np.asarray(joint_positions, dtype=np.float64))
        return self.chain.forward_kinematics(q).get_matrix()[0].numpy()

    def tcp_position(self, joint_positions: np.ndarray) -> np.ndarray:
        return self.tcp_pose(joint_positions)[:3, 3]
