"""Writing simulated LeRobotDatasets: contract frames, sharded parallel writing, atomic and resumable output.

A job of N episodes is cut into shards of consecutive episode indices; episode i always uses the seed
``seed + i``, so the result does not depend on the shard size or the number of worker processes. Each shard is
written as its own LeRobotDataset into ``<root>.shards/`` (first into a temporary folder, then renamed), and
its results file ``shard-N.json`` is written last, atomically: that file is the commit point, so a shard
without it is redone (whatever a killed run left of it is deleted first) and an interrupted job re-run with
the same arguments skips exactly the committed shards. The shards are then merged with LeRobot's
``aggregate_datasets`` into a temporary folder inside the work folder, renamed to ``root``: a dataset at
``root`` is always complete.

The work folder is created with a marker file (:mod:`lerobot_lidea.utils.workdir`): an existing
``<root>.shards/`` without it (a folder of the user's own) is refused, never adopted or deleted. A work folder
with no committed shard holds nothing worth keeping, so a run with other arguments may take it over (a run
that failed on a bad argument does not block the corrected command); one with committed shards of another
job is refused.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from tqdm import tqdm

from lerobot_lidea.convert.fs import write_json_atomic
from lerobot_lidea.dataset import contract
from lerobot_lidea.sim.env import DEPTH_KEY, EXTRINSICS_KEY, K_KEY, MASK_KEY, RGB_KEY
from lerobot_lidea.utils.workdir import claim_work_dir, remove_work_dir

SHARDS_SUFFIX = ".shards"
JOB_FILE = "job.json"
MERGE_DIR = "merged.tmp"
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


def observation_to_frame(observation: dict, action: np.ndarray, task: str) -> dict:
    """An env observation (``pixels_agent_pos``) + the recorded action -> a demo frame with contract keys."""
    camera = contract.DEFAULT_CAMERA
    return {
        contract.rgb_key(camera): observation["pixels"][RGB_KEY],
        contract.depth_key(camera): contract.stored_depth(observation[DEPTH_KEY][0])[..., None],
        contract.hand_mask_key(camera): contract.hand_mask_frame_value(observation["pixels"][MASK_KEY]),
        contract.intrinsics_key(camera): observation[K_KEY],
        contract.extrinsics_key(camera): observation[EXTRINSICS_KEY],
        contract.STATE_KEY: observation["agent_pos"],
        contract.ACTION_KEY: np.asarray(action, dtype=np.float32),
        contract.JOINTS_KEY: observation["joints"],
        contract.HAND_KEYPOINTS_KEY: observation["hand.keypoints"],
        contract.EMBODIMENT_KEY: observation["embodiment"],
        "task": task,
    }


def create_dataset(repo_id: str, root: Path, features: dict, use_videos: bool) -> LeRobotDataset:
    return LeRobotDataset.create(
        repo_id=repo_id,
        fps=contract.DEFAULT_FPS,
        features=features,
        root=root,
        robot_type=contract.ROBOT_TYPE,
        use_videos=use_videos,
        image_writer_threads=0,
    )


@dataclass(frozen=True)
class Shard:
    index: int
    episode_indices: tuple[int, ...]

    @property
    def name(self) -> str:
        return f"shard-{self.index:05d}"


def plan_shards(num_episodes: int, episodes_per_shard: int) -> list[Shard]:
    if num_episodes < 1 or episodes_per_shard < 1:
        raise ValueError(
            f"num_episodes and episodes_per_shard must be >= 1, got {num_episodes}, {episodes_per_shard}"
        )
    starts = range(0, num_episodes, episodes_per_shard)
    return [
        Shard(i, tuple(range(start, min(start + episodes_per_shard, num_episodes))))
        for i, start in enumerate(starts)
    ]


# A shard writer: (job, shard, shard repo_id, temporary shard root) -> per-episode results. Must be picklable.
ShardWriter = Callable[[object, Shard, str, Path], list[EpisodeResult]]


def _run_shard(args: tuple) -> tuple[Shard, list[EpisodeResult]]:
    writer, job, shard, repo_id, shards_dir = args
    final = shards_dir / shard.name
    temporary = shards_dir / f".{shard.name}.tmp"
    # Not committed (no shard-N.json): anything of this shard is a killed run's leftover, in the job's own
    # work folder. A dataset renamed into place just before a kill would otherwise block the rename below.
    for leftover in (temporary, final):
        shutil.rmtree(leftover, ignore_errors=True)
    results = writer(job, shard, f"{repo_id}_{shard.name}", temporary)
    if temporary.exists():
        temporary.rename(final)
    write_json_atomic(_results_path(shards_dir, shard), [asdict(r) for r in results])  # the commit point
    return shard, results


def _results_path(shards_dir: Path, shard: Shard) -> Path:
    return shards_dir / f"{shard.name}.json"


def _load_shard_results(shards_dir: Path, shard: Shard) -> list[EpisodeResult] | None:
    """Results of a shard committed by an earlier run (its json is written only after its dataset)."""
    path = _results_path(shards_dir, shard)
    if not path.is_file():
        return None
    return [EpisodeResult(**entry) for entry in json.loads(path.read_text())]


def _committed_shards(shards_dir: Path) -> list[Path]:
    return sorted(shards_dir.glob("shard-*.json"))


def _claim(shards_dir: Path, job_json: str) -> bool:
    """Make ``shards_dir`` this job's work folder; True if it was created now."""
    created = claim_work_dir(
        shards_dir, WORK_DIR_OWNER, "the work folder of lidea-sim-demos / lidea-sim-pairs"
    )
    job_file = shards_dir / JOB_FILE
    if job_file.exists() and job_file.read_text() != job_json:
        if _committed_shards(shards_dir):
            raise FileExistsError(
                f"{shards_dir} holds shards of a different job ({job_file}); rerun with the same arguments "
                f"to resume it, or delete {shards_dir} to start over"
            )
        logging.info("%s holds no finished shard of its earlier job: starting this job there", shards_dir)
        for child in shards_dir.iterdir():
            if child.is_dir():
                shutil.rmtree(child)
    job_file.write_text(job_json)
    return created


