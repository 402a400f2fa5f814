"""Resumable, sharded, parallel writing of one output: chunks of episodes are written into ``<root>.shards/``,
then merged into ``<root>``. Every writer of the package runs on it: ``lidea-sim-demos``, ``lidea-sim-pairs``,
``lidea-convert`` and ``lidea-synthesize-pseudo`` (locally in ``num_workers`` processes, or one shard per
datatrove/SLURM task through ``shard_index`` / ``num_shards``).

The episodes are cut into fixed chunks of ``episodes_per_chunk`` consecutive episodes; a chunk is the unit of
work, of atomic writing and of sharding (chunk ``c`` belongs to shard ``c % num_shards``). Layout of the work
directory ``<root>.shards/``:

- ``plan.json``: the job's fingerprint and the ordered episode keys (a rerun of another job is refused);
- ``chunk-<n>/``: a finished chunk (written as ``chunk-<n>.tmp/`` and renamed when complete), with
  ``lidea_chunk.json`` recording each episode's outcome (episodes left out are recorded too, so they are not
  retried): the rename is the commit point;
- ``group-<n>/``: with more than ``merge_group_size`` chunks, groups of consecutive chunks merged (in
  parallel) before the final merge;
- ``merged.tmp/``: the final merge in progress, renamed to ``<root>`` when finished.

Rerunning the same command after a kill resumes: finished chunks are kept, ``*.tmp`` leftovers are rewritten
and the merge runs once every chunk is finished. ``<root>`` only appears, complete, at the end.

The work directory is created with a marker file (:mod:`lerobot_lidea.utils.workdir`): an existing
``<root>.shards/`` without it (a folder of the user's own) is refused and never adopted or deleted. A job with
``scratch_until_committed`` treats a work folder without any finished chunk as holding nothing worth keeping:
another job may take it over, and a run that fails before finishing a chunk removes the folder it created.
"""

from __future__ import annotations

import abc
import json
import logging
import multiprocessing
import os
import shutil
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from tqdm import tqdm

from lerobot_lidea.dataset.files import write_json_atomic
from lerobot_lidea.utils.workdir import claim_work_dir, remove_work_dir

logger = logging.getLogger(__name__)

WORK_DIR_SUFFIX = ".shards"
PLAN_FILE = "plan.json"
CHUNK_MANIFEST = "lidea_chunk.json"
MERGE_DIR = "merged.tmp"


class Outcome(Protocol):
    """What became of one episode of a chunk, as stored in the chunk's manifest."""

    @property
    def frames_written(self) -> int: ...

    def to_dict(self) -> dict: ...


class ShardedJob(abc.ABC):
    """One output: how to list, write and merge its episodes. Pickled to every worker process."""

    name: str = "job"  # the plan's job name and the progress bar's description
    progress_unit: str = "episode"
    work_dir_owner: str = "lidea"  # the work folder's marker (:func:`claim_work_dir`)
    work_dir_description: str = "its work folder"
    scratch_until_committed: bool = False
    # Consecutive episodes per chunk, and chunks merged per group before the final merge (None: no groups).
    episodes_per_chunk: int = 1
    merge_group_size: int | None = None

    @abc.abstractmethod
    def episodes(self) -> list: ...

    def episode_key(self, episode: Any) -> str:
        """The name of an episode of :meth:`episodes` in the plan."""
        return episode.key

    @abc.abstractmethod
    def fingerprint(self) -> str:
        """Everything that determines the output: a rerun resumes only an equal fingerprint."""

    @abc.abstractmethod
    def write_chunk(self, episodes: Sequence, output_dir: Path, strict: bool) -> list[Outcome]:
        """Write these episodes into ``output_dir`` (absent beforehand; may stay absent if no frame is
        written); with ``strict`` the first bad input is raised instead of recorded as left out."""

    @abc.abstractmethod
    def outcome_from_dict(self, data: dict) -> Outcome: ...

    @abc.abstractmethod
    def merge(self, chunk_dirs: Sequence[Path], output_dir: Path, pack_files: bool = True) -> None:
        """Merge finished non-empty chunks (or merged groups of them), in order, into ``output_dir``.

        ``pack_files=False`` (the final merge of groups, whose files are already large) keeps each source's
        data and video files as separate files instead of rewriting them into shared ones."""

    def nothing_written(self, outcomes: list[Outcome]) -> str:
        """The error message when no episode has a frame written."""
        return f"no episode was written (all {len(outcomes)} left out); nothing written"

    def progress_postfix(self, frames_this_run: int, outcomes: list[Outcome]) -> dict[str, object]:
        """Extra fields of the progress bar after a chunk (``outcomes``: every chunk's so far)."""
        return {}

    def finish_output(self, merge_dir: Path, output_root: Path, outcomes: list[Outcome]) -> None:
        """Add to the merged output (at ``merge_dir``, to become ``output_root``) before it is renamed into
        place, e.g. a summary file."""
        return None


