"""The converters' jobs (``lidea-convert``, ``lidea-synthesize-pseudo``) on the package's resumable sharded
writer (:mod:`lerobot_lidea.dataset.sharded_writer`: chunks in ``<root>.shards/``, merged into ``<root>``,
locally or one shard per datatrove/SLURM task).

A finished output records the fingerprint of the command that wrote it; a rerun into it with another input or
other output options is refused instead of printing the old summary.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_lidea.convert.errors import BadInputError, Scope, SkippedItem
from lerobot_lidea.convert.sources.base import EpisodeSpec
from lerobot_lidea.dataset.sharded_writer import ShardedJob, work_dir_of, write_sharded
from lerobot_lidea.utils.workdir import remove_work_dir

logger = logging.getLogger(__name__)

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

    @property
    def frames_written(self) -> int:
        return self.num_frames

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


class ConversionJob(ShardedJob):
    """One kind of converter output: how to list, convert and merge its episodes."""

    name: str = "convert"
    work_dir_owner = WORK_DIR_OWNER
    # Path, relative to the output root, of the summary file whose presence marks a finished output.
    summary_file: str = "meta/lidea_conversion.json"

    def outcome_from_dict(self, data: dict) -> EpisodeOutcome:
        return EpisodeOutcome.from_dict(data)

    def nothing_written(self, outcomes: list[EpisodeOutcome]) -> str:
        skipped = [item for o in outcomes for item in o.skipped]
        return "no episode could be converted:\n" + "\n".join(
            f"  - {item}" for item in skipped[:MAX_LISTED_SKIPS]
        )

    def progress_postfix(self, frames_this_run: int, outcomes: list[EpisodeOutcome]) -> dict[str, object]:
        return {"frames": frames_this_run, "skipped": sum(len(o.skipped) for o in outcomes)}

    def finish_output(self, merge_dir: Path, output_root: Path, outcomes: list[EpisodeOutcome]) -> None:
        summary_path = merge_dir / self.summary_file
        summary_path.parent.mkdir(parents=True, exist_ok=True)
        data = _summary(output_root, True, outcomes).to_dict()
        summary_path.write_text(json.dumps({**data, "fingerprint": self.fingerprint()}, indent=2))


def _summary(output: Path, complete: bool, outcomes: list[EpisodeOutcome], **extra) -> ConversionSummary:
    return ConversionSummary(
        output,
        complete,
        sum(o.num_episodes for o in outcomes),
        sum(o.num_frames for o in outcomes),
        [item for o in outcomes for item in o.skipped],
        repaired=[item for o in outcomes for item in o.repaired],
        **extra,
    )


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
    finished = _finished_summary(output_root, job)
    if finished is not None:
        logger.info(f"{output_root} is already a finished conversion of this command")
        if not keep_shards:
            remove_work_dir(work_dir_of(output_root), WORK_DIR_OWNER)
        return finished
    if output_root.exists():
        raise FileExistsError(
            f"{output_root} exists and is not a finished conversion of this command: choose another --root"
        )
    run = write_sharded(
        job,
        output_root,
        num_workers=num_workers,
        shard_index=shard_index,
        num_shards=num_shards,
        strict=strict,
        keep_work_dir=keep_shards,
    )
    return _summary(
        output_root if run.complete else run.work_dir,
        run.complete,
        run.outcomes,
        frames_this_run=run.frames_this_run,
        elapsed_s=time.perf_counter() - start,
        shard=None if shard_index is None else f"{shard_index}/{num_shards}",
    )
