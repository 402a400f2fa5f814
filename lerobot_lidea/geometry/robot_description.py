"""Robot description (URDF or MJCF) -> kinematic chain, joint mapping and per-link collision shapes.

The chain is a pytorch-kinematics ``Chain`` (float64). Joint values given by the user (``joint_names``: the
actuated, non-mimic joints, in description order) are mapped to the chain's joint parameters by an affine map
``chain_q = user_q[source] * scale + offset`` that also covers mimic joints (URDF ``<mimic>``, MJCF joint
equalities) and MuJoCo's reference positions (``qpos0``).

Collision shapes are expressed in a local frame ``T_link_shape``: primitives are centred at its origin with
their axis along z (sizes are half-extents / radius and half-length), meshes are re-centred on their bounding
box centre.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import pytorch_kinematics as pk
import torch
import trimesh
import yourdfpy
from lxml import etree

logger = logging.getLogger(__name__)

ShapeKind = Literal["sphere", "box", "cylinder", "capsule", "mesh"]

_URDF_JOINT_TYPES = {"revolute", "continuous", "prismatic", "fixed"}


@dataclass(frozen=True)
class CollisionShape:
    """One collision geometry rigidly attached to ``link``.

    ``size``: sphere ``(radius,)``, box ``(hx, hy, hz)`` half-extents, cylinder / capsule ``(radius,
    half_length)`` along the shape z axis, mesh ``()`` (the geometry is ``mesh``, in the shape frame).
    """

    link: str
    kind: ShapeKind
    T_link_shape: np.ndarray
    size: tuple[float, ...] = ()
    mesh: trimesh.Trimesh | None = None


@dataclass(frozen=True)
class RobotDescription:
    """Kinematics and collision geometry of one robot; poses are in the chain root frame (``base_link``)."""

    name: str
    chain: pk.Chain
    base_link: str
    link_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    joint_limits: np.ndarray  # (J, 2) lower, upper; +-inf where unbounded
    default_positions: np.ndarray  # (J,) used for joints a caller leaves out
    chain_joint_source: np.ndarray  # (K,) index into joint_names for each chain joint parameter
    chain_joint_scale: np.ndarray  # (K,)
    chain_joint_offset: np.ndarray  # (K,)
    shapes: tuple[CollisionShape, ...]
    urdf_path: Path | None = None  # the URDF it was read from (None: an MJCF)

    @classmethod
    def from_urdf(cls, path: str | Path, mesh_dir: str | Path | None = None) -> RobotDescription:
        """Parse a URDF (yourdfpy) and build its chain (pytorch-kinematics).

        Mesh filenames (relative, absolute or ``package://``) are resolved against ``mesh_dir`` (default: the
        URDF's folder, then its parents) with yourdfpy's filename handler.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"URDF file not found: {path}")
        _check_urdf_tree(path)
        try:
            urdf = yourdfpy.URDF.load(
                str(path),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        except (ValueError, TypeError, KeyError, IndexError, AttributeError) as error:  # e.g. xyz="1 x 2"
            raise ValueError(f"{path}: not a valid URDF ({type(error).__name__}: {error})") from error
        for joint in urdf.robot.joints:
            if joint.type not in _URDF_JOINT_TYPES:
                raise ValueError(
                    f"{path}: joint '{joint.name}' has type '{joint.type}'; "
                    f"supported: {sorted(_URDF_JOINT_TYPES)}"
                )
        try:
            chain = pk.build_chain_from_urdf(path.read_bytes()).to(dtype=torch.float64)
        except (ValueError, TypeError, KeyError, IndexError, AttributeError) as error:
            raise ValueError(f"{path}: not a valid URDF chain ({type(error).__name__}: {error})") from error

        joint_names = tuple(urdf.actuated_joint_names)
        limits = np.array([_urdf_limits(urdf.joint_map[name]) for name in joint_names], dtype=np.float64)
        defaults = np.clip(np.zeros(len(joint_names)), limits[:, 0], limits[:, 1])

        masters = {
            j.name: (j.mimic.joint, _or(j.mimic.multiplier, 1.0), _or(j.mimic.offset, 0.0))
            for j in urdf.robot.joints
            if j.mimic is not None
        }
        affine = [
            _resolve_mimic(name, masters, joint_names, path) for name in chain.get_joint_parameter_names()
        ]

        resolve = partial(yourdfpy.filename_handler_magic, dir=str(mesh_dir or path.parent))
        shapes = tuple(
            _urdf_collision_shape(link.name, collision, resolve, path)
            for link in urdf.robot.links
            for collision in link.collisions
        )
        return cls._build(
            name=urdf.robot.name,
            chain=chain,
            link_names=tuple(link.name for link in urdf.robot.links),
            joint_names=joint_names,
            limits=limits,
            defaults=defaults,
            affine=affine,
            shapes=shapes,
            path=path,
            urdf_path=path,
        )

    @classmethod
    def from_mjcf(cls, path: str | Path) -> RobotDescription:
        """Compile an MJCF with MuJoCo and read bodies, joints and collision geoms from the compiled model.

        Links are bodies; the world body is the base (its own geoms, e.g. a floor, are not robot geometry).
        Collision geoms are those with ``contype`` or ``conaffinity`` set. Hinge and slide joints only; joint
        values are MuJoCo ``qpos``. Linear joint equalities become mimic joints.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"MJCF file not found: {path}")
        model = mujoco.MjModel.from_xml_path(str(path))
        chain = _chain_from_mjmodel(model, path)
        joint_ids = [j for j in range(model.njnt) if model.jnt_type[j] in _MJ_JOINT_TYPES]
        mimics = _mjcf_mimics(model, path)

        joint_names = tuple(model.joint(j).name for j in joint_ids if j not in mimics)
        name_to_user = {name: i for i, name in enumerate(joint_names)}
        qpos0 = {model.joint(j).name: float(model.qpos0[model.jnt_qposadr[j]]) for j in joint_ids}
        limits = np.array(
            [
                model.jnt_range[j] if model.jnt_limited[j] else (-np.inf, np.inf)
                for j in joint_ids
                if j not in mimics
            ],
            dtype=np.float64,
        ).reshape(-1, 2)
        defaults = np.clip([qpos0[name] for name in joint_names], limits[:, 0], limits[:, 1])

        affine = []
        for name in chain.get_joint_parameter_names():
            joint_id = model.joint(name).id
            if joint_id in mimics:
                master_id, poly = mimics[joint_id]
                master = model.joint(master_id).name
                # MuJoCo: q - q0 = a0 + a1 (q_master - q0_master); the chain takes q - q0.
                affine.append((name_to_user[master], poly[1], poly[0] - poly[1] * qpos0[master]))
            else:
                affine.append((name_to_user[name], 1.0, -qpos0[name]))

        shapes = tuple(
            _mjcf_geom_shape(model, geom_id, path)
            for geom_id in range(model.ngeom)
            if model.geom_bodyid[geom_id] != 0
            and (model.geom_contype[geom_id] or model.geom_conaffinity[geom_id])
        )
        return cls._build(
            name=path.stem,
            chain=chain,
            link_names=tuple(model.body(b).name for b in range(model.nbody)),
            joint_names=joint_names,
            limits=limits,
            defaults=defaults,
            affine=affine,
            shapes=shapes,
            path=path,
        )

    @classmethod
    def _build(
        cls,
        *,
        name: str,
        chain: pk.Chain,
        link_names: tuple[str, ...],
        joint_names: tuple[str, ...],
        limits: np.ndarray,
        defaults: np.ndarray,
        affine: list[tuple[int, float, float]],
        shapes: tuple[CollisionShape, ...],
        path: Path,
        urdf_path: Path | None = None,
    ) -> RobotDescription:
        if not shapes:
            raise ValueError(f"{path}: the robot has no collision geometry to filter with")
        source, scale, offset = zip(*affine, strict=True) if affine else ((), (), ())
        return cls(
            name=name,
            chain=chain,
            base_link=chain.idx_to_frame[0],
            link_names=link_names,
            joint_names=joint_names,
            joint_limits=limits,
            default_positions=np.asarray(defaults, dtype=np.float64),
            chain_joint_source=np.asarray(source, dtype=np.int64),
            chain_joint_scale=np.asarray(scale, dtype=np.float64),
            chain_joint_offset=np.asarray(offset, dtype=np.float64),
            shapes=shapes,
            urdf_path=urdf_path,
        )


def _or(value: float | None, default: float) -> float:
    return default if value is None else float(value)


def _check_urdf_tree(path: Path) -> None:
    """Raise a ``ValueError`` naming ``path`` unless it is URDF XML whose joints form one tree of links with
    at least one movable joint (yourdfpy and pytorch-kinematics fail on the others with unrelated errors)."""
    try:
        robot = etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as error:
        raise ValueError(f"{path}: not valid XML ({error})") from None
    if robot.tag != "robot":
        raise ValueError(f"{path}: the root element must be <robot>, got <{robot.tag}>")
    links = [link.get("name") for link in robot.findall("link")]
    if not links or None in links:
        raise ValueError(f"{path}: a URDF needs at least one <link>, each with a name")
    parent_of: dict[str, tuple[str, str]] = {}
    movable = 0
    for joint in robot.findall("joint"):
        name, parent, child = joint.get("name"), joint.find("parent"), joint.find("child")
        if name is None or parent is None or child is None:
            raise ValueError(
                f"{path}: every <joint> needs a name, a <parent link=...> and a <child link=...>"
            )
        parent_link, child_link = parent.get("link"), child.get("link")
        for link in (parent_link, child_link):
            if link not in links:
                raise ValueError(f"{path}: joint '{name}' refers to link '{link}', which is not defined")
        if child_link in parent_of:
            raise ValueError(
                f"{path}: link '{child_link}' is the child of two joints "
                f"('{parent_of[child_link][1]}', '{name}')"
            )
        parent_of[child_link] = (parent_link, name)
        movable += joint.get("type") != "fixed" and joint.find("mimic") is None
    for link in links:
        seen = {link}
        while link in parent_of:
            link = parent_of[link][0]
            if link in seen:
                raise ValueError(f"{path}: the joints form a cycle through link '{link}'")
            seen.add(link)
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise ValueError(f"{path}: the links must form one tree, found {len(roots)} root links {roots}")
    if not movable:
        raise ValueError(f"{path}: the robot has no movable joint (every joint is fixed or mimic)")


def _urdf_limits(joint: yourdfpy.Joint) -> tuple[float, float]:
    if joint.type == "continuous" or joint.limit is None:
        return (-np.inf, np.inf)
    lower = -np.inf if joint.limit.lower is None else joint.limit.lower
    upper = np.inf if joint.limit.upper is None else joint.limit.upper
    return (lower, upper)


def _resolve_mimic(
    name: str, masters: dict[str, tuple[str, float, float]], joint_names: tuple[str, ...], path: Path
) -> tuple[int, float, float]:
    """(user joint index, scale, offset) of a chain joint, following mimic-of-mimic chains."""
    scale, offset, seen = 1.0, 0.0, {name}
    while name in masters:
        name, multiplier, mimic_offset = masters[name]
        scale, offset = scale * multiplier, offset + scale * mimic_offset
        if name in seen:
            raise ValueError(f"{path}: mimic joints form a cycle through '{name}'")
        seen.add(name)
    if name not in joint_names:
        raise ValueError(f"{path}: mimic joints refer to '{name}', which is not an actuated joint")
    return joint_names.index(name), scale, offset


def _urdf_collision_shape(
    link: str, collision: yourdfpy.Collision, resolve: Callable[[str], str], path: Path
) -> CollisionShape:
    T_link_geom = np.eye(4) if collision.origin is None else np.asarray(collision.origin, dtype=np.float64)
    geometry = collision.geometry
    if geometry.box is not None:
        return CollisionShape(link, "box", T_link_geom, tuple(np.asarray(geometry.box.size) / 2.0))
    if geometry.cylinder is not None:
        return CollisionShape(
            link, "cylinder", T_link_geom, (geometry.cylinder.radius, geometry.cylinder.length / 2.0)
        )
    if geometry.sphere is not None:
        return CollisionShape(link, "sphere", T_link_geom, (geometry.sphere.radius,))
    if geometry.mesh is not None:
        filename = resolve(geometry.mesh.filename)
        if not Path(filename).is_file():
            raise FileNotFoundError(
                f"{path}: collision mesh '{geometry.mesh.filename}' of link '{link}' not found "
                "(pass mesh_dir= the folder that package:// or relative paths refer to)"
            )
        mesh = trimesh.load(filename, force="mesh")
        if geometry.mesh.scale is not None:
            mesh.apply_scale(geometry.mesh.scale)
        return _mesh_shape(link, T_link_geom, mesh)
    raise ValueError(f"{path}: collision of link '{link}' has no box, cylinder, sphere or mesh geometry")


def _mesh_shape(link: str, T_link_mesh: np.ndarray, mesh: trimesh.Trimesh) -> CollisionShape:
    """A mesh shape whose frame sits at the centre of the mesh's bounding box."""
    if len(mesh.faces) == 0:
        raise ValueError(f"collision mesh of link '{link}' has no faces")
    T_mesh_shape = trimesh.transformations.translation_matrix(mesh.bounds.mean(axis=0))
    mesh = mesh.copy()
    mesh.apply_transform(np.linalg.inv(T_mesh_shape))
    return CollisionShape(link, "mesh", T_link_mesh @ T_mesh_shape, (), mesh)


_MJ_JOINT_TYPES = {
    mujoco.mjtJoint.mjJNT_HINGE.value: "revolute",
    mujoco.mjtJoint.mjJNT_SLIDE.value: "prismatic",
}


def _pose_matrix(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, quat_wxyz)
    T[:3, :3] = rotation.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _transform(T: np.ndarray) -> pk.Transform3d:
    return pk.Transform3d(matrix=torch.as_tensor(T, dtype=torch.float64), dtype=torch.float64)


def _chain_from_mjmodel(model: mujoco.MjModel, path: Path) -> pk.Chain:
    """pytorch-kinematics chain of a compiled MuJoCo model, one frame per body.

    A hinge rotates about its anchor ``jnt_pos``: the body frame is ``T_parent_body @ Tr(p) R(q) Tr(-p)`` per
    joint, so a body with anchored or several joints gets helper frames named ``"<body>/<joint>"`` (the chain
    layout pytorch-kinematics' own MJCF import, which ignores anchors, cannot express).
    """
    frames = [pk.Frame(model.body(0).name, link=pk.Link(model.body(0).name), joint=pk.Joint())]
    for body_id in range(1, model.nbody):
        body = model.body(body_id).name
        parent = frames[model.body_parentid[body_id]]
        T_offset = _pose_matrix(model.body_pos[body_id], model.body_quat[body_id])
        joint_ids = range(model.body_jntadr[body_id], model.body_jntadr[body_id] + model.body_jntnum[body_id])
        for joint_id in joint_ids:
            joint = model.joint(joint_id)
            if model.jnt_type[joint_id] not in _MJ_JOINT_TYPES:
                raise ValueError(
                    f"{path}: joint '{joint.name}' of body '{body}' is a "
                    f"{mujoco.mjtJoint(model.jnt_type[joint_id])}; only hinge and slide joints are supported "
                    "(a robot file, not a scene with free objects)"
                )
            if not joint.name:
                raise ValueError(f"{path}: every joint needs a name (one in body '{body}' has none)")
            anchor = model.jnt_pos[joint_id]
            is_body_frame = joint_id == joint_ids[-1] and not anchor.any()
            name = body if is_body_frame else f"{body}/{joint.name}"
            limits = tuple(model.jnt_range[joint_id]) if model.jnt_limited[joint_id] else None
            frame = pk.Frame(
                name,
                link=pk.Link(name, offset=_transform(T_offset)),
                joint=pk.Joint(
                    joint.name,
                    offset=_transform(trimesh.transformations.translation_matrix(anchor)),
                    joint_type=_MJ_JOINT_TYPES[model.jnt_type[joint_id]],
                    axis=model.jnt_axis[joint_id],
                    dtype=torch.float64,
                    limits=limits,
                ),
            )
            parent.add_child(frame)
            parent, T_offset = frame, trimesh.transformations.translation_matrix(-anchor)
        if parent.name != body:
            frame = pk.Frame(body, link=pk.Link(body, offset=_transform(T_offset)), joint=pk.Joint())
            parent.add_child(frame)
            parent = frame
        frames.append(parent)
    return pk.Chain(frames[0], dtype=torch.float64)


def _mjcf_mimics(model: mujoco.MjModel, path: Path) -> dict[int, tuple[int, np.ndarray]]:
    """{follower joint id: (master joint id, polycoef)} from active two-joint equality constraints."""
    mimics = {}
    for eq_id in range(model.neq):
        if model.eq_type[eq_id] != mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[eq_id]:
            continue
        follower, master = int(model.eq_obj1id[eq_id]), int(model.eq_obj2id[eq_id])
        poly = model.eq_data[eq_id, :5]
        if master < 0 or np.any(poly[2:]):
            raise ValueError(
                f"{path}: joint equality on '{model.joint(follower).name}' must couple two joints linearly "
                f"(polycoef a2..a4 = 0), got master id {master}, polycoef {poly.tolist()}"
            )
        mimics[follower] = (master, poly.copy())
    for follower, (master, _) in mimics.items():
        if master in mimics:
            raise ValueError(
                f"{path}: joint '{model.joint(follower).name}' follows '{model.joint(master).name}', "
                "which itself follows another joint (chained joint equalities are not supported)"
            )
    return mimics


def _mjcf_geom_shape(model: mujoco.MjModel, geom_id: int, path: Path) -> CollisionShape:
    link = model.body(model.geom_bodyid[geom_id]).name
    T_link_geom = _pose_matrix(model.geom_pos[geom_id], model.geom_quat[geom_id])
    kind, size = model.geom_type[geom_id], model.geom_size[geom_id]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return CollisionShape(link, "sphere", T_link_geom, (float(size[0]),))
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return CollisionShape(link, "capsule", T_link_geom, (float(size[0]), float(size[1])))
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return CollisionShape(link, "cylinder", T_link_geom, (float(size[0]), float(size[1])))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return CollisionShape(link, "box", T_link_geom, tuple(float(s) for s in size))
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return _mesh_shape(link, T_link_geom, trimesh.creation.icosphere(subdivisions=3).apply_scale(size))
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh_id = model.geom_dataid[geom_id]
        first_vertex, first_face = model.mesh_vertadr[mesh_id], model.mesh_faceadr[mesh_id]
        vertices = model.mesh_vert[first_vertex : first_vertex + model.mesh_vertnum[mesh_id]]
        faces = model.mesh_face[first_face : first_face + model.mesh_facenum[mesh_id]]
        return _mesh_shape(
            link, T_link_geom, trimesh.Trimesh(vertices.astype(np.float64), faces, process=False)
        )
    raise ValueError(
        f"{path}: collision geom {geom_id} ('{model.geom(geom_id).name}') of body '{link}' has unsupported "
        f"type {mujoco.mjtGeom(kind)}; robot geoms must be sphere, capsule, cylinder, box, ellipsoid or mesh"
    )
