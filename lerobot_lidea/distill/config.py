"""Draccus configuration of ``lidea-distill`` (transitive DINOv3 feature distillation, stages 1 and 2, and the
self-supervised pre-training of a teacher, stage 0).

Presets live in ``configs/distill_*.yaml`` and are loaded with ``--config_path=...``; every field can be
overridden on the command line (``--crops.n_local=4``). Defaults follow DINOv3 (docs/distillation.md lists the
deviations).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from lerobot_lidea.utils.flags import check_fraction, check_min, check_positive

HeadMode = Literal["warmup", "feature"]


@dataclass
class PairsConfig:
    """A paired LeRobotDataset in the data contract's pair layout (``contract.pair_features``); for stage 0
    any LeRobotDataset with the image feature ``image_key``."""

    repo_id: str = ""
    # Local dataset folder; ``None`` means ``$HF_LEROBOT_HOME/<repo_id>`` (or a Hub download when online).
    root: str | None = None
    # Subset of episode indices (``None`` = all).
    episodes: list[int] | None = None
    # Stage 0 only: the image feature to pre-train on, e.g. observation.images.front of lidea-sim-demos data.
    image_key: str = ""


@dataclass
class CropsConfig:
    """Multi-crop views: the teacher always sees the full teacher-domain image, the student crops."""

    # (height, width) the full teacher image is resized to; multiples of the patch size.
    teacher_size: tuple[int, int] = (224, 224)
    global_size: int = 224
    local_size: int = 96
    n_global: int = 2
    n_local: int = 8
    global_scale: tuple[float, float] = (0.32, 1.0)
    local_scale: tuple[float, float] = (0.05, 0.32)
    aspect_ratio: tuple[float, float] = (3 / 4, 4 / 3)
    # Probability that a local crop is a Region-of-Interaction crop (stage 1 only; must be 0 for stage 2
    # whenever there are local crops).
    roi_prob: float = 0.5
    # Extra context around the RoI box: the crop side is at least (1 + roi_margin) x the box side.
    roi_margin: float = 0.25
    # 0 = RoInt crops exactly centred on the box, 1 = anywhere as long as the box stays inside the crop.
    roi_jitter: float = 0.5
    # Photometric augmentation of student crops (DINO recipe); no flips: they break pixel-paired targets.
    color_jitter_prob: float = 0.8
    brightness: float = 0.4
    contrast: float = 0.4
    saturation: float = 0.2
    hue: float = 0.1
    grayscale_prob: float = 0.2
    # Gaussian-blur probability of global crop 1, the other global crops, and local crops.
    blur_prob: tuple[float, float, float] = (1.0, 0.1, 0.5)
    solarize_prob: float = 0.2  # second global crop only

    def __post_init__(self) -> None:
        for name in ("global_size", "local_size", "n_global"):
            check_min(getattr(self, name), f"--crops.{name}", 1)
        check_min(self.n_local, "--crops.n_local", 0)
        for side in self.teacher_size:
            check_min(side, "--crops.teacher_size", 1)
        for name in ("roi_prob", "color_jitter_prob", "grayscale_prob", "solarize_prob", "roi_jitter"):
            check_fraction(getattr(self, name), f"--crops.{name}")
        for probability in self.blur_prob:
            check_fraction(probability, "--crops.blur_prob")
        for name in ("roi_margin", "brightness", "contrast", "saturation"):
            check_min(getattr(self, name), f"--crops.{name}", 0, integer=False)
        if not 0.0 <= self.hue <= 0.5:
            raise ValueError(f"--crops.hue must be in [0, 0.5], got {self.hue!r}")
        for name in ("global_scale", "local_scale", "aspect_ratio"):
            low, high = getattr(self, name)
            if not 0 < check_positive(low, f"--crops.{name}") <= high:
                raise ValueError(
                    f"--crops.{name} must be (low, high) with 0 < low <= high, got {(low, high)}"
                )


@dataclass
class LossConfig:
    """L = dino_weight * L_DINO + ibot_weight * L_iBOT + koleo_weight * L_KoLeo (DINOv3 definitions)."""

    dino_weight: float = 1.0
    ibot_weight: float = 1.0
    koleo_weight: float = 0.1
    student_temp: float = 0.1
    teacher_temp: float = 0.07
    # Teacher temperature at the start of the head warm-up, raised linearly to ``teacher_temp`` over it.
    warmup_teacher_temp: float = 0.04
    sinkhorn_iterations: int = 3
    # iBOT block masking of the student's global crops.
    mask_probability: float = 0.5
    mask_ratio: tuple[float, float] = (0.1, 0.5)
    mask_min_patches: int = 4

    def __post_init__(self) -> None:
        for name in ("dino_weight", "ibot_weight", "koleo_weight"):
            check_min(getattr(self, name), f"--loss.{name}", 0, integer=False)
        for name in ("student_temp", "teacher_temp", "warmup_teacher_temp"):
            check_positive(getattr(self, name), f"--loss.{name}")
        check_min(self.sinkhorn_iterations, "--loss.sinkhorn_iterations", 0)
        check_min(self.mask_min_patches, "--loss.mask_min_patches", 0)
        check_fraction(self.mask_probability, "--loss.mask_probability")
        low, high = (check_fraction(ratio, "--loss.mask_ratio") for ratio in self.mask_ratio)
        if low > high:
            raise ValueError(f"--loss.mask_ratio must be (low, high) with low <= high, got {self.mask_ratio}")


@dataclass
class HeadConfig:
    """DINO/iBOT prototype heads (``head_mode=warmup``); unused by the head-free ``head_mode=feature``."""

    n_prototypes: int = 65536
    ibot_n_prototypes: int = 65536
    bottleneck_dim: int = 256
    hidden_dim: int = 2048
    n_layers: int = 3
    # Phase 0: both backbones frozen, student heads trained, teacher heads = EMA of student heads. Stage 0
    # has no frozen phase: there it is the teacher-temperature warm-up alone.
    warmup_steps: int = 1000
    # EMA momentum of the teacher heads, cosine-increased to 1 over the warm-up (stage 0: of the teacher's
    # backbone and heads, over the whole run).
    teacher_momentum: float = 0.994

    def __post_init__(self) -> None:
        for name in ("n_prototypes", "ibot_n_prototypes", "bottleneck_dim", "hidden_dim", "n_layers"):
            check_min(getattr(self, name), f"--head.{name}", 1)
        check_min(self.warmup_steps, "--head.warmup_steps", 0)
        check_fraction(self.teacher_momentum, "--head.teacher_momentum")


@dataclass
class OptimConfig:
    head_lr: float = 1e-3
    min_lr_ratio: float = 0.1  # cosine decay floor, relative to the peak lr
    lr_warmup_steps: int = (
        500  # linear warm-up of each group's lr (the backbone's starts after the head warm-up)
    )
    weight_decay: float = 0.04
    betas: tuple[float, float] = (0.9, 0.999)
    layer_decay: float = 0.9
    patch_embed_lr_mult: float = 0.2
    grad_clip: float = 3.0  # max grad norm, applied to the backbone and each head separately

    def __post_init__(self) -> None:
        check_positive(self.head_lr, "--optim.head_lr")
        check_fraction(self.min_lr_ratio, "--optim.min_lr_ratio")
        check_min(self.lr_warmup_steps, "--optim.lr_warmup_steps", 0)
        for name in ("weight_decay", "patch_embed_lr_mult", "grad_clip"):
            check_min(getattr(self, name), f"--optim.{name}", 0, integer=False)
        for beta in self.betas:
            check_fraction(beta, "--optim.betas", below_one=True)
        if check_fraction(self.layer_decay, "--optim.layer_decay") == 0.0:
            raise ValueError(f"--optim.layer_decay must be in (0, 1], got {self.layer_decay!r}")


@dataclass
class WandbConfig:
    """Optional Weights & Biases logging through ``accelerate``'s tracker."""

    enable: bool = False
    project: str = "lidea-distill"
    entity: str | None = None
    mode: str | None = None  # "online", "offline" or "disabled"


