"""The trained side of distillation: the student backbone and (``head_mode=warmup``) its prototype heads."""

from __future__ import annotations

import torch
from torch import nn
from transformers import DINOv3ViTModel

from lerobot_lidea.distill.heads import PrototypeHeads
from lerobot_lidea.vision.dinov3 import encode


class DistillStudent(nn.Module):
    """Encodes all student crops in one ``forward`` (one call per step, as DDP expects).

    Outputs (crop-major rows, i.e. row ``c * B + b`` is crop ``c`` of sample ``b``): ``global_cls`` ``(Ng*B,
    D)``, ``global_patches`` ``(Ng*B, P, D)``, ``local_cls`` ``(Nl*B, D)`` and, with heads, ``global_logits``,
    ``local_logits`` (DINO head) and ``masked_logits`` ``(M, K)`` (iBOT head on the masked patches, in
    ``masks.nonzero()`` order).
    """

    def __init__(self, backbone: DINOv3ViTModel, heads: PrototypeHeads | None):
        super().__init__()
        self.backbone = backbone
        self.heads = heads

    def forward(
        self,
        global_crops: torch.Tensor,
        local_crops: torch.Tensor,
        masks: torch.Tensor,
        train_backbone: bool = True,
    ) -> dict[str, torch.Tensor]:
        with torch.set_grad_enabled(train_backbone and torch.is_grad_enabled()):
            global_tokens = encode(self.backbone, global_crops, bool_masked_pos=masks)
            local_cls = (
                encode(self.backbone, local_crops).cls
                if local_crops.shape[0]
                else global_tokens.cls.new_zeros((0, global_tokens.cls.shape[1]))
            )
        outputs = {
            "global_cls": global_tokens.cls,
            "global_patches": global_tokens.patches,
            "local_cls": local_cls,
        }
        if self.heads is not None:
            logits = self.heads.dino(torch.cat([global_tokens.cls, local_cls]))
            outputs["global_logits"], outputs["local_logits"] = logits.split(
                [global_tokens.cls.shape[0], local_cls.shape[0]]
            )
            outputs["masked_logits"] = self.heads.ibot(global_tokens.patches[masks])
        return outputs
