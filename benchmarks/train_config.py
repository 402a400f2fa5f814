"""Shared by the policy benchmarks: dataset and preset arguments, the `lerobot-train` config built, and the
dataset's frames pre-processed once (optionally cached in a file)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import draccus
import torch
from lerobot.configs.train import TrainPipelineConfig
from lerobot.utils.constants import ACTION

from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.policy.dense_features_step import dense_features_key

REPO = Path(__file__).resolve().parents[1]


def dataset_parser(description: str, frames_cache: bool = False) -> argparse.ArgumentParser:
    """``--root``, ``--repo_id`` (a demo dataset), ``--config_path`` (default: the sim preset) and, with
    ``frames_cache``, ``--frames_cache`` (see ``preprocessed_frames``)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--root", required=True)
    parser.add_argument("--repo_id", required=True)
    parser.add_argument("--config_path", default=str(REPO / "configs" / "lidea_sim.yaml"))
    if frames_cache:
        parser.add_argument(
            "--frames_cache",
            type=Path,
            default=None,
            help="file keeping the pre-processed frames for the next run with the same pre-processing",
        )
    return parser


def train_config(args: argparse.Namespace, overrides: list[str], *fixed: str) -> TrainPipelineConfig:
    """The preset on the dataset, on CPU, with ``fixed`` flags and then the user's ``lerobot-train`` flags."""
    return draccus.parse(
        TrainPipelineConfig,
        args.config_path,
        args=[
            f"--dataset.repo_id={args.repo_id}",
            f"--dataset.root={args.root}",
            "--policy.device=cpu",
            *fixed,
            *[o for o in overrides if o != "--"],
        ],
    )


def model_input_keys(policy: LideaConfig) -> list[str]:
    """The pre-processed keys the LIDEA model reads (besides the action)."""
    return [
        contract.POINTCLOUD_KEY,
        contract.POINTCLOUD_MASK_KEY,
        dense_features_key(policy.camera),
        policy.depth_key,
        contract.intrinsics_key(policy.camera),
        contract.extrinsics_key(policy.camera),
        contract.EMBODIMENT_KEY,
        contract.STATE_KEY,
    ]


def preprocessed_frames(args: argparse.Namespace, dataset, preprocessor, keys: list[str]) -> dict:
    """Every frame through the pre-processor once: ``keys``, the action chunk and ``frame_index`` (N, ...).

    With ``--frames_cache`` the result is kept in that file (written whole, then renamed) and reused by a run
    with the same dataset and pre-processor; a cache made with another one is an error.
    """
    step_configs = [step.get_config() for step in preprocessor.steps if hasattr(step, "get_config")]
    fingerprint = repr((str(args.root), args.repo_id, step_configs))
    cache = args.frames_cache
    if cache is not None and cache.exists():
        frames = torch.load(cache)
        if frames.pop("fingerprint") != fingerprint:
            raise SystemExit(f"--frames_cache {cache}: made from another dataset or pre-processor")
        print(f"loaded {len(frames[ACTION])} pre-processed frames from {cache}")
        return frames
    start = time.perf_counter()
    store: dict[str, list] = {key: [] for key in [*keys, ACTION, "frame_index"]}
    for batch in torch.utils.data.DataLoader(dataset, batch_size=32, num_workers=1):
        with torch.no_grad():
            observation = preprocessor({k: v for k, v in batch.items() if k != ACTION})
        for key in keys:
            store[key].append(observation[key])
        store[ACTION].append(batch[ACTION])
        store["frame_index"].append(batch["frame_index"])
    frames = {key: torch.cat(values) for key, values in store.items()}
    print(f"pre-processed {len(frames[ACTION])} frames in {time.perf_counter() - start:.0f} s")
    if cache is not None:
        partial = cache.with_suffix(".partial")
        torch.save({**frames, "fingerprint": fingerprint}, partial)
        partial.rename(cache)
    return frames
