"""Offline cache of a dataset's hybrid-cloud backgrounds, so training need not filter its frames each step.

What is cached, per frame: the output of ``filter_and_fill`` without the virtual gripper (unproject, hand
filter, workspace crop, voxel grid, robot filter), which depends only on the frame's stored depth, colour,
camera, joints, gripper width and hand mask. Training batches (they carry the dataset's global frame
``index``) read it in ``lidea_filter_and_fill`` and still fill the gripper at the TCP of their own
``observation.state`` and pack to ``max_points`` per sample, exactly as the live path does; the random
augmentations (the policy's rigid transform, the dense features' colour jitter) act after this step. The
cached colours are those of the stored images: a ``--dataset.image_transforms`` colour change would not reach
them.

Layout of a cache folder (row = global frame ``index``; memory-mappable ``.npy``):
    ``points.npy`` (P, 3) float32, base frame, metres; ``colors.npy`` (P, 3) float32 RGB in [0, 1];
    ``offsets.npy`` (num_frames + 1,) int64: frame i is rows ``offsets[i]:offsets[i + 1]``;
    ``meta.json``: ``signature`` (the step's ``cache_signature()``: camera, depth unit, SHA-256 of the robot
    description, margin, workspace box, voxel size, hand dilation, pixel stride, filter switches, format) and
    ``dataset`` (``repo_id``, ``num_frames`` and a SHA-256 of ``meta/info.json``, the episode metadata and the
    data files' sizes). Training refuses a cache whose signature or dataset differ (one-line ``ValueError``).

Building writes ``<output>.partial/blocks/block-NNNNNN.npz`` (``FRAMES_PER_BLOCK`` frames each, written to a
temporary name and renamed); a rerun skips the finished blocks. When all are there they are concatenated,
``meta.json`` is written, the blocks (and nothing else) are removed and the folder is renamed to ``<output>``,
so an existing ``<output>`` is always a finished cache. A lock on ``<output>.partial/key.json`` keeps a second
builder out. Training only reads: every process of ``accelerate launch`` memory-maps the same files.

    python -m lerobot_lidea.policy.cloud_cache_cli --dataset.repo_id=local/stack50 \\
        --dataset.root=data/stack50 --train_config=configs/lidea_sim.yaml --output_dir=cache/stack50_clouds
then train with the same settings and ``--policy.hybrid_cloud_cache=cache/stack50_clouds``. That command
(:mod:`lerobot_lidea.policy.cloud_cache_cli`) lives in the policy layer, as it reads the filter settings from
a policy config; this module only needs a ``FilterAndFillProcessorStep``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from numpy.lib.format import open_memmap
from tqdm import tqdm

if TYPE_CHECKING:
    from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata

    from lerobot_lidea.processors.filter_and_fill import FilterAndFillProcessorStep

# The command that builds a cache (lerobot_lidea.policy.cloud_cache_cli), named in this module's errors.
BUILD_COMMAND = "python -m lerobot_lidea.policy.cloud_cache_cli"
CACHE_FORMAT = 1  # bump when the background that filter_and_fill computes changes (cached = live)
POINTS_FILE = "points.npy"
COLORS_FILE = "colors.npy"
OFFSETS_FILE = "offsets.npy"
META_FILE = "meta.json"
KEY_FILE = "key.json"
BLOCKS_DIR = "blocks"
FRAMES_PER_BLOCK = 64


def dataset_fingerprint(meta: LeRobotDatasetMetadata) -> dict[str, Any]:
    """``repo_id``, ``num_frames`` and a SHA-256 of the dataset's metadata files and data file sizes."""
    root = Path(meta.root)
    digest = hashlib.sha256()
    for path in [root / "meta" / "info.json", *sorted((root / "meta" / "episodes").rglob("*.parquet"))]:
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    for path in sorted((root / "data").rglob("*.parquet")):
        digest.update(f"{path.relative_to(root).as_posix()}\0{path.stat().st_size}".encode())
    return {
        "repo_id": meta.repo_id,
        "num_frames": int(meta.total_frames),
        "metadata_sha256": digest.hexdigest(),
    }


