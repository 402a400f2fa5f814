"""DexYCB (Chao et al., CVPR'21) -> human demos. Layout (re-implemented from the dataset's documentation):

```
calibration/intrinsics/<serial>_640x480.yml   color: {fx, fy, ppx, ppy}
calibration/extrinsics_<id>/extrinsics.yml    extrinsics: {<serial>: [12, 3x4 row-major camera -> world]}
<YYYYMMDD>-subject-<NN>/<YYYYMMDD_HHMMSS>/
    meta.yml                                  serials, num_frames, ycb_ids, ycb_grasp_ind, mano_sides,
                                              extrinsics (calibration id)
    <serial>/color_%06d.jpg                   RGB
    <serial>/aligned_depth_to_color_%06d.png  uint16 millimetres
    <serial>/labels_%06d.npz                  seg (255 = hand), joint_3d [1, 21, 3] camera frame, metres
                                              (all -1 when the hand is not annotated)
```
One episode per (sequence, camera). ``joint_3d`` needs no MANO; ``seg == 255`` is the hand mask.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import ConvertConfig, HumanDemoConfig
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.readers import load_npz, load_yaml, read_depth_png, read_rgb, to_numpy
from lerobot_lidea.convert.record import FrameRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, Source
from lerobot_lidea.convert.sources.common import (
    DEXYCB_DEPTH_UNITS_PER_METRE,
    camera_in_base,
    require_key,
    rigid_from_3x4,
    select_cameras,
    transform_points,
)

DEXYCB_FPS = 30.0
DEXYCB_IMAGE_SIZE = (480, 640)  # (H, W) of the released images and of the intrinsics files' names
HAND_LABEL = 255
# YCB objects of DexYCB by ycb id (1-based).
YCB_OBJECTS = (
    "master chef can", "cracker box", "sugar box", "tomato soup can", "mustard bottle", "tuna fish can",
    "pudding box", "gelatin box", "potted meat can", "banana", "pitcher base", "bleach cleanser", "bowl",
    "mug", "power drill", "wood block", "scissors", "large marker", "large clamp", "extra large clamp",
    "foam brick",
)  # fmt: skip


@ConvertConfig.register_subclass("dexycb")
@dataclass
class DexYCBConfig(HumanDemoConfig):
    # Units per metre of the depth PNGs (DexYCB: millimetres).
    depth_units_per_metre: float = DEXYCB_DEPTH_UNITS_PER_METRE

    def make_source(self) -> DexYCBSource:
        return DexYCBSource(self)


class DexYCBSource(Source):
    config: DexYCBConfig

    @property
    def native_fps(self) -> float:
        return DEXYCB_FPS

    def list_episodes(self) -> list[EpisodeSpec]:
        src = Path(self.config.src)
        sequences = sorted(p.parent for p in src.glob("*-subject-*/*/meta.yml"))
        if not sequences:
            raise BadInputError(
                src, "sequences", "no <date>-subject-<NN>/<date_time>/meta.yml found", Scope.EPISODE
            )
        cameras_per_sequence = {seq: sorted(p.name for p in seq.iterdir() if p.is_dir()) for seq in sequences}
        available = sorted({camera for cameras in cameras_per_sequence.values() for camera in cameras})
        wanted = select_cameras(available, self.config.cameras, str(src))
        return [
            EpisodeSpec(
                f"{seq.relative_to(src).as_posix()}/{camera}", str(seq / camera), {"sequence": str(seq)}
            )
            for seq in sequences
            for camera in wanted
            if camera in cameras_per_sequence[seq]
        ]

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        sequence = Path(spec.paths["sequence"])
        serial = Path(spec.path).name
        meta_path = sequence / "meta.yml"
        meta = load_yaml(meta_path, "meta")
        if serial not in [str(s) for s in meta.get("serials", [])]:
            raise BadInputError(meta_path, "serials", f"unknown camera id {serial}", Scope.EPISODE)
        calibration = Path(self.config.src) / "calibration"
        height, width = DEXYCB_IMAGE_SIZE
        intrinsics_path = calibration / "intrinsics" / f"{serial}_{width}x{height}.yml"
        if not intrinsics_path.is_file():
            raise BadInputError(
                intrinsics_path,
                "intrinsics",
                f"unknown camera id {serial}: no intrinsics file",
                Scope.EPISODE,
            )
        color = load_yaml(intrinsics_path, "intrinsics").get("color", {})
        try:
            K = np.array(
                [[color["fx"], 0, color["ppx"]], [0, color["fy"], color["ppy"]], [0, 0, 1]], dtype=float
            )
        except KeyError as error:
            raise BadInputError(intrinsics_path, f"color.{error.args[0]}", "missing", Scope.EPISODE) from None
        extrinsics_path = (
            calibration / f"extrinsics_{require_key(meta, 'extrinsics', meta_path)}" / "extrinsics.yml"
        )
        extrinsics = load_yaml(extrinsics_path, "extrinsics").get("extrinsics", {})
        if serial not in extrinsics:
            raise BadInputError(extrinsics_path, f"extrinsics.{serial}", "unknown camera id", Scope.EPISODE)
        T_world_cam = rigid_from_3x4(extrinsics[serial], str(extrinsics_path), f"extrinsics.{serial}")
        try:
            task = f"pick up the {YCB_OBJECTS[meta['ycb_ids'][meta['ycb_grasp_ind']] - 1]}"
        except (KeyError, IndexError, TypeError):
            raise BadInputError(
                meta_path, "ycb_ids/ycb_grasp_ind", "missing or out of range", Scope.EPISODE
            ) from None
        side = str(meta.get("mano_sides", ["right"])[0])
        num_frames = int(require_key(meta, "num_frames", meta_path))
        frames = self._frames(
            sequence / serial, num_frames, K, T_world_cam, side, str(intrinsics_path), str(extrinsics_path)
        )
        return OpenEpisode(task, frames)

    def _frames(
        self,
        camera_dir: Path,
        num_frames: int,
        K: np.ndarray,
        T_world_cam: np.ndarray,
        side: str,
        intrinsics_path: str,
        extrinsics_path: str,
    ) -> Iterator[FrameRecord | BadInputError]:
        T_base_cam = camera_in_base(self.config.base_frame, T_world_cam)
        for index in range(0, num_frames, self.frame_stride):
            frame_id = f"{index:06d}"
            color_path = camera_dir / f"color_{frame_id}.jpg"
            depth_path = camera_dir / f"aligned_depth_to_color_{frame_id}.png"
            labels_path = camera_dir / f"labels_{frame_id}.npz"
            try:
                labels = load_npz(labels_path, "labels")
                if "joint_3d" not in labels or "seg" not in labels:
                    raise BadInputError(labels_path, "joint_3d/seg", f"missing, found {sorted(labels)}")
                joints_cam = to_numpy(labels["joint_3d"], labels_path, "joint_3d", (21, 3))
                if np.all(joints_cam == -1):
                    raise BadInputError(labels_path, "joint_3d", "no hand annotated in this frame (all -1)")
                yield FrameRecord(
                    rgb=read_rgb(color_path),
                    K=K,
                    T_base_cam=T_base_cam,
                    frame_id=frame_id,
                    frame_number=index // self.frame_stride,
                    sources={
                        "rgb": str(color_path),
                        "depth_m": str(depth_path),
                        "hand_mask": str(labels_path),
                        "keypoints_base": str(labels_path),
                        "K": intrinsics_path,
                        "T_base_cam": extrinsics_path,
                    },
                    depth_m=read_depth_png(depth_path, self.config.depth_units_per_metre),
                    hand_mask=labels["seg"] == HAND_LABEL,
                    keypoints_base=transform_points(T_base_cam, joints_cam),
                    hand_side=side,
                    calibrated_size=DEXYCB_IMAGE_SIZE,
                )
            except BadInputError as error:
                error.frame = frame_id
                yield error
