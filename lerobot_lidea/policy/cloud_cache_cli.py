"""``python -m lerobot_lidea.policy.cloud_cache_cli``: build a dataset's hybrid-cloud cache.

    python -m lerobot_lidea.policy.cloud_cache_cli --dataset.repo_id=local/stack50 \\
        --dataset.root=data/stack50 --train_config=configs/lidea_sim.yaml --output_dir=cache/stack50_clouds

then train with the same settings and ``--policy.hybrid_cloud_cache=cache/stack50_clouds``. The filter
settings come from ``--train_config`` (a ``lerobot-train`` config file, plus any ``--policy.*`` flags), from
``--policy_path`` (a pretrained policy folder) or from ``--policy.*`` flags alone. The cache itself (layout,
keys, resume) is :mod:`lerobot_lidea.processors.cloud_cache`; this command sits in the policy layer because
it turns a policy config into the filter-and-fill step.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import draccus

from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.processors.cloud_cache import BUILD_COMMAND, build_hybrid_cloud_cache
from lerobot_lidea.utils.cli import UsageError, command

PROG = BUILD_COMMAND


@dataclass
class CloudCacheDatasetConfig:
    repo_id: str
    root: str | None = None


@dataclass
class CloudCacheConfig:
    """The command's flags (module doc)."""

    dataset: CloudCacheDatasetConfig
    output_dir: Path
    policy: LideaConfig = field(default_factory=lambda: LideaConfig(device="cpu", push_to_hub=False))
    # A lerobot-train config file (YAML/JSON, e.g. configs/lidea_sim.yaml): its policy + any --policy.* flags.
    train_config: Path | None = None
    # A pretrained policy folder (its config.json).
    policy_path: Path | None = None
    num_workers: int = 0  # processes filtering frames

    def __post_init__(self) -> None:
        if self.num_workers < 0:
            raise ValueError(f"--num_workers must be >= 0, got {self.num_workers}")
        if self.train_config is not None and self.policy_path is not None:
            raise ValueError("--train_config and --policy_path are exclusive: give one")


def resolve_policy(cfg: CloudCacheConfig, argv: Sequence[str]) -> LideaConfig:
    """The policy config whose filter-and-fill settings the cache is built with."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.configs.train import TrainPipelineConfig

    if cfg.policy_path is not None:
        if not (cfg.policy_path / "config.json").is_file():
            raise FileNotFoundError(f"--policy_path={cfg.policy_path}: no config.json in that folder")
        policy = PreTrainedConfig.from_pretrained(str(cfg.policy_path))
        source = f"--policy_path={cfg.policy_path}"
    elif cfg.train_config is not None:
        if not cfg.train_config.is_file():
            raise FileNotFoundError(f"--train_config={cfg.train_config}: no such file")
        policy_flags = [a for a in argv if a.startswith("--policy.")]
        policy = draccus.parse(
            TrainPipelineConfig,
            str(cfg.train_config),
            args=[f"--dataset.repo_id={cfg.dataset.repo_id}", *policy_flags],
        ).policy
        source = f"--train_config={cfg.train_config}"
    else:
        return cfg.policy
    if not isinstance(policy, LideaConfig):
        raise UsageError(f"{source} is not a lidea policy (type {getattr(policy, 'type', None)!r})")
    return policy


@command(PROG)
def main(argv: Sequence[str] | None = None) -> None:
    from lerobot.datasets import LeRobotDataset

    from lerobot_lidea.policy.processor_lidea import make_filter_and_fill_step

    logging.basicConfig(level=logging.INFO)
    argv = list(sys.argv[1:] if argv is None else argv)
    cfg = draccus.parse(CloudCacheConfig, args=argv)
    policy = resolve_policy(cfg, argv)
    if cfg.dataset.root is not None and not (Path(cfg.dataset.root) / "meta" / "info.json").is_file():
        raise FileNotFoundError(
            f"--dataset.root={cfg.dataset.root}: not a LeRobot dataset (no meta/info.json)"
        )
    dataset = LeRobotDataset(cfg.dataset.repo_id, root=cfg.dataset.root)
    step = make_filter_and_fill_step(policy, training=False)
    out = build_hybrid_cloud_cache(dataset, step, cfg.output_dir, cfg.num_workers)
    logging.info(f"wrote {out} ({dataset.meta.total_frames} frames)")


if __name__ == "__main__":
    main()
