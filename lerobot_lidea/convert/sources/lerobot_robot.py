"""Robot recordings made with ``lerobot-record`` on an arm (default: the Flexiv Rizon 4) -> robot demos of the
data contract.

``lerobot-record`` stores the robot's raw scalar features (the arm layout of
:mod:`lerobot_lidea.dataset.raw_arm_layout` with the joint names of the arm's ``--urdf``, the Rizon 4's
``joint1`` … ``joint7`` by default): an ``observation.state`` (TCP vector, joints, per-camera K and
T_base_cam, 42-D on the Rizon 4) and a 10-D TCP action, or a joint action (joints + gripper width) in joint
mode. This post-processing splits the raw state into the contract keys (``observation.joints`` named as the
URDF's joints), attaches (or replaces) the camera calibration from ``--calibration`` (the file of
``lidea-calibrate-camera``), turns joint actions into TCP actions with the URDF's forward kinematics, and adds
the robot constants (zero hand keypoints and mask, embodiment 0). Recordings already in contract form pass
through with only the calibration applied.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import ConvertConfig
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.lerobot_reader import SourceDataset
from lerobot_lidea.convert.readers import load_json, to_numpy
from lerobot_lidea.convert.record import FrameRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, OutputKind, Source
from lerobot_lidea.convert.sources.common import check_joint_names, require_key
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.raw_arm_layout import joint_action_names, split_raw_state
from lerobot_lidea.geometry.robot_model import RobotModel, robot_model
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector


@ConvertConfig.register_subclass("robot")
@dataclass
class RobotRecordingConfig(ConvertConfig):
    # Repo id of the recorded dataset at --src (any label when it is local).
    src_repo_id: str = "local/flexiv_recording"
    # Camera of the recording written as the contract's `front` camera.
    camera: str = contract.DEFAULT_CAMERA
    # Robot calibration file (lidea-calibrate-camera): replaces the recorded T_base_cam (and K if it has one).
    calibration: Path | None = None
    # URDF of the recorded arm (default: the repo's Rizon 4 + 2F-85): its joint names (the raw `<joint>.pos`
    # features, the output's observation.joints) and the forward kinematics of joint-mode actions.
    urdf: Path | None = None

    def make_source(self) -> RobotRecordingSource:
        return RobotRecordingSource(self)


class RobotRecordingSource(Source):
    output_kind = OutputKind.ROBOT_DEMO
    config: RobotRecordingConfig

    def __init__(self, config: RobotRecordingConfig):
        super().__init__(config)
        self.dataset = SourceDataset(config.src_repo_id, Path(config.src))

    @property
    def robot(self) -> RobotModel:
        return robot_model(self.config.urdf)

    @property
    def native_fps(self) -> float:
        return float(self.dataset.meta.fps)

    def list_episodes(self) -> list[EpisodeSpec]:
        return [
            EpisodeSpec(f"episode_{index:06d}", str(self.config.src), {"episode_index": str(index)})
            for index in range(self.dataset.meta.total_episodes)
        ]

    def _calibration(self) -> tuple[np.ndarray | None, np.ndarray | None, str]:
        if self.config.calibration is None:
            return None, None, ""
        path = Path(self.config.calibration)
        cameras = require_key(load_json(path, "calibration"), "cameras", path)
        entry = require_key(cameras, self.config.camera, path, f"cameras.{self.config.camera}")
        T_base_cam = to_numpy(require_key(entry, "T_base_cam", path), path, "T_base_cam", (4, 4))
        K = None if entry.get("K") is None else to_numpy(entry["K"], path, "K", (3, 3))
        return T_base_cam, K, str(path)

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        features = self.dataset.meta.features
        rgb_key = contract.rgb_key(self.config.camera)
        for key in (rgb_key, contract.STATE_KEY, contract.ACTION_KEY):
            if key not in features:
                raise BadInputError(Path(spec.path) / "meta/info.json", key, "missing feature", Scope.EPISODE)
        if contract.JOINTS_KEY in features:  # a recording already in contract form
            check_joint_names(features, spec.path, self.joint_names, self.robot.urdf_path)
        episode_index = int(spec.paths["episode_index"])
        task = (
            str(self.dataset.meta.episodes[episode_index]["tasks"][0])
            if "tasks" in self.dataset.meta.episodes.column_names
            else ""
        )
        return OpenEpisode(task, self._frames(spec, episode_index))

    def _tcp_action(self, action: np.ndarray, names: list[str]) -> np.ndarray:
        if action.shape == (contract.STATE_DIM,):
            return action
        if names == joint_action_names(self.joint_names):
            num_joints = self.robot.num_joints
            return pose_to_tcp_vector(self.robot.tcp_pose(action[:num_joints]), action[num_joints])
        raise BadInputError(self.config.src, "action", f"unknown action layout {names}", Scope.EPISODE)

    def _frames(self, spec: EpisodeSpec, episode_index: int) -> Iterator[FrameRecord | BadInputError]:
        features = self.dataset.meta.features
        camera = self.config.camera
        state_names = list(features[contract.STATE_KEY]["names"])
        action_names = list(features[contract.ACTION_KEY]["names"])
        T_calibrated, K_calibrated, calibration_path = self._calibration()
        info_path = str(Path(spec.path) / "meta/info.json")
        depth_key = contract.depth_key(camera)
        for offset, frame in enumerate(self.dataset.frames(episode_index)):
            if offset % self.frame_stride:
                continue
            frame_id = str(int(frame["frame_index"]))
            try:
                state = np.asarray(frame[contract.STATE_KEY], dtype=np.float64)
                if state.shape == (contract.STATE_DIM,):
                    parts = {
                        key: np.asarray(frame[key], dtype=np.float64)
                        for key in (
                            contract.JOINTS_KEY,
                            contract.intrinsics_key(camera),
                            contract.extrinsics_key(camera),
                        )
                        if key in frame
                    }
                    parts[contract.STATE_KEY] = state
                else:
                    parts = split_raw_state(state, state_names, self.joint_names, camera)
                T_base_cam = (
                    T_calibrated if T_calibrated is not None else parts.get(contract.extrinsics_key(camera))
                )
                K = K_calibrated if K_calibrated is not None else parts.get(contract.intrinsics_key(camera))
                if T_base_cam is None or K is None:
                    raise BadInputError(
                        info_path,
                        "camera calibration",
                        "the recording has no K / T_base_cam: pass --calibration",
                        Scope.EPISODE,
                    )
                yield FrameRecord(
                    rgb=frame[contract.rgb_key(camera)],
                    K=np.asarray(K).reshape(3, 3),
                    T_base_cam=np.asarray(T_base_cam).reshape(4, 4),
                    frame_id=frame_id,
                    frame_number=offset // self.frame_stride,
                    sources={
                        "rgb": info_path,
                        "K": calibration_path or info_path,
                        "T_base_cam": calibration_path or info_path,
                    },
                    depth_m=frame.get(depth_key),
                    joints=parts.get(contract.JOINTS_KEY),
                    state=parts[contract.STATE_KEY],
                    action=self._tcp_action(
                        np.asarray(frame[contract.ACTION_KEY], dtype=np.float64), action_names
                    ),
                )
            except ValueError as error:  # raw state without the expected names
                raise BadInputError(info_path, contract.STATE_KEY, str(error), Scope.EPISODE) from None
