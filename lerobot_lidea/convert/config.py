"""Options of ``lidea-convert``: one draccus config class per subcommand, sharing :class:`ConvertConfig`."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import draccus
from lerobot.utils.constants import HF_LEROBOT_HOME

from lerobot_lidea.dataset.contract import DEFAULT_FPS
from lerobot_lidea.utils.flags import check_minimums, check_positive

if TYPE_CHECKING:
    from lerobot_lidea.convert.sources.base import Source

# Smallest value of each integer option (checked when the options are parsed).
MIN_IMAGE_SIZE = 32
OPTION_MINIMUMS = {
    "fps": 1,
    "image_height": MIN_IMAGE_SIZE,
    "image_width": MIN_IMAGE_SIZE,
    "min_frames": 0,
    "max_episodes": 1,
    "num_workers": 1,
    "num_shards": 1,
    "shard_index": 0,
    "episodes_per_chunk": 1,
    "merge_group_size": 2,
    "image_writer_threads": 0,
}
OPTIONAL_OPTIONS = ("max_episodes", "shard_index")

# Options that change how a conversion runs but not what it writes: excluded from the output fingerprint, so a
# resumed run may use other values.
EXECUTION_OPTIONS = frozenset(
    {"num_workers", "shard_index", "num_shards", "strict", "keep_shards", "image_writer_threads"}
)


@dataclass
class ConvertConfig(draccus.ChoiceRegistry):
    """Options shared by every converter."""

    # Input dataset directory (its layout is described in docs/converters.md).
    src: Path | None = None
    # Output LeRobotDataset repo id and directory (default $HF_LEROBOT_HOME/<repo_id>). Must not exist unless
    # it is the finished output of this same command.
    repo_id: str = "local/lidea_converted"
    root: Path | None = None
    # Output frame rate; the recordings are subsampled to it (must divide the recording rate).
    fps: int = DEFAULT_FPS
    # Output image size; frames are resized to it and the intrinsics K follow.
    image_height: int = 480
    image_width: int = 640
    # Store images as videos (smaller, lossy) instead of PNG in parquet.
    use_videos: bool = False
    # Language instruction for every episode, replacing the dataset's own.
    task: str | None = None
    # Episodes left with fewer frames (after skipping bad frames) are skipped.
    min_frames: int = 2
    # Convert only the first N episodes of the input (for trials).
    max_episodes: int | None = None
    # Parallel worker processes on this machine.
    num_workers: int = 1
    # Convert only shard `shard_index` of `num_shards` (cluster jobs); a run without `shard_index` merges.
    shard_index: int | None = None
    num_shards: int = 1
    # Stop at the first bad input instead of skipping it.
    strict: bool = False
    # Keep the per-episode datasets under <root>.shards after merging.
    keep_shards: bool = False
    # Consecutive episodes written as one unit (one dataset, renamed into place when whole): the granularity
    # of resuming and sharding. Chunks merged per group (in parallel) before the final merge of the groups.
    episodes_per_chunk: int = 8
    merge_group_size: int = 64
    # Threads writing PNG frames in each worker.
    image_writer_threads: int = 4

    def make_source(self) -> Source:
        raise NotImplementedError(f"{type(self).__name__} does not define a source")

    @property
    def output_root(self) -> Path:
        return Path(self.root) if self.root is not None else HF_LEROBOT_HOME / self.repo_id

    def __post_init__(self) -> None:
        self.check_options()

    def check_options(self) -> None:
        """Numeric options, checked as soon as they are parsed (a ValueError naming the flag)."""
        check_minimums(self, OPTION_MINIMUMS, OPTIONAL_OPTIONS)
        if hasattr(self, "depth_units_per_metre"):  # the RGB-D converters
            check_positive(self.depth_units_per_metre, "--depth_units_per_metre")
        if self.shard_index is not None and not 0 <= self.shard_index < self.num_shards:
            raise ValueError(
                f"--shard_index must be in [0, --num_shards={self.num_shards}), got {self.shard_index}"
            )

    def validate(self) -> None:
        self.check_options()
        if self.src is None:
            raise ValueError("--src=<input directory> is required")

    def fingerprint(self) -> str:
        """Hash of every option that affects the output (a resumed run must match it)."""
        options = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in EXECUTION_OPTIONS
        }
        options["config"] = type(self).__qualname__
        encoded = json.dumps(options, sort_keys=True, default=str).encode()
        return hashlib.sha256(encoded).hexdigest()[:16]


class BaseFrame(StrEnum):
    """The frame of the human-demo poses (``observation.hand.keypoints``, the state, ``T_base_cam``)."""

    CAMERA = "camera"  # the recording camera: T_base_cam = identity
    WORLD = "world"  # the dataset's world / mocap frame (shared by all cameras of a sequence)


class MaskFallback(StrEnum):
    """Hand mask for frames the dataset gives none."""

    KEYPOINTS = "keypoints"  # skeleton of the projected keypoints drawn with finger-width strokes
    NONE = "none"  # all-zero mask


@dataclass
class HumanDemoConfig(ConvertConfig):
    """Options of the human hand-object dataset converters."""

    # Camera ids (serials / names) to convert, default all; one episode per (sequence, camera).
    cameras: list[str] | None = None
    # Hand turned into the virtual gripper (bimanual datasets give one episode per chosen hand).
    hand_side: str = "right"
    base_frame: BaseFrame = BaseFrame.CAMERA
    hand_mask_fallback: MaskFallback = MaskFallback.KEYPOINTS
    # URDF of the arm these demos will be mixed with (default: the repo's Rizon 4 + 2F-85): its joints name
    # the demos' observation.joints (zeros in a human frame), so that aggregate_datasets merges the two.
    urdf: Path | None = None

    def validate(self) -> None:
        super().validate()
        if self.hand_side not in ("right", "left"):
            raise ValueError(f"--hand_side must be 'right' or 'left', got {self.hand_side!r}")
