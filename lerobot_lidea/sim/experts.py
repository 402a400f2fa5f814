"""Scripted experts for both embodiments: a task's waypoints, time-parametrised, as absolute TCP actions.

The same task waypoints drive the robot (through the TCP controller) and the human hand (kinematically), so
the two demonstrate the same strategy; :class:`~lerobot_lidea.sim.motion.MotionStyle` gives each episode its
randomised, embodiment-typical variation. Segments follow minimum-jerk profiles (position and width
interpolated, orientation slerped); humans add a smooth tremor.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector
from lerobot_lidea.sim.motion import MotionStyle, Waypoint


def minimum_jerk(tau: float) -> float:
    """Minimum-jerk time scaling s(tau) on [0, 1] (zero velocity and acceleration at both ends)."""
    tau = float(np.clip(tau, 0.0, 1.0))
    return float(np.clip(tau**3 * (10 - 15 * tau + 6 * tau**2), 0.0, 1.0))  # clip float round-off near 1


class ScriptedExpert:
    """Produces the expert's action (10,) for every control period of an episode on ``sim``.

    Args:
        sim: a reset :class:`~lerobot_lidea.sim.scene.TabletopSim` (its embodiment selects the style).
        rng: the episode's random generator (style sampling, jitter, tremor).
    """

    def __init__(self, sim, rng: np.random.Generator) -> None:
        self.sim = sim
        self.dt = 1.0 / sim.config.control_fps
        home_yaw = float(np.arctan2(*sim.tcp_pose()[:3, 1][[1, 0]]))
        workspace_xy = np.mean(
            [sim.data.xpos[sim.body_id(b)][:2] for b in sim.task.graspable_bodies] or [[0.5, 0]], 0
        )
        self.style = MotionStyle.sample(
            sim.embodiment, rng, home_yaw, np.asarray(sim.config.shoulder_position[:2]), workspace_xy
        )
        self._waypoints = sim.task.expert_waypoints(sim, self.style)
        T, width = sim.agent_tcp_pose(), sim.agent_width()
        self._from: tuple[np.ndarray, float] = (T, width)
        self._target: Waypoint | None = None
        self._elapsed = 0.0
        self._tremor = np.zeros(3)
        self.done = False
        self._next_waypoint()

    def _next_waypoint(self) -> None:
        if self._target is not None:
            self._from = (self._target.T_base_tcp, self._target.width)
        self._target = next(self._waypoints, None)
        self._elapsed = 0.0
        if self._target is None:
            self.done = True
            return
        T_from, T_to = self._from[0], self._target.T_base_tcp
        self._slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_from[:3, :3], T_to[:3, :3]])))

    def act(self) -> np.ndarray:
        """The TCP target (x, y, z, r6, width) at the end of the next control period."""
        if self.done:
            T, width = self._from
        else:
            self._elapsed += self.dt
            waypoint = self._target
            s = minimum_jerk(self._elapsed / max(waypoint.duration, 1e-6))
            T = np.eye(4)
            T[:3, 3] = (1 - s) * self._from[0][:3, 3] + s * waypoint.T_base_tcp[:3, 3]
            T[:3, :3] = self._slerp([s]).as_matrix()[0]
            width = (1 - s) * self._from[1] + s * waypoint.width
            if self._elapsed >= waypoint.duration + waypoint.hold - 1e-9:
                self._next_waypoint()
        if self.style.embodiment is Embodiment.HUMAN:
            # Smooth physiological tremor: a first-order low-pass filtered random walk.
            self._tremor = 0.7 * self._tremor + self.style.rng.normal(0.0, self.style.tremor, size=3)
            T = T.copy()
            T[:3, 3] += self._tremor
        return pose_to_tcp_vector(T, float(np.clip(width, 0.0, 0.085))).astype(np.float32)
