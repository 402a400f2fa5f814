"""Stage-2 pair synthesis: real robot frames + recorded joints -> {I_P', I_R} pairs.

The robot is rendered at the recorded joint configuration and gripper width through the frame's calibrated
camera and pasted over the real image: the pair differs only in how the robot looks (rendered vs real). The
RoI box (:mod:`lerobot_lidea.geometry.roi`) frames the gripper pads at the recorded TCP pose.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.lerobot_reader import SourceDataset
from lerobot_lidea.convert.record import PairRecord
from lerobot_lidea.convert.render_robot import RobotRenderer, composite
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, OutputKind, Source
from lerobot_lidea.convert.sources.common import check_joint_names
from lerobot_lidea.convert.synthesis_config import SynthesizeConfig
from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry.camera import PinholeCamera
from lerobot_lidea.geometry.robot_model import robot_model
from lerobot_lidea.geometry.roi import roi_box
from lerobot_lidea.geometry.rotations import tcp_vector_to_pose


class RenderedRobotPairSource(Source):
    """Pairs from a robot demo dataset of the contract (``observation.joints``, K, ``T_base_cam``)."""

    output_kind = OutputKind.PAIRS_STAGE_2
    config: SynthesizeConfig

    def __init__(self, config: SynthesizeConfig):
        super().__init__(config)
        self.dataset = SourceDataset(config.src_repo_id, Path(config.src))
        self._renderer: RobotRenderer | None = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_renderer": None}

    @property
    def renderer(self) -> RobotRenderer:
        if self._renderer is None:
            self._renderer = RobotRenderer(self.config.robot.urdf, self.config.robot.package_dirs)
        return self._renderer

    @property
    def native_fps(self) -> float:
        return float(self.dataset.meta.fps)

    def list_episodes(self) -> list[EpisodeSpec]:
        return [
            EpisodeSpec(f"episode_{i:06d}", str(self.config.src), {"episode_index": str(i)})
            for i in range(self.dataset.meta.total_episodes)
        ]

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        for key in (contract.rgb_key(), contract.JOINTS_KEY, contract.STATE_KEY, contract.intrinsics_key()):
            if key not in self.dataset.meta.features:
                raise BadInputError(Path(spec.path) / "meta/info.json", key, "missing feature", Scope.EPISODE)
        robot = robot_model(self.config.robot.urdf)
        check_joint_names(self.dataset.meta.features, spec.path, robot.joint_names, robot.urdf_path)
        return OpenEpisode("", self._frames(spec))

    def _frames(self, spec: EpisodeSpec) -> Iterator[PairRecord | BadInputError]:
        camera = contract.DEFAULT_CAMERA
        frames = self.dataset.frames(int(spec.paths["episode_index"]))
        for offset, frame in enumerate(frames):
            if offset % self.frame_stride:
                continue
            if float(frame[contract.EMBODIMENT_KEY].reshape(-1)[0]) != contract.Embodiment.ROBOT:
                raise BadInputError(
                    spec.path, f"{spec.key}: {contract.EMBODIMENT_KEY}", "not a robot episode", Scope.EPISODE
                )
            real = frame[contract.rgb_key(camera)]
            height, width = real.shape[:2]
            K = frame[contract.intrinsics_key(camera)].reshape(3, 3)
            T_base_cam = frame[contract.extrinsics_key(camera)].reshape(4, 4)
            state = frame[contract.STATE_KEY]
            render = self.renderer.render(
                frame[contract.JOINTS_KEY], float(state[-1]), K, T_base_cam, height, width
            )
            pseudo, _ = composite(real, render)
            T_cam_tcp = np.linalg.inv(T_base_cam) @ tcp_vector_to_pose(state)[0]
            yield PairRecord(
                images={contract.PAIR_PSEUDO_ROBOT_KEY: pseudo, contract.PAIR_ROBOT_KEY: real},
                roi_box=roi_box(PinholeCamera(K, np.eye(4), width, height), T_cam_tcp, float(state[-1])),
                frame_id=str(int(frame["frame_index"])),
                sources={contract.PAIR_ROBOT_KEY: spec.path, "roi_box": spec.path},
            )
