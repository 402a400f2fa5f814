"""LeRobot writing for every sharded job (the simulator's demos and pairs, every converter): one small dataset
per chunk of episodes, merged by ``aggregate_datasets``.

A chunk is written as a complete, finalized LeRobotDataset in a temporary directory which
:mod:`lerobot_lidea.dataset.sharded_writer` renames into place only once it is whole, so a killed job leaves
either finished chunks or ``*.tmp`` directories that the next run deletes. An episode that fails half-way is
dropped from its chunk's buffer.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_lidea.dataset.contract import ROBOT_TYPE
from lerobot_lidea.dataset.files import link_tree


@dataclass
class DatasetSettings:
    """What every chunk dataset of one conversion shares."""

    repo_id: str
    fps: int
    features: dict[str, dict]
    use_videos: bool = False
    image_writer_threads: int = 4
    parallel_encoding: bool = True
    robot_type: str = ROBOT_TYPE


class ChunkWriter:
    """Episodes written one after the other into one new LeRobotDataset at ``root`` (created at the first
    frame, so a chunk without frames leaves nothing)."""

    def __init__(self, root: Path, settings: DatasetSettings):
        self.root = root
        self.settings = settings
        self._dataset: LeRobotDataset | None = None

    def write_episode(self, frames: Iterable[dict[str, np.ndarray]], task: str, min_frames: int = 1) -> int:
        """The next episode, from ``frames``; returns its length, or 0 (nothing kept) under ``min_frames``."""
        num_frames = 0
        try:
            for frame in frames:
                self._create_once().add_frame({**frame, "task": task})
                num_frames += 1
        except BaseException:
            if self._dataset is not None:
                self._dataset.clear_episode_buffer()
            raise
        if num_frames == 0:
            return 0
        if num_frames < max(min_frames, 1):
            self._dataset.clear_episode_buffer()
            return 0
        self._dataset.save_episode(parallel_encoding=self.settings.parallel_encoding)
        return num_frames

    def _create_once(self) -> LeRobotDataset:
        if self._dataset is None:
            s = self.settings
            self._dataset = LeRobotDataset.create(
                s.repo_id,
                s.fps,
                s.features,
                root=self.root,
                robot_type=s.robot_type,
                use_videos=s.use_videos,
                image_writer_threads=s.image_writer_threads,
            )
        return self._dataset

    def close(self) -> None:
        if self._dataset is not None:
            self._dataset.finalize()

    def __enter__(self) -> ChunkWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def merge_datasets(repo_id: str, roots: Sequence[Path], output_root: Path, pack_files: bool = True) -> None:
    """Concatenate datasets, in order, into a new dataset at ``output_root`` with LeRobot's
    ``aggregate_datasets`` (a single dataset is hard-linked as it is). ``pack_files=False`` keeps every
    source's data and video files as files of their own (no rewriting of growing shared files)."""
    if not roots:
        raise ValueError("no dataset to merge")
    if len(roots) == 1:
        link_tree(roots[0], output_root, ignore=("lidea_*.json",))
        return
    aggregate_datasets(
        repo_ids=[repo_id] * len(roots),
        aggr_repo_id=repo_id,
        roots=list(roots),
        aggr_root=output_root,
        concatenate_videos=pack_files,
        concatenate_data=pack_files,
    )
