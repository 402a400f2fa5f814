"""A kinematic human right hand + forearm with the 21-keypoint MANO/OpenPose structure.

Keypoints (OpenPose order): 0 wrist; thumb 1 CMC, 2 MCP, 3 IP, 4 tip; index 5 MCP, 6 PIP, 7 DIP, 8 tip;
middle 9-12; ring 13-16; little 17-20. The skeleton lives in a hand frame H (x radial = thumb side, y dorsal,
z distal, origin at the wrist). Besides the wrist pose its only degree of freedom is a pinch aperture: for
every aperture the thumb and index joint angles are solved once (least squares) so that the two tips lie
exactly at ``PINCH_CENTER_H -+ aperture / 2 * PINCH_AXIS_H``, a fixed line perpendicular to the fitted
approach; the other fingers stay tucked in a fist. Hence the virtual gripper that
:func:`lerobot_lidea.geometry.fit_gripper_to_hand` fits to the keypoints is a *fixed* frame of the hand, with
its pads on the fingertips, and :meth:`HandSkeleton.keypoints_for_gripper` inverts the fit exactly: given a
TCP pose and a gripper width it returns keypoints whose fitted gripper is that pose and width.

In MuJoCo the hand is a set of mocap bodies (one capsule per bone, an ellipsoid palm, a forearm capsule)
placed from the keypoints every physics substep, skin-coloured. Fingers and palm collide with objects; the
forearm is visual only. The grasp assist (in :class:`~lerobot_lidea.sim.scene.TabletopSim`) is documented in
docs/sim.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, HandKeypoint
from lerobot_lidea.geometry.hand_fit import DEFAULT_TIP_BIAS_M, fit_gripper_to_hand

WRIST, THUMB_TIP, INDEX_TIP = HandKeypoint.WRIST, HandKeypoint.THUMB_TIP, HandKeypoint.INDEX_TIP
FINGERS = ("index", "middle", "ring", "little")
FINGER_MCP_H = {
    "index": (0.023, 0.0, 0.092),
    "middle": (0.002, 0.0, 0.095),
    "ring": (-0.018, 0.0, 0.089),
    "little": (-0.036, 0.0, 0.079),
}
FINGER_LENGTHS = {
    "index": (0.040, 0.024, 0.021),
    "middle": (0.045, 0.028, 0.022),
    "ring": (0.042, 0.026, 0.021),
    "little": (0.034, 0.020, 0.019),
}
FINGER_SPLAY = {"index": 0.0, "middle": -0.03, "ring": -0.10, "little": -0.20}
# Curl (MCP, PIP, DIP flexion, rad) of the non-pinching fingers when open / closed.
# They stay tucked in a fist (the posture keeping them furthest behind the fingertips along the fitted
# approach: >= 2.7 cm for the middle finger), closing a little more with the pinch.
OTHER_CURL_OPEN = {"middle": (1.55, 1.6, 0.95), "ring": (1.55, 1.6, 0.95), "little": (1.5, 1.6, 0.95)}
OTHER_CURL_CLOSED = {"middle": (1.7, 1.8, 1.0), "ring": (1.7, 1.8, 1.0), "little": (1.7, 1.8, 1.0)}
THUMB_CMC_H = np.array([0.022, -0.014, 0.028])
THUMB_LENGTHS = (0.046, 0.032, 0.027)
THUMB_REST_DIRECTION_H = np.array([0.62, -0.50, 0.60]) / np.linalg.norm([0.62, -0.50, 0.60])
# Pinch line in the hand frame: tips at PINCH_CENTER_H -+ aperture / 2 * PINCH_AXIS_H (thumb -> index). It
# lies in the index finger's flexion plane and is perpendicular to the fitted approach (knuckles -> pinch
# centre), so the fitted gripper's pads land exactly on the fingertips.
PINCH_CENTER_H = np.array([0.023, -0.055, 0.122])
_APPROACH_H = PINCH_CENTER_H - (np.add(FINGER_MCP_H["index"], FINGER_MCP_H["middle"]) / 2)
PINCH_AXIS_H = np.array([0.0, _APPROACH_H[2], -_APPROACH_H[1]]) / np.linalg.norm(_APPROACH_H[1:])
# Tip-to-tip distances covered: fully closed pads (bias) to the 2F-85 stroke plus a margin.
MIN_APERTURE_M = DEFAULT_TIP_BIAS_M
MAX_APERTURE_M = GRIPPER_STROKE_M + DEFAULT_TIP_BIAS_M
NUM_APERTURES = 33

SKIN_RGBA = (0.87, 0.67, 0.55, 1.0)
FOREARM_LENGTH_M = 0.26
FOREARM_RADIUS_M = 0.032
TIP_RADIUS_M = 0.0065  # fingertip half-thickness: the contact surface lies 6.5 mm from the tip keypoint
PALM_HALF_SIZE_M = (0.036, 0.012, 0.042)

# (parent keypoint, child keypoint, capsule radius) of every finger bone.
BONES: tuple[tuple[int, int, float], ...] = (
    (1, 2, 0.010),
    (2, 3, 0.0085),
    (3, 4, TIP_RADIUS_M),
    *(
        (base + j, base + j + 1, radius)
        for base in (5, 9, 13, 17)
        for j, radius in enumerate((0.0085, 0.0075, TIP_RADIUS_M))
    ),
    (5, 17, 0.010),  # knuckle bar
)
THUMB_DISTAL_BONE, INDEX_DISTAL_BONE = 2, 5
_BONE_PARENTS = np.array([a for a, _, _ in BONES])
_BONE_CHILDREN = np.array([b for _, b, _ in BONES])


def _chain(base: np.ndarray, direction: np.ndarray, axis: np.ndarray, lengths, flexions) -> list[np.ndarray]:
    """Joint positions of a planar chain flexing about ``axis`` (each flexion adds to the previous)."""
    points, angle = [base], 0.0
    for length, flexion in zip(lengths, flexions, strict=True):
        angle += flexion
        points.append(points[-1] + length * Rotation.from_rotvec(angle * axis).apply(direction))
    return points


def _finger_frame(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    splay = FINGER_SPLAY[name]
    direction = np.array([np.sin(splay), 0.0, np.cos(splay)])
    axis = np.cross(direction, [0.0, -1.0, 0.0])  # flexion turns the finger towards the palm (-y)
    return np.asarray(FINGER_MCP_H[name], dtype=float), direction, axis / np.linalg.norm(axis)


def _finger_points(name: str, flexions) -> list[np.ndarray]:
    base, direction, axis = _finger_frame(name)
    return _chain(base, direction, axis, FINGER_LENGTHS[name], flexions)


def _thumb_points(params: np.ndarray) -> list[np.ndarray]:
    """Thumb CMC..tip from the CMC rotation (rotation vector, 3) and the MCP and IP flexions."""
    cmc = Rotation.from_rotvec(params[:3])
    axis = np.cross(THUMB_REST_DIRECTION_H, [0.0, -1.0, 0.0])
    axis = cmc.apply(axis / np.linalg.norm(axis))
    direction = cmc.apply(THUMB_REST_DIRECTION_H)
    return _chain(THUMB_CMC_H, direction, axis, THUMB_LENGTHS, (0.0, params[3], params[4]))


def _solve_pinch(aperture: float, index_guess: np.ndarray, thumb_guess: np.ndarray):
    """Index (MCP, PIP; DIP = 0.7 PIP) and thumb angles putting the tips on the pinch line."""
    index_target = PINCH_CENTER_H + aperture / 2 * PINCH_AXIS_H
    thumb_target = PINCH_CENTER_H - aperture / 2 * PINCH_AXIS_H

    def index_residual(q):
        tip = _finger_points("index", (q[0], q[1], 0.7 * q[1]))[-1]
        return np.concatenate([tip - index_target, 1e-6 * (q - index_guess)])

    def thumb_residual(q):
        tip = _thumb_points(q)[-1]
        return np.concatenate([tip - thumb_target, 1e-6 * (q - thumb_guess)])

    index_q = least_squares(index_residual, index_guess, bounds=([0.0, 0.0], [1.6, 1.9])).x
    thumb_bounds = ([-1.5, -1.5, -1.5, 0.0, 0.0], [1.5, 1.5, 1.5, 1.5, 1.5])
    thumb_q = least_squares(thumb_residual, thumb_guess, bounds=thumb_bounds).x
    return index_q, thumb_q


@dataclass(frozen=True)
class HandPosture:
    """21 keypoints in the hand frame at one aperture (tip-to-tip distance, metres)."""

    aperture: float
    keypoints_H: np.ndarray


class HandSkeleton:
    """The hand's keypoints as a function of wrist pose and pinch aperture; inverse of the gripper fit."""

    def __init__(self) -> None:
        apertures = np.linspace(MIN_APERTURE_M, MAX_APERTURE_M, NUM_APERTURES)
        index_q, thumb_q = np.array([0.7, 0.8]), np.array([0.0, 0.0, 0.0, 0.2, 0.2])
        table = []
        for aperture in apertures:
            index_q, thumb_q = _solve_pinch(aperture, index_q, thumb_q)
            closure = 1.0 - (aperture - apertures[0]) / (apertures[-1] - apertures[0])
            points = [np.zeros(3), *_thumb_points(thumb_q)]
            points += _finger_points("index", (index_q[0], index_q[1], 0.7 * index_q[1]))
            for name in FINGERS[1:]:
                curl = np.add(
                    OTHER_CURL_OPEN[name],
                    closure * np.subtract(OTHER_CURL_CLOSED[name], OTHER_CURL_OPEN[name]),
                )
                points += _finger_points(name, curl)
            table.append(np.stack(points))
        self.apertures = apertures
        self.keypoints_table_H = np.stack(table)  # (A, 21, 3)
        tip_error = np.abs(
            np.linalg.norm(
                self.keypoints_table_H[:, INDEX_TIP] - self.keypoints_table_H[:, THUMB_TIP], axis=-1
            )
            - apertures
        ).max()
        if tip_error > 1e-5:
            raise RuntimeError(
                f"hand pinch posture solve failed: tips off the pinch line by {tip_error:.2e} m"
            )
        # Tips on a fixed line and fixed knuckles: the fitted gripper is one hand-frame pose at every
        # aperture.
        self.T_H_tcp, _ = fit_gripper_to_hand(self.keypoints_table_H[0])

    def posture(self, width: float) -> HandPosture:
        """Keypoints (hand frame) whose fitted gripper width is ``width`` (clamped to the range)."""
        aperture = float(np.clip(width + DEFAULT_TIP_BIAS_M, self.apertures[0], self.apertures[-1]))
        i = int(np.clip(np.searchsorted(self.apertures, aperture) - 1, 0, len(self.apertures) - 2))
        t = (aperture - self.apertures[i]) / (self.apertures[i + 1] - self.apertures[i])
        keypoints = (1 - t) * self.keypoints_table_H[i] + t * self.keypoints_table_H[i + 1]
        return HandPosture(aperture=aperture, keypoints_H=keypoints)

    def keypoints_for_gripper(self, T_base_tcp: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
        """(21, 3) base-frame keypoints and the wrist pose ``T_base_H`` realising a virtual gripper pose.

        The fit is rigid-motion equivariant, so the keypoints' fitted gripper is exactly ``T_base_tcp``.
        """
        keypoints_H = self.posture(width).keypoints_H
        T_base_H = T_base_tcp @ self.T_tcp_H
        return keypoints_H @ T_base_H[:3, :3].T + T_base_H[:3, 3], T_base_H

    @cached_property
    def T_tcp_H(self) -> np.ndarray:
        return np.linalg.inv(self.T_H_tcp)

    @cached_property
    def palm_center_H(self) -> np.ndarray:
        knuckles = self.keypoints_table_H[0, [5, 9, 13, 17]].mean(axis=0)
        return np.array([knuckles[0], 0.0, knuckles[2] / 2])


def _quats_z_to(directions: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) of the smallest rotations taking +z onto (N, 3) directions."""
    d = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    quats = np.stack([1.0 + d[:, 2], -d[:, 1], d[:, 0], np.zeros(len(d))], axis=1)
    antiparallel = quats[:, 0] < 1e-9
    quats[antiparallel] = [0.0, 1.0, 0.0, 0.0]
    return quats / np.linalg.norm(quats, axis=-1, keepdims=True)


def _matrix_to_quat(R: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).flatten())
    return quat


@dataclass
class HandBodies:
    """Names of the hand's mocap bodies/geoms in the compiled model (prefix ``hand/``)."""

    bones: list[str]
    palm: str = "hand/palm"
    forearm: str = "hand/forearm"


def add_hand_to_spec(spec: mujoco.MjSpec, skeleton: HandSkeleton, group: int, contype: int) -> HandBodies:
    """Add the hand's mocap bodies (bone capsules, palm box, forearm) to ``spec``, parked below the table."""
    material = spec.add_material(name="hand/skin", rgba=SKIN_RGBA, specular=0.25, shininess=0.3)
    material_name = material.name
    keypoints = skeleton.keypoints_table_H[-1]
    bones = []
    for i, (a, b, radius) in enumerate(BONES):
        name = f"hand/bone{i}"
        body = spec.worldbody.add_body(name=name, mocap=True, pos=[0, 0, -2])
        half_length = np.linalg.norm(keypoints[b] - keypoints[a]) / 2
        body.add_geom(
            name=f"{name}/geom",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[radius, half_length, 0],
            material=material_name,
            group=group,
            contype=contype,
            conaffinity=1,
            friction=[1.2, 0.01, 0.001],
        )
        bones.append(name)
    palm = spec.worldbody.add_body(name="hand/palm", mocap=True, pos=[0, 0, -2])
    palm.add_geom(
        name="hand/palm/geom",
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        size=PALM_HALF_SIZE_M,
        material=material_name,
        group=group,
        contype=contype,
        conaffinity=1,
    )
    forearm = spec.worldbody.add_body(name="hand/forearm", mocap=True, pos=[0, 0, -2])
    forearm.add_geom(
        name="hand/forearm/geom",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[FOREARM_RADIUS_M, FOREARM_LENGTH_M / 2, 0],
        material=material_name,
        group=group,
        contype=0,
        conaffinity=0,
    )
    return HandBodies(bones=bones)


class HandRig:
    """Places the hand's mocap bodies in a compiled model from keypoints and a wrist pose."""

    def __init__(
        self, model: mujoco.MjModel, skeleton: HandSkeleton, bodies: HandBodies, shoulder_base
    ) -> None:
        self.skeleton = skeleton
        self.shoulder_base = np.asarray(shoulder_base, dtype=float)
        body_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in bodies.bones]
        self._bone_mocap = np.array([model.body_mocapid[i] for i in body_ids])
        self._palm_mocap = model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bodies.palm)]
        self._forearm_mocap = model.body_mocapid[
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bodies.forearm)
        ]
        self.palm_body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bodies.palm)
        self.geom_ids = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{name}/geom") for name in bodies.bones]
            + [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{bodies.palm}/geom")]
            + [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{bodies.forearm}/geom")]
        )
        self.tip_geom_ids = (self.geom_ids[THUMB_DISTAL_BONE], self.geom_ids[INDEX_DISTAL_BONE])

    def place(self, data: mujoco.MjData, keypoints_base: np.ndarray, T_base_H: np.ndarray) -> None:
        """Move every mocap body to the pose given by the keypoints (bones) and wrist pose (palm, forearm)."""
        parents, children = keypoints_base[_BONE_PARENTS], keypoints_base[_BONE_CHILDREN]
        data.mocap_pos[self._bone_mocap] = (parents + children) / 2
        data.mocap_quat[self._bone_mocap] = _quats_z_to(children - parents)
        data.mocap_pos[self._palm_mocap] = T_base_H[:3, :3] @ self.skeleton.palm_center_H + T_base_H[:3, 3]
        data.mocap_quat[self._palm_mocap] = _matrix_to_quat(T_base_H[:3, :3])
        wrist = keypoints_base[WRIST]
        # The forearm leaves the wrist backwards along the hand, bent towards the demonstrator's shoulder.
        proximal = -T_base_H[:3, 2]
        to_shoulder = self.shoulder_base - wrist
        to_shoulder /= np.linalg.norm(to_shoulder)
        direction = proximal + 1.5 * to_shoulder
        direction /= np.linalg.norm(direction)
        data.mocap_pos[self._forearm_mocap] = wrist + direction * (FOREARM_LENGTH_M / 2 + FOREARM_RADIUS_M)
        data.mocap_quat[self._forearm_mocap] = _quats_z_to(direction[None])[0]

    def park(self, data: mujoco.MjData) -> None:
        """Move the hand out of the scene (below the table)."""
        ids = [*self._bone_mocap, self._palm_mocap, self._forearm_mocap]
        data.mocap_pos[ids] = [0.0, 0.0, -2.0]
