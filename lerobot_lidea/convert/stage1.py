"""Stage-1 pseudo-robot synthesis: human demo episodes -> HPP paired sequences {I_H, I_P}.

Per episode: fit the virtual gripper to the hand keypoints over time (``fit_gripper_to_hand_sequence``), stand
the robot behind the hand (:mod:`placement`), solve the arm's IK for every gripper pose (:mod:`ik`), remove
the human with the inpainter, render the robot at the solved joints through the data's camera and paste it
over the inpainted frame (hidden where the depth map puts the scene in front of it). Frames whose gripper pose
the arm cannot reach are skipped and listed.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.errors import BadInputError, Scope, SkippedItem
from lerobot_lidea.convert.hpp_layout import (
    HppSequenceMeta,
    HppSequenceWriter,
    link_sequence,
    write_hpp_manifest,
)
from lerobot_lidea.convert.ik import ArmIK
from lerobot_lidea.convert.lerobot_reader import SourceDataset
from lerobot_lidea.convert.pipeline import ConversionJob, EpisodeOutcome, handle_bad_input, skip_episode
from lerobot_lidea.convert.placement import PlacementMode, place_robot_base
from lerobot_lidea.convert.render_robot import RobotRenderer, composite
from lerobot_lidea.convert.sources.base import EpisodeSpec
from lerobot_lidea.convert.synthesis_config import SynthesizeConfig
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.sharded_writer import read_chunk_outcomes
from lerobot_lidea.geometry.camera import PinholeCamera
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand_sequence
from lerobot_lidea.geometry.human_mask import dilate_mask
from lerobot_lidea.geometry.roi import roi_box


class Stage1Job(ConversionJob):
    """Reads human demos from a LeRobotDataset and writes one HPP sequence per episode."""

    name = "synthesize-stage1"
    summary_file = "lidea_conversion.json"

    def __init__(self, config: SynthesizeConfig):
        self.config = config
        self.episodes_per_chunk = config.episodes_per_chunk
        self.src = Path(config.src)
        self.dataset = SourceDataset(config.src_repo_id, self.src)
        self._renderer: RobotRenderer | None = None
        self._ik: ArmIK | None = None

    def __getstate__(self) -> dict:  # renderers and solvers are rebuilt in each worker process
        return {**self.__dict__, "_renderer": None, "_ik": None}

    @property
    def renderer(self) -> RobotRenderer:
        if self._renderer is None:
            self._renderer = RobotRenderer(self.config.robot.urdf, self.config.robot.package_dirs)
        return self._renderer

    @property
    def ik(self) -> ArmIK:
        if self._ik is None:
            self._ik = ArmIK(self.config.robot.urdf)
        return self._ik

    def sequence_id(self, spec: EpisodeSpec) -> str:
        return f"{self.config.src_repo_id.replace('/', '__')}__{spec.key}"

    def episodes(self) -> list[EpisodeSpec]:
        specs = [
            EpisodeSpec(f"episode_{i:06d}", str(self.src), {"episode_index": str(i)})
            for i in range(self.dataset.meta.total_episodes)
        ]
        return specs if self.config.max_episodes is None else specs[: self.config.max_episodes]

    def fingerprint(self) -> str:
        return self.config.fingerprint()

    def write_chunk(
        self, specs: Sequence[EpisodeSpec], output_dir: Path, strict: bool
    ) -> list[EpisodeOutcome]:
        outcomes = []
        for spec in specs:
            sequence_dir = output_dir / spec.key
            try:
                outcomes.append(self._convert_episode(spec, sequence_dir, strict))
            except BadInputError as error:
                if strict:
                    raise
                error = BadInputError(error.path, error.field, error.reason, Scope.EPISODE)
                outcomes.append(skip_episode(error, spec, [], strict))
            if outcomes[-1].num_frames == 0:
                shutil.rmtree(sequence_dir, ignore_errors=True)
        return outcomes

    def _convert_episode(self, spec: EpisodeSpec, sequence_dir: Path, strict: bool) -> EpisodeOutcome:
        frames = list(self.dataset.frames(int(spec.paths["episode_index"])))
        if (
            not frames
            or float(frames[0][contract.EMBODIMENT_KEY].reshape(-1)[0]) != contract.Embodiment.HUMAN
        ):
            raise BadInputError(spec.path, f"{spec.key}: {contract.EMBODIMENT_KEY}", "not a human episode")
        frames = frames[:: self.stride(spec)]
        skipped: list[SkippedItem] = []
        task = self.config.task or str(frames[0].get("task", ""))
        meta = HppSequenceMeta(task=task, source=self.config.src_repo_id, fps=float(self.config.fps))
        writer = HppSequenceWriter(sequence_dir, meta)
        for item in self._synthesize(spec, frames):
            if isinstance(item, BadInputError):
                handle_bad_input(item, spec.key, skipped, strict)
            else:
                writer.add_frame(*item[:3], **item[3])
        num_frames = writer.close()
        if num_frames < max(self.config.min_frames, 1):
            reason = f"{num_frames} frames synthesized, fewer than --min_frames={self.config.min_frames}"
            return skip_episode(
                BadInputError(spec.path, "frames", reason, Scope.EPISODE), spec, skipped, strict
            )
        return EpisodeOutcome(spec.key, num_frames, skipped)

    def stride(self, spec: EpisodeSpec) -> int:
        stride = self.dataset.meta.fps / self.config.fps
        if stride < 1 or abs(stride - round(stride)) > 1e-6:
            raise ValueError(
                f"--fps={self.config.fps} must divide the input dataset's {self.dataset.meta.fps} fps"
            )
        return round(stride)

    def _synthesize(self, spec: EpisodeSpec, frames: list[dict]):
        """(human, pseudo-robot, robot mask, annotations) per frame, or a BadInputError for a skipped one."""
        camera = contract.DEFAULT_CAMERA
        K = [f[contract.intrinsics_key(camera)].reshape(3, 3) for f in frames]
        T_base_cam = [f[contract.extrinsics_key(camera)].reshape(4, 4) for f in frames]
        keypoints_cam = np.stack(
            [
                (f[contract.HAND_KEYPOINTS_KEY].reshape(21, 3) - T[:3, 3]) @ T[:3, :3]
                for f, T in zip(frames, T_base_cam, strict=True)
            ]
        )
        try:
            T_cam_tcp, widths = fit_gripper_to_hand_sequence(keypoints_cam, smoothing=self.config.smoothing)
        except ValueError as error:
            raise BadInputError(
                spec.path, f"{spec.key}: {contract.HAND_KEYPOINTS_KEY}", str(error), Scope.EPISODE
            ) from None
        if self.config.placement.mode == PlacementMode.DATASET:
            T_cam_base = np.stack([np.linalg.inv(T) for T in T_base_cam])
        else:
            T_cam_base = np.repeat(
                place_robot_base(T_cam_tcp, self.config.placement)[None], len(frames), axis=0
            )
        T_base_tcp = np.linalg.inv(T_cam_base) @ T_cam_tcp
        solutions = self.ik.solve_sequence(T_base_tcp)
        rgb = [f[contract.rgb_key(camera)] for f in frames]
        masks = [f[contract.hand_mask_key(camera)][..., 0] > 0 for f in frames]
        inpainted = self.config.inpainter.make()(rgb, masks)
        removed = [dilate_mask(m, self.config.inpainter.dilation_px) for m in masks]
        height, width = rgb[0].shape[:2]
        for index, frame in enumerate(frames):
            result = solutions[index]
            if not result.within(self.config.ik_position_tolerance_m, self.config.ik_rotation_tolerance_rad):
                yield BadInputError(
                    spec.path,
                    "arm IK",
                    f"gripper pose unreachable for the robot placed by --placement "
                    f"(error {result.position_error_m * 100:.1f} cm, {result.rotation_error_rad:.2f} rad)",
                    frame=str(int(frame["frame_index"])),
                )
                continue
            render = self.renderer.render(
                result.joints, widths[index], K[index], np.linalg.inv(T_cam_base[index]), height, width
            )
            depth = frame.get(contract.depth_key(camera)) if self.config.depth_occlusion else None
            pseudo, visible = composite(inpainted[index], render, depth, removed[index])
            camera_frame = PinholeCamera(K[index], np.eye(4), width, height)
            annotations = {
                "frame_index": np.int64(frame["frame_index"]),
                "K": K[index],
                "hand_keypoints_cam": keypoints_cam[index],
                "T_cam_tcp": T_cam_tcp[index],
                "gripper_width": np.float64(widths[index]),
                "T_cam_base": T_cam_base[index],
                "joints": result.joints,
                "roi_box": roi_box(camera_frame, T_cam_tcp[index], widths[index]),
            }
            yield rgb[index], pseudo, visible, annotations

    def merge(self, chunk_dirs: Sequence[Path], output_dir: Path, pack_files: bool = True) -> None:
        sequence_ids, num_frames = [], 0
        specs = {spec.key: spec for spec in self.episodes()}
        for chunk_dir in chunk_dirs:
            for outcome in read_chunk_outcomes(self, chunk_dir):
                if outcome.num_frames:
                    sequence_id = self.sequence_id(specs[outcome.key])
                    link_sequence(chunk_dir / outcome.key, output_dir, sequence_id)
                    sequence_ids.append(sequence_id)
                    num_frames += outcome.num_frames
        write_hpp_manifest(output_dir, sequence_ids, num_frames)
