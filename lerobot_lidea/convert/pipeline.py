"""Resumable, sharded, parallel conversion: chunks of episodes are converted into ``<root>.shards/``, then
merged into ``<root>``.

The episodes are cut into fixed chunks of ``episodes_per_chunk`` consecutive episodes; a chunk is the unit of
work, of atomic writing and of sharding (chunk ``c`` belongs to shard ``c % num_shards``). Layout of the work
directory ``<root>.shards/``:

- ``plan.json``: the output fingerprint and the ordered episode keys (a rerun with other options is refused);
- ``chunk-<n>/``: a finished chunk (written as ``chunk-<n>.tmp/`` and renamed when complete), with
  ``lidea_chunk.json`` recording each episode's frame count and skipped items (unusable episodes are recorded
  there too, so they are not retried);
- ``group-<n>/``: with more than ``merge_group_size`` chunks, groups of consecutive chunks merged (in
  parallel) before the final merge;
- ``merged.tmp/``: the final merge in progress, renamed to ``<root>`` when finished.

Rerunning the same command after a kill resumes: finished chunks are kept, ``*.tmp`` leftovers are rewritten
and the merge runs once every chunk is finished. ``<root>`` only appears, complete, at the end.

The work directory is created with a marker file (:mod:`lerobot_lidea.utils.workdir`): an existing
``<root>.shards/`` without it (a folder of the user's own) is refused and never adopted or deleted. A finished
output records the fingerprint of the command that wrote it; a rerun into it with another input or other
output options is refused instead of printing the old summary.
"""

from __future__ import annotations

import abc
import json
import logging
import multiprocessing
import os
import shutil
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from lerobot_lidea.convert.errors import BadInputError, Scope, SkippedItem
from lerobot_lidea.convert.fs import write_json_atomic
from lerobot_lidea.convert.sources.base import EpisodeSpec
from lerobot_lidea.utils.workdir import claim_work_dir, remove_work_dir

logger = logging.getLogger(__name__)

PLAN_FILE = "plan.json"
CHUNK_MANIFEST = "lidea_chunk.json"
MERGE_DIR = "merged.tmp"
MAX_LISTED_SKIPS = 50
WORK_DIR_OWNER = "lidea-convert"


class OutputMismatchError(FileExistsError):
    """``--root`` is a finished output of another command (another input or other output options)."""


@dataclass
class EpisodeOutcome:
    """What became of one input episode: its frames written (as ``num_episodes`` output episodes: more than
    one when it was split at gaps), the frames or the episode left out, and what was repaired."""

    key: str
    num_frames: int
    skipped: list[SkippedItem] = field(default_factory=list)
    repaired: list[SkippedItem] = field(default_factory=list)
    num_episodes: int | None = None  # None: 1 if any frame was written

    def __post_init__(self) -> None:
        if self.num_episodes is None:
            self.num_episodes = 1 if self.num_frames > 0 else 0

    def to_dict(self) -> dict:
        return {
            "key": self.key,
            "num_frames": self.num_frames,
            "num_episodes": self.num_episodes,
            "skipped": [s.to_dict() for s in self.skipped],
            "repaired": [s.to_dict() for s in self.repaired],
        }

    @classmethod
    def from_dict(cls, data: dict) -> EpisodeOutcome:
        return cls(
            data["key"],
            data["num_frames"],
            [SkippedItem(**s) for s in data["skipped"]],
            [SkippedItem(**s) for s in data.get("repaired", [])],
            data.get("num_episodes"),
        )


