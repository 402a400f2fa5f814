"""TACO (Liu et al., CVPR'24) -> human demos. Layout (from the dataset's documentation and toolkit):

```
Allocentric_RGB_Videos/<triplet>/<seq>/<serial>.mp4
Allocentric_Camera_Parameters/<triplet>/<seq>/calibration.json
    {<serial>: {K: [9], R: [9], T: [3], imgSize: [w, h]}}, world -> camera: p_cam = R p_world + T
Egocentric_RGB_Videos/<triplet>/<seq>/color.mp4
Egocentric_Depth_Videos/<triplet>/<seq>/egocentric_depth.avi     16-bit grey (--depth_units_per_metre)
Egocentric_Camera_Parameters/<triplet>/<seq>/egocentric_intrinsic.txt       3x3
                                            /egocentric_frame_extrinsic.npy [N, 4, 4] world -> camera
Hand_Poses/<triplet>/<seq>/{left,right}_hand.pkl         {frame key: {hand_pose (48,), hand_trans (3,)}}
Hand_Poses/<triplet>/<seq>/{left,right}_hand_shape.pkl   {hand_shape: (1, 10) or (10,)}
```
Hands are MANO parameters only (axis-angle, no PCA, flat hand mean, wrist-centred, ``+ hand_trans`` = world
metres), so a MANO layer is required (``--mano.model_dir``). Frames: the sorted keys of ``<side>_hand.pkl``.
One episode per (sequence, camera); the chosen ``--hand_side`` drives the gripper, both hands form the mask.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import ConvertConfig, HumanDemoConfig, MaskFallback
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.mano import ManoConfig, ManoFn, make_mano_fn
from lerobot_lidea.convert.masks import hand_mask_from_keypoints
from lerobot_lidea.convert.readers import iter_video_frames, load_json, load_npy, load_pickle, to_numpy
from lerobot_lidea.convert.record import FrameRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, Source
from lerobot_lidea.convert.sources.common import (
    TACO_DEPTH_UNITS_PER_METRE,
    camera_in_base,
    require_key,
    select_cameras,
    transform_points,
)

TACO_FPS = 30.0
EGOCENTRIC = "egocentric"
HAND_SIDES = ("right", "left")


@ConvertConfig.register_subclass("taco")
@dataclass
class TacoConfig(HumanDemoConfig):
    mano: ManoConfig = field(default_factory=ManoConfig)
    # Units per metre of the egocentric depth video (current README: 4000, i.e. 0.25 mm; older: 1000).
    depth_units_per_metre: float = TACO_DEPTH_UNITS_PER_METRE
    # Read Marker_Removed_Allocentric_RGB_Videos/ instead of Allocentric_RGB_Videos/.
    marker_removed: bool = False

    def make_source(self) -> TacoSource:
        return TacoSource(self)


def task_from_triplet(triplet: str) -> str:
    """'(dust, roller, pan)' -> 'dust the pan with the roller'."""
    parts = [part.strip() for part in triplet.strip().strip("()").split(",")]
    if len(parts) != 3:
        return triplet
    action, tool, target = parts
    return f"{action} the {target} with the {tool}"


class TacoSource(Source):
    config: TacoConfig

    def __init__(self, config: TacoConfig, mano_fn: ManoFn | None = None):
        super().__init__(config)
        self.mano_fn = mano_fn or make_mano_fn(config.mano, "TACO")

    @property
    def native_fps(self) -> float:
        return TACO_FPS

    @property
    def _allocentric_videos(self) -> str:
        return (
            "Marker_Removed_Allocentric_RGB_Videos"
            if self.config.marker_removed
            else "Allocentric_RGB_Videos"
        )

    def list_episodes(self) -> list[EpisodeSpec]:
        src = Path(self.config.src)
        sequences = sorted(
            p.parent.relative_to(src / "Hand_Poses") for p in src.glob("Hand_Poses/*/*/right_hand.pkl")
        )
        if not sequences:
            raise BadInputError(src, "Hand_Poses", "no Hand_Poses/<triplet>/<seq>/right_hand.pkl found")
        cameras_per_sequence = {}
        for seq in sequences:
            cameras = sorted(p.stem for p in (src / self._allocentric_videos / seq).glob("*.mp4"))
            if (src / "Egocentric_RGB_Videos" / seq / "color.mp4").is_file():
                cameras.append(EGOCENTRIC)
            cameras_per_sequence[seq] = cameras
        available = sorted({camera for cameras in cameras_per_sequence.values() for camera in cameras})
        wanted = select_cameras(available, self.config.cameras, str(src))
        return [
            EpisodeSpec(
                f"{seq.as_posix()}/{camera}", str(src / "Hand_Poses" / seq), {"sequence": seq.as_posix()}
            )
            for seq in sequences
            for camera in wanted
            if camera in cameras_per_sequence[seq]
        ]

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        src = Path(self.config.src)
        seq = spec.paths["sequence"]
        camera = spec.key.rsplit("/", 1)[1]
        hands = {side: self._hand_joints_world(src / "Hand_Poses" / seq, side) for side in HAND_SIDES}
        num_frames = hands[self.config.hand_side][0]
        if camera == EGOCENTRIC:
            params = src / "Egocentric_Camera_Parameters" / seq
            K_path = params / "egocentric_intrinsic.txt"
            K = to_numpy(load_txt(K_path), K_path, "intrinsics", (3, 3))
            extrinsics_path = params / "egocentric_frame_extrinsic.npy"
            T_cam_world = load_npy(extrinsics_path, "extrinsics")
            if T_cam_world.shape != (num_frames, 4, 4):
                raise BadInputError(
                    extrinsics_path,
                    "extrinsics",
                    f"expected ({num_frames}, 4, 4), got {T_cam_world.shape}",
                    Scope.EPISODE,
                )
            rgb_path = src / "Egocentric_RGB_Videos" / seq / "color.mp4"
            depth_path = src / "Egocentric_Depth_Videos" / seq / "egocentric_depth.avi"
            image_size = None
        else:
            calibration_path = src / "Allocentric_Camera_Parameters" / seq / "calibration.json"
            calibration = require_key(load_json(calibration_path, "calibration"), camera, calibration_path)
            K = to_numpy(
                require_key(calibration, "K", calibration_path, f"{camera}.K"),
                calibration_path,
                f"{camera}.K",
                (3, 3),
            )
            T = np.eye(4)
            T[:3, :3] = to_numpy(
                require_key(calibration, "R", calibration_path, f"{camera}.R"),
                calibration_path,
                f"{camera}.R",
                (3, 3),
            )
            T[:3, 3] = to_numpy(
                require_key(calibration, "T", calibration_path, f"{camera}.T"),
                calibration_path,
                f"{camera}.T",
                (3,),
            )
            T_cam_world = np.broadcast_to(T, (num_frames, 4, 4))
            width, height = require_key(calibration, "imgSize", calibration_path, f"{camera}.imgSize")
            image_size = (int(height), int(width))
            rgb_path = src / self._allocentric_videos / seq / f"{camera}.mp4"
            depth_path = None
            K_path = extrinsics_path = calibration_path
        triplet = seq.split("/")[0]
        frames = self._frames(
            hands,
            src / "Hand_Poses" / seq,
            K,
            T_cam_world,
            rgb_path,
            depth_path,
            image_size,
            str(K_path),
            str(extrinsics_path),
        )
        return OpenEpisode(task_from_triplet(triplet), frames)

    def _hand_joints_world(self, hand_dir: Path, side: str) -> tuple[int, dict[int, tuple[str, np.ndarray]]]:
        """(number of frames, {kept frame index: (frame key, (21, 3) world joints in metres)}) of one hand."""
        poses_path = hand_dir / f"{side}_hand.pkl"
        shape_path = hand_dir / f"{side}_hand_shape.pkl"
        poses = load_pickle(poses_path, f"{side} hand poses")
        if not isinstance(poses, dict):
            raise BadInputError(
                poses_path, "hand poses", f"expected a dict of frames, got {type(poses).__name__}"
            )
        shape = require_key(load_pickle(shape_path, "hand_shape"), "hand_shape", shape_path)
        betas = to_numpy(shape, shape_path, "hand_shape", (10,))
        keys = sorted(poses)
        joints = {}
        for index in range(0, len(keys), self.frame_stride):
            key = keys[index]
            entry = poses[key]
            pose = to_numpy(
                require_key(entry, "hand_pose", poses_path, f"{key}.hand_pose"),
                poses_path,
                f"{key}.hand_pose",
                (48,),
            )
            trans = to_numpy(
                require_key(entry, "hand_trans", poses_path, f"{key}.hand_trans"),
                poses_path,
                f"{key}.hand_trans",
                (3,),
            )
            joints[index] = (str(key), self.mano_fn(pose.reshape(16, 3), betas, side) + trans)
        return len(keys), joints

    def _frames(
        self,
        hands: dict[str, tuple[int, dict[int, tuple[str, np.ndarray]]]],
        hands_path: Path,
        K: np.ndarray,
        T_cam_world: np.ndarray,
        rgb_path: Path,
        depth_path: Path | None,
        image_size: tuple[int, int] | None,
        K_path: str,
        extrinsics_path: str,
    ) -> Iterator[FrameRecord | BadInputError]:
        num_frames, hand = hands[self.config.hand_side]
        other_hand = hands["left" if self.config.hand_side == "right" else "right"][1]
        hand_path = hands_path / f"{self.config.hand_side}_hand.pkl"
        rgb_frames = iter_video_frames(rgb_path, "rgb")
        depth_frames = iter_video_frames(depth_path, "depth", "gray16le") if depth_path is not None else None
        for index in range(num_frames):
            rgb = next(rgb_frames, None)
            depth_raw = next(depth_frames, None) if depth_frames is not None else None
            if rgb is None or (depth_frames is not None and depth_raw is None):
                raise BadInputError(
                    rgb_path if rgb is None else depth_path,
                    "frames",
                    f"the video ends before hand frame {index} of {num_frames}",
                    Scope.EPISODE,
                )
            if index not in hand:
                continue
            key, joints_world = hand[index]
            T_world_cam = np.linalg.inv(T_cam_world[index])
            T_base_cam = camera_in_base(self.config.base_frame, T_world_cam)
            T_base_world = T_base_cam @ T_cam_world[index]
            height, width = rgb.shape[:2]
            mask = None
            if self.config.hand_mask_fallback == MaskFallback.KEYPOINTS:
                mask = np.zeros((height, width), dtype=bool)
                for joints in (joints_world, other_hand.get(index, (None, None))[1]):
                    if joints is not None:
                        mask |= hand_mask_from_keypoints(
                            transform_points(T_cam_world[index], joints), K, height, width
                        )
            yield FrameRecord(
                rgb=rgb,
                K=K,
                T_base_cam=T_base_cam,
                frame_id=key,
                frame_number=index // self.frame_stride,
                sources={
                    "rgb": str(rgb_path),
                    "depth_m": str(depth_path),
                    "keypoints_base": str(hand_path),
                    "K": K_path,
                    "T_base_cam": extrinsics_path,
                },
                depth_m=None
                if depth_raw is None
                else depth_raw.astype(np.float32) / np.float32(self.config.depth_units_per_metre),
                hand_mask=mask,
                keypoints_base=transform_points(T_base_world, joints_world),
                hand_side=self.config.hand_side,
                calibrated_size=image_size,
            )


def load_txt(path: Path) -> np.ndarray:
    try:
        return np.loadtxt(path)
    except (OSError, ValueError) as error:
        raise BadInputError(path, "intrinsics", f"unreadable text matrix ({error})", Scope.EPISODE) from None
