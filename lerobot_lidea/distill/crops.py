"""Multi-crop views for distillation: full teacher image, student global/local crops, Region-of-Interaction
crops.

Randomness comes from torch's global generator (torchvision v2 transforms use it); callers that need
reproducible views run this under ``torch.random.fork_rng`` with a per-sample seed (see ``pairs_dataset``).
Boxes are ``(top, left, height, width)`` integer pixel crops of the source image.
"""

from __future__ import annotations

import math

import torch
from torchvision.transforms import v2
from torchvision.transforms.v2 import functional as TF

from lerobot_lidea.distill.config import CropsConfig
from lerobot_lidea.vision.dinov3 import IMAGENET_MEAN, IMAGENET_STD, RESAMPLING, encoder_input

CropBox = tuple[int, int, int, int]  # top, left, height, width
BLUR_KERNEL = 9
BLUR_SIGMA = (0.1, 2.0)


def _uniform(low: float, high: float) -> float:
    return low + (high - low) * torch.rand(()).item()


def roi_crop_box(
    image_hw: tuple[int, int],
    roi_xyxy: torch.Tensor,
    scale: tuple[float, float],
    aspect_ratio: tuple[float, float],
    margin: float,
    jitter: float,
) -> CropBox | None:
    """A crop inside the image that contains the RoI box, centred on it up to ``jitter``.

    The crop area is drawn like a local crop (``scale`` of the image, ``aspect_ratio``), then enlarged to at
    least ``(1 + margin)`` times the box and shrunk to the image. Returns ``None`` when the box does not
    overlap the image (e.g. an all-zero box for frames without contact).
    """
    height, width = image_hw
    x0 = min(max(math.floor(float(roi_xyxy[0])), 0), width)
    y0 = min(max(math.floor(float(roi_xyxy[1])), 0), height)
    x1 = min(max(math.ceil(float(roi_xyxy[2])), 0), width)
    y1 = min(max(math.ceil(float(roi_xyxy[3])), 0), height)
    if x1 <= x0 or y1 <= y0:
        return None
    area = height * width * _uniform(*scale)
    aspect = math.exp(_uniform(math.log(aspect_ratio[0]), math.log(aspect_ratio[1])))
    crop_w = min(width, max(round(math.sqrt(area * aspect)), math.ceil((x1 - x0) * (1 + margin))))
    crop_h = min(height, max(round(math.sqrt(area / aspect)), math.ceil((y1 - y0) * (1 + margin))))

    def place(low: int, high: int, crop: int, image: int) -> int:
        # Any start in [high - crop, low] keeps [low, high) inside the crop; clamp to the image afterwards.
        start = (low + high - crop) / 2 + jitter * _uniform(-1.0, 1.0) * (crop - (high - low)) / 2
        return min(max(round(start), max(0, high - crop)), min(low, image - crop))

    return place(y0, y1, crop_h, height), place(x0, x1, crop_w, width), crop_h, crop_w


def normalised_xyxy(box: CropBox, image_hw: tuple[int, int]) -> torch.Tensor:
    """``(4,)`` box ``[x0, y0, x1, y1]`` as fractions of the image width/height."""
    top, left, crop_h, crop_w = box
    height, width = image_hw
    return torch.tensor([left / width, top / height, (left + crop_w) / width, (top + crop_h) / height])


class DistillViews:
    """Turns one pair ``(teacher image, student image, RoI box)`` into the tensors of one training sample.

    Images are float ``(3, H, W)`` in [0, 1]; outputs are ImageNet-normalised. The teacher image is only
    resized (no augmentation), so its features are the clean targets.
    """

    def __init__(self, crops: CropsConfig, use_roi: bool):
        self.cfg = crops
        self.use_roi = use_roi and crops.roi_prob > 0
        self.global_sampler = v2.RandomResizedCrop(crops.global_size, crops.global_scale, crops.aspect_ratio)
        self.local_sampler = v2.RandomResizedCrop(crops.local_size, crops.local_scale, crops.aspect_ratio)
        blur_first, blur_other, blur_local = crops.blur_prob
        self.global_photometric = [
            self._photometric(
                blur_first if index == 0 else blur_other, crops.solarize_prob if index == 1 else 0.0
            )
            for index in range(crops.n_global)
        ]
        self.local_photometric = self._photometric(blur_local, 0.0)

    def _photometric(self, blur_prob: float, solarize_prob: float) -> v2.Compose:
        cfg = self.cfg
        return v2.Compose(
            [
                v2.RandomApply(
                    [v2.ColorJitter(cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue)],
                    p=cfg.color_jitter_prob,
                ),
                v2.RandomGrayscale(p=cfg.grayscale_prob),
                v2.RandomApply([v2.GaussianBlur(BLUR_KERNEL, BLUR_SIGMA)], p=blur_prob),
                v2.RandomSolarize(threshold=0.5, p=solarize_prob),
                v2.Normalize(list(IMAGENET_MEAN), list(IMAGENET_STD)),
            ]
        )

    @staticmethod
    def _crop(image: torch.Tensor, box: CropBox, size: int) -> torch.Tensor:
        cropped = TF.resized_crop(image, *box, size=[size, size], interpolation=RESAMPLING, antialias=True)
        return cropped.clamp(0.0, 1.0)

    def __call__(
        self, teacher_image: torch.Tensor, student_image: torch.Tensor, roi_xyxy: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        if teacher_image.shape != student_image.shape:
            raise ValueError(
                f"paired images must have the same shape, got {tuple(teacher_image.shape)} (teacher) and "
                f"{tuple(student_image.shape)} (student)"
            )
        image_hw = tuple(student_image.shape[-2:])

        global_boxes = [self._box(self.global_sampler, student_image) for _ in range(self.cfg.n_global)]
        global_crops = [
            photometric(self._crop(student_image, box, self.cfg.global_size))
            for box, photometric in zip(global_boxes, self.global_photometric, strict=True)
        ]
        local_crops, local_is_roi = [], []
        for _ in range(self.cfg.n_local):
            box = None
            if self.use_roi and torch.rand(()).item() < self.cfg.roi_prob:
                box = roi_crop_box(
                    image_hw,
                    roi_xyxy,
                    self.cfg.local_scale,
                    self.cfg.aspect_ratio,
                    self.cfg.roi_margin,
                    self.cfg.roi_jitter,
                )
            local_is_roi.append(box is not None)
            box = box or self._box(self.local_sampler, student_image)
            local_crops.append(self.local_photometric(self._crop(student_image, box, self.cfg.local_size)))

        local_shape = (0, 3, self.cfg.local_size, self.cfg.local_size)
        return {
            "teacher": encoder_input(teacher_image, self.cfg.teacher_size),
            "global_crops": torch.stack(global_crops),
            "global_boxes": torch.stack([normalised_xyxy(box, image_hw) for box in global_boxes]),
            "local_crops": torch.stack(local_crops) if local_crops else torch.zeros(local_shape),
            "local_is_roi": torch.tensor(local_is_roi, dtype=torch.bool),
        }

    @staticmethod
    def _box(sampler: v2.RandomResizedCrop, image: torch.Tensor) -> CropBox:
        params = sampler.make_params([image])
        return params["top"], params["left"], params["height"], params["width"]