@dataclass
class ConversionSummary:
    """What a run produced (or, for a shard run, what this shard produced so far)."""

    output: Path
    complete: bool
    episodes: int
    frames: int
    skipped: list[SkippedItem]
    frames_this_run: int = 0
    elapsed_s: float = 0.0
    shard: str | None = None
    repaired: list[SkippedItem] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "output": str(self.output),
            "complete": self.complete,
            "episodes": self.episodes,
            "frames": self.frames,
            "skipped": [s.to_dict() for s in self.skipped],
            "repaired": [s.to_dict() for s in self.repaired],
        }

    def format(self) -> str:
        skipped_episodes = [s for s in self.skipped if s.frame is None]
        lines = [
            f"{'Shard ' + self.shard if self.shard else 'Output'}: {self.output}"
            + ("" if self.complete else " (not merged yet)"),
            f"  episodes written: {self.episodes}, frames: {self.frames}"
            + (
                f" ({self.frames_this_run} in this run, {self.frames_this_run / self.elapsed_s:.1f} frames/s)"
                if self.elapsed_s > 0 and self.frames_this_run
                else ""
            ),
            f"  skipped: {len(skipped_episodes)} episodes, {len(self.skipped) - len(skipped_episodes)} frames"
            "",
        ]
        lines += [f"    - {item}" for item in self.skipped[:MAX_LISTED_SKIPS]]
        if len(self.skipped) > MAX_LISTED_SKIPS:
            lines.append(f"    ... and {len(self.skipped) - MAX_LISTED_SKIPS} more (see the summary file)")
        if self.repaired:
            repaired_episodes = sum(1 for s in self.repaired if s.frame is None)
            lines.append(
                f"  repaired: {repaired_episodes} episodes, {len(self.repaired) - repaired_episodes} frames"
            )
            lines += [f"    - {item}" for item in self.repaired[:MAX_LISTED_SKIPS]]
            if len(self.repaired) > MAX_LISTED_SKIPS:
                lines.append(
                    f"    ... and {len(self.repaired) - MAX_LISTED_SKIPS} more (see the summary file)"
                )
        return "\n".join(lines)


class ConversionJob(abc.ABC):
    """One kind of output: how to list, convert and merge its episodes. Pickled to every worker process."""

    name: str = "convert"
    # Path, relative to the output root, of the summary file whose presence marks a finished output.
    summary_file: str = "meta/lidea_conversion.json"
    # Consecutive episodes per chunk, and chunks merged per group before the final merge (None: no groups).
    episodes_per_chunk: int = 1
    merge_group_size: int | None = None

    @abc.abstractmethod
    def episodes(self) -> list[EpisodeSpec]: ...

    @abc.abstractmethod
    def fingerprint(self) -> str: ...

    @abc.abstractmethod
    def convert_chunk(
        self, specs: Sequence[EpisodeSpec], output_dir: Path, strict: bool
    ) -> list[EpisodeOutcome]:
        """Write these episodes into ``output_dir`` (absent beforehand; left absent if no frame is written).

        An episode whose input is unusable is recorded as skipped (:func:`skip_episode`); with ``strict`` the
        first bad input is raised instead."""

    @abc.abstractmethod
    def merge(self, chunk_dirs: Sequence[Path], output_dir: Path, pack_files: bool = True) -> None:
        """Merge finished non-empty chunks (or merged groups of them), in order, into ``output_dir``.

        ``pack_files=False`` (the final merge of groups, whose files are already large) keeps each source's
        data and video files as separate files instead of rewriting them into shared ones."""


def handle_bad_input(error: BadInputError, episode: str, skipped: list[SkippedItem], strict: bool) -> None:
    """Record a frame-scope error as skipped; re-raise episode-scope errors, and any error if ``strict``."""
    if strict or error.scope == Scope.EPISODE:
        raise error
    skipped.append(SkippedItem.from_error(error, episode))


def skip_episode(
    error: BadInputError, spec: EpisodeSpec, skipped: list[SkippedItem], strict: bool
) -> EpisodeOutcome:
    """The outcome of an episode left out for ``error`` (raised instead if ``strict``)."""
    if strict:
        raise error
    return EpisodeOutcome(spec.key, 0, [*skipped, SkippedItem.from_error(error, spec.key)])


def _chunk_dir(work_dir: Path, chunk: int) -> Path:
    return work_dir / f"chunk-{chunk:08d}"


def read_chunk_outcomes(chunk_dir: Path) -> list[EpisodeOutcome] | None:
    manifest = chunk_dir / CHUNK_MANIFEST
    if not manifest.is_file():
        return None
    return [EpisodeOutcome.from_dict(d) for d in json.loads(manifest.read_text())]


