"""What a tabletop task provides: its objects, randomised reset, staged success and its expert's waypoints."""

from __future__ import annotations

import abc
from collections.abc import Iterator
from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_lidea.sim.appearance import ObjectColor, jitter_color
from lerobot_lidea.sim.motion import MotionStyle, Waypoint

if TYPE_CHECKING:
    from lerobot_lidea.sim.scene import TabletopSim

# Where unused objects (e.g. the OOD distractor in an in-distribution episode) wait: on the floor, out of
# view.
PARKING_XY = (-1.2, 1.5)


class StageTracker:
    """Progressive staged success as in the paper's tables: stage k counts once stages 1..k were reached."""

    def __init__(self, stage_names: tuple[str, ...]) -> None:
        self.stage_names = stage_names
        self.reached = [False] * len(stage_names)

    def update(self, conditions: list[bool]) -> list[bool]:
        if len(conditions) != len(self.stage_names):
            raise ValueError(f"expected {len(self.stage_names)} stage conditions, got {len(conditions)}")
        for k, condition in enumerate(conditions):
            if condition and (k == 0 or self.reached[k - 1]):
                self.reached[k] = True
        return list(self.reached)


class TabletopTask(abc.ABC):
    """A task modelled on one of the paper's: builds/resets its objects, scores stages, plans an expert."""

    name: ClassVar[str]
    description: ClassVar[str]
    stage_names: ClassVar[tuple[str, ...]]
    max_episode_steps: ClassVar[int]
    graspable_bodies: ClassVar[tuple[str, ...]] = ()  # the hand's grasp assist may weld these
    interaction_bodies: ClassVar[tuple[str, ...]] = ()  # bodies the agent touches (for the ROI box)
    colors: ClassVar[dict[str, ObjectColor]] = {}

    @abc.abstractmethod
    def build(self, spec: mujoco.MjSpec) -> None:
        """Add the task's bodies (and an OOD distractor) to the scene spec."""

    def bind(self, model: mujoco.MjModel) -> None:
        """Resolve names in the compiled model (called once, after compilation)."""
        self.model = model

    @abc.abstractmethod
    def reset(self, sim: TabletopSim, rng: np.random.Generator, ood: bool) -> None:
        """Sample object poses and colours (``ood``: novel target colour + a training-colour distractor)."""

    @abc.abstractmethod
    def stage_conditions(self, sim: TabletopSim) -> list[bool]:
        """Whether each stage's condition holds in the current state (before the progressive latch)."""

    @abc.abstractmethod
    def expert_waypoints(self, sim: TabletopSim, style: MotionStyle) -> Iterator[Waypoint]:
        """The scripted expert's TCP waypoints, generated lazily from the live scene."""

    # ------------------------------------------------------------------ helpers for subclasses

    def set_colors(self, rng: np.random.Generator, ood: bool, geoms_by_object: dict[str, list[int]]) -> None:
        """Jittered training colours; in OOD mode the objects with a ``novel`` colour take it."""
        for name, color in self.colors.items():
            base = color.novel if (ood and color.novel is not None) else color.training
            rgb = jitter_color(base, rng)
            for geom in geoms_by_object[name]:
                self.model.geom_rgba[geom, :3] = rgb


def add_box_body(
    spec: mujoco.MjSpec,
    name: str,
    half_size,
    mass: float,
    rgba,
    free: bool = True,
    friction=(1.0, 0.01, 0.001),
) -> mujoco.MjsBody:
    """A (free) box body with one collision geom named ``<name>/geom``, parked out of view."""
    body = spec.worldbody.add_body(name=name, pos=[*PARKING_XY, -0.7])
    if free:
        body.add_freejoint(name=f"{name}/joint")
    body.add_geom(
        name=f"{name}/geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=half_size,
        mass=mass,
        rgba=rgba,
        friction=friction,
        condim=4,
    )
    return body


def set_free_body_pose(sim: TabletopSim, body_name: str, position, yaw: float) -> None:
    """Place a free body at ``position`` with heading ``yaw`` (rad about z), at rest."""
    joint = sim.model.body_jntadr[sim.body_id(body_name)]
    qpos, qvel = sim.model.jnt_qposadr[joint], sim.model.jnt_dofadr[joint]
    sim.data.qpos[qpos : qpos + 3] = position
    sim.data.qpos[qpos + 3 : qpos + 7] = Rotation.from_euler("z", yaw).as_quat(scalar_first=True)
    sim.data.qvel[qvel : qvel + 6] = 0.0


def park_free_body(sim: TabletopSim, body_name: str, slot: int = 0) -> None:
    set_free_body_pose(sim, body_name, [PARKING_XY[0] - 0.2 * slot, PARKING_XY[1], -0.7], 0.0)


def body_yaw(sim: TabletopSim, body_name: str) -> float:
    R = sim.data.xmat[sim.body_id(body_name)].reshape(3, 3)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def sample_separated_xy(
    rng: np.random.Generator, low, high, count: int, min_distance: float, max_tries: int = 1000
) -> np.ndarray:
    """``count`` points uniform in the box [low, high], ``min_distance`` apart (rejection sampling)."""
    for _ in range(max_tries):
        points = rng.uniform(low, high, size=(count, 2))
        distances = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.eye(count) * 1e9
        if distances.min() >= min_distance:
            return points
    raise RuntimeError(f"could not place {count} objects {min_distance} m apart in {low}..{high}")
