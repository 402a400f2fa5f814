"""OakInk2 (Zhan et al., CVPR'24) -> human demos. Layout (from the dataset's README):

```
data/<seq_key>/<serial>/<frame_id>.jpg            848x480 RGB (the preview tool reads <frame_id:06d>.png)
anno_preview/<seq_key>.pkl                        cam_def {serial: name}, cam_selection [name], frame_id_list,
                                                  cam_intr {cam: {fid: (3, 3)}}, cam_extr {cam: {fid: (4, 4)}}
                                                  (world -> camera, per frame), raw_mano {fid:
                                                  {rh__pose_coeffs [1, 16, 4] quaternions (w, x, y, z),
                                                  rh__tsl [1, 3], rh__betas [1, 10], lh__...}}
program/desc_info/<seq_key>.json                  {"((lh_first, lh_last), (rh_first, rh_last))":
                                                  {"seg_desc": str}}
```
Hands are MANO parameters only (manotorch, quaternion mode, flat hand mean, wrist-centred, ``+ tsl`` = world
metres), so a MANO layer is required (``--mano.model_dir``). One episode per (sequence, camera, primitive
segment of the chosen hand, with its ``seg_desc`` as task); without a program file, one per (sequence,
camera).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import ConvertConfig, HumanDemoConfig
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.mano import ManoConfig, ManoFn, make_mano_fn
from lerobot_lidea.convert.readers import load_json, load_pickle, read_rgb, to_numpy
from lerobot_lidea.convert.record import FrameRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, Source
from lerobot_lidea.convert.sources.common import (
    camera_in_base,
    quat_wxyz_to_axis_angle,
    require_key,
    select_cameras,
    transform_points,
)

OAKINK2_FPS = 30.0
OAKINK2_IMAGE_SIZE = (480, 848)
DEFAULT_TASK = "manipulate the objects"
WHOLE_SEQUENCE = "all"


@ConvertConfig.register_subclass("oakink2")
@dataclass
class OakInk2Config(HumanDemoConfig):
    mano: ManoConfig = field(default_factory=ManoConfig)

    def make_source(self) -> OakInk2Source:
        return OakInk2Source(self)


def hand_segments(desc_info: dict, hand_side: str) -> list[tuple[int, int, str]]:
    """[(first frame, last frame, description)] of the primitives the given hand takes part in, in order."""
    segments = []
    for key, value in desc_info.items():
        lh_interval, rh_interval = ast.literal_eval(key)
        interval = rh_interval if hand_side == "right" else lh_interval
        if interval is not None:
            segments.append((int(interval[0]), int(interval[1]), str(value.get("seg_desc", DEFAULT_TASK))))
    return sorted(segments)


class OakInk2Source(Source):
    config: OakInk2Config

    def __init__(self, config: OakInk2Config, mano_fn: ManoFn | None = None):
        super().__init__(config)
        self.mano_fn = mano_fn or make_mano_fn(config.mano, "OakInk2")

    @property
    def native_fps(self) -> float:
        return OAKINK2_FPS

    def list_episodes(self) -> list[EpisodeSpec]:
        src = Path(self.config.src)
        annotations = sorted((src / "anno_preview").glob("*.pkl"))
        if not annotations:
            raise BadInputError(src / "anno_preview", "annotations", "no <seq_key>.pkl found")
        specs = []
        for anno_path in annotations:
            seq_key = anno_path.stem
            anno = load_pickle(anno_path, "anno_preview")
            cameras = [str(c) for c in require_key(anno, "cam_selection", anno_path)]
            desc_path = src / "program" / "desc_info" / f"{seq_key}.json"
            segments = (
                hand_segments(load_json(desc_path, "desc_info"), self.config.hand_side)
                if desc_path.is_file()
                else [(-1, -1, DEFAULT_TASK)]
            )
            for camera in select_cameras(cameras, self.config.cameras, str(anno_path)):
                for first, last, task in segments:
                    segment = WHOLE_SEQUENCE if first < 0 else f"{first}-{last}"
                    specs.append(
                        EpisodeSpec(
                            f"{seq_key}/{camera}/{segment}",
                            str(src / "data" / seq_key),
                            {"anno": str(anno_path), "camera": camera, "segment": segment, "task": task},
                        )
                    )
        return specs

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        anno_path = Path(spec.paths["anno"])
        anno = load_pickle(anno_path, "anno_preview")
        camera = spec.paths["camera"]
        serial_of = {
            str(name): str(serial) for serial, name in require_key(anno, "cam_def", anno_path).items()
        }
        if camera not in serial_of:
            raise BadInputError(anno_path, "cam_def", f"unknown camera id {camera}", Scope.EPISODE)
        frame_ids = [int(f) for f in require_key(anno, "frame_id_list", anno_path)]
        if spec.paths["segment"] != WHOLE_SEQUENCE:
            first, last = (int(v) for v in spec.paths["segment"].split("-"))
            frame_ids = [f for f in frame_ids if first <= f <= last]
        intrinsics = self._per_camera(anno, "cam_intr", camera, serial_of[camera], anno_path)
        extrinsics = self._per_camera(anno, "cam_extr", camera, serial_of[camera], anno_path)
        raw_mano = require_key(anno, "raw_mano", anno_path)
        image_dir = Path(spec.path) / serial_of[camera]
        frames = self._frames(
            frame_ids[:: self.frame_stride], image_dir, intrinsics, extrinsics, raw_mano, anno_path
        )
        return OpenEpisode(spec.paths["task"], frames)

    @staticmethod
    def _per_camera(anno: dict, field_name: str, camera: str, serial: str, path: Path) -> dict:
        table = require_key(anno, field_name, path)
        for key in (camera, serial):
            if key in table:
                return table[key]
        raise BadInputError(path, f"{field_name}.{camera}", "unknown camera id", Scope.EPISODE)

    def _frames(
        self,
        frame_ids: list[int],
        image_dir: Path,
        intrinsics: dict,
        extrinsics: dict,
        raw_mano: dict,
        anno_path: Path,
    ) -> Iterator[FrameRecord | BadInputError]:
        prefix = "rh" if self.config.hand_side == "right" else "lh"
        for frame_number, frame_id in enumerate(frame_ids):
            try:
                K = to_numpy(
                    require_key(intrinsics, frame_id, anno_path, f"cam_intr[{frame_id}]", Scope.FRAME),
                    anno_path,
                    "cam_intr",
                    (3, 3),
                )
                T_cam_world = to_numpy(
                    require_key(extrinsics, frame_id, anno_path, f"cam_extr[{frame_id}]", Scope.FRAME),
                    anno_path,
                    "cam_extr",
                    (4, 4),
                )
                mano = require_key(raw_mano, frame_id, anno_path, f"raw_mano[{frame_id}]", Scope.FRAME)
                quats = to_numpy(
                    require_key(mano, f"{prefix}__pose_coeffs", anno_path, scope=Scope.FRAME),
                    anno_path,
                    f"raw_mano[{frame_id}].{prefix}__pose_coeffs",
                    (16, 4),
                )
                tsl = to_numpy(
                    require_key(mano, f"{prefix}__tsl", anno_path, scope=Scope.FRAME),
                    anno_path,
                    f"raw_mano[{frame_id}].{prefix}__tsl",
                    (3,),
                )
                betas = to_numpy(
                    require_key(mano, f"{prefix}__betas", anno_path, scope=Scope.FRAME),
                    anno_path,
                    f"raw_mano[{frame_id}].{prefix}__betas",
                    (10,),
                )
                joints_world = (
                    self.mano_fn(quat_wxyz_to_axis_angle(quats), betas, self.config.hand_side) + tsl
                )
                T_base_cam = camera_in_base(self.config.base_frame, np.linalg.inv(T_cam_world))
                image_path = self._image_path(image_dir, frame_id)
                yield FrameRecord(
                    rgb=read_rgb(image_path),
                    K=K,
                    T_base_cam=T_base_cam,
                    frame_id=str(frame_id),
                    frame_number=frame_number,
                    sources={
                        "rgb": str(image_path),
                        "keypoints_base": str(anno_path),
                        "K": str(anno_path),
                        "T_base_cam": str(anno_path),
                    },
                    keypoints_base=transform_points(T_base_cam @ T_cam_world, joints_world),
                    hand_side=self.config.hand_side,
                    calibrated_size=OAKINK2_IMAGE_SIZE,
                )
            except BadInputError as error:
                error.frame = str(frame_id)
                yield error

    @staticmethod
    def _image_path(image_dir: Path, frame_id: int) -> Path:
        for candidate in (
            image_dir / f"{frame_id}.jpg",
            image_dir / f"{frame_id:06d}.png",
            image_dir / f"{frame_id:06d}.jpg",
        ):
            if candidate.is_file():
                return candidate
        return image_dir / f"{frame_id}.jpg"