@dataclass
class DistillConfig:
    # 1: teacher E_H (human images) -> student E_P (pseudo-robot); 2: E_P (pseudo-robot) -> E_R (robot);
    # 0: self-supervised pre-training on one image stream, the teacher an EMA of the student (DINOv3 recipe).
    stage: int = 1
    # Hub id or local `transformers` DINOv3 ViT folder; the student is initialised from the same weights (in
    # stage 0 this is only the initialisation: the teacher then follows the student).
    teacher: str = ""
    pairs: PairsConfig = field(default_factory=PairsConfig)
    output_dir: str = ""
    steps: int = 10000
    batch_size: int = 64  # pairs per device and step
    lr: float = 2e-5  # peak backbone lr, before layer decay
    head_mode: HeadMode = "warmup"
    head: HeadConfig = field(default_factory=HeadConfig)
    crops: CropsConfig = field(default_factory=CropsConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    # RoPE coordinate rescaling of the student in train mode (HF default 2.0 jitters; None = deterministic).
    student_pos_embed_rescale: float | None = None
    # "fp32" = accelerate's "no" (a bare `no` would be read as YAML false).
    mixed_precision: Literal["fp32", "bf16", "fp16"] = "fp32"
    num_workers: int = 4
    seed: int = 1000
    log_freq: int = 20
    save_freq: int = 1000
    resume: bool = False
    wandb: WandbConfig = field(default_factory=WandbConfig)

    def __post_init__(self) -> None:
        check_positive(self.lr, "--lr")
        check_min(self.num_workers, "--num_workers", 0)
        check_min(self.log_freq, "--log_freq", 1)
        check_min(self.save_freq, "--save_freq", 1)
        check_positive(self.student_pos_embed_rescale, "--student_pos_embed_rescale", optional=True)
        if self.stage not in (0, 1, 2):
            raise ValueError(f"--stage must be 0, 1 or 2, got {self.stage!r}")
        if self.stage == 0 and self.head_mode != "warmup":
            raise ValueError(
                "--stage=0 needs --head_mode=warmup: self-distillation without prototype heads collapses"
            )
        if self.stage == 2 and self.crops.roi_prob > 0 and self.crops.n_local > 0:
            raise ValueError(
                "--crops.roi_prob must be 0 for stage 2 (pseudo -> real uses standard multi-crop, "
                "no RoInt crops)"
            )
        if self.steps < 1 or self.batch_size < 1:
            raise ValueError(f"--steps and --batch_size must be >= 1, got {self.steps} and {self.batch_size}")
        if self.loss.koleo_weight > 0 and self.batch_size < 2:
            raise ValueError(
                f"KoLeo (--loss.koleo_weight > 0) needs --batch_size >= 2, got {self.batch_size}"
            )
        if self.head_mode == "warmup" and self.head.warmup_steps >= self.steps:
            raise ValueError(
                f"--head.warmup_steps ({self.head.warmup_steps}) must be smaller than --steps "
                f"({self.steps}): "
                "the student backbone is only trained after the head warm-up"
            )

    def validate_paths(self) -> None:
        """Checks that need the command-line values (not called for presets loaded in isolation)."""
        if not self.teacher:
            raise ValueError("--teacher is required (a hub id or a local transformers DINOv3 model folder)")
        if self.stage == 0 and not self.pairs.image_key:
            raise ValueError("--stage=0 needs --pairs.image_key (e.g. observation.images.front)")
        if not self.pairs.repo_id:
            raise ValueError(
                "--pairs.repo_id is required (use any label, e.g. local/pairs, with --pairs.root)"
            )
        if not self.output_dir:
            raise ValueError("--output_dir is required")

    @property
    def output_path(self) -> Path:
        return Path(self.output_dir)
