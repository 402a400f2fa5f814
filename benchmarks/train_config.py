"""Shared by the policy benchmarks: dataset and preset arguments, and the `lerobot-train` config built."""

from __future__ import annotations

import argparse
from pathlib import Path

import draccus
from lerobot.configs.train import TrainPipelineConfig

REPO = Path(__file__).resolve().parents[1]


def dataset_parser(description: str) -> argparse.ArgumentParser:
    """``--root``, ``--repo_id`` (a demo dataset) and ``--config_path`` (default: the sim preset)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--root", required=True)
    parser.add_argument("--repo_id", required=True)
    parser.add_argument("--config_path", default=str(REPO / "configs" / "lidea_sim.yaml"))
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
