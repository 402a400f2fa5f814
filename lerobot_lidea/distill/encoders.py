"""The two encoders of a distillation run (the frozen teacher, the trainable student) and a tiny random DINOv3
for tests and CPU presets; loading and the token split are ``lerobot_lidea.vision.dinov3``'s."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

from transformers import DINOv3ViTModel

from lerobot_lidea.vision.dinov3 import load_encoder, random_dinov3, save_encoder


def load_teacher(name_or_path: str | Path) -> DINOv3ViTModel:
    """The frozen teacher: ``eval()`` (no RoPE jitter, no drop-path) and ``requires_grad=False``."""
    teacher = load_encoder(name_or_path)
    teacher.eval()
    teacher.requires_grad_(False)
    return teacher


def make_student(teacher: DINOv3ViTModel, pos_embed_rescale: float | None) -> DINOv3ViTModel:
    """A trainable copy of ``teacher`` with its own config (``pos_embed_rescale=None``: no RoPE jitter)."""
    student = copy.deepcopy(teacher)
    student.config.pos_embed_rescale = pos_embed_rescale
    student.requires_grad_(True)
    student.train()
    return student


def make_tiny_dinov3(
    path: str | Path,
    *,
    patch_size: int = 8,
    hidden_size: int = 64,
    num_hidden_layers: int = 2,
    num_attention_heads: int = 2,
    intermediate_size: int = 128,
    num_register_tokens: int = 4,
    seed: int = 0,
) -> Path:
    """Writes a tiny random DINOv3 ViT folder (for tests, CPU presets and demos; 4 registers, as released)
    and returns its path."""
    model = random_dinov3(
        {
            "patch_size": patch_size,
            "hidden_size": hidden_size,
            "num_hidden_layers": num_hidden_layers,
            "num_attention_heads": num_attention_heads,
            "intermediate_size": intermediate_size,
            "num_register_tokens": num_register_tokens,
            "image_size": 8 * patch_size,
        },
        seed,
    )
    save_encoder(model, path)
    return Path(path)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m lerobot_lidea.distill.encoders OUTPUT_DIR  (writes a tiny DINOv3)")
    print(make_tiny_dinov3(sys.argv[1]))
