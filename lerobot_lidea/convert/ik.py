"""Arm inverse kinematics to the ``tcp`` link of the Rizon 4 + 2F-85 URDF (pytorch-kinematics).

A sequence is solved frame by frame, warm-started from the previous solution (plus the home posture and a few
random restarts): among the converged restarts the one closest to the previous joints wins, so the rendered
arm moves smoothly and stays on one IK branch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytorch_kinematics as pk
import torch

from lerobot_lidea.dataset.contract import HOME_JOINTS_RAD
from lerobot_lidea.geometry.robot_model import IKResult, robot_model


class ArmIK:
    """``T_base_tcp -> joints`` for the arm of a URDF (default: the repo's Rizon 4 + 2F-85); a ``TcpIK``."""

    def __init__(
        self,
        urdf_path: Path | None = None,
        num_random_restarts: int = 6,
        max_iterations: int = 80,
        position_tolerance_m: float = 1e-3,
        rotation_tolerance_rad: float = 1e-2,
        seed: int = 0,
    ):
        self.robot = robot_model(urdf_path)
        self.chain = self.robot.chain
        limits = np.stack([self.robot.joint_lower, self.robot.joint_upper], axis=1)
        self.joint_limits = torch.tensor(limits, dtype=torch.float64)
        self.num_random_restarts = num_random_restarts
        self.max_iterations = max_iterations
        self.position_tolerance_m = position_tolerance_m
        self.rotation_tolerance_rad = rotation_tolerance_rad
        self._rng = np.random.default_rng(seed)

    def forward(self, joints: np.ndarray) -> np.ndarray:
        """(7,) -> (4, 4) T_base_tcp."""
        return self.robot.tcp_pose(joints)

    def solve(self, T_base_tcp: np.ndarray, q_start: np.ndarray = HOME_JOINTS_RAD) -> IKResult:
        """One pose (4, 4) -> the solution closest to ``q_start``."""
        return self.solve_sequence(np.asarray(T_base_tcp)[None], q_start)[0]

    def solve_sequence(self, poses: np.ndarray, start_joints: np.ndarray = HOME_JOINTS_RAD) -> list[IKResult]:
        """(N, 4, 4) TCP poses -> IK results, solved in one batch from shared starts (``start_joints``, home,
        random restarts); each frame keeps the converged solution closest to the previous frame's joints."""
        lower, upper = self.joint_limits[:, 0].numpy(), self.joint_limits[:, 1].numpy()
        random = self._rng.uniform(lower, upper, size=(self.num_random_restarts, len(lower)))
        start_joints = np.clip(np.asarray(start_joints, dtype=np.float64), lower, upper)
        solver = pk.PseudoInverseIK(
            self.chain,
            retry_configs=torch.as_tensor(np.vstack([start_joints, HOME_JOINTS_RAD, random])),
            joint_limits=self.joint_limits,
            max_iterations=self.max_iterations,
            pos_tolerance=self.position_tolerance_m,
            rot_tolerance=self.rotation_tolerance_rad,
            early_stopping_any_converged=True,
        )
        solution = solver.solve(pk.Transform3d(matrix=torch.as_tensor(np.asarray(poses, dtype=np.float64))))
        joints = solution.solutions.numpy()
        position_error, rotation_error = solution.err_pos.numpy(), solution.err_rot.numpy()
        converged = solution.converged.numpy()
        results, previous = [], start_joints
        for frame in range(len(poses)):
            if converged[frame].any():
                candidates = np.flatnonzero(converged[frame])
                best = candidates[np.argmin(np.linalg.norm(joints[frame, candidates] - previous, axis=1))]
                previous = joints[frame, best]
            else:
                best = int(np.argmin(position_error[frame] + 0.1 * rotation_error[frame]))
            results.append(
                IKResult(
                    joints[frame, best].copy(),
                    float(position_error[frame, best]),
                    float(rotation_error[frame, best]),
                )
            )
        return results
