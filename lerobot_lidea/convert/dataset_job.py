"""The conversion job behind every ``lidea-convert`` subcommand: a source's episodes -> one LeRobotDataset."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from lerobot_lidea.convert.config import ConvertConfig, HumanDemoConfig, MaskFallback
from lerobot_lidea.convert.contract_frames import (
    EPISODE_BREAK,
    continuous,
    human_state,
    record_demo_frame,
    record_pair_frame,
    with_next_state_actions_split,
)
from lerobot_lidea.convert.errors import BadInputError, Scope, SkippedItem
from lerobot_lidea.convert.pipeline import ConversionJob, EpisodeOutcome, handle_bad_input, skip_episode
from lerobot_lidea.convert.record import FrameRecord, PairRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, OutputKind, Source
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.chunk_writer import ChunkWriter, DatasetSettings, merge_datasets


def output_features(
    kind: OutputKind,
    height: int,
    width: int,
    use_videos: bool,
    joint_names: Sequence[str] = contract.JOINT_NAMES,
) -> dict[str, dict]:
    if kind in (OutputKind.HUMAN_DEMO, OutputKind.ROBOT_DEMO):
        return contract.demo_features(height, width, use_videos=use_videos, joint_names=joint_names)
    stage = 1 if kind == OutputKind.PAIRS_STAGE_1 else 2
    return contract.pair_features(stage, height, width, use_videos=use_videos)


class _Parts:
    """The continuous parts of an episode's ``(frame id, frame)`` items, split at :data:`EPISODE_BREAK`."""

    def __init__(self, items: Iterator):
        self._items = iter(items)
        self.exhausted = False
        self.part_ids: list[str] = []

    def next_part(self) -> Iterator[dict]:
        self.part_ids = []
        for item in self._items:
            if item is EPISODE_BREAK:
                return
            self.part_ids.append(item[0])
            yield item[1]
        self.exhausted = True


