"""The paper's feature-alignment analysis of a distilled encoder (sequence similarity curves and patch PCA).

For every paired sequence, the cosine similarity between the first frame's global (CLS) feature and the
features of all frames ``t`` is computed for three conditions (stage 1 names; stage 2 reads pseudo-robot ->
robot):

* ``in_sequence``: ``E_P(I_P[0])`` vs ``E_P(I_P[t])`` -- the upper bound, the student domain's own
  consistency;
* ``cross_domain_unaligned``: ``DINO(I_H[0])`` vs ``DINO(I_P[t])`` -- the teacher encoder on both domains;
* ``cross_domain_aligned``: ``E_H(I_H[0])`` vs ``E_P(I_P[t])`` -- teacher on its domain, student on its own.

``E_H`` is the frozen teacher, so "unaligned" and "aligned" differ only in the encoder of the student domain.
Also reported: the frame-paired similarity ``cos(teacher(I_H[t]), encoder(I_P[t]))`` before/after (CLS and
per-patch, the features the policy consumes), the same per-patch similarity over the *differing patches* only
(patches whose pixels differ between the paired frames by more than ``changed_patch_threshold``: in stage 1
the hand or arm, elsewhere both encoders see the same pixels; in stage 2 most patches), and a PCA of the patch
features of one pair (teacher on the human frame, teacher and student on the pseudo-robot frame).
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from transformers import DINOv3ViTModel  # noqa: E402

from lerobot_lidea.dataset import contract  # noqa: E402
from lerobot_lidea.distill.config import PairsConfig  # noqa: E402
from lerobot_lidea.distill.pairs_dataset import check_pair_keys, open_pairs_dataset, pair_image_keys  # noqa: E402
from lerobot_lidea.utils.flags import check_fraction, check_min
from lerobot_lidea.vision.dinov3 import (  # noqa: E402  # noqa: E402
    EncoderTokens,
    encode,
    imagenet_normalised,
    load_encoder,
    resized_image,
)

REPORT_FILE = "align_report.json"
CURVES_FILE = "sequence_similarity.png"
PCA_FILE = "pca_patches.png"
CURVES = ("in_sequence", "cross_domain_unaligned", "cross_domain_aligned")


@dataclass
class AlignReportConfig:
    # Encoder of the teacher domain, also the unaligned baseline (stage 1: the pretrained DINOv3 = E_H).
    teacher: str = ""
    # Aligned encoder of the student domain (a lidea-distill DIR/encoder folder or a hub id).
    student: str = ""
    pairs: PairsConfig = field(default_factory=PairsConfig)
    output_dir: str = ""
    # 1 or 2; None infers it from the dataset's image keys.
    stage: int | None = None
    # Image key of the student domain instead of the stage's own, e.g. observation.images.robot on stage-1
    # triplets (`lidea-sim-pairs --real_like_robot=true`) to check E_H(human) ~ E_R(robot) after both stages.
    student_image_key: str | None = None
    # (height, width) the encoders see; None = the dataset's image size floored to the patch size.
    image_size: tuple[int, int] | None = None
    max_episodes: int = 32
    max_frames: int | None = None
    # Pair shown in the PCA figure: the middle frame of this (loaded) sequence.
    pca_sequence: int = 0
    # Mean absolute pixel difference (RGB in [0, 1]) above which a patch counts as differing.
    changed_patch_threshold: float = 0.05
    batch_size: int = 32
    device: str = "cuda" if torch.cuda.is_available() else "cpu"

    def __post_init__(self) -> None:
        if self.stage not in (None, 1, 2):
            raise ValueError(f"--stage must be 1, 2 or omitted, got {self.stage!r}")
        check_min(self.max_episodes, "--max_episodes", 1)
        check_min(self.max_frames, "--max_frames", 1, optional=True)
        check_min(self.pca_sequence, "--pca_sequence", 0)
        check_min(self.batch_size, "--batch_size", 1)
        check_fraction(self.changed_patch_threshold, "--changed_patch_threshold")
        for side in self.image_size or ():
            check_min(side, "--image_size", 1)


def load_sequences(cfg: AlignReportConfig) -> tuple[list[dict[str, torch.Tensor]], tuple[str, str]]:
    """The first ``max_episodes`` sequences as ``{key: (T, 3, H, W) float [0, 1]}`` (up to ``max_frames``)."""
    dataset = open_pairs_dataset(cfg.pairs)
    stage = cfg.stage or (1 if contract.PAIR_HUMAN_KEY in dataset.meta.features else 2)
    keys = pair_image_keys(stage)
    if cfg.student_image_key is not None:
        keys = (keys[0], cfg.student_image_key)
    check_pair_keys(dataset, keys, stage)
    episode_of_row = dataset.hf_dataset.select_columns(["episode_index"])["episode_index"]
    frames: dict[int, dict[str, list[torch.Tensor]]] = defaultdict(lambda: defaultdict(list))
    for index, episode_tensor in enumerate(episode_of_row):
        episode = int(episode_tensor)
        if episode not in frames and len(frames) == cfg.max_episodes:
            break
        if cfg.max_frames is not None and len(frames[episode][keys[0]]) >= cfg.max_frames:
            continue
        item = dataset[index]
        for key in keys:
            frames[episode][key].append(item[key])
    sequences = [{key: torch.stack(images) for key, images in episode.items()} for episode in frames.values()]
    return sequences, keys


@torch.no_grad()
def _encode_all(model: DINOv3ViTModel, inputs: torch.Tensor, batch_size: int) -> EncoderTokens:
    """Tokens of ``(T, 3, H, W)`` encoder inputs (resized and normalised), ``batch_size`` at a time."""
    device = next(model.parameters()).device
    outputs = [encode(model, chunk.to(device)) for chunk in inputs.split(batch_size)]
    return EncoderTokens(
        cls=torch.cat([out.cls for out in outputs]).float().cpu(),
        patches=torch.cat([out.patches for out in outputs]).float().cpu(),
        grid_hw=outputs[0].grid_hw,
    )


def changed_patches(
    images_a: torch.Tensor, images_b: torch.Tensor, patch: int, threshold: float
) -> torch.Tensor:
    """``(T, h * w)`` bool: patches whose mean absolute pixel difference between the paired frames exceeds
    ``threshold`` (``(T, 3, H, W)`` float [0, 1] images of the encoder's input size)."""
    difference = (images_a - images_b).abs().mean(dim=1, keepdim=True)
    return (F.avg_pool2d(difference, patch) > threshold).flatten(1)


def _mean_curve(curves: list[torch.Tensor]) -> list[float]:
    """Per-frame mean over sequences of different lengths (frame ``t`` over the sequences that reach it)."""
    length = max(len(curve) for curve in curves)
    return [
        float(torch.stack([curve[t] for curve in curves if len(curve) > t]).mean()) for t in range(length)
    ]


def _pca_rgb(features: list[torch.Tensor], grid_hw: tuple[int, int]) -> list[np.ndarray]:
    """Projects each ``(P, D)`` set on the first 3 principal components of all sets jointly, as RGB grids."""
    stacked = torch.cat(features)
    mean = stacked.mean(dim=0, keepdim=True)
    _, _, components = torch.pca_lowrank(stacked - mean, q=3, center=False)
    projected = (stacked - mean) @ components[:, :3]
    low, high = projected.quantile(0.01, dim=0), projected.quantile(0.99, dim=0)
    rgb = ((projected - low) / (high - low).clamp(min=1e-6)).clamp(0, 1)
    return [chunk.reshape(*grid_hw, 3).numpy() for chunk in rgb.split([len(f) for f in features])]


def _write_figure(figure: plt.Figure, path: Path) -> None:
    partial = path.with_name(path.name + ".partial.png")
    figure.savefig(partial, dpi=120, bbox_inches="tight")
    plt.close(figure)
    os.replace(partial, path)


def run_report(cfg: AlignReportConfig) -> dict:
    """Computes the report, writes the JSON and PNGs to ``cfg.output_dir`` and returns the JSON content."""
    for name in ("teacher", "student", "output_dir"):
        if not getattr(cfg, name):
            raise ValueError(f"--{name} is required")
    if not cfg.pairs.repo_id:
        raise ValueError("--pairs.repo_id is required")
    teacher = load_encoder(cfg.teacher, "--teacher").to(cfg.device).eval()
    student = load_encoder(cfg.student, "--student").to(cfg.device).eval()
    sequences, (teacher_key, student_key) = load_sequences(cfg)
    patch = teacher.config.patch_size
    height, width = sequences[0][teacher_key].shape[-2:]
    size_hw = cfg.image_size or (max(patch, height // patch * patch), max(patch, width // patch * patch))

    curves: dict[str, list[torch.Tensor]] = {name: [] for name in CURVES}
    paired_before, paired_after, patches_before, patches_after = [], [], [], []
    changed_before, changed_after, changed_share = [], [], []
    encoded = []
    for sequence in sequences:
        own_images = resized_image(sequence[teacher_key], size_hw)
        other_images = resized_image(sequence[student_key], size_hw)
        other_inputs = imagenet_normalised(other_images)
        teacher_own = _encode_all(teacher, imagenet_normalised(own_images), cfg.batch_size)
        teacher_other = _encode_all(teacher, other_inputs, cfg.batch_size)
        student_other = _encode_all(student, other_inputs, cfg.batch_size)
        encoded.append((teacher_own, teacher_other, student_other))
        curves["in_sequence"].append(F.cosine_similarity(student_other.cls[:1], student_other.cls))
        curves["cross_domain_unaligned"].append(F.cosine_similarity(teacher_own.cls[:1], teacher_other.cls))
        curves["cross_domain_aligned"].append(F.cosine_similarity(teacher_own.cls[:1], student_other.cls))
        paired_before.append(F.cosine_similarity(teacher_own.cls, teacher_other.cls))
        paired_after.append(F.cosine_similarity(teacher_own.cls, student_other.cls))
        patches_before.append(
            F.cosine_similarity(teacher_own.patches, teacher_other.patches, dim=-1).flatten()
        )
        patches_after.append(
            F.cosine_similarity(teacher_own.patches, student_other.patches, dim=-1).flatten()
        )
        changed = changed_patches(own_images, other_images, patch, cfg.changed_patch_threshold).flatten()
        changed_share.append(changed.float())
        changed_before.append(patches_before[-1][changed])
        changed_after.append(patches_after[-1][changed])

    mean_curves = {name: _mean_curve(values) for name, values in curves.items()}
    summary = {f"{name}_mean": float(np.mean(values)) for name, values in mean_curves.items()}
    gap_before = summary["in_sequence_mean"] - summary["cross_domain_unaligned_mean"]
    gap_after = summary["in_sequence_mean"] - summary["cross_domain_aligned_mean"]
    summary["gap_closed_fraction"] = 1.0 - gap_after / gap_before if abs(gap_before) > 1e-9 else None
    summary["paired_cosine_unaligned"] = float(torch.cat(paired_before).mean())
    summary["paired_cosine_aligned"] = float(torch.cat(paired_after).mean())
    summary["paired_patch_cosine_unaligned"] = float(torch.cat(patches_before).mean())
    summary["paired_patch_cosine_aligned"] = float(torch.cat(patches_after).mean())
    summary["differing_patch_share"] = float(torch.cat(changed_share).mean())
    has_changed = bool(torch.cat(changed_share).any())
    summary["differing_patch_cosine_unaligned"] = (
        float(torch.cat(changed_before).mean()) if has_changed else None
    )
    summary["differing_patch_cosine_aligned"] = (
        float(torch.cat(changed_after).mean()) if has_changed else None
    )
    report = {
        "teacher": cfg.teacher,
        "student": cfg.student,
        "pairs": {"repo_id": cfg.pairs.repo_id, "root": cfg.pairs.root},
        "domains": {"teacher": teacher_key, "student": student_key},
        "image_size": list(size_hw),
        "num_sequences": len(sequences),
        "frames_per_sequence": [len(sequence[teacher_key]) for sequence in sequences],
        "curves": mean_curves,
        "summary": summary,
    }

    output = Path(cfg.output_dir)
    output.mkdir(parents=True, exist_ok=True)
    _plot_curves(mean_curves, teacher_key, student_key, output / CURVES_FILE)
    pick = min(cfg.pca_sequence, len(sequences) - 1)
    _plot_pca(sequences[pick], encoded[pick], teacher_key, student_key, output / PCA_FILE)
    partial = output / (REPORT_FILE + ".partial")
    partial.write_text(json.dumps(report, indent=2))
    os.replace(partial, output / REPORT_FILE)
    return report


def _short(key: str) -> str:
    return key.removeprefix("observation.images.")


def _plot_curves(curves: dict[str, list[float]], teacher_key: str, student_key: str, path: Path) -> None:
    teacher_name, student_name = _short(teacher_key), _short(student_key)
    labels = {
        "in_sequence": f"in-sequence mean: E({student_name}[0]) vs E({student_name}[t])",
        "cross_domain_unaligned": f"cross-domain, no alignment: E_T({teacher_name}[0]) vs "
        f"E_T({student_name}[t])",
        "cross_domain_aligned": f"cross-domain, aligned: E_T({teacher_name}[0]) vs E_S({student_name}[t])",
    }
    colours = {
        "in_sequence": "tab:blue",
        "cross_domain_unaligned": "tab:purple",
        "cross_domain_aligned": "tab:green",
    }
    figure, axis = plt.subplots(figsize=(7, 4))
    for name, values in curves.items():
        axis.plot(range(len(values)), values, label=labels[name], color=colours[name], linewidth=2)
    axis.set_xlabel("frame t in sequence")
    axis.set_ylabel("cosine similarity to frame 0 (CLS)")
    axis.set_title("Sequence-level feature similarity")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    _write_figure(figure, path)


def _plot_pca(
    sequence: dict[str, torch.Tensor],
    encoded: tuple[EncoderTokens, EncoderTokens, EncoderTokens],
    teacher_key: str,
    student_key: str,
    path: Path,
) -> None:
    frame = len(sequence[teacher_key]) // 2
    teacher_own, teacher_other, student_other = (tokens.patches[frame] for tokens in encoded)
    grid_hw = encoded[0].grid_hw
    pca = _pca_rgb([teacher_own, teacher_other, student_other], grid_hw)
    cos_before = F.cosine_similarity(teacher_own, teacher_other, dim=-1).reshape(grid_hw).numpy()
    cos_after = F.cosine_similarity(teacher_own, student_other, dim=-1).reshape(grid_hw).numpy()
    teacher_name, student_name = _short(teacher_key), _short(student_key)
    panels = [
        (sequence[teacher_key][frame].permute(1, 2, 0).numpy(), f"{teacher_name} image"),
        (sequence[student_key][frame].permute(1, 2, 0).numpy(), f"{student_name} image"),
        (pca[0], f"PCA teacher({teacher_name})"),
        (pca[1], f"PCA teacher({student_name}) (unaligned)"),
        (pca[2], f"PCA student({student_name}) (aligned)"),
        (cos_before, "patch cos, unaligned"),
        (cos_after, "patch cos, aligned"),
    ]
    figure, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 3))
    for axis, (image, title) in zip(axes, panels, strict=True):
        if image.ndim == 2:
            shown = axis.imshow(image, vmin=-1, vmax=1, cmap="viridis")
            figure.colorbar(shown, ax=axis, fraction=0.046)
        else:
            axis.imshow(image, interpolation="nearest")
        axis.set_title(title, fontsize=8)
        axis.axis("off")
    _write_figure(figure, path)