def _convert_chunk(
    job: ConversionJob, specs: Sequence[EpisodeSpec], chunk: int, work_dir: Path, strict: bool
) -> list[EpisodeOutcome]:
    final_dir = _chunk_dir(work_dir, chunk)
    tmp_dir = final_dir.with_name(final_dir.name + ".tmp")
    shutil.rmtree(tmp_dir, ignore_errors=True)
    try:
        outcomes = job.convert_chunk(specs, tmp_dir, strict)
    except BaseException:
        shutil.rmtree(tmp_dir, ignore_errors=True)
        raise
    if not any(o.num_frames for o in outcomes):
        shutil.rmtree(tmp_dir, ignore_errors=True)  # keep only the manifest of an empty chunk
    tmp_dir.mkdir(parents=True, exist_ok=True)
    (tmp_dir / CHUNK_MANIFEST).write_text(json.dumps([o.to_dict() for o in outcomes], indent=2))
    os.replace(tmp_dir, final_dir)
    return outcomes


_worker_job: ConversionJob | None = None


def _init_worker(job: ConversionJob) -> None:
    global _worker_job
    _worker_job = job


def _convert_in_worker(
    specs: Sequence[EpisodeSpec], chunk: int, work_dir: Path, strict: bool
) -> list[EpisodeOutcome]:
    return _convert_chunk(_worker_job, specs, chunk, work_dir, strict)


def _merge_group_in_worker(chunk_dirs: list[Path], group_dir: Path) -> Path:
    return _merge_group(_worker_job, chunk_dirs, group_dir)


def _merge_group(job: ConversionJob, chunk_dirs: Sequence[Path], group_dir: Path) -> Path:
    tmp_dir = group_dir.with_name(group_dir.name + ".tmp")
    shutil.rmtree(tmp_dir, ignore_errors=True)
    job.merge(chunk_dirs, tmp_dir)
    os.replace(tmp_dir, group_dir)
    return group_dir


def _parallel_map(
    job: ConversionJob, worker_fn, calls: list[tuple], num_workers: int, serial_fn, on_result
) -> None:
    """``on_result(i, fn(*calls[i]))`` for every call: in this process, or in ``num_workers`` spawned ones."""
    if num_workers <= 1 or len(calls) <= 1:
        for i, args in enumerate(calls):
            on_result(i, serial_fn(job, *args))
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        num_workers, mp_context=context, initializer=_init_worker, initargs=(job,)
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


def _check_plan(work_dir: Path, job: ConversionJob, keys: list[str]) -> None:
    plan = {"job": job.name, "fingerprint": job.fingerprint(), "episodes": keys}
    plan_path = work_dir / PLAN_FILE
    if plan_path.is_file():
        existing = json.loads(plan_path.read_text())
        if existing["fingerprint"] != plan["fingerprint"] or existing["episodes"] != keys:
            raise RuntimeError(
                f"{work_dir} holds an unfinished conversion with other options or another input: rerun the "
                f"same command to resume it, or delete {work_dir} to start over"
            )
        return
    write_json_atomic(plan_path, plan)


def _finished_summary(root: Path, job: ConversionJob) -> ConversionSummary | None:
    """The stored summary of a finished conversion at ``root`` written by this same command (None if
    ``root`` is no finished conversion); raises :class:`OutputMismatchError` if another command wrote it."""
    summary_path = root / job.summary_file
    if not summary_path.is_file():
        return None
    try:
        data = json.loads(summary_path.read_text())
        summary = ConversionSummary(
            root,
            True,
            data["episodes"],
            data["frames"],
            [SkippedItem(**s) for s in data["skipped"]],
            repaired=[SkippedItem(**s) for s in data.get("repaired", [])],
        )
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise OutputMismatchError(
            f"{summary_path}: unreadable conversion summary ({error}); {root} is left untouched: choose "
            "another --root"
        ) from None
    stored, wanted = data.get("fingerprint"), job.fingerprint()
    if stored != wanted:
        what = (
            "records no command fingerprint (an older lidea-convert wrote it)"
            if stored is None
            else f"was written by another command (fingerprint {stored}, this command's is {wanted}: "
            "another --src or other output options)"
        )
        raise OutputMismatchError(
            f"--root={root} is a finished conversion that {what}; it is left untouched: choose another "
            "--root (or delete it to convert again)"
        )
    return summary


def _merged_groups(
    job: ConversionJob, chunk_dirs: list[Path], work_dir: Path, num_workers: int
) -> list[Path]:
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