class DatasetConversionJob(ConversionJob):
    """Reads episodes from ``config.make_source()`` (or an injected source) and writes contract frames."""

    def __init__(self, config: ConvertConfig, source: Source | None = None, name: str | None = None):
        self.config = config
        self.source = source if source is not None else config.make_source()
        self.name = name or config.get_choice_name(type(config))
        self.episodes_per_chunk = config.episodes_per_chunk
        self.merge_group_size = config.merge_group_size
        self.joint_names = self.source.joint_names
        self.features = output_features(
            self.source.output_kind,
            config.image_height,
            config.image_width,
            config.use_videos,
            self.joint_names,
        )
        self.settings = DatasetSettings(
            config.repo_id,
            config.fps,
            self.features,
            use_videos=config.use_videos,
            image_writer_threads=config.image_writer_threads,
            parallel_encoding=config.num_workers <= 1,
        )

    def episodes(self) -> list[EpisodeSpec]:
        specs = self.source.list_episodes()
        return specs if self.config.max_episodes is None else specs[: self.config.max_episodes]

    def fingerprint(self) -> str:
        return self.config.fingerprint()

    def write_chunk(
        self, specs: Sequence[EpisodeSpec], output_dir: Path, strict: bool
    ) -> list[EpisodeOutcome]:
        with ChunkWriter(output_dir, self.settings) as writer:
            return [self._convert_episode(spec, writer, strict) for spec in specs]

    def _convert_episode(self, spec: EpisodeSpec, writer: ChunkWriter, strict: bool) -> EpisodeOutcome:
        """Write one input episode: as one output episode, or as one per continuous part where frames were
        skipped in its middle (each part shorter than ``--min_frames`` is left out and named)."""
        skipped: list[SkippedItem] = []
        repaired: list[SkippedItem] = []
        kept = written_frames = written_parts = parts = 0
        try:
            opened = self.source.open_episode(spec)
            repaired = [SkippedItem.from_error(e, spec.key) for e in opened.repaired]
            task = self.config.task or opened.task
            items = _Parts(self._frames(spec, opened, skipped, strict))
            while not items.exhausted:
                num_frames = writer.write_episode(items.next_part(), task, self.config.min_frames)
                part_ids = items.part_ids
                kept += len(part_ids)
                parts += bool(part_ids)
                if num_frames:
                    written_frames += num_frames
                    written_parts += 1
                elif part_ids and not (items.exhausted and parts == 1):  # a short part of a split episode
                    reason = (
                        f"continuous part of {len(part_ids)} frame(s) between skipped frames, fewer than "
                        f"--min_frames={self.config.min_frames}"
                    )
                    for frame_id in part_ids:
                        error = BadInputError(spec.path, "frames", reason, frame=frame_id)
                        handle_bad_input(error, spec.key, skipped, strict)
        except BadInputError as error:
            if strict:
                raise
            error = BadInputError(error.path, error.field, error.reason, Scope.EPISODE)
            if written_parts == 0:
                return skip_episode(error, spec, [], strict)
            # Continuous parts already written stay; the rest of the episode is left out and named.
            rest = SkippedItem(spec.key, "rest of the episode", error.path, error.field, error.reason)
            skipped.append(rest)
        if written_frames == 0:
            reason = f"{kept} usable frames, fewer than --min_frames={self.config.min_frames}"
            return skip_episode(
                BadInputError(spec.path, "frames", reason, Scope.EPISODE), spec, skipped, strict
            )
        if parts > 1:
            repaired.append(
                SkippedItem(
                    spec.key,
                    None,
                    spec.path,
                    "frames",
                    f"split at skipped frames into {written_parts} continuous episode(s), so that timestamps "
                    "follow the source's frame numbers",
                )
            )
        return EpisodeOutcome(spec.key, written_frames, skipped, repaired, written_parts)

    def merge(self, chunk_dirs: Sequence[Path], output_dir: Path, pack_files: bool = True) -> None:
        merge_datasets(self.config.repo_id, chunk_dirs, output_dir, pack_files)

    def _checked_records(
        self, spec: EpisodeSpec, opened: OpenEpisode, skipped: list[SkippedItem], strict: bool
    ) -> Iterator[FrameRecord | PairRecord]:
        height, width = self.config.image_height, self.config.image_width
        frames = iter(opened.frames)
        while True:
            try:
                item = next(frames)
            except StopIteration:
                return
            except BadInputError as error:  # the reader cannot go on: the rest of the episode is unreadable
                raise BadInputError(error.path, error.field, error.reason, Scope.EPISODE) from None
            if isinstance(item, BadInputError):
                handle_bad_input(item, spec.key, skipped, strict)
                continue
            try:
                if isinstance(item, FrameRecord):
                    item.check(len(self.joint_names))
                else:
                    item.check()
                yield item.resized(height, width)
            except BadInputError as error:
                error.frame = error.frame or item.frame_id
                handle_bad_input(error, spec.key, skipped, strict)

    def _frames(
        self, spec: EpisodeSpec, opened: OpenEpisode, skipped: list[SkippedItem], strict: bool
    ) -> Iterator[tuple[str, dict[str, np.ndarray]] | object]:
        """(frame id, contract frame) of every kept frame, and :data:`EPISODE_BREAK` where frames with
        ``frame_number`` were skipped in between."""
        records = self._checked_records(spec, opened, skipped, strict)
        kind = self.source.output_kind
        if kind in (OutputKind.PAIRS_STAGE_1, OutputKind.PAIRS_STAGE_2, OutputKind.ROBOT_DEMO):
            previous = None
            for record in records:
                if not continuous(previous, record):
                    yield EPISODE_BREAK
                previous = record
                frame = (
                    record_demo_frame(record, record.state, record.action)
                    if kind == OutputKind.ROBOT_DEMO
                    else record_pair_frame(record)
                )
                yield record.frame_id, frame
        else:
            fallback = (
                self.config.hand_mask_fallback
                if isinstance(self.config, HumanDemoConfig)
                else MaskFallback.NONE
            )
            states = self._human_states(spec, records, skipped, strict)
            for item in with_next_state_actions_split(states):
                if item is EPISODE_BREAK:
                    yield item
                    continue
                record, state, action = item
                frame = record_demo_frame(record, state, action, fallback, num_joints=len(self.joint_names))
                yield record.frame_id, frame

    @staticmethod
    def _human_states(
        spec: EpisodeSpec, records: Iterator[FrameRecord], skipped: list[SkippedItem], strict: bool
    ) -> Iterator[tuple[FrameRecord, np.ndarray]]:
        for record in records:
            try:
                yield record, human_state(record)
            except BadInputError as error:
                error.frame = record.frame_id
                handle_bad_input(error, spec.key, skipped, strict)
