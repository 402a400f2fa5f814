"""``LideaTabletopEnv``: the MuJoCo tabletop as a gymnasium env for ``lerobot-eval`` and the demo recorder.

Action: the absolute TCP target ``[x, y, z, r6, width]`` (base frame, metres; the data contract's ``action``),
for the robot (IK-controlled arm) or, with ``embodiment="human"``, for the kinematic hand's virtual gripper.

Observation keys are chosen so that LeRobot's ``preprocess_observation`` yields exactly the data contract's
keys (``observation.<key>``), with the same dtypes/layouts a LeRobotDataset of the contract loads as:

================================  =========================  ==============================================
env key                           array                      after ``preprocess_observation``
================================  =========================  ==============================================
``pixels/front``                  (H, W, 3) uint8            ``observation.images.front`` float [0, 1] CHW
``pixels/front_hand_mask``        (H, W, 1) uint8 0/255      ``observation.images.front_hand_mask`` [0, 1]
``images.front_depth``            (1, H, W) float32, mm      ``observation.images.front_depth`` (mm, CHW)
``agent_pos``                     (10,) TCP state            ``observation.state``
``joints``                        (7,) rad                   ``observation.joints``
``hand.keypoints``                (63,) m                    ``observation.hand.keypoints``
``embodiment``                    (1,) 0 robot / 1 human     ``observation.embodiment``
``camera.front.K``                (9,)                       ``observation.camera.front.K``
``camera.front.T_base_cam``       (16,)                      ``observation.camera.front.T_base_cam``
================================  =========================  ==============================================

Depth is float32 millimetres, 0 = no measurement, channel-first (1, H, W): what ``LeRobotDataset`` returns for
a depth feature with its default ``depth_output_unit="mm"`` (the depth is not an 8-bit image, so it is not a
``pixels`` entry, which LeRobot requires to be uint8). With ``obs_type="state"`` nothing is rendered.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.contract import (
    GRIPPER_STROKE_M,
    NUM_HAND_KEYPOINTS,
    NUM_JOINTS,
    STATE_DIM,
    Embodiment,
)
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector, tcp_vector_to_pose
from lerobot_lidea.sim.camera import D415Config
from lerobot_lidea.sim.scene import CAMERA_NAME, SimConfig, TabletopSim, parse_embodiment
from lerobot_lidea.sim.tasks import StageTracker, make_task

OBS_TYPES = ("pixels_agent_pos", "state")
# TCP positions the env accepts (base frame, metres); targets outside are clipped.
WORKSPACE_LOW = np.array([0.15, -0.55, -0.01])
WORKSPACE_HIGH = np.array([0.9, 0.55, 0.7])
DEPTH_MM_MAX = 65535.0

RGB_KEY = CAMERA_NAME
MASK_KEY = f"{CAMERA_NAME}_hand_mask"
DEPTH_KEY = f"images.{CAMERA_NAME}_depth"
K_KEY = f"camera.{CAMERA_NAME}.K"
EXTRINSICS_KEY = f"camera.{CAMERA_NAME}.T_base_cam"
VECTOR_KEYS = {
    "agent_pos": STATE_DIM,
    "joints": NUM_JOINTS,
    "hand.keypoints": 3 * NUM_HAND_KEYPOINTS,
    "embodiment": 1,
    K_KEY: 9,
    EXTRINSICS_KEY: 16,
}


class LideaTabletopEnv(gym.Env):
    """Tabletop manipulation with staged success (``info["stages"]``, ``info["is_success"]``).

    Args:
        task: ``stack``, ``close_lid`` or ``prepare_bread``.
        embodiment: ``robot`` (default; for evaluation) or ``human`` (for recording human demos).
        obs_type: ``pixels_agent_pos`` (images, depth and vectors) or ``state`` (vectors only, no rendering).
        observation_width / observation_height: camera resolution (intrinsics scale with it).
        depth_noise: D415-like depth noise and holes (default on, as ``lidea-sim-demos`` records).
        ood: out-of-distribution scenes (novel target colour + a distractor of the training colour).
        episode_length: maximum steps per episode (truncation); default: the task's.
        fps: control rate (Hz).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "stack",
        embodiment: str = "robot",
        obs_type: str = "pixels_agent_pos",
        observation_width: int = 640,
        observation_height: int = 480,
        depth_noise: bool = True,
        ood: bool = False,
        episode_length: int | None = None,
        fps: int = 10,
        render_mode: str | None = "rgb_array",
        urdf_path: str | None = None,
    ) -> None:
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {OBS_TYPES}, got {obs_type!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self._task = make_task(task)
        self.task = task
        self.task_description = self._task.description
        self.embodiment = parse_embodiment(embodiment)
        self.obs_type = obs_type
        self.ood = ood
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": fps}
        self._max_episode_steps = episode_length or self._task.max_episode_steps
        camera = D415Config(width=observation_width, height=observation_height, depth_noise=depth_noise)
        sim_config = SimConfig(camera=camera, control_fps=fps)
        if urdf_path is not None:
            sim_config.urdf_path = urdf_path
        self.sim = TabletopSim(self._task, sim_config)
        self._K = self.sim.camera.K.astype(np.float32).reshape(9)
        self._T_base_cam = self.sim.camera.T_base_cam.astype(np.float32).reshape(16)
        self.observation_space = self._make_observation_space(observation_height, observation_width)
        low = np.r_[WORKSPACE_LOW, -np.ones(6), 0.0].astype(np.float32)
        high = np.r_[WORKSPACE_HIGH, np.ones(6), GRIPPER_STROKE_M].astype(np.float32)
        self.action_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self._stages = StageTracker(self._task.stage_names)
        self._steps = 0
        self._last_rgb: np.ndarray | None = None

    def _make_observation_space(self, height: int, width: int) -> spaces.Dict:
        vectors = {
            key: spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
            for key, size in VECTOR_KEYS.items()
        }
        if self.obs_type == "state":
            return spaces.Dict(vectors)
        pixels = spaces.Dict(
            {
                RGB_KEY: spaces.Box(0, 255, shape=(height, width, 3), dtype=np.uint8),
                MASK_KEY: spaces.Box(0, 255, shape=(height, width, 1), dtype=np.uint8),
            }
        )
        depth = spaces.Box(0.0, DEPTH_MM_MAX, shape=(1, height, width), dtype=np.float32)
        return spaces.Dict({"pixels": pixels, DEPTH_KEY: depth, **vectors})

    # ------------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.sim.reset(self.embodiment, self.np_random, ood=self.ood)
        self._stages = StageTracker(self._task.stage_names)
        self._steps = 0
        observation = self._observation()
        return observation, self._info(self._stages.reached)

    def step(self, action: np.ndarray):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (STATE_DIM,) or not np.isfinite(action).all():
            raise ValueError(f"action must be a finite (10,) TCP vector [x, y, z, r6, width], got {action!r}")
        T_base_tcp, width = tcp_vector_to_pose(action)
        T_base_tcp[:3, 3] = np.clip(T_base_tcp[:3, 3], WORKSPACE_LOW, WORKSPACE_HIGH)
        self.sim.apply_action(pose_to_tcp_vector(T_base_tcp, float(np.clip(width, 0.0, GRIPPER_STROKE_M))))
        self._steps += 1
        reached = self._stages.update(self._task.stage_conditions(self.sim))
        info = self._info(reached)
        terminated = info["is_success"]
        truncated = self._steps >= self._max_episode_steps
        reward = float(np.mean(reached))
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> np.ndarray:
        if self._last_rgb is None:
            self._last_rgb = self.sim.render(depth=False, hand_mask=False)["rgb"]
        return self._last_rgb

    def close(self) -> None:
        self.sim.close()

    # ------------------------------------------------------------------ helpers

    def stage_names(self) -> tuple[str, ...]:
        return self._task.stage_names

    def _info(self, reached: list[bool]) -> dict:
        return {"is_success": bool(reached[-1]), "stages": np.array(reached, dtype=bool)}

    def _observation(self) -> dict:
        human = self.sim.embodiment is Embodiment.HUMAN
        observation = {
            "agent_pos": self.sim.agent_state_vector(),
            "joints": np.zeros(NUM_JOINTS, np.float32)
            if human
            else self.sim.joint_positions().astype(np.float32),
            "hand.keypoints": (
                self.sim.hand_keypoints().reshape(-1).astype(np.float32)
                if human
                else np.zeros(3 * NUM_HAND_KEYPOINTS, np.float32)
            ),
            "embodiment": np.array([float(self.sim.embodiment)], np.float32),
            K_KEY: self._K.copy(),
            EXTRINSICS_KEY: self._T_base_cam.copy(),
        }
        self._last_rgb = None
        if self.obs_type == "state":
            return observation
        frame = self.sim.render(depth=True, hand_mask=human, rng=self.np_random)
        height, width = frame["rgb"].shape[:2]
        mask = frame["hand_mask"] if human else np.zeros((height, width), dtype=bool)
        self._last_rgb = frame["rgb"]
        observation["pixels"] = {
            RGB_KEY: frame["rgb"],
            MASK_KEY: (mask.astype(np.uint8) * 255)[..., None],
        }
        observation[DEPTH_KEY] = contract.depth_m_to_mm(frame["depth"])[None].astype(np.float32)
        return observation
