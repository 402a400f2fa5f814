"""Distillation losses against straightforward loop implementations (values and gradients)."""

import numpy as np
import pytest
import torch

from lerobot_lidea.distill.heads import DINOHead, PrototypeHeads
from lerobot_lidea.distill.losses import cosine_distance, dino_loss, ibot_loss, koleo_loss, sinkhorn_knopp


def reference_sinkhorn(logits: np.ndarray, temp: float, iterations: int) -> np.ndarray:
    """Sinkhorn-Knopp written out: Q = exp(logits / T)^T, alternately normalise prototypes and samples."""
    q = np.exp(logits.astype(np.float64) / temp).T  # (K, N)
    n_prototypes, n_samples = q.shape
    q = q / q.sum()
    for _ in range(iterations):
        for k in range(n_prototypes):
            q[k] = q[k] / q[k].sum() / n_prototypes
        for n in range(n_samples):
            q[:, n] = q[:, n] / q[:, n].sum() / n_samples
    return (q * n_samples).T


def log_softmax_loop(row: torch.Tensor, temp: float) -> torch.Tensor:
    scaled = row / temp
    return scaled - torch.log(torch.exp(scaled).sum())


def reference_dino(student: torch.Tensor, teacher: torch.Tensor, temp: float) -> torch.Tensor:
    terms = []
    for s in range(student.shape[0]):
        for t in range(teacher.shape[0]):
            for b in range(student.shape[1]):
                terms.append(-(teacher[t, b] * log_softmax_loop(student[s, b], temp)).sum())
    return torch.stack(terms).mean()


def reference_ibot(
    student: torch.Tensor, teacher: torch.Tensor, masks: torch.Tensor, temp: float
) -> torch.Tensor:
    total = student.new_zeros(())
    row = 0
    for image_mask in masks:
        count = int(image_mask.sum())
        for _ in range(count):
            total = total - (teacher[row] * log_softmax_loop(student[row], temp)).sum() / count
            row += 1
    return total / masks.shape[0]


