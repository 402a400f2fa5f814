"""What a dataset reader provides: a deterministic list of episodes, and each episode's frames on demand."""

from __future__ import annotations

import abc
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

from lerobot_lidea.convert.errors import BadInputError
from lerobot_lidea.convert.record import FrameRecord, PairRecord
from lerobot_lidea.dataset import contract

if TYPE_CHECKING:
    from lerobot_lidea.convert.config import ConvertConfig


class OutputKind(StrEnum):
    HUMAN_DEMO = "human_demo"
    ROBOT_DEMO = "robot_demo"
    PAIRS_STAGE_1 = "pairs_stage_1"
    PAIRS_STAGE_2 = "pairs_stage_2"


@dataclass(frozen=True)
class EpisodeSpec:
    """One output episode: a stable unique ``key``, its main input ``path`` (named in messages) and what the
    reader needs to open it (picklable)."""

    key: str
    path: str
    paths: dict[str, str] = field(default_factory=dict)


@dataclass
class OpenEpisode:
    """An opened episode: its language task and its frames, in order.

    ``frames`` yields records, or a :class:`BadInputError` for a frame that cannot be read (the conversion
    skips it and goes on); it raises :class:`BadInputError` when the rest of the episode cannot be read.
    ``repaired`` names what the reader filled in for missing input (listed as repaired in the summary).
    """

    task: str
    frames: Iterator[FrameRecord | PairRecord | BadInputError]
    repaired: list[BadInputError] = field(default_factory=list)


class Source(abc.ABC):
    """A dataset reader. Constructed from its config in every worker process."""

    output_kind: OutputKind = OutputKind.HUMAN_DEMO

    def __init__(self, config: ConvertConfig):
        self.config = config

    @property
    @abc.abstractmethod
    def native_fps(self) -> float:
        """Frame rate of the recordings; frames are subsampled by ``native_fps / config.fps``."""

    @property
    def joint_names(self) -> list[str]:
        """The arm joints naming the demos' ``observation.joints``, in order: those of the config's ``--urdf``
        (the recorded arm, or the arm human demos are for), else the Rizon 4's."""
        urdf = getattr(self.config, "urdf", None)  # demo converters have one, pair converters do not
        if urdf is None:
            return contract.JOINT_NAMES
        from lerobot_lidea.geometry.robot_model import robot_model  # pytorch-kinematics, only when asked

        return robot_model(urdf).joint_names

    @property
    def frame_stride(self) -> int:
        return self.stride_for(self.native_fps)

    def stride_for(self, native_fps: float) -> int:
        """Every how many recorded frames one is kept to reach ``config.fps``."""
        stride = native_fps / self.config.fps
        if stride < 1 or abs(stride - round(stride)) > 1e-6:
            raise ValueError(
                f"--fps={self.config.fps} must divide the recording rate {native_fps:g} fps of "
                f"{type(self).__name__} (the converter keeps every (native / fps)-th frame)"
            )
        return round(stride)

    @abc.abstractmethod
    def list_episodes(self) -> list[EpisodeSpec]:
        """Every episode of the input, in a deterministic order (raises ``BadInputError`` if none can be)."""

    @abc.abstractmethod
    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        """Open one episode (raises :class:`BadInputError` with episode scope if it cannot be read)."""
