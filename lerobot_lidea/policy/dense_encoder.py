"""Frozen DINOv3 ViT (``transformers.DINOv3ViTModel``) as a dense 2D patch-feature encoder.

RGB (B, 3, H, W) in [0, 1] → ``vision.dinov3.encoder_input`` (bicubic antialiased resampling to
``image_size``, as distillation's crops, then ImageNet normalisation) → ViT → patch tokens (after CLS and the
register tokens) as a (B, D, h, w) map, h = H'/16, w = W'/16 (288x512 → 18x32). The encoder is frozen and
always in ``eval()`` (no RoPE jitter, no drop-path), as LIDEA's E_H / E_R are.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from transformers import AutoConfig, DINOv3ViTConfig, DINOv3ViTModel

from lerobot_lidea.policy.configuration_lidea import RANDOM_INIT_BACKBONE
from lerobot_lidea.vision.dinov3 import encode, encoder_input, load_encoder, random_dinov3


def build_dinov3(
    source: str, random_config: dict | None = None, seed: int = 0, argument: str = "vision_backbone"
):
    """A DINOv3 ViT from a hub id / local ``transformers`` folder, or ``"random-init"``: a seeded random model
    built from ``random_config`` (``DINOv3ViTConfig`` fields), identical for identical (config, seed)."""
    if source != RANDOM_INIT_BACKBONE:
        model = load_encoder(source, argument=f"--policy.{argument}")
    else:
        if not random_config:
            raise ValueError(f"--policy.{argument}={RANDOM_INIT_BACKBONE!r} needs `random_vision_config`")
        model = random_dinov3(random_config, seed)
    model.config.pos_embed_rescale = None  # no train-mode RoPE jitter: deterministic features
    return model


class DenseImageEncoder(nn.Module):
    """RGB in [0, 1] → frozen DINOv3 patch features (B, D, h, w)."""

    def __init__(self, model: DINOv3ViTModel, image_size: tuple[int, int]):
        super().__init__()
        patch = model.config.patch_size
        if image_size[0] % patch or image_size[1] % patch:
            raise ValueError(f"image_size {tuple(image_size)} must be a multiple of the patch size {patch}")
        self.model = model.requires_grad_(False).eval()
        self.image_size = tuple(image_size)

    @property
    def feature_dim(self) -> int:
        return self.model.config.hidden_size

    @property
    def grid_hw(self) -> tuple[int, int]:
        patch = self.model.config.patch_size
        return self.image_size[0] // patch, self.image_size[1] // patch

    def train(self, mode: bool = True) -> DenseImageEncoder:
        """Frozen: stays in eval mode whatever the caller asks."""
        return super().train(False)

    @torch.no_grad()
    def forward(self, rgb: Tensor) -> Tensor:
        if rgb.dim() != 4 or rgb.shape[1] != 3:
            raise ValueError(f"expected RGB images (B, 3, H, W) in [0, 1], got shape {tuple(rgb.shape)}")
        return encode(self.model, encoder_input(rgb.float(), self.image_size)).patch_map()


def backbone_feature_dim(source: str, random_config: dict | None = None) -> int:
    """Width D of ``source``'s patch features, read from its config (no weights are loaded)."""
    if source == RANDOM_INIT_BACKBONE:
        return int((random_config or {}).get("hidden_size", DINOv3ViTConfig().hidden_size))
    try:
        return int(AutoConfig.from_pretrained(source).hidden_size)
    except OSError as error:
        raise FileNotFoundError(
            f"cannot read the config of vision backbone {source!r} (a hub id needs the network or a cached "
            f"copy; or pass a local folder, or set --policy.vision_feature_dim): {error}"
        ) from error