def reference_koleo(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    x = x / x.norm(dim=1, keepdim=True)
    terms = []
    for i in range(x.shape[0]):
        others = [j for j in range(x.shape[0]) if j != i]
        nearest = min(others, key=lambda j: float((x[i] - x[j]).norm().detach()))
        terms.append(-torch.log((x[i] - x[nearest] + eps).norm() + eps))
    return torch.stack(terms).mean()


@pytest.mark.parametrize("temp", [0.04, 0.07])
def test_sinkhorn_matches_reference_and_balances(temp):
    logits = torch.randn(12, 7, generator=torch.Generator().manual_seed(0)) * 3
    probs = sinkhorn_knopp(logits, temp, n_iterations=3)
    np.testing.assert_allclose(
        probs.numpy(), reference_sinkhorn(logits.numpy(), temp, 3), rtol=1e-4, atol=1e-6
    )
    torch.testing.assert_close(probs.sum(dim=1), torch.ones(12))
    # More iterations converge to equal prototype mass N / K.
    balanced = sinkhorn_knopp(logits / 3, temp, n_iterations=300)
    torch.testing.assert_close(balanced.sum(dim=0), torch.full((7,), 12 / 7), atol=1e-3, rtol=0)


def test_dino_loss_value_and_gradient():
    generator = torch.Generator().manual_seed(1)
    student = torch.randn(3, 4, 6, generator=generator, dtype=torch.float64, requires_grad=True)
    teacher = torch.softmax(torch.randn(2, 4, 6, generator=generator, dtype=torch.float64), dim=-1)
    value = dino_loss(student.float(), teacher.float(), 0.1)
    expected = reference_dino(student, teacher, 0.1)
    assert value.item() == pytest.approx(expected.item(), rel=1e-5)
    (grad,) = torch.autograd.grad(dino_loss(student, teacher, 0.1), student)
    (expected_grad,) = torch.autograd.grad(expected, student)
    torch.testing.assert_close(grad.double(), expected_grad, rtol=1e-5, atol=1e-7)


def test_dino_loss_skips_same_view_pairs_for_self_distillation():
    generator = torch.Generator().manual_seed(3)
    student = torch.randn(2, 4, 6, generator=generator, dtype=torch.float64)
    teacher = torch.softmax(torch.randn(2, 4, 6, generator=generator, dtype=torch.float64), dim=-1)
    value = dino_loss(student, teacher, 0.1, skip_same_view=True)
    crossed = (
        reference_dino(student[:1], teacher[1:], 0.1) + reference_dino(student[1:], teacher[:1], 0.1)
    ) / 2
    assert value.item() == pytest.approx(crossed.item(), rel=1e-6)
    assert value.item() != pytest.approx(dino_loss(student, teacher, 0.1).item(), rel=1e-6)
    with pytest.raises(ValueError, match="S == T >= 2"):
        dino_loss(student, teacher[:1], 0.1, skip_same_view=True)


def test_ibot_loss_value_and_gradient():
    generator = torch.Generator().manual_seed(2)
    masks = torch.tensor([[1, 0, 1, 1], [0, 0, 0, 0], [0, 1, 0, 0]], dtype=torch.bool)
    n_masked = int(masks.sum())
    student = torch.randn(n_masked, 5, generator=generator, dtype=torch.float64, requires_grad=True)
    teacher = torch.softmax(torch.randn(n_masked, 5, generator=generator, dtype=torch.float64), dim=-1)
    value = ibot_loss(student, teacher, masks, 0.1)
    expected = reference_ibot(student, teacher, masks, 0.1)
    assert value.item() == pytest.approx(expected.item(), rel=1e-5)
    (grad,) = torch.autograd.grad(value, student)
    (expected_grad,) = torch.autograd.grad(expected, student)
    torch.testing.assert_close(grad.double(), expected_grad, rtol=1e-4, atol=1e-6)


def test_koleo_value_and_gradient():
    x = torch.randn(6, 4, generator=torch.Generator().manual_seed(3), dtype=torch.float64, requires_grad=True)
    value = koleo_loss(x)
    expected = reference_koleo(x)
    assert value.item() == pytest.approx(expected.item(), rel=1e-5)
    (grad,) = torch.autograd.grad(value, x)
    (expected_grad,) = torch.autograd.grad(expected, x)
    torch.testing.assert_close(grad.double(), expected_grad, rtol=1e-4, atol=1e-6)
    # Spreading the points raises their nearest-neighbour distances: the loss drops.
    clustered = torch.randn(4, 4, generator=torch.Generator().manual_seed(4)) * 0.01 + 1.0
    assert koleo_loss(torch.eye(4)) < koleo_loss(clustered)


def test_koleo_needs_two_samples():
    with pytest.raises(ValueError, match="at least 2"):
        koleo_loss(torch.randn(1, 3))


def test_cosine_distance():
    a = torch.tensor([[1.0, 0.0], [1.0, 1.0]])
    b = torch.tensor([[0.0, 2.0], [2.0, 2.0]])
    torch.testing.assert_close(cosine_distance(a, b), torch.tensor([1.0, 0.0]), atol=1e-6, rtol=0)


def test_dino_head_layout_and_normalised_bottleneck():
    head = DINOHead(in_dim=8, n_prototypes=11, hidden_dim=16, bottleneck_dim=4, n_layers=3)
    assert head.last_layer.bias is None
    assert [m.out_features for m in head.mlp if isinstance(m, torch.nn.Linear)] == [16, 16, 4]
    x = torch.randn(5, 8)
    bottleneck = torch.nn.functional.normalize(head.mlp(x), dim=-1)
    torch.testing.assert_close(head(x), bottleneck @ head.last_layer.weight.t())
    # Logits are bounded by the prototype norms because the bottleneck has unit length.
    assert (head(x).abs() <= head.last_layer.weight.norm(dim=1) + 1e-6).all()


def test_ema_update_moves_towards_source():
    teacher = PrototypeHeads(4, 6, 5, 8, 3, 2)
    student = PrototypeHeads(4, 6, 5, 8, 3, 2)
    before = [p.clone() for p in teacher.parameters()]
    teacher.ema_update_(student, momentum=0.75)
    for old, new, source in zip(before, teacher.parameters(), student.parameters(), strict=True):
        torch.testing.assert_close(new, 0.75 * old + 0.25 * source)
