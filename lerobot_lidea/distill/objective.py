"""The distillation objective ``L = L_DINO + L_iBOT + 0.1 * L_KoLeo`` against a frozen, single-view teacher.

The teacher sees one full image per pair, so every student crop (``Ng`` globals, ``Nl`` locals) is compared
with that single view: DINO terms are weighted ``Ng / (Ng + Nl)`` (globals) and ``Nl / (Ng + Nl)`` (locals),
DINOv3's term-count weighting re-derived for one teacher view. iBOT compares the masked patches of each global
crop with the teacher's patch features of the same image region (RoIAlign of the full-image patch map to the
crop box). KoLeo acts on the pre-head CLS of the global crops, summed over crops as in DINOv3. Local crops
only get DINO.

In stage 0 (self-supervised pre-training) the teacher is an EMA of the student and sees the student's ``Ng``
global crops unmasked, as in DINOv3: global crop ``s`` is compared with the teacher's other global crops
(never itself), local crops with all of them, and iBOT targets are the teacher's patches of the same crop.

``head_mode=warmup`` uses prototype heads, Sinkhorn-Knopp targets and cross-entropy (DINOv3's definitions);
``head_mode=feature`` replaces each cross-entropy by the cosine distance of the pre-head features (no heads);
its patch term covers every patch of the global crops (masked patches are predicted, visible ones matched).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchvision.ops import roi_align

from lerobot_lidea.distill.config import DistillConfig
from lerobot_lidea.distill.heads import PrototypeHeads
from lerobot_lidea.distill.losses import (
    cosine_distance,
    dino_loss,
    ibot_loss,
    koleo_loss,
    sinkhorn_knopp,
)


def teacher_patch_targets(
    patch_map: torch.Tensor, boxes_xyxy: torch.Tensor, n_crops: int, grid_hw: tuple[int, int]
) -> torch.Tensor:
    """Teacher patch features under each student crop's patches (RoIAlign with adaptive sampling).

    A student patch covering exactly one teacher patch gets that patch's feature; larger student patches
    average the bilinearly sampled teacher features under them.

    Args:
        patch_map: ``(B, D, h, w)`` teacher patch map of the full images.
        boxes_xyxy: ``(n_crops * B, 4)`` crop-major crop boxes as fractions of the image size.
        grid_hw: the student crop's patch grid.

    Returns:
        ``(n_crops * B, grid_h * grid_w, D)`` float32 features.
    """
    batch, _, height, width = patch_map.shape
    scale = boxes_xyxy.new_tensor([width, height, width, height])
    sample_index = torch.arange(n_crops * batch, device=boxes_xyxy.device) % batch
    rois = torch.cat([sample_index[:, None].to(boxes_xyxy.dtype), boxes_xyxy * scale], dim=1)
    pooled = roi_align(patch_map.float(), rois.float(), output_size=grid_hw, sampling_ratio=-1, aligned=True)
    return pooled.flatten(2).transpose(1, 2)


@dataclass
class TeacherView:
    """The teacher's outputs: one view (the full image, stages 1 and 2) or one per global crop (stage 0)."""

    cls: torch.Tensor  # (T * B, D) view-major CLS of T teacher views
    patch_targets: torch.Tensor  # (Ng * B, P, D): teacher_patch_targets, or the crops' own patches
    n_views: int = 1


