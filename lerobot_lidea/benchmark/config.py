"""Draccus configuration of ``lidea-benchmark`` (presets ``configs/benchmark_*.yaml``).

Every field is a flag (``--policy.steps=4000``, ``--data.num_workers=2``). Seeds: robot demo i uses
``data.robot_seed + i``, human demo i ``data.human_seed + i`` (OOD human demos ``data.ood_human_seed + i``),
pair sequence i of distillation stage s ``encoders.stage<s>_seed + i``, evaluation episode i
``eval_seed + i``; all these ranges must be disjoint, so no demonstration ever shares a scene with an
evaluation episode.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml

from lerobot_lidea.sim.tasks import TASKS
from lerobot_lidea.utils.cli import UsageError

PRESETS = Path(__file__).resolve().parents[1] / "configs"  # also the repository's configs/ (a symlink)
# Fields that select what to run or where, not what a cell measures: left out of the output fingerprint.
NOT_FINGERPRINTED = ("output_dir", "cells")
# Policy flags the benchmark sets per cell (not allowed in policy.extra_args).
CELL_POLICY_FLAGS = (
    "--policy.vision_backbone",
    "--policy.human_encoder",
    "--policy.robot_encoder",
    "--policy.filter_robot",
    "--policy.filter_human",
    "--policy.fill_gripper",
    "--policy.human_sampling_ratio",
)


@dataclass
class DataConfig:
    """Scripted demonstrations (``lidea-sim-demos``)."""

    task: str = "stack"
    robot_demos_few: int = 10
    robot_demos_all: int = 50
    human_demos: int = 40
    image_width: int = 128
    image_height: int = 96
    robot_seed: int = 0
    human_seed: int = 10_000
    ood_human_seed: int = 20_000
    num_workers: int = 1


@dataclass
class EncodersConfig:
    """E_H (the teacher), and E_P / E_R distilled from it (``lidea-sim-pairs`` + ``lidea-distill``)."""

    # E_H: a local transformers DINOv3 folder or a hub id; None = the policy preset's vision backbone (its
    # seeded random-init model is written to <output_dir>/encoders/teacher). Patch size 16.
    teacher: str | None = None
    # A lidea-distill stage-0 preset (e.g. distill_pretrain_tiny.yaml): E_H is then pre-trained here,
    # self-supervised, on the human demos' frames, starting from the random-init backbone (a random ViT's
    # features carry little scene information). None = the random-init backbone itself. Ignored with
    # --encoders.teacher or a pretrained policy backbone.
    teacher_pretrain_preset: str | None = None
    # Ready-made E_P / E_R folders instead of distilling them here (None = distil).
    stage1: str | None = None
    stage2: str | None = None
    # lidea-distill presets of the two stages (the paper-scale ones differ: distill_stage<s>_vitb16.yaml).
    stage1_preset: str = str(PRESETS / "distill_tiny.yaml")
    stage2_preset: str = str(PRESETS / "distill_tiny.yaml")
    steps: int | None = None  # both stages; None = each preset's
    batch_size: int | None = None
    seed: int = 1000
    pairs_frames: int = 512
    frames_per_sequence: int = 8
    pairs_width: int = 64
    pairs_height: int = 64
    stage1_seed: int = 30_000
    stage2_seed: int = 40_000
    extra_args: list[str] = field(default_factory=list)  # more lidea-distill flags, verbatim


@dataclass
class PolicyRunConfig:
    """``lerobot-train`` of every cell."""

    preset: str = str(PRESETS / "lidea_sim.yaml")
    device: str = "cpu"
    # None = the preset's own value (LeRobot's default where the preset has none).
    steps: int | None = None
    batch_size: int | None = None
    seed: int | None = None
    human_sampling_ratio: float | None = 0.5  # cells with both embodiments; None = as sampled
    # Training processes per cell: > 1 runs `lerobot-train` under `accelerate launch`, data-parallel, with
    # `batch_size` per process (docs/performance.md: on the 2-core CPU two processes of 8 run 1.4x faster
    # than one of 16).
    num_processes: int = 1
    extra_args: list[str] = field(default_factory=list)  # more lerobot-train flags, verbatim


@dataclass
class EvalRunConfig:
    """``lerobot-eval`` of every cell (episodes and seed: the top-level ``eval_episodes`` / ``eval_seed``)."""

    batch_size: int = 1
    episode_length: int | None = None  # control steps; None = the task's
    extra_args: list[str] = field(default_factory=list)  # more lerobot-eval flags, verbatim


@dataclass
class BenchmarkConfig:
    output_dir: str = "outputs/benchmark"
    cells: str = ""  # comma-separated subset, e.g. robot_10,robot_50; empty = every cell
    eval_seed: int = 100_000
    eval_episodes: int = 50
    data: DataConfig = field(default_factory=DataConfig)
    encoders: EncodersConfig = field(default_factory=EncodersConfig)
    policy: PolicyRunConfig = field(default_factory=PolicyRunConfig)
    eval: EvalRunConfig = field(default_factory=EvalRunConfig)

    def validate(self) -> None:
        """UsageError naming the flag."""
        if self.data.task not in TASKS:
            raise UsageError(f"--data.task: unknown task {self.data.task!r}; available: {sorted(TASKS)}")
        for flag, value, minimum in (
            ("--eval_episodes", self.eval_episodes, 1),
            ("--data.robot_demos_few", self.data.robot_demos_few, 1),
            ("--data.human_demos", self.data.human_demos, 1),
            ("--data.num_workers", self.data.num_workers, 1),
            ("--encoders.steps", self.encoders.steps, 1),
            ("--encoders.batch_size", self.encoders.batch_size, 1),
            ("--encoders.pairs_frames", self.encoders.pairs_frames, 1),
            ("--encoders.frames_per_sequence", self.encoders.frames_per_sequence, 1),
            ("--policy.steps", self.policy.steps, 1),
            ("--policy.batch_size", self.policy.batch_size, 1),
            ("--policy.num_processes", self.policy.num_processes, 1),
            ("--eval.batch_size", self.eval.batch_size, 1),
        ):
            if value is not None and value < minimum:
                raise UsageError(f"{flag} must be >= {minimum}, got {value}")
        if self.data.robot_demos_all <= self.data.robot_demos_few:
            raise UsageError(
                f"--data.robot_demos_all ({self.data.robot_demos_all}) must exceed --data.robot_demos_few "
                f"({self.data.robot_demos_few})"
            )
        ratio = self.policy.human_sampling_ratio
        if ratio is not None and not 0.0 <= ratio <= 1.0:
            raise UsageError(f"--policy.human_sampling_ratio must be in [0, 1], got {ratio}")
        self.policy.preset = resolve_preset(self.policy.preset, "--policy.preset")
        for stage in (1, 2):
            flag, attribute = f"--encoders.stage{stage}_preset", f"stage{stage}_preset"
            setattr(self.encoders, attribute, resolve_preset(getattr(self.encoders, attribute), flag))
        if self.encoders.teacher_pretrain_preset is not None:
            self.encoders.teacher_pretrain_preset = resolve_preset(
                self.encoders.teacher_pretrain_preset, "--encoders.teacher_pretrain_preset"
            )
        for argument in self.policy.extra_args:
            if argument.split("=")[0] in CELL_POLICY_FLAGS:
                raise UsageError(
                    f"--policy.extra_args: {argument.split('=')[0]} is set per cell by the benchmark"
                )
        self._check_seeds()

    def seed_ranges(self) -> dict[str, tuple[int, int]]:
        """First and last seed of every seeded source (inclusive)."""
        d, e = self.data, self.encoders
        sequences = math.ceil(e.pairs_frames / e.frames_per_sequence)
        return {
            "--data.robot_seed": (d.robot_seed, d.robot_seed + d.robot_demos_all - 1),
            "--data.human_seed": (d.human_seed, d.human_seed + d.human_demos - 1),
            "--data.ood_human_seed": (d.ood_human_seed, d.ood_human_seed + d.human_demos - 1),
            "--encoders.stage1_seed": (e.stage1_seed, e.stage1_seed + sequences - 1),
            "--encoders.stage2_seed": (e.stage2_seed, e.stage2_seed + sequences - 1),
            "--eval_seed": (self.eval_seed, self.eval_seed + self.eval_episodes - 1),
        }

    def _check_seeds(self) -> None:
        ranges = sorted(self.seed_ranges().items(), key=lambda item: item[1])
        for (flag_a, (lo_a, hi_a)), (flag_b, (lo_b, _)) in zip(ranges, ranges[1:], strict=False):
            if lo_b <= hi_a:
                raise UsageError(
                    f"{flag_b}: seeds {lo_b}.. overlap the seeds {lo_a}..{hi_a} of {flag_a}; "
                    "demonstration, pair and evaluation seeds must be disjoint"
                )

    def fingerprint_fields(self) -> dict:
        """The fields a cell's result depends on: everything but ``output_dir`` and ``cells``, the presets by
        their content's SHA-256 (an edited preset is a different config)."""
        fields = {k: v for k, v in asdict(self).items() if k not in NOT_FINGERPRINTED}
        presets = [("policy", "preset"), ("encoders", "stage1_preset"), ("encoders", "stage2_preset")]
        # Off = absent, so that folders made before an option existed keep their fingerprint.
        if fields["policy"]["num_processes"] == 1:
            del fields["policy"]["num_processes"]
        if fields["encoders"]["teacher_pretrain_preset"] is None:
            del fields["encoders"]["teacher_pretrain_preset"]
        else:
            presets.append(("encoders", "teacher_pretrain_preset"))
        for section, key in presets:
            preset = Path(fields[section][key])
            fields[section][key] = {
                "name": preset.name,
                "sha256": hashlib.sha256(preset.read_bytes()).hexdigest(),
            }
        return fields

    def fingerprint(self) -> str:
        canonical = json.dumps(self.fingerprint_fields(), sort_keys=True)
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def resolve_preset(path: str, flag: str) -> str:
    """Absolute path of a preset: as given, else the package's own ``configs/`` file of that name."""
    for candidate in (Path(path), PRESETS / Path(path).name):
        if candidate.is_file():
            return str(candidate.resolve())
    raise UsageError(f"{flag}: no such file {path} (nor {PRESETS / Path(path).name})")


def preset_value(preset: str, key: str) -> object:
    """A top-level value of a ``lerobot-train`` preset (None if it has none)."""
    return (yaml.safe_load(Path(preset).read_text()) or {}).get(key)


def policy_preset_backbone(preset: str) -> tuple[str, dict, int]:
    """(vision_backbone, random_vision_config, random_vision_seed) of a ``lerobot-train`` preset's policy."""
    from lerobot_lidea.policy.configuration_lidea import LideaConfig

    policy = (yaml.safe_load(Path(preset).read_text()) or {}).get("policy", {})
    defaults = LideaConfig.__dataclass_fields__
    return (
        policy.get("vision_backbone", defaults["vision_backbone"].default),
        policy.get("random_vision_config", defaults["random_vision_config"].default_factory()),
        int(policy.get("random_vision_seed", defaults["random_vision_seed"].default)),
    )
