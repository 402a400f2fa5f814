"""``lidea_filter_and_fill``: RGB-D observation -> padded hybrid point cloud, as a LeRobot processor step.

Place it after ``to_batch_processor`` and before ``device_processor`` / ``normalizer_processor`` in the
policy preprocessor: it needs the raw (unnormalised) ``observation.state`` and computes on the CPU. The same
step runs in training (batches from LeRobotDataset) and deployment (one observation, batched or not).

With ``hybrid_cloud_cache`` set (:mod:`lerobot_lidea.processors.cloud_cache`), a batch that carries the
dataset's global frame ``index`` (training) reads each frame's background cloud (everything before the gripper
fill) from that cache; the virtual gripper is still filled from the batch's ``observation.state`` and the
cloud packed as in the live path, so the output is identical. Observations without ``index`` (deployment,
``lerobot-eval``) always run :func:`~lerobot_lidea.geometry.fill.filter_and_fill`.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.configs.types import FeatureType
from lerobot.configs.video import DEPTH_METER_UNIT, DEPTH_MILLIMETER_UNIT
from lerobot.processor import EnvTransition, ObservationProcessorStep, ProcessorStepRegistry, TransitionKey

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry.fill import FilterAndFillParams, HybridCloud, arm_joint_names, filter_and_fill
from lerobot_lidea.geometry.fill import fill_gripper as fill_gripper_points
from lerobot_lidea.geometry.gripper_template import GripperTemplate
from lerobot_lidea.geometry.rotations import tcp_vector_to_pose
from lerobot_lidea.geometry.validation import check_embodiment
from lerobot_lidea.processors.cloud_cache import CACHE_FORMAT, HybridCloudCache

if TYPE_CHECKING:
    from lerobot_lidea.geometry.robot_description import RobotDescription
    from lerobot_lidea.geometry.robot_filter import RobotFilter

BUILTIN_PREFIX = "builtin:"
DEPTH_SCALE_TO_M = {DEPTH_MILLIMETER_UNIT: 1e-3, DEPTH_METER_UNIT: 1.0}
POINT_CHANNELS = 6  # x, y, z, r, g, b
# A measured gripper width may leave the 2F-85 stroke [0, 0.085] m by this much (sensor noise) and is clipped
# to it; a width further outside is an error, not clipped.
WIDTH_TOLERANCE_M = 1e-3


def resolve_robot_description(spec: str) -> Path:
    """``"builtin:<name>"`` -> the packaged ``lerobot_lidea/assets/<name>.urdf``; anything else is a path."""
    if spec.startswith(BUILTIN_PREFIX):
        path = Path(str(resources.files("lerobot_lidea") / "assets" / f"{spec[len(BUILTIN_PREFIX) :]}.urdf"))
    else:
        path = Path(spec).expanduser()
    if not path.is_file():
        raise FileNotFoundError(f"robot_description {spec!r}: no such file {path}")
    return path


def load_robot_description(spec: str) -> RobotDescription:
    """The URDF (or MJCF, ``.xml``) of ``spec`` (see :func:`resolve_robot_description`); imports trimesh,
    MuJoCo and pytorch-kinematics on first use."""
    from lerobot_lidea.geometry.robot_description import RobotDescription

    path = resolve_robot_description(spec)
    if path.suffix.lower() == ".xml":
        return RobotDescription.from_mjcf(path)
    return RobotDescription.from_urdf(path)


def load_robot_filter(spec: str, margin: float) -> RobotFilter:
    from lerobot_lidea.geometry.robot_filter import RobotFilter

    return RobotFilter(load_robot_description(spec), margin=margin)


def robot_arm_joint_names(spec: str) -> list[str]:
    """The arm joints of robot description ``spec`` in its order (the gripper's joints left out): the order
    of ``observation.joints``."""
    return list(arm_joint_names(load_robot_description(spec).joint_names))


@dataclass
@ProcessorStepRegistry.register("lidea_filter_and_fill")
class FilterAndFillProcessorStep(ObservationProcessorStep):
    """Write the embodiment-agnostic hybrid cloud of each frame into the observation.

    Reads (B = batch; the batch dimension may be absent for a single observation):
        ``observation.images.<camera>`` (B, 3, H, W) float [0, 1]; ``observation.images.<camera>_depth``
        (B, 1, H, W) in ``depth_unit`` (LeRobot's default "mm"; 0 = hole); ``observation.camera.<camera>.K``
        (B, 9); ``observation.camera.<camera>.T_base_cam`` (B, 16); ``observation.state`` (B, 10) TCP vector;
        ``observation.embodiment`` (B, 1) (absent = robot, as in deployment); robot frames:
        ``observation.joints`` (B, J) the arm joints in the robot description's order (rad or m); human
        frames: ``observation.images.<camera>_hand_mask`` (B, 1, H, W) in [0, 1].

    Writes:
        ``observation.pointcloud`` (B, max_points, 6) float32 ``[x, y, z, r, g, b]``: robot base frame,
        metres, RGB in [0, 1]; valid points first (the background voxels, then the virtual gripper's points),
        zero padding after. ``observation.pointcloud_mask`` (B, max_points) bool, True for valid points.
        A frame with more than ``max_points`` points keeps every gripper point and a fixed-seed random subset
        of the background (deterministic: the same input gives the same output).

    Config: ``robot_description`` is ``"builtin:rizon4_2f85"`` or a URDF/MJCF path; ``robot_margin`` (m) is
    the robot filter's margin; workspace box and voxel size in metres; ``hand_dilation_px`` grows the hand
    mask; ``pixel_stride`` unprojects every n-th pixel (faster, ~same voxels when the pixel footprint times n
    stays below the voxel size); ``filter_robot`` / ``filter_human`` / ``fill_gripper`` switch stages off for
    ablations. ``hybrid_cloud_cache`` (a cache folder) and ``cache_dataset`` (the training dataset's
    fingerprint, which the cache must match; None = not checked) are set for training only.
    """

    camera: str = contract.DEFAULT_CAMERA
    depth_unit: str = DEPTH_MILLIMETER_UNIT
    robot_description: str = "builtin:rizon4_2f85"
    robot_margin: float = 0.01
    workspace_min: list[float] = field(default_factory=lambda: list(FilterAndFillParams.workspace_min))
    workspace_max: list[float] = field(default_factory=lambda: list(FilterAndFillParams.workspace_max))
    voxel_size: float = FilterAndFillParams.voxel_size
    hand_dilation_px: int = FilterAndFillParams.hand_dilation_px
    pixel_stride: int = FilterAndFillParams.pixel_stride
    gripper_point_spacing: float = 0.005
    gripper_color: list[float] = field(default_factory=lambda: list(FilterAndFillParams.gripper_color))
    max_points: int = 20000
    filter_robot: bool = True
    filter_human: bool = True
    fill_gripper: bool = True
    hybrid_cloud_cache: str | None = None
    cache_dataset: dict[str, Any] | None = None

    def __post_init__(self):
        if self.depth_unit not in DEPTH_SCALE_TO_M:
            raise ValueError(f"depth_unit must be one of {sorted(DEPTH_SCALE_TO_M)}, got {self.depth_unit!r}")
        self.workspace_min, self.workspace_max, self.gripper_color = (
            [float(v) for v in values]
            for values in (self.workspace_min, self.workspace_max, self.gripper_color)
        )
        if isinstance(self.max_points, bool) or not isinstance(self.max_points, int) or self.max_points < 1:
            raise ValueError(f"max_points must be an integer >= 1, got {self.max_points!r}")
        if not (isinstance(self.robot_margin, int | float) and np.isfinite(self.robot_margin)) or (
            self.robot_margin < 0
        ):
            raise ValueError(
                f"robot_margin must be a finite distance >= 0 (metres), got {self.robot_margin!r}"
            )
        self._params = FilterAndFillParams(
            workspace_min=tuple(self.workspace_min),
            workspace_max=tuple(self.workspace_max),
            voxel_size=self.voxel_size,
            hand_dilation_px=self.hand_dilation_px,
            pixel_stride=self.pixel_stride,
            gripper_color=tuple(self.gripper_color),
            filter_robot=self.filter_robot,
            filter_human=self.filter_human,
            fill=self.fill_gripper,
        )
        self._template = GripperTemplate(self.gripper_point_spacing)
        if self.fill_gripper and len(self._template) >= self.max_points:
            raise ValueError(
                f"max_points ({self.max_points}) must exceed the gripper template's "
                f"{len(self._template)} points"
            )
        self._robot_filter = (
            load_robot_filter(self.robot_description, self.robot_margin) if self.filter_robot else None
        )
        self._cache: HybridCloudCache | None = None

    @property
    def cache(self) -> HybridCloudCache | None:
        """The hybrid-cloud cache, opened on first use (deployment has no frame index and never opens it)."""
        if self.hybrid_cloud_cache and self._cache is None:
            self._cache = HybridCloudCache(
                self.hybrid_cloud_cache, self.cache_signature(), self.cache_dataset
            )
        return self._cache

    def cache_signature(self) -> dict[str, Any]:
        """What determines a frame's background cloud (every stage before the gripper fill): a cache is only
        valid for the same signature. The gripper spacing/colour, ``fill_gripper`` and ``max_points`` act
        after the cache and are free to differ."""
        description = None
        if self.filter_robot:
            description = hashlib.sha256(resolve_robot_description(self.robot_description).read_bytes())
        return {
            "format": CACHE_FORMAT,
            "camera": self.camera,
            "depth_unit": self.depth_unit,
            "robot_description_sha256": description.hexdigest() if description else None,
            "robot_margin": float(self.robot_margin) if self.filter_robot else None,
            "workspace_min": self.workspace_min,
            "workspace_max": self.workspace_max,
            "voxel_size": float(self.voxel_size),
            "hand_dilation_px": self.hand_dilation_px if self.filter_human else None,
            "pixel_stride": self.pixel_stride,
            "filter_robot": self.filter_robot,
            "filter_human": self.filter_human,
        }

    def _required(self, observation: dict[str, Any], key: str, why: str) -> torch.Tensor:
        if key not in observation:
            raise KeyError(f"lidea_filter_and_fill needs {key!r} in the observation ({why})")
        return observation[key]

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        """As the base class, but forgets the transition afterwards, so a later bare :meth:`observation`
        call never reads (frame index, episode) from a stale one."""
        try:
            return super().__call__(transition)
        finally:
            self._current_transition = None

    def _origin(self, b: int) -> str:
        """``" (sample b, episode e, dataset index i)"``: where sample ``b`` came from, as far as the
        transition's complementary data says (training batches carry ``episode_index`` and ``index``)."""
        data = (self._current_transition or {}).get(TransitionKey.COMPLEMENTARY_DATA) or {}
        origin = [f"sample {b}"]
        for key, name in (("episode_index", "episode"), ("index", "dataset index")):
            value = data.get(key)
            if isinstance(value, torch.Tensor):
                value = value.detach().cpu().numpy()
            values = np.asarray(value).reshape(-1) if value is not None else np.empty(0)
            if values.dtype.kind in "iuf" and len(values) > b:
                origin.append(f"{name} {int(values[b])}")
        return f" ({', '.join(origin)})"

    def _tcp(self, observation: dict[str, torch.Tensor], b: int) -> tuple[np.ndarray, float]:
        """TCP pose (4, 4) and gripper width (m, clipped to the stroke) of sample ``b``."""
        state = observation[contract.STATE_KEY][b].detach().cpu().double().numpy()
        if state.shape != (contract.STATE_DIM,):
            raise ValueError(
                f"{contract.STATE_KEY}[{b}] must be the {contract.STATE_DIM}-value TCP vector "
                f"[x, y, z, r6, width], got shape {tuple(state.shape)}{self._origin(b)}"
            )
        if not np.isfinite(state).all():
            raise ValueError(
                f"{contract.STATE_KEY}[{b}] contains NaN or inf values: {state.tolist()}{self._origin(b)}"
            )
        T_base_tcp, width = tcp_vector_to_pose(state)
        width = float(width)
        stroke = contract.GRIPPER_STROKE_M
        if not (np.isfinite(width) and -WIDTH_TOLERANCE_M <= width <= stroke + WIDTH_TOLERANCE_M):
            raise ValueError(
                f"{contract.STATE_KEY}[{b}] gripper width (last value) must be in [0, {stroke}] m, the 2F-85 "
                f"stroke, got {width!r}{self._origin(b)}"
            )
        return T_base_tcp, float(np.clip(width, 0.0, stroke))

    def _frame_cloud(
        self, observation: dict[str, torch.Tensor], b: int, params: FilterAndFillParams
    ) -> HybridCloud:
        """Filter-and-fill sample ``b`` of a batched observation."""
        cam = self.camera
        depth = self._required(observation, contract.depth_key(cam), "depth image")[b]
        rgb = self._required(observation, contract.rgb_key(cam), "colour image")[b]
        K = self._required(observation, contract.intrinsics_key(cam), "camera intrinsics")[b]
        T_base_cam = self._required(observation, contract.extrinsics_key(cam), "camera extrinsics")[b]
        T_base_tcp, width = self._tcp(observation, b)
        embodiment = observation.get(contract.EMBODIMENT_KEY)
        embodiment = (
            Embodiment.ROBOT
            if embodiment is None
            else check_embodiment(embodiment.reshape(-1)[b], f"{contract.EMBODIMENT_KEY}[{b}]")
        )
        joints = hand_mask = None
        if embodiment is Embodiment.ROBOT and self.filter_robot:
            joints = (
                self._required(observation, contract.JOINTS_KEY, "robot frames: arm joints")[b].cpu().numpy()
            )
        if embodiment is Embodiment.HUMAN and self.filter_human:
            hand_mask = self._required(observation, contract.hand_mask_key(cam), "human frames: hand mask")[b]
            hand_mask = hand_mask.detach().cpu().numpy()
        depth_m = depth.detach().cpu().float().numpy().squeeze(0) * np.float32(
            DEPTH_SCALE_TO_M[self.depth_unit]
        )
        return filter_and_fill(
            depth_m,
            K.detach().cpu().numpy(),
            T_base_cam.detach().cpu().numpy(),
            T_base_tcp,
            width,
            embodiment,
            rgb=rgb.detach().cpu().float().permute(1, 2, 0).numpy(),
            joint_positions=joints,
            hand_mask=hand_mask,
            robot_filter=self._robot_filter,
            template=self._template,
            params=params,
        )

    def background_cloud(self, observation: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Points (N, 3) and colours (N, 3) float32 of one unbatched frame without the virtual gripper: what
        the hybrid-cloud cache stores."""
        batched = {k: v.unsqueeze(0) if isinstance(v, torch.Tensor) else v for k, v in observation.items()}
        self._required(batched, contract.STATE_KEY, "TCP pose and gripper width")
        cloud = self._frame_cloud(batched, 0, replace(self._params, fill=False))
        return cloud.points.astype(np.float32, copy=False), cloud.colors.astype(np.float32, copy=False)

    def _cached_cloud(self, observation: dict[str, torch.Tensor], b: int, row: int) -> HybridCloud:
        """Sample ``b``'s cached background (frame ``row``), filled with the gripper of its state."""
        points, colors = self.cache.background(row)
        num_background = len(points)
        if self.fill_gripper:
            T_base_tcp, width = self._tcp(observation, b)
            points, colors = fill_gripper_points(
                points, T_base_tcp, width, self._template, colors, self._params.gripper_color
            )
        return HybridCloud(points, colors, is_gripper=np.arange(len(points)) >= num_background)

    def _pack(self, cloud: HybridCloud) -> np.ndarray:
        """(max_points, 6) padded xyz+rgb; subsamples the background if the cloud is too large."""
        n = len(cloud.points)
        if n > self.max_points:
            background = np.flatnonzero(~cloud.is_gripper)
            num_kept = self.max_points - int(cloud.is_gripper.sum())
            kept = np.random.default_rng(0).choice(background, num_kept, replace=False)
            rows = np.concatenate([np.sort(kept), np.flatnonzero(cloud.is_gripper)])
            points, colors, n = cloud.points[rows], cloud.colors[rows], self.max_points
        else:
            points, colors = cloud.points, cloud.colors
        packed = np.zeros((self.max_points, POINT_CHANNELS), dtype=np.float32)
        packed[:n, :3], packed[:n, 3:] = points, colors
        return packed

    def _frame_index(self) -> Any:
        """The batch's dataset frame ``index`` (complementary data; None outside training or when the step
        is called on a bare observation)."""
        if self._current_transition is None:
            return None
        return (self._current_transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}).get("index")

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        state = self._required(observation, contract.STATE_KEY, "TCP pose and gripper width")
        unbatched = state.ndim == 1
        batched = {
            k: v.unsqueeze(0) if unbatched and isinstance(v, torch.Tensor) else v
            for k, v in observation.items()
        }
        samples = range(batched[contract.STATE_KEY].shape[0])
        index = self._frame_index() if self.hybrid_cloud_cache else None
        if index is not None and self.cache is not None:
            rows = torch.as_tensor(index).reshape(-1).tolist()
            clouds = [self._cached_cloud(batched, b, rows[b]) for b in samples]
        else:
            clouds = [self._frame_cloud(batched, b, self._params) for b in samples]
        pointcloud = torch.from_numpy(np.stack([self._pack(c) for c in clouds])).to(state.device)
        mask = torch.zeros(pointcloud.shape[:2], dtype=torch.bool, device=state.device)
        for b, cloud in enumerate(clouds):
            mask[b, : min(len(cloud.points), self.max_points)] = True
        observation[contract.POINTCLOUD_KEY] = pointcloud[0] if unbatched else pointcloud
        observation[contract.POINTCLOUD_MASK_KEY] = mask[0] if unbatched else mask
        return observation

    def get_config(self) -> dict[str, Any]:
        return asdict(self)

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation_features = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        observation_features[contract.POINTCLOUD_KEY] = PolicyFeature(
            type=FeatureType.ENV, shape=(self.max_points, POINT_CHANNELS)
        )
        observation_features[contract.POINTCLOUD_MASK_KEY] = PolicyFeature(
            type=FeatureType.ENV, shape=(self.max_points,)
        )
        return {**features, PipelineFeatureType.OBSERVATION: observation_features}