@dataclass
class ShardedRun:
    """What a run of :func:`write_sharded` left: every episode's outcome (of this shard, for a shard run)."""

    work_dir: Path
    outcomes: list
    frames_this_run: int
    complete: bool


def work_dir_of(output_root: Path) -> Path:
    return Path(f"{output_root}{WORK_DIR_SUFFIX}")


def chunk_dir(work_dir: Path, chunk: int) -> Path:
    return work_dir / f"chunk-{chunk:08d}"


def read_chunk_outcomes(job: ShardedJob, chunk_path: Path) -> list[Outcome] | None:
    """The outcomes of a finished chunk (None if it is not finished)."""
    manifest = chunk_path / CHUNK_MANIFEST
    if not manifest.is_file():
        return None
    return [job.outcome_from_dict(d) for d in json.loads(manifest.read_text())]


def write_sharded(
    job: ShardedJob,
    output_root: Path,
    *,
    num_workers: int = 1,
    shard_index: int | None = None,
    num_shards: int = 1,
    strict: bool = False,
    keep_work_dir: bool = False,
) -> ShardedRun:
    """Write (this shard of) ``job``'s episodes, resuming earlier runs; merge them into ``output_root`` unless
    ``shard_index`` is given. ``output_root`` must not exist."""
    work_dir = work_dir_of(output_root)
    specs = job.episodes()
    created = claim_work_dir(work_dir, job.work_dir_owner, job.work_dir_description)
    try:
        _check_plan(work_dir, job, [job.episode_key(spec) for spec in specs])
        run = _write_and_merge(
            job, specs, Path(output_root), work_dir, num_workers, shard_index, num_shards, strict
        )
    except BaseException:
        if job.scratch_until_committed and created and not _finished_chunks(work_dir):
            remove_work_dir(work_dir, job.work_dir_owner)  # nothing worth resuming: leave no trace
        raise
    if run.complete and not keep_work_dir:
        remove_work_dir(work_dir, job.work_dir_owner)
    return run


def _finished_chunks(work_dir: Path) -> list[Path]:
    return sorted(p.parent for p in work_dir.glob(f"chunk-*/{CHUNK_MANIFEST}") if not p.parent.suffix)


def _check_plan(work_dir: Path, job: ShardedJob, keys: list[str]) -> None:
    plan = {"job": job.name, "fingerprint": job.fingerprint(), "episodes": keys}
    plan_path = work_dir / PLAN_FILE
    if plan_path.is_file():
        existing = json.loads(plan_path.read_text())
        if existing["fingerprint"] == plan["fingerprint"] and existing["episodes"] == keys:
            return
        if not (job.scratch_until_committed and not _finished_chunks(work_dir)):
            raise FileExistsError(
                f"{work_dir} holds unfinished work of a different job (other options or another input): "
                f"rerun the same command to resume it, or delete {work_dir} to start over"
            )
        logger.info("%s holds no finished chunk of its earlier job: starting this job there", work_dir)
        for child in work_dir.iterdir():
            if child.is_dir():
                shutil.rmtree(child)
    write_json_atomic(plan_path, plan)


def _write_and_merge(
    job: ShardedJob,
    specs: list,
    output_root: Path,
    work_dir: Path,
    num_workers: int,
    shard_index: int | None,
    num_shards: int,
    strict: bool,
) -> ShardedRun:
    size = job.episodes_per_chunk
    chunks = [specs[i : i + size] for i in range(0, len(specs), size)]
    mine = [c for c in range(len(chunks)) if shard_index is None or c % num_shards == shard_index]
    outcomes = {c: read_chunk_outcomes(job, chunk_dir(work_dir, c)) for c in mine}
    pending = [c for c in mine if outcomes[c] is None]
    if len(pending) < len(mine):
        logger.info(
            f"resuming: {len(mine) - len(pending)} of {len(mine)} chunks already written in {work_dir}"
        )

    total_episodes = sum(len(chunks[c]) for c in mine)
    done_episodes = total_episodes - sum(len(chunks[c]) for c in pending)
    new_frames = 0
    with tqdm(total=total_episodes, initial=done_episodes, desc=job.name, unit=job.progress_unit) as progress:

        def record(chunk: int, chunk_outcomes: list[Outcome]) -> None:
            nonlocal new_frames
            outcomes[chunk] = chunk_outcomes
            new_frames += sum(o.frames_written for o in chunk_outcomes)
            progress.update(len(chunk_outcomes))
            postfix = job.progress_postfix(new_frames, [o for c in outcomes.values() if c for o in c])
            if postfix:
                progress.set_postfix(postfix)

        calls = [(chunks[c], c, work_dir, strict) for c in pending]
        _parallel_map(
            job, _write_chunk_in_worker, calls, num_workers, _write_chunk, lambda i, r: record(pending[i], r)
        )

    episode_outcomes = [o for c in mine for o in outcomes[c]]
    if shard_index is not None:
        return ShardedRun(work_dir, episode_outcomes, new_frames, complete=False)
    chunk_dirs = [chunk_dir(work_dir, c) for c in mine if any(o.frames_written for o in outcomes[c])]
    if not chunk_dirs:
        raise RuntimeError(job.nothing_written(episode_outcomes))
    merge_dir = work_dir / MERGE_DIR
    shutil.rmtree(merge_dir, ignore_errors=True)
    sources = _merged_groups(job, chunk_dirs, work_dir, num_workers)
    job.merge(sources, merge_dir, pack_files=sources is chunk_dirs)
    job.finish_output(merge_dir, output_root, episode_outcomes)
    os.replace(merge_dir, output_root)
    return ShardedRun(work_dir, episode_outcomes, new_frames, complete=True)