def write_sharded_dataset(
    writer: ShardWriter,
    job,
    repo_id: str,
    root: Path,
    shards: list[Shard],
    num_workers: int = 1,
    description: str = "episodes",
) -> list[EpisodeResult]:
    """Write every shard (in ``num_workers`` processes) and merge them into ``root``; all episode results.

    ``job`` (a dataclass) identifies the work: re-running with an equal job resumes, a different one is
    refused.
    """
    root = Path(root)
    if root.exists():
        raise FileExistsError(f"output dataset root {root} already exists; choose a new --root")
    shards_dir = root.with_name(root.name + SHARDS_SUFFIX)
    created = _claim(shards_dir, json.dumps(asdict(job), sort_keys=True, default=str))
    try:
        return _write_and_merge(writer, job, repo_id, root, shards_dir, shards, num_workers, description)
    except BaseException:
        if created and not _committed_shards(shards_dir):  # nothing worth resuming: leave no trace
            remove_work_dir(shards_dir, WORK_DIR_OWNER)
        raise


def _write_and_merge(
    writer: ShardWriter,
    job,
    repo_id: str,
    root: Path,
    shards_dir: Path,
    shards: list[Shard],
    num_workers: int,
    description: str,
) -> list[EpisodeResult]:
    results: dict[int, list[EpisodeResult]] = {}
    pending = []
    for shard in shards:
        done = _load_shard_results(shards_dir, shard)
        if done is not None:
            results[shard.index] = done
        else:
            pending.append(shard)
    if len(pending) < len(shards):
        logging.info(
            "resuming: %d of %d shards already written in %s",
            len(shards) - len(pending),
            len(shards),
            shards_dir,
        )
    progress = tqdm(total=sum(len(s.episode_indices) for s in shards), desc=description, unit="ep")
    progress.update(sum(len(r) for r in results.values()))
    tasks = [(writer, job, shard, repo_id, shards_dir) for shard in pending]
    if num_workers > 1 and len(tasks) > 1:
        with multiprocessing.get_context("spawn").Pool(min(num_workers, len(tasks))) as pool:
            for shard, shard_results in pool.imap_unordered(_run_shard, tasks):
                results[shard.index] = shard_results
                progress.update(len(shard_results))
    else:
        for task in tasks:
            shard, shard_results = _run_shard(task)
            results[shard.index] = shard_results
            progress.update(len(shard_results))
    progress.close()

    written = [s for s in shards if any(r.kept for r in results[s.index])]
    if not written:
        raise RuntimeError(
            f"no episode was kept (all {sum(map(len, results.values()))} failed); nothing written"
        )
    temporary_root = shards_dir / MERGE_DIR
    shutil.rmtree(temporary_root, ignore_errors=True)
    if len(written) == 1:
        shutil.copytree(shards_dir / written[0].name, temporary_root)
    else:
        aggregate_datasets(
            repo_ids=[f"{repo_id}_{s.name}" for s in written],
            aggr_repo_id=repo_id,
            roots=[shards_dir / s.name for s in written],
            aggr_root=temporary_root,
        )
    temporary_root.rename(root)
    remove_work_dir(shards_dir, WORK_DIR_OWNER)
    return [r for s in shards for r in results[s.index]]


def stage_summary(results: list[EpisodeResult], stage_names: tuple[str, ...]) -> str:
    """Success rate per stage (progressive, as in the paper's tables) over the episodes."""
    stages = np.array([r.stages for r in results], dtype=bool)
    rates = " | ".join(
        f"stage {i + 1} ({name}): {100 * stages[:, i].mean():.1f}%" for i, name in enumerate(stage_names)
    )
    kept = sum(r.kept for r in results)
    return f"{len(results)} episodes, {kept} kept | {rates} | success: {100 * stages[:, -1].mean():.1f}%"
