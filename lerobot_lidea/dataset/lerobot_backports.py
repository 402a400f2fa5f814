"""A backport of LeRobot's own fix for action-chunk queries on image datasets (huggingface/lerobot#4392).

In LeRobot < 0.7 a delta-timestamp query (``action`` over the next ``chunk_size`` rows) reads whole rows, so
the dataset-level transform decodes every embedded image of every queried row and throws them away: 63 PNG
decodes per sample for a 20-step chunk over three image columns (RGB, depth, hand mask), ~30 ms of the
DataLoader worker's ~32 ms per sample on 128x96 demos. LeRobot 0.7 reads each queried key through a
single-column view instead; this module installs the same read into 0.6.x's ``DatasetReader`` when the
plugin is imported (so ``lerobot-train`` uses it with no flag). Returned items are identical
(``tests/test_lerobot_backports.py``); with LeRobot >= 0.7 nothing is changed.
"""

from __future__ import annotations

from importlib.metadata import version

import torch
from lerobot.datasets import dataset_reader
from lerobot.datasets.io_utils import hf_transform_to_torch

FIXED_IN = (0, 7)
# LeRobot's own query, kept as the reference (tests, benchmarks/bench_data_path.py).
LEROBOT_QUERY = dataset_reader.DatasetReader._query_hf_dataset


def _column_view(reader: dataset_reader.DatasetReader, key: str):
    """``reader.hf_dataset`` restricted to ``key`` (same torch transform), cached per underlying dataset."""
    cache = reader.__dict__.setdefault("_lidea_column_views", {})
    source, view = cache.get(key, (None, None))
    if source is not reader.hf_dataset:
        view = reader.hf_dataset.select_columns([key])
        view.set_transform(hf_transform_to_torch)
        cache[key] = (reader.hf_dataset, view)
    return view


def _query_hf_dataset_by_column(
    self: dataset_reader.DatasetReader, query_indices: dict[str, list[int]]
) -> dict:
    """LeRobot 0.6.1's ``DatasetReader._query_hf_dataset``, reading only the queried key's column."""
    result: dict = {}
    for key, q_idx in query_indices.items():
        if key in self._meta.video_keys:
            continue
        relative_indices = (
            q_idx
            if self._absolute_to_relative_idx is None
            else [self._absolute_to_relative_idx[idx] for idx in q_idx]
        )
        result[key] = torch.stack(_column_view(self, key)[relative_indices][key])
    return result


def _release(distribution: str) -> tuple[int, ...]:
    return tuple(int(part) for part in version(distribution).split(".")[:2] if part.isdigit())


def install() -> bool:
    """Install the column-pruned query into LeRobot < 0.7; returns whether it was installed."""
    if _release("lerobot") >= FIXED_IN:
        return False
    dataset_reader.DatasetReader._query_hf_dataset = _query_hf_dataset_by_column
    return True
