"""DINOv3 ViT encoders, in one place for distillation and deployment: loading (hub id, local
``transformers`` folder or a seeded random init), the input pipeline (resampling, ImageNet normalisation) and
the token split.

DINOv3 ViTs emit ``[CLS, registers..., patches...]``: the CLS token is index 0 and the patch tokens start at
``1 + config.num_register_tokens`` (4 for the released models, 0 for a default ``DINOv3ViTConfig``).

Input pipeline: float RGB in [0, 1] → bicubic, antialiased resampling (DINOv3's training crops use bicubic) →
clamp to [0, 1] → ImageNet mean / std. Distillation's crops and the policy's frames go through the same
functions, so an encoder is deployed on the resampling it was distilled on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torchvision.transforms import InterpolationMode
from torchvision.transforms.v2 import functional as TF
from transformers import AutoModel, DINOv3ViTConfig, DINOv3ViTImageProcessor, DINOv3ViTModel
from transformers.image_utils import PILImageResampling
from transformers.utils.constants import IMAGENET_DEFAULT_MEAN, IMAGENET_DEFAULT_STD

IMAGENET_MEAN = tuple(IMAGENET_DEFAULT_MEAN)
IMAGENET_STD = tuple(IMAGENET_DEFAULT_STD)
RESAMPLING = InterpolationMode.BICUBIC


@dataclass
class EncoderTokens:
    """Final-LayerNorm outputs of a DINOv3 ViT, split by token type."""

    cls: torch.Tensor  # (B, D)
    patches: torch.Tensor  # (B, h * w, D), row-major over the patch grid
    grid_hw: tuple[int, int]

    def patch_map(self) -> torch.Tensor:
        """Patch tokens as a feature map ``(B, D, h, w)``."""
        h, w = self.grid_hw
        return self.patches.transpose(1, 2).unflatten(2, (h, w))


def encode(
    model: DINOv3ViTModel, pixel_values: torch.Tensor, bool_masked_pos: torch.Tensor | None = None
) -> EncoderTokens:
    """Runs ``model`` on ImageNet-normalised ``(B, 3, H, W)`` images (H, W multiples of the patch size)."""
    patch = model.config.patch_size
    height, width = pixel_values.shape[-2:]
    if height % patch or width % patch:
        raise ValueError(f"image size {height}x{width} is not a multiple of the encoder's patch size {patch}")
    hidden = model(pixel_values=pixel_values, bool_masked_pos=bool_masked_pos).last_hidden_state
    first_patch = 1 + model.config.num_register_tokens
    return EncoderTokens(
        cls=hidden[:, 0], patches=hidden[:, first_patch:], grid_hw=(height // patch, width // patch)
    )


def resized_image(image: torch.Tensor, size_hw: tuple[int, int]) -> torch.Tensor:
    """Float [0, 1] image(s) ``(..., 3, H, W)`` resampled to ``size_hw`` (bicubic, antialiased), in [0, 1]."""
    return TF.resize(image, list(size_hw), RESAMPLING, antialias=True).clamp(0.0, 1.0)


def imagenet_normalised(image: torch.Tensor) -> torch.Tensor:
    """Float [0, 1] image(s) ``(..., 3, H, W)`` normalised with the ImageNet mean and std (DINOv3's input)."""
    return TF.normalize(image, list(IMAGENET_MEAN), list(IMAGENET_STD))


def encoder_input(image: torch.Tensor, size_hw: tuple[int, int]) -> torch.Tensor:
    """The whole float [0, 1] image as a DINOv3 input of ``size_hw``: resampled, then normalised."""
    return imagenet_normalised(resized_image(image, size_hw))


def load_encoder(name_or_path: str | Path, argument: str = "--teacher") -> DINOv3ViTModel:
    """Loads a float32 DINOv3 ViT from a hub id or a local folder; ``argument`` names the option in errors."""
    source = str(name_or_path)
    try:
        model = AutoModel.from_pretrained(source, dtype=torch.float32)
    except OSError as error:
        raise FileNotFoundError(
            f"{argument}={source!r} is neither a local transformers model folder (with config.json) nor a "
            f"loadable hub id (offline runs need a local folder or a cached model): {error}"
        ) from error
    if not isinstance(model, DINOv3ViTModel):
        raise ValueError(
            f"{argument}={source!r} is a {type(model).__name__} (model_type "
            f"{model.config.model_type!r}); a DINOv3 ViT (model_type 'dinov3_vit') is required"
        )
    return model


def random_dinov3(config_fields: dict, seed: int) -> DINOv3ViTModel:
    """A seeded random-init DINOv3 ViT, identical for identical ``(config_fields, seed)``.

    It keeps the released models' token layout (no key bias) but uses ``layerscale_value=1`` unless
    ``config_fields`` says otherwise, so that the random blocks actually mix tokens (with the released 1e-5 a
    random model's CLS ignores the image).
    """
    config = DINOv3ViTConfig(**{"layerscale_value": 1.0, "key_bias": False, **config_fields})
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return DINOv3ViTModel(config)


def save_encoder(model: DINOv3ViTModel, path: str | Path) -> None:
    """Writes a ``transformers`` folder (config, weights, image processor) that ``AutoModel`` loads; its image
    processor resamples bicubically, as this package does."""
    model.save_pretrained(path)
    DINOv3ViTImageProcessor(resample=PILImageResampling.BICUBIC).save_pretrained(path)