def _write_chunk(job: ShardedJob, specs: Sequence, chunk: int, work_dir: Path, strict: bool) -> list[Outcome]:
    final_dir = chunk_dir(work_dir, chunk)
    tmp_dir = final_dir.with_name(final_dir.name + ".tmp")
    shutil.rmtree(tmp_dir, ignore_errors=True)  # a killed run's leftover, in the job's own work folder
    try:
        outcomes = job.write_chunk(specs, tmp_dir, strict)
    except BaseException:
        shutil.rmtree(tmp_dir, ignore_errors=True)
        raise
    if not any(o.frames_written for o in outcomes):
        shutil.rmtree(tmp_dir, ignore_errors=True)  # keep only the manifest of an empty chunk
    tmp_dir.mkdir(parents=True, exist_ok=True)
    (tmp_dir / CHUNK_MANIFEST).write_text(json.dumps([o.to_dict() for o in outcomes], indent=2))
    os.replace(tmp_dir, final_dir)  # the commit point
    return outcomes


_worker_job: ShardedJob | None = None


def _init_worker(job: ShardedJob) -> None:
    global _worker_job
    _worker_job = job


def _write_chunk_in_worker(specs: Sequence, chunk: int, work_dir: Path, strict: bool) -> list[Outcome]:
    return _write_chunk(_worker_job, specs, chunk, work_dir, strict)


def _merge_group_in_worker(chunk_dirs: list[Path], group_dir: Path) -> Path:
    return _merge_group(_worker_job, chunk_dirs, group_dir)


def _merge_group(job: ShardedJob, chunk_dirs: Sequence[Path], group_dir: Path) -> Path:
    tmp_dir = group_dir.with_name(group_dir.name + ".tmp")
    shutil.rmtree(tmp_dir, ignore_errors=True)
    job.merge(chunk_dirs, tmp_dir)
    os.replace(tmp_dir, group_dir)
    return group_dir


def _parallel_map(
    job: ShardedJob,
    worker_fn: Callable,
    calls: list[tuple],
    num_workers: int,
    serial_fn: Callable,
    on_result: Callable[[int, Any], None],
) -> None:
    """``on_result(i, fn(*calls[i]))`` for every call: in this process, or in ``num_workers`` spawned ones."""
    if num_workers <= 1 or len(calls) <= 1:
        for i, args in enumerate(calls):
            on_result(i, serial_fn(job, *args))
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        min(num_workers, len(calls)), mp_context=context, initializer=_init_worker, initargs=(job,)
    ) as pool:
        futures = {pool.submit(worker_fn, *args): i for i, args in enumerate(calls)}
        remaining = set(futures)
        while remaining:
            done, remaining = wait(remaining, return_when=FIRST_EXCEPTION)
            for future in done:
                if future.exception() is not None:
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise future.exception()
                on_result(futures[future], future.result())


def _merged_groups(job: ShardedJob, chunk_dirs: list[Path], work_dir: Path, num_workers: int) -> list[Path]:
    """With more chunks than ``job.merge_group_size``, merge fixed groups of consecutive chunks first (in
    parallel, each kept once finished), so that the final merge reads a few group datasets."""
    size = job.merge_group_size
    if size is None or len(chunk_dirs) <= size:
        return chunk_dirs
    groups = [chunk_dirs[i : i + size] for i in range(0, len(chunk_dirs), size)]
    group_dirs = [work_dir / f"group-{i:06d}" for i in range(len(groups))]
    calls = [
        (group, group_dir)
        for group, group_dir in zip(groups, group_dirs, strict=True)
        if not group_dir.exists()
    ]
    with tqdm(
        total=len(groups), initial=len(groups) - len(calls), desc=f"{job.name} merge", unit="group"
    ) as bar:
        _parallel_map(
            job, _merge_group_in_worker, calls, num_workers, _merge_group, lambda i, _: bar.update(1)
        )
    return group_dirs
