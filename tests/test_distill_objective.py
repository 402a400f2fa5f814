"""The combined objective: teacher patch targets under student crops, term weighting, head-free variant."""

import pytest
import torch

from lerobot_lidea.distill.config import CropsConfig, DistillConfig, LossConfig
from lerobot_lidea.distill.heads import PrototypeHeads
from lerobot_lidea.distill.losses import dino_loss, koleo_loss, sinkhorn_knopp
from lerobot_lidea.distill.objective import DistillObjective, TeacherView, teacher_patch_targets


def test_patch_targets_are_exact_on_matching_grids():
    patch_map = torch.randn(2, 5, 4, 6)
    full = torch.tensor([[0.0, 0.0, 1.0, 1.0]]).repeat(2, 1)
    targets = teacher_patch_targets(patch_map, full, n_crops=1, grid_hw=(4, 6))
    torch.testing.assert_close(targets, patch_map.flatten(2).transpose(1, 2))
    # The right half of the image at half the grid width: exactly the right-hand teacher patches.
    right = torch.tensor([[0.5, 0.0, 1.0, 1.0]]).repeat(2, 1)
    targets = teacher_patch_targets(patch_map, right, n_crops=1, grid_hw=(4, 3))
    torch.testing.assert_close(targets, patch_map[..., 3:].flatten(2).transpose(1, 2))


def test_patch_targets_follow_crop_major_order():
    patch_map = torch.randn(3, 2, 2, 2)
    boxes = torch.tensor([[0.0, 0.0, 1.0, 1.0]]).repeat(6, 1)  # 2 crops x 3 samples
    targets = teacher_patch_targets(patch_map, boxes, n_crops=2, grid_hw=(2, 2))
    for row in range(6):
        torch.testing.assert_close(targets[row], patch_map[row % 3].flatten(1).t())


def _config(**crops) -> DistillConfig:
    return DistillConfig(
        crops=CropsConfig(n_global=2, **crops), loss=LossConfig(koleo_weight=0.1), head_mode="feature"
    )


def _student(
    batch: int, n_global: int, n_local: int, dim: int = 6, patches: int = 4
) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(0)
    return {
        "global_cls": torch.randn(n_global * batch, dim, generator=generator),
        "global_patches": torch.randn(n_global * batch, patches, dim, generator=generator),
        "local_cls": torch.randn(n_local * batch, dim, generator=generator),
    }


def test_feature_variant_is_zero_when_student_equals_teacher_apart_from_koleo():
    batch = 3
    student = _student(batch, 2, 4)
    teacher_cls = student["global_cls"][:batch]
    student["global_cls"] = teacher_cls.repeat(2, 1)
    student["local_cls"] = teacher_cls.repeat(4, 1) * 2.0  # scale does not change the cosine
    teacher = TeacherView(cls=teacher_cls, patch_targets=student["global_patches"].clone())
    masks = torch.zeros(2 * batch, 4, dtype=torch.bool)
    losses = DistillObjective(_config(n_local=4))(student, teacher, masks, None, 0.07)
    assert losses["dino"].item() == pytest.approx(0.0, abs=1e-6)
    assert losses["ibot"].item() == pytest.approx(0.0, abs=1e-6)
    expected_koleo = sum(koleo_loss(crop) for crop in student["global_cls"].unflatten(0, (2, batch)))
    assert losses["koleo"].item() == pytest.approx(expected_koleo.item(), rel=1e-6)
    assert losses["loss"].item() == pytest.approx(0.1 * expected_koleo.item(), abs=1e-6)
    assert losses["cls_cosine"].item() == pytest.approx(1.0, abs=1e-6)
    assert losses["patch_cosine"].item() == pytest.approx(1.0, abs=1e-6)


def test_prototype_variant_weights_globals_and_locals_by_term_count():
    batch, n_local, dim, k = 4, 6, 6, 5
    torch.manual_seed(0)
    heads = PrototypeHeads(dim, k, k, 8, 4, 2)
    student = _student(batch, 2, n_local, dim)
    student["global_logits"] = torch.randn(2 * batch, k)
    student["local_logits"] = torch.randn(n_local * batch, k)
    masks = torch.zeros(2 * batch, 4, dtype=torch.bool)
    masks[0, :2] = True
    student["masked_logits"] = torch.randn(2, k)
    teacher = TeacherView(cls=torch.randn(batch, dim), patch_targets=torch.randn(2 * batch, 4, dim))
    cfg = _config(n_local=n_local)
    losses = DistillObjective(cfg)(student, teacher, masks, heads, 0.07)
    probs = sinkhorn_knopp(heads.dino(teacher.cls), 0.07)[None]
    global_term = dino_loss(student["global_logits"].unflatten(0, (2, batch)), probs, 0.1)
    local_term = dino_loss(student["local_logits"].unflatten(0, (n_local, batch)), probs, 0.1)
    expected = (2 * global_term + n_local * local_term) / (2 + n_local)
    assert losses["dino"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert losses["ibot"].item() > 0