def run_conversion(
    job: ConversionJob,
    output_root: Path,
    *,
    num_workers: int = 1,
    shard_index: int | None = None,
    num_shards: int = 1,
    strict: bool = False,
    keep_shards: bool = False,
) -> ConversionSummary:
    """Convert (this shard of) ``job``'s episodes, resuming earlier runs; merge them into ``output_root``."""
    start = time.perf_counter()
    output_root = Path(output_root)
    work_dir = Path(f"{output_root}.shards")
    finished = _finished_summary(output_root, job)
    if finished is not None:
        logger.info(f"{output_root} is already a finished conversion of this command")
        if not keep_shards:
            remove_work_dir(work_dir, WORK_DIR_OWNER)
        return finished
    if output_root.exists():
        raise FileExistsError(
            f"{output_root} exists and is not a finished conversion of this command: choose another --root"
        )

    specs = job.episodes()
    claim_work_dir(work_dir, WORK_DIR_OWNER, "its work folder")
    _check_plan(work_dir, job, [spec.key for spec in specs])
    shard_label = None if shard_index is None else f"{shard_index}/{num_shards}"
    size = job.episodes_per_chunk
    chunks = [specs[i : i + size] for i in range(0, len(specs), size)]
    mine = [c for c in range(len(chunks)) if shard_index is None or c % num_shards == shard_index]
    outcomes = {c: read_chunk_outcomes(_chunk_dir(work_dir, c)) for c in mine}
    pending = [c for c in mine if outcomes[c] is None]
    if len(pending) < len(mine):
        logger.info(f"resuming: {len(mine) - len(pending)} of {len(mine)} chunks already converted")

    total_episodes = sum(len(chunks[c]) for c in mine)
    done_episodes = total_episodes - sum(len(chunks[c]) for c in pending)
    new_frames = 0
    with tqdm(total=total_episodes, initial=done_episodes, desc=job.name, unit="episode") as progress:

        def record(chunk: int, chunk_outcomes: list[EpisodeOutcome]) -> None:
            nonlocal new_frames
            outcomes[chunk] = chunk_outcomes
            new_frames += sum(o.num_frames for o in chunk_outcomes)
            progress.update(len(chunk_outcomes))
            progress.set_postfix(
                frames=new_frames, skipped=sum(len(o.skipped) for c in outcomes.values() if c for o in c)
            )

        calls = [(chunks[c], c, work_dir, strict) for c in pending]
        _parallel_map(
            job,
            _convert_in_worker,
            calls,
            num_workers,
            _convert_chunk,
            lambda i, result: record(pending[i], result),
        )

    episode_outcomes = [o for c in mine for o in outcomes[c]]
    skipped = [item for o in episode_outcomes for item in o.skipped]
    repaired = [item for o in episode_outcomes for item in o.repaired]
    episodes = sum(o.num_episodes for o in episode_outcomes)
    frames = sum(o.num_frames for o in episode_outcomes)
    elapsed = time.perf_counter() - start
    if shard_index is not None:
        return ConversionSummary(
            work_dir, False, episodes, frames, skipped, new_frames, elapsed, shard_label, repaired
        )

    chunk_dirs = [_chunk_dir(work_dir, c) for c in mine if any(o.num_frames for o in outcomes[c])]
    if not chunk_dirs:
        raise RuntimeError(
            "no episode could be converted:\n"
            + "\n".join(f"  - {item}" for item in skipped[:MAX_LISTED_SKIPS])
        )
    merge_dir = work_dir / MERGE_DIR
    shutil.rmtree(merge_dir, ignore_errors=True)
    sources = _merged_groups(job, chunk_dirs, work_dir, num_workers)
    job.merge(sources, merge_dir, pack_files=sources is chunk_dirs)
    summary = ConversionSummary(
        output_root, True, episodes, frames, skipped, new_frames, time.perf_counter() - start, None, repaired
    )
    summary_path = merge_dir / job.summary_file
    summary_path.parent.mkdir(parents=True, exist_ok=True)
    summary_path.write_text(json.dumps({**summary.to_dict(), "fingerprint": job.fingerprint()}, indent=2))
    os.replace(merge_dir, output_root)
    if not keep_shards:
        remove_work_dir(work_dir, WORK_DIR_OWNER)
    return summary
