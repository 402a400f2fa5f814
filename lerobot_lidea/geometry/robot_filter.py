"""Robot point filter: points within ``margin`` of the robot's collision geometry at a joint configuration.

LIDEA removes the robot arm from robot-demonstration clouds with forward kinematics and the link geometry
("points within a predefined margin of the occupancy volume"). Per call:

1. FK (pytorch-kinematics) gives the base-frame pose of every collision shape.
2. Cull: points outside the box around all shapes (+ margin) are skipped; the rest are binned into a coarse
   grid (``cull_cell_size``) whose cells hold, as a bit set, the shapes that may come within ``margin`` of the
   cell. A cell is marked when a lower bound of the shape's distance at its centre is at most ``margin`` +
   half the cell diagonal, so culling never changes the result, only the work.
3. Exact test of the remaining (point, shape) pairs in the shape frame, in float32: analytic signed distance
   for spheres, boxes, cylinders and capsules; trilinear lookup in a signed-distance grid precomputed at
   construction (``mesh_sdf_pitch``) for meshes.

Steps 2 and 3 for primitives run in one numba pass over the points (``robot_filter_kernel``, compiled on the
first call); mesh lookups stay in NumPy / SciPy on the (point, mesh) pairs that the pass leaves.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

from lerobot_lidea.geometry import robot_filter_kernel
from lerobot_lidea.geometry.robot_description import CollisionShape, RobotDescription
from lerobot_lidea.geometry.validation import ArrayLike, check_points, to_numpy

logger = logging.getLogger(__name__)

JointPositions = ArrayLike | Sequence[float] | Mapping[str, float]

_MAX_CULL_BITS = 64  # one uint64 bit set per cull cell; beyond 64 shapes, neighbouring shapes share a bit
_SURFACE_SAMPLES_PER_PITCH = 3  # surface sample spacing = pitch / 3 when building a mesh distance grid
_CULL_ROUNDING = 1e-6  # m added to the cull tolerance against float rounding (changes only the work)


class _PrimitiveDistance:
    """Size and bounds of a primitive in its own frame (centred, axis z); its distance is the kernel's."""

    cull_slack = 0.0

    def __init__(self, shape: CollisionShape):
        self.cull_kind = shape.kind
        self.cull_size = np.asarray(shape.size, dtype=np.float32)
        radius, half_length = self.cull_size[0], (self.cull_size[1] if shape.kind != "sphere" else 0.0)
        if shape.kind == "box":
            half_extents, self.bounding_radius = self.cull_size, np.linalg.norm(self.cull_size)
        elif shape.kind == "cylinder":
            half_extents, self.bounding_radius = (radius, radius, half_length), np.hypot(radius, half_length)
        else:  # sphere, capsule
            half_extents, self.bounding_radius = (radius, radius, half_length + radius), half_length + radius
        self.half_extents = np.asarray(half_extents, dtype=np.float64)


