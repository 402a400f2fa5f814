"""A user's own RealSense human recordings -> human demos. Layout of ``--src`` (one folder per episode):

```
<episode>/
    meta.json            optional: {"task": str, "fps": 30, "hand_side": "right",
                         "depth_units_per_metre": 1000}
    intrinsics.json      colour intrinsics, pyrealsense2 names: {"width", "height", "fx", "fy", "ppx", "ppy"}
    calibration.json     optional: the robot calibration file of lidea-calibrate-camera
                         ({"cameras": {"front": {"T_base_cam": [16]}}}); without it, base = camera
    color/<stem>.png|jpg RGB frames (<stem> sorts in time order, e.g. 000123)
    depth/<stem>.png     uint16 depth aligned to colour, depth_units_per_metre per metre (RealSense: 1000)
    poem/<stem>.npz      hand estimator output, POEM's names: pred_joints_3d (21, 3) or (1, 21, 3), camera
                         frame, metres, OpenPose order
    masks: Grounded-SAM2 output, either video tracking  mask_data/mask_<stem>.npy + json_data/mask_<stem>.json
           or the image demo JSON                       masks/<stem>.json (COCO RLE annotations)
```
A frame without a ``poem/<stem>.npz`` has no hand and is skipped.

Frames are the union of the stems of ``color/``, ``depth/`` and ``poem/``; integer stems are frame numbers
(a number missing from all three folders is a dropped frame), other stems only give the order. Every
``native_fps / fps``-th frame is kept, counted in frame numbers, so a missing file never shifts which source
frame lands at which timestamp: the frame is skipped and named (colour PNG missing, depth PNG missing while
the episode has depth, no POEM output), and the episode is split there into continuous episodes. An episode
folder (one with ``intrinsics.json``, ``color/``, ``depth/`` or ``poem/``) without ``intrinsics.json`` is
skipped and named; an episode without any depth PNG is written with depth 0 (no measurement) and listed as
repaired.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import BaseFrame, ConvertConfig, HumanDemoConfig
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.masks import read_hand_mask
from lerobot_lidea.convert.readers import load_json, load_npz, read_depth_png, read_rgb, to_numpy
from lerobot_lidea.convert.record import FrameRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, Source
from lerobot_lidea.convert.sources.common import require_key, transform_points
from lerobot_lidea.dataset.contract import DEFAULT_CAMERA

REALSENSE_DEPTH_UNITS_PER_METRE = 1000.0
DEFAULT_FPS = 30.0
DEFAULT_TASK = "free hand motion"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
EPISODE_ENTRIES = ("intrinsics.json", "color", "depth", "poem")
# Integer stems are frame numbers unless they cover less than this share of their range (e.g. timestamps).
MIN_FRAME_NUMBER_DENSITY = 0.5


def _stems(folder: Path, suffixes: tuple[str, ...]) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in folder.iterdir() if p.suffix.lower() in suffixes and p.is_file()}


def frame_sequence(stems: set[str]) -> list[tuple[str, str | None]]:
    """Every source frame in time order as (name, stem), the stem None for a frame number missing from every
    folder (integer stems are frame numbers; other stems, or sparse numbers such as timestamps, only give the
    order)."""
    if stems and all(stem.isdigit() for stem in stems):
        by_number: dict[int, str] = {}
        for stem in sorted(stems):
            by_number.setdefault(int(stem), stem)
        first, last = min(by_number), max(by_number)
        if len(by_number) >= MIN_FRAME_NUMBER_DENSITY * (last - first + 1):
            width = len(by_number[first])
            return [
                (by_number.get(number, f"{number:0{width}d}"), by_number.get(number))
                for number in range(first, last + 1)
            ]
        return [(by_number[number], by_number[number]) for number in sorted(by_number)]
    return [(stem, stem) for stem in sorted(stems)]


@ConvertConfig.register_subclass("human-rgbd")
@dataclass
class HumanRGBDConfig(HumanDemoConfig):
    # Robot calibration file (lidea-calibrate-camera) used for every episode without its own calibration.json.
    calibration: Path | None = None
    # Camera entry of the calibration file.
    calibration_camera: str = DEFAULT_CAMERA
    # Grounded-SAM2 class names forming the hand mask (prompts such as "hand. arm.").
    mask_classes: list[str] = field(default_factory=lambda: ["hand", "arm"])
    depth_units_per_metre: float = REALSENSE_DEPTH_UNITS_PER_METRE
    # "world" = the robot base of the calibration (the camera itself when there is none).
    base_frame: BaseFrame = BaseFrame.WORLD

    def make_source(self) -> HumanRGBDSource:
        return HumanRGBDSource(self)


class HumanRGBDSource(Source):
    config: HumanRGBDConfig

    @property
    def native_fps(self) -> float:
        """Default recording rate; an episode's meta.json ``fps`` overrides it."""
        return DEFAULT_FPS

    def list_episodes(self) -> list[EpisodeSpec]:
        src = Path(self.config.src)
        if not src.is_dir():
            raise BadInputError(src, "src", "not a directory")
        episodes = sorted(
            p
            for p in src.iterdir()
            if p.is_dir() and not p.name.startswith(".") and any((p / e).exists() for e in EPISODE_ENTRIES)
        )
        if not episodes:
            raise BadInputError(src, "episodes", "no <episode>/ folder with intrinsics.json, color/ or poem/")
        return [EpisodeSpec(p.name, str(p)) for p in episodes]

    @staticmethod
    def _meta(episode: Path) -> dict:
        meta_path = episode / "meta.json"
        return load_json(meta_path, "meta") if meta_path.is_file() else {}

    def _T_base_cam(self, episode: Path) -> tuple[np.ndarray, str]:
        calibration_path = episode / "calibration.json"
        if not calibration_path.is_file():
            if self.config.calibration is None:
                return np.eye(4), "<identity: no calibration>"
            calibration_path = Path(self.config.calibration)
        cameras = require_key(load_json(calibration_path, "calibration"), "cameras", calibration_path)
        entry = require_key(cameras, self.config.calibration_camera, calibration_path, "cameras")
        T_base_cam = to_numpy(
            require_key(entry, "T_base_cam", calibration_path), calibration_path, "T_base_cam", (4, 4)
        )
        return T_base_cam, str(calibration_path)

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        episode = Path(spec.path)
        meta = self._meta(episode)
        intrinsics_path = episode / "intrinsics.json"
        intrinsics = load_json(intrinsics_path, "intrinsics")
        try:
            K = np.array(
                [
                    [intrinsics["fx"], 0, intrinsics["ppx"]],
                    [0, intrinsics["fy"], intrinsics["ppy"]],
                    [0, 0, 1],
                ],
                dtype=np.float64,
            )
            size = (int(intrinsics["height"]), int(intrinsics["width"]))
        except (KeyError, TypeError, ValueError) as error:
            raise BadInputError(
                intrinsics_path, "fx/fy/ppx/ppy/width/height", f"missing or invalid ({error})"
            ) from None
        if self.config.base_frame == BaseFrame.CAMERA:
            T_base_cam, T_path = np.eye(4), "<identity: --base_frame=camera>"
        else:
            T_base_cam, T_path = self._T_base_cam(episode)
        units = float(meta.get("depth_units_per_metre", self.config.depth_units_per_metre))
        side = str(meta.get("hand_side", self.config.hand_side))
        color_paths = _stems(episode / "color", IMAGE_SUFFIXES)
        if not color_paths:
            raise BadInputError(episode / "color", "color", "no RGB frames", Scope.EPISODE)
        depth_stems = set(_stems(episode / "depth", (".png",)))
        poem_stems = set(_stems(episode / "poem", (".npz",)))
        sequence = frame_sequence(set(color_paths) | depth_stems | poem_stems)
        try:
            stride = self.stride_for(float(meta.get("fps", self.native_fps)))
        except (TypeError, ValueError) as error:  # this episode's own rate: skip it, not the whole run
            raise BadInputError(episode / "meta.json", "fps", str(error), Scope.EPISODE) from None
        repaired = []
        if not depth_stems:
            repaired.append(
                BadInputError(
                    episode / "depth",
                    "depth",
                    "no depth/<stem>.png in this episode: depth written as 0 (no measurement)",
                    Scope.EPISODE,
                )
            )
        frames = self._frames(
            episode,
            sequence[::stride],
            color_paths,
            depth_stems,
            K,
            size,
            T_base_cam,
            units,
            side,
            str(intrinsics_path),
            T_path,
        )
        return OpenEpisode(str(meta.get("task", DEFAULT_TASK)), frames, repaired)

    def _mask(self, episode: Path, stem: str, size: tuple[int, int]) -> tuple[np.ndarray | None, str]:
        for path in (episode / "mask_data" / f"mask_{stem}.npy", episode / "masks" / f"{stem}.json"):
            if path.is_file():
                return read_hand_mask(path, self.config.mask_classes, *size), str(path)
        return None, ""

    def _frames(
        self,
        episode: Path,
        frames: list[tuple[str, str | None]],
        color_paths: dict[str, Path],
        depth_stems: set[str],
        K: np.ndarray,
        size: tuple[int, int],
        T_base_cam: np.ndarray,
        depth_units_per_metre: float,
        side: str,
        K_path: str,
        T_path: str,
    ) -> Iterator[FrameRecord | BadInputError]:
        for frame_number, (name, stem) in enumerate(frames):
            if stem is None:
                yield BadInputError(
                    episode,
                    "frames",
                    "frame number missing from color/, depth/ and poem/ (dropped)",
                    frame=name,
                )
                continue
            depth_path = episode / "depth" / f"{stem}.png"
            hand_path = episode / "poem" / f"{stem}.npz"
            try:
                if stem not in color_paths:
                    raise BadInputError(episode / "color" / f"{stem}.png", "rgb", "file is missing")
                if depth_stems and stem not in depth_stems:
                    raise BadInputError(
                        depth_path, "depth", "file is missing (the episode's other frames have depth)"
                    )
                hand = load_npz(hand_path, "hand keypoints")
                joints = to_numpy(
                    require_key(hand, "pred_joints_3d", hand_path, scope=Scope.FRAME),
                    hand_path,
                    "pred_joints_3d",
                    (21, 3),
                )
                mask, mask_path = self._mask(episode, stem, size)
                yield FrameRecord(
                    rgb=read_rgb(color_paths[stem]),
                    K=K,
                    T_base_cam=T_base_cam,
                    frame_id=stem,
                    sources={
                        "rgb": str(color_paths[stem]),
                        "depth_m": str(depth_path),
                        "hand_mask": mask_path,
                        "keypoints_base": str(hand_path),
                        "K": K_path,
                        "T_base_cam": T_path,
                    },
                    depth_m=read_depth_png(depth_path, depth_units_per_metre) if depth_stems else None,
                    hand_mask=mask,
                    keypoints_base=transform_points(T_base_cam, joints),
                    hand_side=side,
                    calibrated_size=size,
                    frame_number=frame_number,
                )
            except BadInputError as error:
                error.frame = stem
                yield error
