"""The on-disk layout of human <-> pseudo-robot paired sequences (HPP-5M style), and its writer.

HPP-5M's release layout is not public; this is the layout ``lidea-convert hpp`` reads and that
``lidea-synthesize-pseudo --stage=1`` (and the simulator) write. See docs/converters.md::

    <root>/
      hpp.json                          {"format": "lidea-hpp", "version": 1, "sequences", "num_frames"}
                                        written last: its presence marks a complete dataset
      sequences/<sequence_id>/
        sequence.json                   {"task", "source", "fps", "hand_side", "height", "width",
                                         "num_frames"}
        human/<frame:06d>.jpg           I_H, the human frame (RGB, JPEG quality 95, no chroma subsampling)
        pseudo_robot/<frame:06d>.png    I_P, the same frame with the human replaced by the rendered robot
        robot_mask/<frame:06d>.png      the rendered robot's silhouette in I_P (uint8 0/255)
        annotations.npz                 per frame (N = num_frames, arrays in frame order):
            frame_index  (N,) int64         index of the frame in its source episode
            K            (N, 3, 3) float64  intrinsics (pixels) of both images
            hand_keypoints_cam (N, 21, 3)   hand keypoints, camera frame, metres, OpenPose order
            T_cam_tcp    (N, 4, 4)          fitted gripper (TCP) pose in the camera frame
            gripper_width (N,)              fitted gripper width, metres
            T_cam_base   (N, 4, 4)          pose of the rendered robot's base in the camera frame
            joints       (N, J)             the rendered robot's J arm joint positions (its URDF's), rad
            roi_box      (N, 4)             Region of Interaction [x_min, y_min, x_max, y_max], pixels

Sequences are written to ``<sequence_id>.tmp`` and renamed when complete.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from lerobot_lidea.dataset.files import link_tree, write_json_atomic

HPP_FORMAT = "lidea-hpp"
HPP_VERSION = 1
MANIFEST_FILE = "hpp.json"
SEQUENCES_DIR = "sequences"
SEQUENCE_FILE = "sequence.json"
ANNOTATIONS_FILE = "annotations.npz"
HUMAN_DIR, PSEUDO_ROBOT_DIR, ROBOT_MASK_DIR = "human", "pseudo_robot", "robot_mask"
ANNOTATION_SHAPES = {
    "frame_index": (),
    "K": (3, 3),
    "hand_keypoints_cam": (21, 3),
    "T_cam_tcp": (4, 4),
    "gripper_width": (),
    "T_cam_base": (4, 4),
    "joints": (None,),  # one per arm joint of the rendered robot (7 for the Rizon 4)
    "roi_box": (4,),
}
JPEG_QUALITY = 95


def shape_matches(shape: tuple[int, ...], expected: tuple[int | None, ...]) -> bool:
    """``shape`` is ``expected``, where ``None`` stands for any length."""
    if len(shape) != len(expected):
        return False
    return all(e is None or s == e for s, e in zip(shape, expected, strict=True))


def frame_name(index: int, suffix: str) -> str:
    return f"{index:06d}{suffix}"


@dataclass
class HppSequenceMeta:
    task: str
    source: str
    fps: float
    hand_side: str = "right"


@dataclass
class HppSequenceWriter:
    """Writes one sequence into ``directory`` (which must not exist); call :meth:`close` to finish it."""

    directory: Path
    meta: HppSequenceMeta
    _annotations: dict[str, list[np.ndarray]] = field(
        default_factory=lambda: {k: [] for k in ANNOTATION_SHAPES}
    )
    _size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        for sub in (HUMAN_DIR, PSEUDO_ROBOT_DIR, ROBOT_MASK_DIR):
            (self.directory / sub).mkdir(parents=True)

    @property
    def num_frames(self) -> int:
        return len(self._annotations["frame_index"])

    def add_frame(
        self,
        human_rgb: np.ndarray,
        pseudo_robot_rgb: np.ndarray,
        robot_mask: np.ndarray,
        **annotations: np.ndarray,
    ) -> None:
        """Append a frame; ``annotations`` are the per-frame arrays of :data:`ANNOTATION_SHAPES`."""
        if set(annotations) != set(ANNOTATION_SHAPES):
            raise ValueError(
                f"annotations must be exactly {sorted(ANNOTATION_SHAPES)}, got {sorted(annotations)}"
            )
        size = human_rgb.shape[:2]
        if pseudo_robot_rgb.shape[:2] != size or robot_mask.shape[:2] != size:
            raise ValueError("human, pseudo-robot and mask images must have the same size")
        if self._size is not None and size != self._size:
            raise ValueError(f"frame size {size} differs from the sequence's {self._size}")
        self._size = size
        index = self.num_frames
        cv2.imwrite(
            str(self.directory / HUMAN_DIR / frame_name(index, ".jpg")),
            cv2.cvtColor(human_rgb, cv2.COLOR_RGB2BGR),
            [
                cv2.IMWRITE_JPEG_QUALITY,
                JPEG_QUALITY,
                cv2.IMWRITE_JPEG_SAMPLING_FACTOR,
                cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444,
            ],
        )
        cv2.imwrite(
            str(self.directory / PSEUDO_ROBOT_DIR / frame_name(index, ".png")),
            cv2.cvtColor(pseudo_robot_rgb, cv2.COLOR_RGB2BGR),
        )
        cv2.imwrite(
            str(self.directory / ROBOT_MASK_DIR / frame_name(index, ".png")),
            robot_mask.astype(np.uint8) * 255,
        )
        for key, shape in ANNOTATION_SHAPES.items():
            value = np.asarray(annotations[key])
            if not shape_matches(value.shape, shape):
                raise ValueError(f"annotation {key} must have shape {shape}, got {value.shape}")
            self._annotations[key].append(value)

    def close(self) -> int:
        """Write the annotations and metadata; returns the number of frames."""
        arrays = {
            key: np.stack(values) if values else np.zeros((0, *(n or 0 for n in ANNOTATION_SHAPES[key])))
            for key, values in self._annotations.items()
        }
        arrays["frame_index"] = arrays["frame_index"].astype(np.int64)
        np.savez(self.directory / ANNOTATIONS_FILE, **arrays)
        height, width = self._size or (0, 0)
        meta = {**self.meta.__dict__, "height": height, "width": width, "num_frames": self.num_frames}
        (self.directory / SEQUENCE_FILE).write_text(json.dumps(meta, indent=2))
        return self.num_frames


def write_hpp_manifest(root: Path, sequence_ids: list[str], num_frames: int) -> None:
    """Write ``hpp.json`` (atomically): the dataset at ``root`` is complete."""
    manifest = {
        "format": HPP_FORMAT,
        "version": HPP_VERSION,
        "sequences": sequence_ids,
        "num_frames": num_frames,
    }
    write_json_atomic(root / MANIFEST_FILE, manifest)


def link_sequence(source_dir: Path, root: Path, sequence_id: str) -> None:
    """Hard-link a finished sequence directory into ``root/sequences/<sequence_id>``."""
    target = root / SEQUENCES_DIR / sequence_id
    target.parent.mkdir(parents=True, exist_ok=True)
    link_tree(source_dir, target)
