"""Canonical per-frame records every dataset reader produces, before they are written as contract frames.

Units are SI: depth in metres (0 = no measurement), keypoints in metres, poses as 4x4 ``T_a_b`` (b -> a). Each
record remembers which file every field came from (``sources``) so a bad value is reported by file and field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import cv2
import numpy as np

from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.dataset.contract import NUM_HAND_KEYPOINTS, NUM_JOINTS, STATE_DIM, HandKeypoint
from lerobot_lidea.geometry.camera import project_points, rescale_intrinsics
from lerobot_lidea.geometry.validation import check_intrinsics, check_rigid_transform

HAND_SIDES = ("right", "left")
# Median ratio of measured depth to keypoint depth outside this range means the depth scale is wrong (a hand
# keypoint lies ~1 cm inside the skin, occluders make the ratio smaller; a unit mix-up is a factor >= 4).
DEPTH_SCALE_RATIO_RANGE = (0.5, 2.0)
MIN_DEPTH_SAMPLES = 5
# Wrist -> middle-finger MCP distance of real hands (~0.09 m): outside this range keypoints are not metres.
PALM_LENGTH_RANGE_M = (0.03, 0.25)
WRIST, MIDDLE_MCP = HandKeypoint.WRIST, HandKeypoint.MIDDLE_MCP


@dataclass
class FrameRecord:
    """One camera frame of a human or robot demo."""

    rgb: np.ndarray  # (H, W, 3) uint8
    K: np.ndarray  # (3, 3) intrinsics of rgb (and of the depth aligned to it)
    T_base_cam: np.ndarray  # (4, 4) camera -> base
    frame_id: str
    sources: dict[str, str] = field(default_factory=dict)  # field name -> file it was read from
    depth_m: np.ndarray | None = None  # (H, W) float32 metres, 0 = no measurement
    hand_mask: np.ndarray | None = None  # (H, W) bool
    keypoints_base: np.ndarray | None = None  # (21, 3) OpenPose order, base frame, metres (human frames)
    hand_side: str = "right"
    joints: np.ndarray | None = None  # (num_joints,) rad, the arm's joints (robot frames)
    state: np.ndarray | None = None  # (10,) TCP vector [x, y, z, r6, width] (robot frames)
    action: np.ndarray | None = None  # (10,) commanded TCP vector (robot frames)
    calibrated_size: tuple[int, int] | None = None  # (H, W) the intrinsics were calibrated for, if known
    # Position of the frame in the source's (subsampled) frame sequence, where the source knows it: records
    # whose numbers are not consecutive have skipped frames between them, and the conversion splits the
    # episode there, so that every written episode is continuous (timestamps = the source's frame numbers).
    frame_number: int | None = None

    @property
    def is_robot(self) -> bool:
        return self.state is not None

    @property
    def image_size(self) -> tuple[int, int]:
        return self.rgb.shape[0], self.rgb.shape[1]

    def source_of(self, name: str) -> str:
        return self.sources.get(name, self.sources.get("rgb", "<unknown file>"))

    def keypoints_cam(self) -> np.ndarray:
        """(21, 3) hand keypoints in the camera frame."""
        T_cam_base = np.linalg.inv(self.T_base_cam)
        return self.keypoints_base @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]

    def check(self, num_joints: int = NUM_JOINTS) -> None:
        """Raise :class:`BadInputError` naming the file and field of the first invalid value (``num_joints``:
        the arm's, default the Rizon 4's)."""
        _check_image(self.rgb, (3,), np.uint8, self.source_of("rgb"), "rgb", self.calibrated_size)
        height, width = self.image_size
        _check_camera(self.K, self.T_base_cam, self.source_of("K"), self.source_of("T_base_cam"))
        if self.depth_m is not None:
            _check_image(self.depth_m, (), np.floating, self.source_of("depth_m"), "depth", (height, width))
            finite = np.isfinite(self.depth_m)
            if not finite.all() or (self.depth_m < 0).any():
                raise BadInputError(
                    self.source_of("depth_m"), "depth", "depth must be finite and >= 0 metres"
                )
        if self.hand_mask is not None:
            _check_image(
                self.hand_mask, (), np.bool_, self.source_of("hand_mask"), "hand_mask", (height, width)
            )
        if self.is_robot:
            _check_vector(self.state, STATE_DIM, self.source_of("state"), "state")
            _check_vector(self.action, STATE_DIM, self.source_of("action"), "action")
            _check_vector(self.joints, num_joints, self.source_of("joints"), "joints")
            return
        if self.hand_side not in HAND_SIDES:
            raise BadInputError(self.source_of("hand_side"), "hand_side", f"must be one of {HAND_SIDES}")
        if self.keypoints_base is None:
            raise BadInputError(self.source_of("keypoints_base"), "hand keypoints", "no hand annotation")
        _check_vector(
            self.keypoints_base, (NUM_HAND_KEYPOINTS, 3), self.source_of("keypoints_base"), "keypoints"
        )
        palm_length = float(np.linalg.norm(self.keypoints_base[MIDDLE_MCP] - self.keypoints_base[WRIST]))
        if not PALM_LENGTH_RANGE_M[0] <= palm_length <= PALM_LENGTH_RANGE_M[1]:
            raise BadInputError(
                self.source_of("keypoints_base"),
                "keypoints",
                f"wrist -> middle-MCP distance is {palm_length:.4g}, not a hand in metres "
                f"(expected {PALM_LENGTH_RANGE_M[0]}-{PALM_LENGTH_RANGE_M[1]} m)",
            )
        if self.depth_m is not None:
            self._check_depth_scale()

    def _check_depth_scale(self) -> None:
        keypoints_cam = self.keypoints_cam()
        in_front = keypoints_cam[:, 2] > 1e-3
        if not in_front.any():
            return
        uv = project_points(keypoints_cam[in_front], self.K)
        pixels = np.round(uv).astype(int)
        height, width = self.image_size
        inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < width) & (pixels[:, 1] >= 0) & (pixels[:, 1] < height)
        measured = self.depth_m[pixels[inside, 1], pixels[inside, 0]]
        expected = keypoints_cam[in_front][inside, 2]
        valid = measured > 0
        if valid.sum() < MIN_DEPTH_SAMPLES:
            return
        ratio = float(np.median(measured[valid] / expected[valid]))
        low, high = DEPTH_SCALE_RATIO_RANGE
        if not low <= ratio <= high:
            raise BadInputError(
                self.source_of("depth_m"),
                "depth scale",
                f"depth at the hand keypoints is {ratio:.3g} x their distance from the camera: the depth "
                "scale does not match this dataset; check the converter's --depth_units_per_metre",
                Scope.EPISODE,
            )

    def resized(self, height: int, width: int) -> FrameRecord:
        """This frame resampled to (height, width); K follows (OpenCV's pixel-centre-aligned resampling)."""
        if self.image_size == (height, width):
            return self
        scale_x, scale_y = width / self.rgb.shape[1], height / self.rgb.shape[0]
        shrink = scale_x < 1 and scale_y < 1
        return dataclasses.replace(
            self,
            rgb=cv2.resize(
                self.rgb, (width, height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
            ),
            K=rescale_intrinsics(self.K, self.image_size, (height, width)),
            depth_m=_resize_nearest(self.depth_m, height, width),
            hand_mask=_resize_nearest(self.hand_mask, height, width),
            calibrated_size=(height, width),
        )


@dataclass
class PairRecord:
    """Strictly paired images of a scene (stage 1: human + pseudo-robot, stage 2: pseudo-robot + robot)."""

    images: dict[str, np.ndarray]  # contract pair key -> (H, W, 3) uint8
    roi_box: np.ndarray  # (4,) [x_min, y_min, x_max, y_max] pixels
    frame_id: str
    sources: dict[str, str] = field(default_factory=dict)

    def check(self) -> None:
        sizes = set()
        for key, image in self.images.items():
            _check_image(image, (3,), np.uint8, self.sources.get(key, "<unknown file>"), key, None)
            sizes.add(image.shape[:2])
        if len(sizes) != 1:
            raise BadInputError(
                self.sources.get("roi_box", "<pair>"), "images", f"paired sizes differ: {sizes}"
            )
        _check_vector(self.roi_box, 4, self.sources.get("roi_box", "<pair>"), "roi_box")

    def resized(self, height: int, width: int) -> PairRecord:
        source_height, source_width = next(iter(self.images.values())).shape[:2]
        if (source_height, source_width) == (height, width):
            return self
        scale = np.array([width / source_width, height / source_height] * 2)
        return dataclasses.replace(
            self,
            images={
                k: cv2.resize(v, (width, height), interpolation=cv2.INTER_AREA)
                for k, v in self.images.items()
            },
            roi_box=(self.roi_box * scale).astype(np.float32),
        )


def _resize_nearest(image: np.ndarray | None, height: int, width: int) -> np.ndarray | None:
    if image is None:
        return None
    as_uint8 = image.dtype == np.bool_
    resized = cv2.resize(
        image.astype(np.uint8) if as_uint8 else image, (width, height), interpolation=cv2.INTER_NEAREST
    )
    return resized.astype(bool) if as_uint8 else resized


def _check_image(
    image: np.ndarray,
    channels: tuple[int, ...],
    dtype: type,
    path: str,
    name: str,
    expected_size: tuple[int, int] | None,
) -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 2 + len(channels) or image.shape[2:] != channels:
        shape = getattr(image, "shape", type(image).__name__)
        raise BadInputError(
            path, name, f"expected an (H, W{''.join(f', {c}' for c in channels)}) image, got {shape}"
        )
    if not np.issubdtype(image.dtype, dtype):
        raise BadInputError(path, name, f"expected dtype {np.dtype(dtype).name}, got {image.dtype}")
    if expected_size is not None and image.shape[:2] != tuple(expected_size):
        raise BadInputError(
            path,
            name,
            f"image size (H, W) = {image.shape[:2]} differs from the calibrated size {tuple(expected_size)}",
        )


def _check_vector(value: np.ndarray | None, shape: int | tuple[int, ...], path: str, name: str) -> None:
    shape = (shape,) if isinstance(shape, int) else shape
    if value is None:
        raise BadInputError(path, name, "missing")
    if np.shape(value) != shape:
        raise BadInputError(path, name, f"expected shape {shape}, got {np.shape(value)}")
    if not np.isfinite(value).all():
        raise BadInputError(path, name, "contains NaN or inf")


def _check_camera(K: np.ndarray, T_base_cam: np.ndarray, K_path: str, T_path: str) -> None:
    try:
        check_intrinsics(K, "K")
    except ValueError as error:
        raise BadInputError(K_path, "intrinsics", str(error)) from None
    try:
        check_rigid_transform(T_base_cam, "T_base_cam", atol=1e-3)
    except ValueError as error:
        raise BadInputError(T_path, "extrinsics", str(error)) from None