class _MeshDistanceGrid:
    """Truncated signed distance of a mesh on a regular grid in the shape frame, looked up trilinearly.

    Node distances are exact point-to-triangle distances to the triangle of the nearest of dense surface
    samples (never below the true distance), truncated at ``band``; the sign comes from ``mesh.contains`` for
    watertight meshes (otherwise the distance is unsigned: a shell, which is all a camera sees). The grid
    spans the mesh bounds + ``band``; outside it the distance is +inf. Culling uses the mesh's bounding box
    (the shape frame is centred on it) with a slack for the interpolation error.
    """

    cull_kind = "box"

    def __init__(self, mesh: trimesh.Trimesh, pitch: float, band: float, link: str):
        self.pitch = float(pitch)
        # The lookup may undercut the true distance by the trilinear error of a 1-Lipschitz field
        # (sqrt(3) pitch) plus the surface-sampling error of inside nodes (about pitch / 3).
        self.cull_slack = 2.0 * float(pitch)
        self.cull_size = ((mesh.bounds[1] - mesh.bounds[0]) / 2).astype(np.float32)
        self.half_extents = self.cull_size.astype(np.float64)
        self.bounding_radius = float(np.linalg.norm(mesh.vertices, axis=1).max())
        origin = mesh.bounds[0] - band
        dims = np.ceil((mesh.bounds[1] - mesh.bounds[0] + 2 * band) / pitch).astype(int) + 1
        axes = [origin[i] + pitch * np.arange(dims[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        distance = np.minimum(_surface_distance(mesh, nodes, pitch, band), band)
        if mesh.is_watertight:
            in_bounds = np.all((nodes >= mesh.bounds[0]) & (nodes <= mesh.bounds[1]), axis=1)
            inside = np.zeros(len(nodes), dtype=bool)
            inside[in_bounds] = mesh.contains(nodes[in_bounds])
            distance[inside] *= -1.0
        else:
            logger.warning("collision mesh of link '%s' is not watertight: using unsigned distance", link)
        self.values = distance.astype(np.float32).reshape(dims)
        self._origin = origin.astype(np.float32)[:, None]
        self._upper = (dims - 1).astype(np.float32)

    def signed_distance(self, p_shape: np.ndarray) -> np.ndarray:
        u = (p_shape - self._origin) * np.float32(1.0 / self.pitch)
        in_grid = (u >= 0.0).all(axis=0) & (u[0] <= self._upper[0]) & (u[1] <= self._upper[1])
        in_grid &= u[2] <= self._upper[2]
        distance = np.full(p_shape.shape[1], np.inf, dtype=np.float32)
        distance[in_grid] = ndimage.map_coordinates(self.values, u[:, in_grid], order=1, prefilter=False)
        return distance


def _surface_distance(mesh: trimesh.Trimesh, nodes: np.ndarray, pitch: float, band: float) -> np.ndarray:
    """Unsigned distance of ``nodes`` to ``mesh`` (>= the true distance; inf beyond ``band``)."""
    spacing = pitch / _SURFACE_SAMPLES_PER_PITCH
    samples, sample_faces = trimesh.sample.sample_surface(
        mesh, max(1000, int(np.ceil(mesh.area / spacing**2))), seed=0
    )
    sample_distance, nearest = cKDTree(samples).query(nodes, distance_upper_bound=band)
    distance = np.full(len(nodes), np.inf)
    near = np.flatnonzero(np.isfinite(sample_distance))
    triangles = mesh.triangles[sample_faces[nearest[near]]]
    closest = trimesh.triangles.closest_point(triangles, nodes[near])
    distance[near] = np.linalg.norm(nodes[near] - closest, axis=1)
    return distance


class RobotFilter:
    """Mask the points of a cloud that belong to the robot, from its description and joint positions.

    Example (Rizon 4 + 2F-85; ``joints`` (7,) rad, ``width`` m)::

        robot_filter = RobotFilter.from_urdf("lerobot_lidea/assets/rizon4_2f85.urdf", margin=0.015)
        keep = ~robot_filter.robot_mask(points_base, np.r_[joints, width / 2])

    Args:
        description: kinematics and collision geometry.
        margin: points whose signed distance to the geometry is <= margin (metres) are robot points.
        mesh_sdf_pitch: grid spacing of the mesh distance grids: the looked-up distance is within about
            sqrt(3) * pitch of the true one (mostly above it); build time and memory grow as pitch^-3.
        cull_cell_size: cell size of the per-call cull grid (speed only, not the result).
    """

    def __init__(
        self,
        description: RobotDescription,
        margin: float = 0.01,
        mesh_sdf_pitch: float = 0.004,
        cull_cell_size: float = 0.03,
    ):
        for name, value, lowest in (
            ("margin", margin, 0.0),
            ("mesh_sdf_pitch", mesh_sdf_pitch, 1e-4),
            ("cull_cell_size", cull_cell_size, 1e-3),
        ):
            if not np.isfinite(value) or value < lowest:
                raise ValueError(f"{name} must be a finite length >= {lowest} m, got {value}")
        self.description = description
        self.margin = float(margin)
        self.cull_cell_size = float(cull_cell_size)
        chain = description.chain
        self._frame_of_link = {name: chain.frame_to_idx[name] for name in description.link_names}
        shapes = description.shapes
        self._shape_frame = np.array([self._frame_of_link[shape.link] for shape in shapes])
        self._T_link_shape = np.stack([shape.T_link_shape for shape in shapes])
        self._distances = [
            _MeshDistanceGrid(shape.mesh, mesh_sdf_pitch, self.margin + 2 * mesh_sdf_pitch, shape.link)
            if shape.kind == "mesh"
            else _PrimitiveDistance(shape)
            for shape in shapes
        ]
        self._half_extents = np.stack([d.half_extents for d in self._distances])
        self._bounding_radius = np.array([d.bounding_radius for d in self._distances])
        self._cull_tolerance = (
            self.margin
            + np.sqrt(3.0) / 2 * self.cull_cell_size
            + np.array([d.cull_slack for d in self._distances])
            + _CULL_ROUNDING
        )
        # Primitive sizes (sphere (r, 0, 0), cylinder / capsule (r, h, 0), box half extents); mesh boxes.
        self._cull_size = np.zeros((len(shapes), 3), dtype=np.float32)
        for shape_id, distance in enumerate(self._distances):
            self._cull_size[shape_id, : len(distance.cull_size)] = distance.cull_size
        self._cull_kind = np.array([robot_filter_kernel.KIND_CODE[d.cull_kind] for d in self._distances])
        self._kind = np.array([robot_filter_kernel.KIND_CODE[shape.kind] for shape in shapes])
        bits = min(len(shapes), _MAX_CULL_BITS)
        self._shape_bit = np.arange(len(shapes)) * bits // len(shapes)
        shapes_of_bit = [np.flatnonzero(self._shape_bit == bit) for bit in range(bits)]
        self._bit_start = np.cumsum([0] + [len(ids) for ids in shapes_of_bit])
        self._bit_shapes = np.concatenate(shapes_of_bit)
        self._mesh_shapes_of_bit = [
            (np.uint64(1 << bit), ids[self._kind[ids] == robot_filter_kernel.MESH])
            for bit, ids in enumerate(shapes_of_bit)
            if (self._kind[ids] == robot_filter_kernel.MESH).any()
        ]
        self._mesh_bits = np.uint64(sum(int(bit) for bit, _ in self._mesh_shapes_of_bit))

    @property
    def mesh_grid_nbytes(self) -> int:
        """Memory held by the precomputed mesh distance grids."""
        return sum(d.values.nbytes for d in self._distances if isinstance(d, _MeshDistanceGrid))

    @classmethod
    def from_urdf(
        cls, path: str | Path, margin: float = 0.01, mesh_dir: str | Path | None = None, **kwargs: float
    ) -> RobotFilter:
        """Filter for a URDF; ``mesh_dir`` resolves mesh paths (see ``RobotDescription.from_urdf``)."""
        return cls(RobotDescription.from_urdf(path, mesh_dir=mesh_dir), margin=margin, **kwargs)

    @classmethod
    def from_mjcf(cls, path: str | Path, margin: float = 0.01, **kwargs: float) -> RobotFilter:
        """Filter for an MJCF robot file; joint values are MuJoCo ``qpos`` of the listed joints."""
        return cls(RobotDescription.from_mjcf(path), margin=margin, **kwargs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Actuated (non-mimic) joints: the order of array ``joint_positions``."""
        return self.description.joint_names

    @property
    def link_names(self) -> tuple[str, ...]:
        return self.description.link_names

    def joint_vector(self, joint_positions: JointPositions) -> np.ndarray:
        """(J,) or (B, J) float64 positions in ``joint_names`` order.

        An array must list every joint; a mapping may leave joints out (they take
        ``description.default_positions``: 0, or MuJoCo's ``qpos0``, clamped into the joint limits).
        """
        names = self.joint_names
        if isinstance(joint_positions, Mapping):
            unknown = sorted(set(joint_positions) - set(names))
            if unknown:
                raise ValueError(f"joint_positions has unknown joints {unknown}; valid joints: {list(names)}")
            q = self.description.default_positions.copy()
            for name, value in joint_positions.items():
                q[names.index(name)] = value
        else:
            if isinstance(joint_positions, torch.Tensor):
                joint_positions = to_numpy(joint_positions, "joint_positions")
            try:
                q = np.asarray(joint_positions, dtype=np.float64)
            except (TypeError, ValueError) as error:
                raise ValueError(
                    f"joint_positions must be numbers (rad or m), got {joint_positions!r}"
                ) from error
            if q.ndim not in (1, 2) or q.shape[-1] != len(names):
                raise ValueError(
                    f"joint_positions must have shape ({len(names)},) or (B, {len(names)}) in the order of "
                    f"joint_names {list(names)}, got shape {q.shape}"
                )
        if not np.isfinite(q).all():
            raise ValueError(f"joint_positions must be finite (rad or m), got {q.tolist()}")
        return q

    def link_poses(self, joint_positions: JointPositions) -> dict[str, np.ndarray]:
        """Base-frame pose ``T_base_link`` of every link: (4, 4), or (B, 4, 4) for batched positions."""
        q = self.joint_vector(joint_positions)
        T = self._frame_poses(np.atleast_2d(q))
        return {name: T[index, 0] if q.ndim == 1 else T[index] for name, index in self._frame_of_link.items()}

    def tcp_pose(self, joint_positions: JointPositions, link: str = "tcp") -> np.ndarray:
        """``T_base_tcp`` (4, 4) (or (B, 4, 4)): the pose of link ``link``."""
        if link not in self._frame_of_link:
            raise ValueError(f"the robot has no link '{link}'; links: {list(self.link_names)}")
        return self.link_poses(joint_positions)[link]

    def robot_mask(self, points_base: ArrayLike, joint_positions: JointPositions) -> np.ndarray:
        """(N,) bool: True where a point lies within ``margin`` of the robot at ``joint_positions``.

        Args:
            points_base: (N, 3) finite points in the robot base frame, metres (numpy or torch).
            joint_positions: (J,) array in ``joint_names`` order or a mapping {joint name: position}.
        """
        check_points(points_base, "points_base")
        points = np.asarray(to_numpy(points_base, "points_base"), dtype=np.float32)
        if not np.isfinite(points).all():
            raise ValueError("points_base must be finite (drop depth holes before filtering)")
        q = self.joint_vector(joint_positions)
        if q.ndim != 1:
            raise ValueError(f"robot_mask takes one configuration, joint_positions has shape {q.shape}")
        cull_bits, primitive_mask = robot_filter_kernel.compiled()  # imports numba

        T_base_shape = self._frame_poses(q[None])[self._shape_frame, 0] @ self._T_link_shape
        R_base_shape, t_base_shape = T_base_shape[:, :3, :3], T_base_shape[:, :3, 3]
        reach = self._reach(T_base_shape, np.full(len(T_base_shape), self.margin))
        lo = (t_base_shape - reach).min(axis=0).astype(np.float32)
        hi = (t_base_shape + reach).max(axis=0).astype(np.float32)
        size = self.cull_cell_size
        cells = np.ceil((hi - lo) / size).astype(np.int64) + 1
        reach = self._reach(T_base_shape, self._cull_tolerance)
        first = np.clip(np.floor((t_base_shape - reach - lo) / size), 0, cells - 1).astype(np.int64)
        last = np.clip(np.floor((t_base_shape + reach - lo) / size), 0, cells - 1).astype(np.int64)
        cell_bits = cull_bits(
            np.ascontiguousarray(R_base_shape),
            np.ascontiguousarray(t_base_shape),
            self._cull_kind,
            self._cull_size,
            self._cull_tolerance,
            self._shape_bit,
            first,
            last - first + 1,
            lo.astype(np.float64),
            size,
            cells,
        )
        R32_base_shape, t32_base_shape = R_base_shape.astype(np.float32), t_base_shape.astype(np.float32)
        mask, pending = primitive_mask(
            np.ascontiguousarray(points),
            lo,
            hi,
            np.float32(1.0 / size),
            cells,
            cell_bits,
            self._bit_start,
            self._bit_shapes,
            R32_base_shape,
            t32_base_shape,
            self._kind,
            self._cull_size,
            np.float32(self.margin),
            self._mesh_bits,
        )
        if self._mesh_shapes_of_bit:
            self._mesh_mask(points, R32_base_shape, t32_base_shape, pending, mask)
        return mask

    def _mesh_mask(
        self,
        points: np.ndarray,
        R32_base_shape: np.ndarray,
        t32_base_shape: np.ndarray,
        pending: np.ndarray,
        mask: np.ndarray,
    ) -> None:
        """Set ``mask`` where a mesh of a point's ``pending`` cull bits is within ``margin`` (grid lookup)."""
        candidates = np.flatnonzero(pending)
        pending = pending.take(candidates)
        for bit, shape_ids in self._mesh_shapes_of_bit:
            selected = candidates.take(np.flatnonzero(pending & bit))
            for shape_id in shape_ids:
                selected = selected[~mask.take(selected)]
                if not len(selected):
                    break
                xyz = np.ascontiguousarray(points.take(selected, axis=0).T)
                p_shape = R32_base_shape[shape_id].T @ (xyz - t32_base_shape[shape_id, :, None])
                mask[selected[self._distances[shape_id].signed_distance(p_shape) <= self.margin]] = True

    def _frame_poses(self, q: np.ndarray) -> np.ndarray:
        """(frames, B, 4, 4) chain frame poses for (B, J) user joint positions."""
        description = self.description
        chain_q = q[:, description.chain_joint_source] * description.chain_joint_scale
        chain_q += description.chain_joint_offset
        with torch.inference_mode():
            return description.chain.forward_kinematics_tensor(torch.from_numpy(chain_q)).numpy()

    def _reach(self, T_base_shape: np.ndarray, padding: np.ndarray) -> np.ndarray:
        """(S, 3) half-size of a base-frame box around each shape grown by ``padding`` (S,).

        The tighter of the boxes around the shape's rotated bounding box and around its bounding sphere.
        """
        box = np.einsum("sij,sj->si", np.abs(T_base_shape[:, :3, :3]), self._half_extents + padding[:, None])
        return np.minimum(box, (self._bounding_radius + padding)[:, None])