class DistillObjective:
    def __init__(self, cfg: DistillConfig):
        self.cfg = cfg
        n_global, n_local = cfg.crops.n_global, cfg.crops.n_local
        self.global_weight = n_global / (n_global + n_local)
        self.local_weight = n_local / (n_global + n_local)

    def __call__(
        self,
        student: dict[str, torch.Tensor],
        teacher: TeacherView,
        masks: torch.Tensor,
        teacher_heads: PrototypeHeads | None,
        teacher_temp: float,
    ) -> dict[str, torch.Tensor]:
        """Returns ``loss`` (the weighted total), its parts ``dino``, ``ibot``, ``koleo`` (unweighted) and, in
        both head modes, the raw-feature agreement ``cls_cosine`` / ``patch_cosine`` of the global crops with
        the teacher (CLS; patches under the same image region), showing a run drifting in feature space."""
        loss_cfg = self.cfg.loss
        n_global = self.cfg.crops.n_global
        batch = teacher.cls.shape[0] // teacher.n_views
        if teacher.n_views not in (1, n_global):
            raise ValueError(f"the teacher has {teacher.n_views} views; expected 1 or {n_global}")
        # Raw-feature distances of the global crops: the head-free loss terms, and the monitor in both modes.
        feature_mode = teacher_heads is None
        if feature_mode and teacher.n_views != 1:
            raise ValueError("head_mode=feature compares with one teacher view (stages 1 and 2)")
        teacher_cls_per_crop = teacher.cls.repeat(n_global // teacher.n_views, 1)
        with torch.set_grad_enabled(feature_mode and torch.is_grad_enabled()):
            global_cls_distance = cosine_distance(student["global_cls"], teacher_cls_per_crop).mean()
            # Every patch of the pixel-paired global crops: masked ones are predicted, visible ones matched.
            patch_distance = cosine_distance(student["global_patches"], teacher.patch_targets).mean()
        if feature_mode:
            dino, ibot = self._feature_terms(student, teacher, global_cls_distance), patch_distance
        else:
            dino, ibot = self._prototype_terms(student, teacher, masks, teacher_heads, teacher_temp)
        global_cls = student["global_cls"].unflatten(0, (n_global, batch))
        koleo = sum(koleo_loss(crop_cls) for crop_cls in global_cls) if loss_cfg.koleo_weight else dino * 0
        total = loss_cfg.dino_weight * dino + loss_cfg.ibot_weight * ibot + loss_cfg.koleo_weight * koleo
        return {
            "loss": total,
            "dino": dino.detach(),
            "ibot": ibot.detach(),
            "koleo": koleo.detach(),
            "cls_cosine": 1.0 - global_cls_distance.detach(),
            "patch_cosine": 1.0 - patch_distance.detach(),
        }

    def _combine_dino(self, global_term: torch.Tensor, local_term: torch.Tensor | None) -> torch.Tensor:
        if local_term is None:
            return global_term
        return self.global_weight * global_term + self.local_weight * local_term

    def _prototype_terms(
        self,
        student: dict[str, torch.Tensor],
        teacher: TeacherView,
        masks: torch.Tensor,
        teacher_heads: PrototypeHeads,
        teacher_temp: float,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        loss_cfg = self.cfg.loss
        batch = teacher.cls.shape[0] // teacher.n_views
        with torch.no_grad():
            cls_probs = sinkhorn_knopp(
                teacher_heads.dino(teacher.cls.float()), teacher_temp, loss_cfg.sinkhorn_iterations
            )
            patch_probs = sinkhorn_knopp(
                teacher_heads.ibot(teacher.patch_targets[masks]), teacher_temp, loss_cfg.sinkhorn_iterations
            )
        cls_probs = cls_probs.unflatten(0, (teacher.n_views, batch))
        global_term = dino_loss(
            student["global_logits"].unflatten(0, (-1, batch)),
            cls_probs,
            loss_cfg.student_temp,
            skip_same_view=teacher.n_views > 1,
        )
        local_term = (
            dino_loss(student["local_logits"].unflatten(0, (-1, batch)), cls_probs, loss_cfg.student_temp)
            if self.cfg.crops.n_local
            else None
        )
        ibot = ibot_loss(student["masked_logits"], patch_probs, masks, loss_cfg.student_temp)
        return self._combine_dino(global_term, local_term), ibot

    def _feature_terms(
        self, student: dict[str, torch.Tensor], teacher: TeacherView, global_cls_distance: torch.Tensor
    ) -> torch.Tensor:
        """The head-free DINO term: CLS cosine distances of the global (given) and local crops, combined."""
        n_local = self.cfg.crops.n_local
        local_term = (
            cosine_distance(student["local_cls"], teacher.cls.repeat(n_local, 1)).mean() if n_local else None
        )
        return self._combine_dino(global_cls_distance, local_term)
