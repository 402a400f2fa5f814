"""Writing simulated LeRobotDatasets on the package's resumable sharded writer.

A job of N episodes is cut into chunks of ``episodes_per_shard`` consecutive episode indices
(:mod:`lerobot_lidea.dataset.sharded_writer`); episode i always uses the seed ``seed + i``, so the result does
not depend on the shard size or the number of worker processes. An interrupted job re-run with the same
arguments skips exactly the finished shards; the merged dataset appears at ``root`` only when complete. A work
folder with no finished shard holds nothing worth keeping, so a run with other arguments may take it over (a
run that failed on a bad argument does not block the corrected command); one with finished shards of another
job is refused.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.chunk_writer import DatasetSettings, merge_datasets
from lerobot_lidea.dataset.frames import demo_frame
from lerobot_lidea.dataset.sharded_writer import ShardedJob, write_sharded
from lerobot_lidea.sim.env import DEPTH_KEY, EXTRINSICS_KEY, K_KEY, MASK_KEY, RGB_KEY

WORK_DIR_OWNER = "lidea-sim"


@dataclass
class EpisodeResult:
    """What one simulated episode achieved (``stages``: progressive stage flags) and how long it was."""

    episode_index: int
    seed: int
    stages: list[bool]
    num_frames: int
    kept: bool

    @property
    def success(self) -> bool:
        return bool(self.stages[-1])

    @property
    def frames_written(self) -> int:
        return self.num_frames if self.kept else 0

    def to_dict(self) -> dict:
        return asdict(self)


def observation_to_frame(observation: dict, action: np.ndarray) -> dict:
    """An env observation (``pixels_agent_pos``) + the recorded action -> a demo frame (without ``task``)."""
    return demo_frame(
        rgb=observation["pixels"][RGB_KEY],
        depth_mm=observation[DEPTH_KEY][0],
        K=observation[K_KEY],
        T_base_cam=observation[EXTRINSICS_KEY],
        state=observation["agent_pos"],
        action=action,
        embodiment=observation["embodiment"],
        hand_mask=observation["pixels"][MASK_KEY],
        joints=observation["joints"],
        hand_keypoints_base=observation["hand.keypoints"],
    )


def dataset_settings(repo_id: str, features: dict, use_videos: bool) -> DatasetSettings:
    """How every shard dataset of a simulated job is created."""
    return DatasetSettings(
        repo_id, contract.DEFAULT_FPS, features, use_videos=use_videos, image_writer_threads=0
    )


# Writes the episodes (indices) of one shard into a new dataset at a root; must be picklable (module level).
EpisodeWriter = Callable[[object, Sequence[int], Path], list[EpisodeResult]]


class SimJob(ShardedJob):
    """``num_episodes`` episodes of a command's ``config`` (a dataclass with ``repo_id``: its fingerprint)."""

    progress_unit = "ep"
    work_dir_owner = WORK_DIR_OWNER
    work_dir_description = "the work folder of lidea-sim-demos / lidea-sim-pairs"
    scratch_until_committed = True

    def __init__(
        self,
        config,
        num_episodes: int,
        episodes_per_shard: int,
        write_episodes: EpisodeWriter,
        description: str,
    ):
        self.config = config
        self.num_episodes = num_episodes
        self.episodes_per_chunk = episodes_per_shard
        self.write_episodes = write_episodes
        self.name = description

    def episodes(self) -> list[int]:
        return list(range(self.num_episodes))

    def episode_key(self, episode: int) -> str:
        return str(episode)

    def fingerprint(self) -> str:
        return json.dumps(asdict(self.config), sort_keys=True, default=str)

    def write_chunk(self, episodes: Sequence[int], output_dir: Path, strict: bool) -> list[EpisodeResult]:
        return self.write_episodes(self.config, episodes, output_dir)

    def outcome_from_dict(self, data: dict) -> EpisodeResult:
        return EpisodeResult(**data)

    def merge(self, chunk_dirs: Sequence[Path], output_dir: Path, pack_files: bool = True) -> None:
        merge_datasets(self.config.repo_id, chunk_dirs, output_dir, pack_files)

    def nothing_written(self, outcomes: list[EpisodeResult]) -> str:
        return f"no episode was kept (all {len(outcomes)} failed); nothing written"


def write_sim_dataset(job: SimJob, root: Path, num_workers: int = 1) -> list[EpisodeResult]:
    """Write every shard of ``job`` (in ``num_workers`` processes) and merge them into ``root``; all episode
    results. Re-running an equal job resumes it."""
    root = Path(root)
    if root.exists():
        raise FileExistsError(f"output dataset root {root} already exists; choose a new --root")
    return write_sharded(job, root, num_workers=num_workers).outcomes


def stage_summary(results: list[EpisodeResult], stage_names: tuple[str, ...]) -> str:
    """Success rate per stage (progressive, as in the paper's tables) over the episodes."""
    stages = np.array([r.stages for r in results], dtype=bool)
    rates = " | ".join(
        f"stage {i + 1} ({name}): {100 * stages[:, i].mean():.1f}%" for i, name in enumerate(stage_names)
    )
    kept = sum(r.kept for r in results)
    return f"{len(results)} episodes, {kept} kept | {rates} | success: {100 * stages[:, -1].mean():.1f}%"
