"""AdamW parameter groups (layer-wise lr decay, no decay on norms/biases/tokens) and the step schedules."""

from __future__ import annotations

import math
from functools import partial

import torch
from torch import nn
from transformers import DINOv3ViTModel

from lerobot_lidea.distill.config import DistillConfig
from lerobot_lidea.distill.heads import PrototypeHeads

NO_DECAY_TOKENS = ("cls_token", "mask_token", "register_tokens")


def backbone_layer_id(name: str, num_layers: int) -> int:
    """0 for the embeddings, ``i + 1`` for block ``i``, ``num_layers + 1`` for the final norm."""
    if name.startswith("embeddings."):
        return 0
    if name.startswith("model.layer."):
        return int(name.split(".")[2]) + 1
    return num_layers + 1


def _decays(name: str, param: nn.Parameter) -> bool:
    return param.ndim > 1 and not name.endswith(NO_DECAY_TOKENS)


def backbone_param_groups(backbone: DINOv3ViTModel, cfg: DistillConfig) -> list[dict]:
    """One group per (layer, decay): ``lr * layer_decay ** depth_from_top`` (patch embedding scaled more)."""
    num_layers = backbone.config.num_hidden_layers
    groups: dict[tuple[int, bool, bool], dict] = {}
    for name, param in backbone.named_parameters():
        layer = backbone_layer_id(name, num_layers)
        is_patch_embed = name.startswith("embeddings.patch_embeddings.")
        decay = _decays(name, param)
        lr = cfg.lr * cfg.optim.layer_decay ** (num_layers + 1 - layer)
        if is_patch_embed:
            lr *= cfg.optim.patch_embed_lr_mult
        group = groups.setdefault(
            (layer, decay, is_patch_embed),
            {
                "params": [],
                "lr": lr,
                "weight_decay": cfg.optim.weight_decay if decay else 0.0,
                "part": "backbone",
            },
        )
        group["params"].append(param)
    return list(groups.values())


def head_param_groups(heads: PrototypeHeads, cfg: DistillConfig) -> list[dict]:
    decay, no_decay = [], []
    for name, param in heads.named_parameters():
        (decay if _decays(name, param) else no_decay).append(param)
    return [
        {"params": decay, "lr": cfg.optim.head_lr, "weight_decay": cfg.optim.weight_decay, "part": "heads"},
        {"params": no_decay, "lr": cfg.optim.head_lr, "weight_decay": 0.0, "part": "heads"},
    ]


def warmup_cosine(step: int, start: int, warmup: int, total: int, min_ratio: float) -> float:
    """0 before ``start``, linear warm-up over ``warmup`` steps, cosine down to ``min_ratio`` at ``total``."""
    if step < start:
        return 0.0
    elapsed = step - start
    if elapsed < warmup:
        return (elapsed + 1) / warmup
    progress = min(1.0, (elapsed - warmup) / max(1, total - start - warmup))
    return min_ratio + (1.0 - min_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def backbone_start_step(cfg: DistillConfig) -> int:
    """The student backbone trains from here on (after the head warm-up in ``head_mode=warmup`` of stages 1
    and 2; from the start in stage 0, whose teacher follows the student)."""
    return cfg.head.warmup_steps if cfg.head_mode == "warmup" and cfg.stage != 0 else 0


def make_optimizer(
    backbone: DINOv3ViTModel, heads: PrototypeHeads | None, cfg: DistillConfig
) -> tuple[torch.optim.AdamW, torch.optim.lr_scheduler.LambdaLR]:
    groups = backbone_param_groups(backbone, cfg) + (
        head_param_groups(heads, cfg) if heads is not None else []
    )
    optimizer = torch.optim.AdamW(groups, betas=cfg.optim.betas)
    schedules = {
        "backbone": partial(
            warmup_cosine,
            start=backbone_start_step(cfg),
            warmup=cfg.optim.lr_warmup_steps,
            total=cfg.steps,
            min_ratio=cfg.optim.min_lr_ratio,
        ),
        "heads": partial(
            warmup_cosine,
            start=0,
            warmup=cfg.optim.lr_warmup_steps,
            total=cfg.steps,
            min_ratio=cfg.optim.min_lr_ratio,
        ),
    }
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, [schedules[group["part"]] for group in groups])
    return optimizer, scheduler


def teacher_temperature(step: int, cfg: DistillConfig) -> float:
    """Linear from ``warmup_teacher_temp`` to ``teacher_temp`` over the head warm-up, then constant."""
    warmup = cfg.head.warmup_steps if cfg.head_mode == "warmup" else 0
    if step >= warmup:
        return cfg.loss.teacher_temp
    return (
        cfg.loss.warmup_teacher_temp + (cfg.loss.teacher_temp - cfg.loss.warmup_teacher_temp) * step / warmup
    )


def teacher_momentum(step: int, cfg: DistillConfig) -> float:
    """EMA momentum of the teacher: cosine from ``teacher_momentum`` to 1 over the head warm-up (stages 1 and
    2, heads only) or over the whole run (stage 0, backbone and heads)."""
    horizon = cfg.steps if cfg.stage == 0 else cfg.head.warmup_steps
    progress = min(1.0, step / max(1, horizon))
    return 1.0 - (1.0 - cfg.head.teacher_momentum) * 0.5 * (1.0 + math.cos(math.pi * progress))
