"""OakInk v1 image set (Yang et al., CVPR'22) -> human demos. Layout (from the dataset's toolkit ``oikit``):

```
image/anno/seq_all.json                      [["<seq_id>/<timestamp>", subject_flag, frame, cam_id], ...]
image/stream_release_v2/<seq_id>/<timestamp>/<cam_name>_<frame>.png     848x480 RGB, no depth
image/anno/hand_j/<info>.pkl                 (21, 3) joints, camera frame, metres, OpenPose order
image/anno/cam_intr/<info>.pkl               (3, 3) K
image/anno/general_info/<info>.pkl           {"cam_extr": (4, 4) world -> camera, "hand_anno": {...}}
    <info> = the seq_all entry joined with "__", "/" replaced by "__"
cam_id: 0 north_east_color, 1 south_east_color, 2 north_west_color, 3 south_west_color
seq_id "A01001_0001_0000": object A01001, intent 0001 use / 0002 hold / 0003 lift up / 0004 hand over
```
``hand_j`` needs no MANO. One episode per (sequence, camera, subject); frames sorted by frame number.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import ConvertConfig, HumanDemoConfig
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.readers import load_json, load_pickle, read_rgb, to_numpy
from lerobot_lidea.convert.record import FrameRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, Source
from lerobot_lidea.convert.sources.common import camera_in_base, require_key, select_cameras, transform_points

OAKINK_FPS = 30.0
OAKINK_IMAGE_SIZE = (480, 848)
CAMERA_NAMES = ("north_east_color", "south_east_color", "north_west_color", "south_west_color")
INTENTS = {"0001": "use", "0002": "hold", "0003": "lift up", "0004": "hand over"}


@ConvertConfig.register_subclass("oakink")
@dataclass
class OakInkConfig(HumanDemoConfig):
    def make_source(self) -> OakInkSource:
        return OakInkSource(self)


def task_from_sequence(seq_id: str) -> str:
    """'A01001_0002_0000' -> 'hold the object A01001'."""
    object_id, intent, *_ = seq_id.split("_")
    return f"{INTENTS.get(intent, 'manipulate')} the object {object_id}"


class OakInkSource(Source):
    config: OakInkConfig

    @property
    def native_fps(self) -> float:
        return OAKINK_FPS

    def list_episodes(self) -> list[EpisodeSpec]:
        src = Path(self.config.src)
        index_path = src / "image" / "anno" / "seq_all.json"
        entries = load_json(index_path, "seq_all")
        wanted = select_cameras(list(CAMERA_NAMES), self.config.cameras, str(index_path))
        episodes = defaultdict(list)
        for position, entry in enumerate(entries):
            if not (isinstance(entry, list) and len(entry) == 4):
                raise BadInputError(
                    index_path, f"[{position}]", f"expected [seq/ts, subject, frame, cam], got {entry}"
                )
            sequence, subject, frame, cam_id = entry
            if not 0 <= int(cam_id) < len(CAMERA_NAMES):
                raise BadInputError(index_path, f"[{position}].cam_id", f"unknown camera id {cam_id}")
            if CAMERA_NAMES[int(cam_id)] in wanted:
                episodes[(sequence, CAMERA_NAMES[int(cam_id)], int(subject))].append(int(frame))
        return [
            EpisodeSpec(
                f"{sequence}/{camera}/subject{subject}",
                str(src / "image" / "stream_release_v2" / sequence),
                {"sequence": sequence, "camera": camera, "subject": str(subject)},
            )
            for (sequence, camera, subject) in sorted(episodes)
        ]

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        src = Path(self.config.src)
        sequence, camera, subject = spec.paths["sequence"], spec.paths["camera"], int(spec.paths["subject"])
        index_path = src / "image" / "anno" / "seq_all.json"
        cam_id = CAMERA_NAMES.index(camera)
        frames = sorted(
            int(frame)
            for seq, sbj, frame, cid in load_json(index_path, "seq_all")
            if seq == sequence and int(sbj) == subject and int(cid) == cam_id
        )
        task = task_from_sequence(sequence.split("/")[0])
        return OpenEpisode(task, self._frames(src, sequence, subject, cam_id, frames[:: self.frame_stride]))

    def _frames(
        self, src: Path, sequence: str, subject: int, cam_id: int, frames: list[int]
    ) -> Iterator[FrameRecord | BadInputError]:
        anno = src / "image" / "anno"
        for frame_number, frame in enumerate(frames):
            info = "__".join(str(x) for x in (sequence, subject, frame, cam_id)).replace("/", "__")
            image_path = (
                src / "image" / "stream_release_v2" / sequence / f"{CAMERA_NAMES[cam_id]}_{frame}.png"
            )
            joints_path = anno / "hand_j" / f"{info}.pkl"
            K_path = anno / "cam_intr" / f"{info}.pkl"
            info_path = anno / "general_info" / f"{info}.pkl"
            try:
                joints_cam = to_numpy(
                    load_pickle(joints_path, "hand_j", Scope.FRAME), joints_path, "hand_j", (21, 3)
                )
                K = to_numpy(load_pickle(K_path, "cam_intr", Scope.FRAME), K_path, "cam_intr", (3, 3))
                general_info = load_pickle(info_path, "general_info", Scope.FRAME)
                T_cam_world = to_numpy(
                    require_key(general_info, "cam_extr", info_path, scope=Scope.FRAME),
                    info_path,
                    "cam_extr",
                    (4, 4),
                )
                T_base_cam = camera_in_base(self.config.base_frame, np.linalg.inv(T_cam_world))
                yield FrameRecord(
                    rgb=read_rgb(image_path),
                    K=K,
                    T_base_cam=T_base_cam,
                    frame_id=str(frame),
                    frame_number=frame_number,
                    sources={
                        "rgb": str(image_path),
                        "keypoints_base": str(joints_path),
                        "K": str(K_path),
                        "T_base_cam": str(info_path),
                    },
                    keypoints_base=transform_points(T_base_cam, joints_cam),
                    hand_side="right",
                    calibrated_size=OAKINK_IMAGE_SIZE,
                )
            except BadInputError as error:
                error.frame = str(frame)
                yield error
