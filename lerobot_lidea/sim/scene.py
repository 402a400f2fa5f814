"""The MuJoCo tabletop: table, D415 camera, lights, the Rizon 4 + 2F-85, a kinematic human hand, task objects.

One compiled model holds both embodiments; :meth:`TabletopSim.set_embodiment` makes one of them visible and
collidable and hides the other (render geom groups + collision bits), so the same scene can be rendered with
the hand, with the robot, or with the robot posed where the hand was (stage-1 pairs).

Frames: the world frame is the robot base frame (base on the table top, z up, table top at z = 0).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, HOME_JOINTS_RAD, Embodiment
from lerobot_lidea.geometry import fit_gripper_to_hand
from lerobot_lidea.geometry.camera import PinholeCamera, add_camera_to_spec
from lerobot_lidea.geometry.robot_model import IKResult, default_urdf_path, robot_model
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector, tcp_vector_to_pose
from lerobot_lidea.sim.appearance import SceneAppearance, add_scene_materials
from lerobot_lidea.sim.camera import D415Config, d415_camera, d415_depth_artifacts
from lerobot_lidea.sim.hand import INDEX_TIP, THUMB_TIP, TIP_RADIUS_M, HandRig, HandSkeleton, add_hand_to_spec
from lerobot_lidea.sim.robot import RobotIndices, TcpController, robot_spec

CAMERA_NAME = "front"
GROUP_SCENE, GROUP_ROBOT, GROUP_HAND = 0, 1, 2
CONTYPE_WORLD, CONTYPE_ROBOT, CONTYPE_HAND = 1, 2, 4
TABLE_HALF_SIZE = (0.7, 0.85, 0.02)
TABLE_CENTER_XY = (0.38, 0.0)
FLOOR_Z = -0.75
ROBOT_PREFIX = "robot/"
GRASP_WELD_PREFIX = "grasp_assist/"
# The hand's grasp assist engages when both fingertip pads (thumb and index) are this close to an object while
# the hand closes: the kinematic fingers then stop instead of shoving the object.
GRASP_ASSIST_DISTANCE_M = 0.003


def parse_embodiment(embodiment: Embodiment | str | int) -> Embodiment:
    """``Embodiment`` from an enum member, its value (0/1) or its name ("robot"/"human")."""
    if isinstance(embodiment, str):
        try:
            return Embodiment[embodiment.upper()]
        except KeyError:
            raise ValueError(f"embodiment must be 'robot' or 'human', got {embodiment!r}") from None
    return Embodiment(embodiment)


@dataclass
class SimConfig:
    """Physics, camera and embodiment settings of the tabletop simulation."""

    camera: D415Config = field(default_factory=D415Config)
    timestep: float = 0.002
    control_fps: int = 10
    urdf_path: str = str(default_urdf_path())
    # Where the human demonstrator's shoulder is (they stand at the robot's left): the forearm points there.
    shoulder_position: tuple[float, float, float] = (0.42, 0.62, 0.42)

    def __post_init__(self) -> None:
        if self.control_fps <= 0 or self.timestep <= 0:
            raise ValueError(f"control_fps and timestep must be > 0, got {self.control_fps}, {self.timestep}")
        if round(1.0 / (self.control_fps * self.timestep)) < 1:
            raise ValueError(
                f"timestep {self.timestep} s is longer than a control period 1/{self.control_fps} s"
            )


@cache
def default_hand_skeleton() -> HandSkeleton:
    return HandSkeleton()


def _add_table_and_lights(spec: mujoco.MjSpec) -> None:
    spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=TABLE_HALF_SIZE,
        pos=[*TABLE_CENTER_XY, -TABLE_HALF_SIZE[2]],
        material="table/plain",
        group=GROUP_SCENE,
        contype=CONTYPE_WORLD,
        conaffinity=CONTYPE_WORLD | CONTYPE_ROBOT | CONTYPE_HAND,
        friction=[0.8, 0.01, 0.001],
    )
    for sx in (-1, 1):
        for sy in (-1, 1):
            leg_xy = np.add(
                TABLE_CENTER_XY, [sx * (TABLE_HALF_SIZE[0] - 0.05), sy * (TABLE_HALF_SIZE[1] - 0.05)]
            )
            spec.worldbody.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.03, 0.03, (-FLOOR_Z - 0.04) / 2],
                pos=[*leg_xy, (FLOOR_Z - 0.04) / 2],
                rgba=[0.3, 0.3, 0.3, 1],
                group=GROUP_SCENE,
            )
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[4, 4, 0.1],
        pos=[0, 0, FLOOR_Z],
        rgba=[0.45, 0.45, 0.47, 1],
        group=GROUP_SCENE,
        contype=CONTYPE_WORLD,
        conaffinity=CONTYPE_WORLD,
    )
    spec.worldbody.add_light(
        name="key", pos=[0.9, -0.6, 1.6], dir=[-0.35, 0.3, -1.0], diffuse=[0.7, 0.7, 0.7], castshadow=True
    )
    spec.worldbody.add_light(
        name="fill", pos=[-0.3, 0.8, 1.4], dir=[0.4, -0.5, -1.0], diffuse=[0.3, 0.3, 0.3], castshadow=False
    )
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.map.znear = 0.01
    # Software GL (OSMesa) budget: one 1024 px shadow map (the key light), no multisampling.
    spec.visual.quality.shadowsize = 1024
    spec.visual.quality.offsamples = 0


class TabletopSim:
    """A task's scene compiled into MuJoCo, with both embodiments, rendering and the TCP controller.

    Args:
        task: the task (builds its objects into the spec and binds to the compiled model).
        config: physics/camera settings.
    """

    def __init__(self, task, config: SimConfig | None = None) -> None:
        self.task = task
        self.config = config or SimConfig()
        self.camera: PinholeCamera = d415_camera(self.config.camera)
        self.skeleton = default_hand_skeleton()
        self.robot_model = robot_model(self.config.urdf_path)
        spec = mujoco.MjSpec()
        spec.compiler.degree = False
        spec.option.timestep = self.config.timestep
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        add_scene_materials(spec)
        _add_table_and_lights(spec)
        add_camera_to_spec(spec, self.camera, CAMERA_NAME)
        spec.attach(
            robot_spec(self.robot_model, group=GROUP_ROBOT, contype=CONTYPE_ROBOT),
            prefix=ROBOT_PREFIX,
            frame=spec.worldbody.add_frame(),
        )
        hand_bodies = add_hand_to_spec(spec, self.skeleton, group=GROUP_HAND, contype=CONTYPE_HAND)
        task.build(spec)
        for body_name in task.graspable_bodies:
            weld = spec.add_equality(
                name=GRASP_WELD_PREFIX + body_name,
                type=mujoco.mjtEq.mjEQ_WELD,
                name1=hand_bodies.palm,
                name2=body_name,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
            )
            weld.active = False
            weld.solref = [0.01, 1.0]
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.robot = RobotIndices.from_model(self.model, ROBOT_PREFIX, self.robot_model)
        self.controller = TcpController(self.model, self.robot)
        self.hand = HandRig(self.model, self.skeleton, hand_bodies, self.config.shoulder_position)
        self.grasp_welds = {
            name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, GRASP_WELD_PREFIX + name)
            for name in task.graspable_bodies
        }
        self.camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)
        self.table_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self.appearance = SceneAppearance(self.model, self.table_geom, self.robot.geom_ids)
        self.n_substeps = max(1, round(1.0 / (self.config.control_fps * self.config.timestep)))
        self.embodiment = Embodiment.ROBOT
        self._robot_contype = self.model.geom_contype[self.robot.geom_ids].copy()
        self._hand_contype = self.model.geom_contype[self.hand.geom_ids].copy()
        self._renderer: mujoco.Renderer | None = None
        self._scene_option = mujoco.MjvOption()
        # Human-embodiment state: commanded virtual gripper and the grasp-assist state.
        self.hand_pose = np.eye(4)
        self.hand_width = 0.0
        self.grasped_body: str | None = None
        self._grasp_width = 0.0
        self._last_commanded_width = 0.0
        self._hand_keypoints = np.zeros((21, 3))
        self._placed_width = 0.0
        task.bind(self.model)

    # ------------------------------------------------------------------ state

    def reset(self, embodiment: Embodiment | str, rng: np.random.Generator, ood: bool = False) -> None:
        """Home the arm, sample the task's objects and the appearance, place the active embodiment."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.robot.qpos] = HOME_JOINTS_RAD
        self.data.ctrl[self.robot.actuators] = HOME_JOINTS_RAD
        open_width = 0.085
        self.data.qpos[self.robot.finger_qpos] = self.robot_model.finger_target(open_width)
        self.data.ctrl[self.robot.gripper_actuator] = self.robot_model.finger_target(open_width)
        self.set_embodiment(embodiment)
        self.appearance.randomize(rng)
        self.task.reset(self, rng, ood)
        mujoco.mj_forward(self.model, self.data)
        self.release_grasp()
        if self.embodiment is Embodiment.HUMAN:
            T_home = self.tcp_pose()
            T_home[:3, 3] += rng.uniform([-0.03, 0.05, 0.02], [0.03, 0.12, 0.08])  # hand enters from its side
            self.hand_pose, self.hand_width = T_home, open_width
            self._last_commanded_width = open_width
            self._place_hand(self.hand_pose, self.hand_width)
        else:
            self.hand.park(self.data)
        mujoco.mj_forward(self.model, self.data)
        # Let objects settle on the table before the episode starts.
        for _ in range(50):
            mujoco.mj_step(self.model, self.data)

    def set_embodiment(self, embodiment: Embodiment | str) -> None:
        """Show/enable one embodiment, hide/disable the other (the base/arm never touches the hand)."""
        self.embodiment = parse_embodiment(embodiment)
        robot_on = self.embodiment is Embodiment.ROBOT
        self.model.geom_contype[self.robot.geom_ids] = self._robot_contype if robot_on else 0
        self.model.geom_conaffinity[self.robot.geom_ids] = 1 if robot_on else 0
        self.model.geom_contype[self.hand.geom_ids] = 0 if robot_on else self._hand_contype
        self.model.geom_conaffinity[self.hand.geom_ids] = 0 if robot_on else 1
        self.set_visible(robot=robot_on, hand=not robot_on)

    def set_visible(self, robot: bool, hand: bool) -> None:
        self._scene_option.geomgroup[GROUP_ROBOT] = robot
        self._scene_option.geomgroup[GROUP_HAND] = hand

    def get_state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def set_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ control

    def step_robot(self, T_base_tcp: np.ndarray, width: float) -> IKResult:
        """One control period towards an absolute TCP target; returns the IK solution of the target."""
        q_start = self.data.ctrl[self.robot.actuators].copy()
        solution = self.controller.solve(T_base_tcp, q_start)
        q_goal = solution.joints
        finger_goal = self.robot_model.finger_target(width)
        max_finger_step = 0.075 * self.model.opt.timestep
        for i in range(1, self.n_substeps + 1):
            self.data.ctrl[self.robot.actuators] = q_start + (q_goal - q_start) * i / self.n_substeps
            finger = self.data.ctrl[self.robot.gripper_actuator]
            self.data.ctrl[self.robot.gripper_actuator] = finger + np.clip(
                finger_goal - finger, -max_finger_step, max_finger_step
            )
            mujoco.mj_step(self.model, self.data)
        return solution

    def step_hand(self, T_base_tcp: np.ndarray, width: float) -> None:
        """One control period moving the kinematic hand to a virtual-gripper target (with grasp assist)."""
        T_start, width_start = self.hand_pose, self.hand_width
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_start[:3, :3], T_base_tcp[:3, :3]])))
        for i in range(1, self.n_substeps + 1):
            s = i / self.n_substeps
            T = np.eye(4)
            T[:3, 3] = (1 - s) * T_start[:3, 3] + s * T_base_tcp[:3, 3]
            T[:3, :3] = slerp(s).as_matrix()
            commanded = (1 - s) * width_start + s * width
            self._update_grasp_assist(commanded)
            actual = max(commanded, self._grasp_width) if self.grasped_body else commanded
            self._place_hand(T, actual)
            mujoco.mj_step(self.model, self.data)
        self.hand_pose = T_base_tcp.copy()
        self.hand_width = float(max(width, self._grasp_width) if self.grasped_body else width)

    def _place_hand(self, T_base_tcp: np.ndarray, width: float) -> None:
        keypoints, T_base_H = self.skeleton.keypoints_for_gripper(T_base_tcp, width)
        self.hand.place(self.data, keypoints, T_base_H)
        self._hand_keypoints = keypoints
        self._placed_width = width

    def _update_grasp_assist(self, commanded_width: float) -> None:
        closing = commanded_width < self._last_commanded_width
        self._last_commanded_width = commanded_width
        if self.grasped_body is not None:
            if commanded_width > self._grasp_width + 0.006:
                self.release_grasp()
            return
        if not closing:  # only a closing hand grasps (an opening one lets go, even if a tip still touches)
            return
        for body_name, weld_id in self.grasp_welds.items():
            body_id = self.body_id(body_name)
            tips = self._hand_keypoints[[THUMB_TIP, INDEX_TIP]]
            if all(self._fingertip_gap(tip, body_id) < GRASP_ASSIST_DISTANCE_M for tip in tips):
                self._activate_weld(weld_id, body_id)
                self.grasped_body = body_name
                self._grasp_width = self._placed_width
                return

    def _activate_weld(self, weld_id: int, body_id: int) -> None:
        palm = self.hand.palm_body_id
        R_palm = self.data.xmat[palm].reshape(3, 3)
        rel_pos = R_palm.T @ (self.data.xpos[body_id] - self.data.xpos[palm])
        quat_palm_inv, rel_quat = np.zeros(4), np.zeros(4)
        mujoco.mju_negQuat(quat_palm_inv, self.data.xquat[palm])
        mujoco.mju_mulQuat(rel_quat, quat_palm_inv, self.data.xquat[body_id])
        self.model.eq_data[weld_id, :3] = 0.0
        self.model.eq_data[weld_id, 3:6] = rel_pos
        self.model.eq_data[weld_id, 6:10] = rel_quat
        self.model.eq_data[weld_id, 10] = 1.0
        self.data.eq_active[weld_id] = 1

    def _fingertip_gap(self, tip_keypoint: np.ndarray, body_id: int) -> float:
        """Gap (m) between a fingertip pad (a tip-radius sphere at the keypoint) and a body's boxes."""
        gaps = []
        for geom in range(
            self.model.body_geomadr[body_id],
            self.model.body_geomadr[body_id] + self.model.body_geomnum[body_id],
        ):
            if self.model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_BOX:
                raise ValueError(f"graspable body {self.model.body(body_id).name!r} must be made of boxes")
            R = self.data.geom_xmat[geom].reshape(3, 3)
            local = R.T @ (tip_keypoint - self.data.geom_xpos[geom])
            outside = np.maximum(np.abs(local) - self.model.geom_size[geom], 0.0)
            gaps.append(np.linalg.norm(outside) - TIP_RADIUS_M)
        return min(gaps)

    def release_grasp(self) -> None:
        for weld_id in self.grasp_welds.values():
            self.data.eq_active[weld_id] = 0
        self.grasped_body = None
        self._grasp_width = 0.0

    # ------------------------------------------------------------------ queries

    def tcp_pose(self) -> np.ndarray:
        """Measured robot TCP pose ``T_base_tcp``."""
        return self.controller.tcp_pose(self.data)

    def gripper_width(self) -> float:
        """Measured width (m), within the stroke like a real gripper's reading (joint limits are soft)."""
        return float(np.clip(2 * self.data.qpos[self.robot.finger_qpos[0]], 0.0, GRIPPER_STROKE_M))

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self.robot.qpos].copy()

    def hand_keypoints(self) -> np.ndarray:
        """(21, 3) current hand keypoints in the base frame (meaningful for the human embodiment)."""
        return self._hand_keypoints.copy()

    def agent_tcp_pose(self) -> np.ndarray:
        """The active embodiment's TCP: measured robot TCP, or the hand's current virtual gripper pose."""
        return self.tcp_pose() if self.embodiment is Embodiment.ROBOT else self.hand_pose.copy()

    def agent_width(self) -> float:
        return self.gripper_width() if self.embodiment is Embodiment.ROBOT else float(self.hand_width)

    def apply_action(self, tcp_vector: np.ndarray) -> None:
        """One control period towards an absolute TCP target ``[x, y, z, r6, width]`` (base frame)."""
        T, width = tcp_vector_to_pose(np.asarray(tcp_vector, dtype=np.float64))
        if self.embodiment is Embodiment.ROBOT:
            self.step_robot(T, float(width))
        else:
            self.step_hand(T, float(width))

    def agent_state_vector(self) -> np.ndarray:
        """The (10,) TCP state: measured robot TCP, or the virtual gripper fitted to the hand keypoints."""
        if self.embodiment is Embodiment.ROBOT:
            return pose_to_tcp_vector(self.tcp_pose(), self.gripper_width()).astype(np.float32)
        T, width = fit_gripper_to_hand(self._hand_keypoints)
        return pose_to_tcp_vector(T, width).astype(np.float32)

    def agent_geom_ids(self) -> np.ndarray:
        return self.robot.geom_ids if self.embodiment is Embodiment.ROBOT else self.hand.geom_ids

    def body_id(self, name: str) -> int:
        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body < 0:
            raise KeyError(f"no body named {name!r} in the scene")
        return body

    def contacts_between(self, geoms_a: np.ndarray, body_id: int) -> set[int]:
        """Geoms of ``geoms_a`` in contact with any geom of ``body_id``."""
        ncon = self.data.ncon
        if ncon == 0:
            return set()
        geom_pairs = self.data.contact.geom[:ncon]
        close = self.data.contact.dist[:ncon] < 0.002
        touching = set()
        for mine, other in ((0, 1), (1, 0)):
            hit = close & (self.model.geom_bodyid[geom_pairs[:, other]] == body_id)
            touching.update(int(g) for g in geom_pairs[hit, mine] if g in geoms_a)
        return touching

    def is_grasping(self, body_name: str) -> bool:
        """Both fingers (robot pads / hand thumb + index tips) hold the body (or the grasp assist does)."""
        if self.embodiment is Embodiment.HUMAN:
            return self.grasped_body == body_name
        body = self.body_id(body_name)
        left = self.model.body(ROBOT_PREFIX + "left_finger").id
        right = self.model.body(ROBOT_PREFIX + "right_finger").id
        touching = self.contacts_between(self.robot.geom_ids, body)
        bodies = {int(self.model.geom_bodyid[g]) for g in touching}
        return left in bodies and right in bodies

    # ------------------------------------------------------------------ rendering

    @property
    def renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.camera.height, self.camera.width)
        return self._renderer

    def render(
        self, depth: bool = True, hand_mask: bool = True, rng: np.random.Generator | None = None
    ) -> dict:
        """{"rgb": (H,W,3) uint8, "depth": (H,W) float32 m (0 = invalid), "hand_mask": (H,W) bool}."""
        renderer = self.renderer
        renderer.update_scene(self.data, camera=self.camera_id, scene_option=self._scene_option)
        out = {"rgb": renderer.render().copy()}
        if depth:
            renderer.enable_depth_rendering()
            with self._without_shadows():
                depth_m = renderer.render().astype(np.float32)
            renderer.disable_depth_rendering()
            depth_m[depth_m > 0.99 * self.model.vis.map.zfar * self.model.stat.extent] = 0.0
            cam = self.config.camera
            if cam.depth_noise:
                if rng is None:
                    raise ValueError("render(depth=True) with camera.depth_noise needs an rng")
                depth_m = d415_depth_artifacts(depth_m, rng, cam.hole_fraction, cam.edge_hole_probability)
            out["depth"] = depth_m
        if hand_mask:
            out["hand_mask"] = self.render_geom_mask(self.hand.geom_ids)
        return out

    def render_geom_mask(self, geom_ids: np.ndarray) -> np.ndarray:
        """(H, W) bool: pixels whose visible surface belongs to one of ``geom_ids``."""
        renderer = self.renderer
        renderer.enable_segmentation_rendering()
        renderer.update_scene(self.data, camera=self.camera_id, scene_option=self._scene_option)
        with self._without_shadows():
            segmentation = renderer.render()
        renderer.disable_segmentation_rendering()
        is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)  # an enum would compare per element
        return is_geom & np.isin(segmentation[..., 0], geom_ids)

    @contextlib.contextmanager
    def _without_shadows(self) -> Iterator[None]:
        """Depth and segmentation passes need no shadow map (the costliest part of software rendering)."""
        flags = self.renderer.scene.flags
        shadow = flags[mujoco.mjtRndFlag.mjRND_SHADOW]
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        try:
            yield
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadow

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