def _check_same(root: Path, what: str, cached: dict[str, Any], wanted: dict[str, Any]) -> None:
    mismatched = {k: (cached.get(k), v) for k, v in wanted.items() if cached.get(k) != v}
    if mismatched:
        raise ValueError(
            f"hybrid-cloud cache {root} was built for another {what} (cached, wanted): {mismatched}; "
            f"rebuild it with `{BUILD_COMMAND}`"
        )


class HybridCloudCache:
    """Read-only, memory-mapped cache; ``background(index)`` → (points (N, 3), colours (N, 3)) float32."""

    def __init__(
        self, root: str | Path, signature: dict[str, Any], dataset: dict[str, Any] | None = None
    ) -> None:
        root = Path(root)
        files = (META_FILE, POINTS_FILE, COLORS_FILE, OFFSETS_FILE)
        if not all((root / name).is_file() for name in files):
            raise FileNotFoundError(
                f"--policy.hybrid_cloud_cache={str(root)!r} is not a finished hybrid-cloud cache (needs "
                f"{', '.join(files)}); build one with `{BUILD_COMMAND}`"
            )
        self.meta = json.loads((root / META_FILE).read_text())
        _check_same(root, "filter-and-fill setting", self.meta["signature"], signature)
        if dataset is not None:
            _check_same(root, "dataset", self.meta["dataset"], dataset)
        self.points = np.load(root / POINTS_FILE, mmap_mode="r")
        self.colors = np.load(root / COLORS_FILE, mmap_mode="r")
        self.offsets = np.load(root / OFFSETS_FILE)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def background(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        if not 0 <= index < len(self):
            raise IndexError(f"frame index {index} is out of the hybrid-cloud cache's range [0, {len(self)})")
        rows = slice(int(self.offsets[index]), int(self.offsets[index + 1]))
        return np.array(self.points[rows]), np.array(self.colors[rows])


def _unchanged(item: Any) -> Any:
    return item


class _BlockClouds(torch.utils.data.Dataset):
    """Item i = block ``blocks[i]``'s (block, frame indices, point counts, points, colours)."""

    def __init__(
        self, dataset: LeRobotDataset, step: FilterAndFillProcessorStep, blocks: list[int], size: int
    ):
        self.dataset, self.step, self.blocks, self.size = dataset, step, blocks, size

    def __len__(self) -> int:
        return len(self.blocks)

    def __getitem__(self, i: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        block = self.blocks[i]
        positions = range(block * self.size, min((block + 1) * self.size, len(self.dataset)))
        index, points, colors = [], [], []
        for position in positions:
            item = self.dataset[position]
            frame_points, frame_colors = self.step.background_cloud(item)
            index.append(int(item["index"]))
            points.append(frame_points)
            colors.append(frame_colors)
        counts = np.array([len(p) for p in points], dtype=np.int64)
        return block, np.array(index, dtype=np.int64), counts, np.concatenate(points), np.concatenate(colors)


def _block_path(blocks: Path, block: int) -> Path:
    return blocks / f"block-{block:06d}.npz"


def _finalize(partial: Path, num_blocks: int, num_frames: int, key: dict[str, Any]) -> None:
    """Concatenate the blocks into the cache's arrays and ``meta.json``; remove the blocks."""
    blocks = partial / BLOCKS_DIR
    counts = np.full(num_frames, -1, dtype=np.int64)
    for block in range(num_blocks):
        with np.load(_block_path(blocks, block)) as archive:
            index = archive["index"]
            if index.min() < 0 or index.max() >= num_frames or (counts[index] >= 0).any():
                raise ValueError(f"the dataset's frame indices are not 0..{num_frames - 1} (block {block})")
            counts[index] = archive["counts"]
    if (counts < 0).any():
        raise ValueError(f"the dataset has no frame with index {int(np.flatnonzero(counts < 0)[0])}")
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    arrays = {
        name: open_memmap(partial / name, mode="w+", dtype=np.float32, shape=(int(offsets[-1]), 3))
        for name in (POINTS_FILE, COLORS_FILE)
    }
    for block in range(num_blocks):
        with np.load(_block_path(blocks, block)) as archive:
            starts = np.concatenate([[0], np.cumsum(archive["counts"])])
            for name, key_in_block in ((POINTS_FILE, "points"), (COLORS_FILE, "colors")):
                values = archive[key_in_block]
                for j, frame in enumerate(archive["index"]):
                    arrays[name][offsets[frame] : offsets[frame + 1]] = values[starts[j] : starts[j + 1]]
    for array in arrays.values():
        array.flush()
    del arrays
    np.save(partial / OFFSETS_FILE, offsets)
    meta = {**key, "num_points": int(offsets[-1]), "dtype": "float32"}
    (partial / META_FILE).write_text(json.dumps(meta, indent=2))
    for block in range(num_blocks):
        _block_path(blocks, block).unlink()
    blocks.rmdir()


def build_hybrid_cloud_cache(
    dataset: LeRobotDataset,
    step: FilterAndFillProcessorStep,
    output_dir: str | Path,
    num_workers: int = 0,
    frames_per_block: int = FRAMES_PER_BLOCK,
) -> Path:
    """Cache every frame's background cloud under ``step``'s settings into ``output_dir`` (module doc)."""
    output_dir = Path(output_dir)
    if output_dir.exists():
        raise FileExistsError(f"--output_dir={output_dir} exists; choose a new folder")
    num_frames = dataset.meta.total_frames
    if len(dataset) != num_frames:
        raise ValueError(
            f"build the cache on the whole dataset ({len(dataset)} of {num_frames} frames loaded)"
        )
    partial = output_dir.with_name(output_dir.name + ".partial")
    key = {"signature": step.cache_signature(), "dataset": dataset_fingerprint(dataset.meta)}
    key_path = partial / KEY_FILE
    if partial.exists() and not key_path.is_file() and any(partial.iterdir()):
        raise FileExistsError(f"{partial} exists and is not a partial hybrid-cloud cache; move it away")
    partial.mkdir(parents=True, exist_ok=True)
    with open(key_path, "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FileExistsError(f"another process is building {partial}") from None
        lock.seek(0)
        stored = lock.read()
        if stored and json.loads(stored) != key:
            raise ValueError(
                f"{partial} holds a partial cache for another dataset or other filter settings; delete it "
                "to start over"
            )
        if not stored:
            lock.write(json.dumps(key))
            lock.flush()
        blocks = partial / BLOCKS_DIR
        blocks.mkdir(exist_ok=True)
        num_blocks = -(-num_frames // frames_per_block)
        todo = [block for block in range(num_blocks) if not _block_path(blocks, block).is_file()]
        done = num_frames - sum(
            min((b + 1) * frames_per_block, num_frames) - b * frames_per_block for b in todo
        )
        loader = torch.utils.data.DataLoader(
            _BlockClouds(dataset, step, todo, frames_per_block),
            batch_size=None,
            num_workers=num_workers,
            collate_fn=_unchanged,
        )
        with tqdm(total=num_frames, initial=done, desc="hybrid clouds", unit="frame") as bar:
            for block, index, counts, points, colors in loader:
                temporary = blocks / f"block-{block:06d}.tmp"
                with open(temporary, "wb") as file:
                    np.savez(file, index=index, counts=counts, points=points, colors=colors)
                os.replace(temporary, _block_path(blocks, block))
                bar.update(len(index))
        _finalize(partial, num_blocks, num_frames, key)
    key_path.unlink()
    partial.rename(output_dir)
    return output_dir
