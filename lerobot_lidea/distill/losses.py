"""DINOv3 training objectives, for a frozen teacher or an EMA one: DINO (CLS), iBOT (masked patches), KoLeo.

All losses are computed in float32. Sinkhorn-Knopp sums over every process when ``torch.distributed`` is
initialised (as DINOv3 does), so the teacher targets are balanced over the global batch.
"""

from __future__ import annotations

import math

import torch
import torch.distributed as dist
import torch.nn.functional as F


def _all_reduce(tensor: torch.Tensor, op: dist.ReduceOp.RedOpType = dist.ReduceOp.SUM) -> torch.Tensor:
    if dist.is_available() and dist.is_initialized():
        dist.all_reduce(tensor, op=op)
    return tensor


def _logsumexp_over_processes(values: torch.Tensor, dim: int) -> torch.Tensor:
    """``logsumexp`` along ``dim`` of the tensor concatenated over all processes along that dimension."""
    local = torch.logsumexp(values, dim=dim, keepdim=True)
    if not (dist.is_available() and dist.is_initialized()):
        return local
    peak = _all_reduce(local.clone(), dist.ReduceOp.MAX)
    peak = torch.where(torch.isfinite(peak), peak, torch.zeros_like(peak))
    return peak + torch.log(_all_reduce(torch.exp(local - peak)))


@torch.no_grad()
def sinkhorn_knopp(teacher_logits: torch.Tensor, teacher_temp: float, n_iterations: int = 3) -> torch.Tensor:
    """Teacher targets ``(N, K)``: softmax(logits / T) rebalanced so every prototype gets equal mass.

    DINOv3's iterations (normalise each prototype's mass to 1/K, then each sample's to 1/N), run in log space
    so that sharp temperatures cannot underflow a prototype to 0/0. Each row sums to 1.
    """
    log_q = teacher_logits.float().t() / teacher_temp  # (K, N); a global scale would cancel in the first step
    n_prototypes = log_q.shape[0]
    n_samples = _all_reduce(torch.tensor(float(log_q.shape[1]), device=log_q.device))
    for _ in range(n_iterations):
        log_q = log_q - _logsumexp_over_processes(log_q, dim=1) - math.log(n_prototypes)
        log_q = log_q - torch.logsumexp(log_q, dim=0, keepdim=True) - torch.log(n_samples)
    return torch.exp(log_q + torch.log(n_samples)).t()


def dino_loss(
    student_logits: torch.Tensor,
    teacher_probs: torch.Tensor,
    student_temp: float,
    skip_same_view: bool = False,
) -> torch.Tensor:
    """Cross-entropy ``-sum_k p_t log p_s`` averaged over (student crop, teacher view, sample).

    Args:
        student_logits: ``(S, B, K)`` prototype logits of S student crops.
        teacher_probs: ``(T, B, K)`` Sinkhorn-Knopp targets of T teacher views.
        skip_same_view: leave out the pairs ``s == t`` (self-distillation's global crops, where student crop
            ``s`` and teacher view ``s`` are the same crop); needs ``S == T >= 2``.
    """
    log_probs = F.log_softmax(student_logits.float() / student_temp, dim=-1)
    cross_entropy = -torch.einsum("sbk,tbk->st", log_probs, teacher_probs.float()) / student_logits.shape[1]
    if not skip_same_view:
        return cross_entropy.mean()
    n_views = cross_entropy.shape[0]
    if cross_entropy.shape[1] != n_views or n_views < 2:
        raise ValueError(f"skip_same_view needs S == T >= 2 views, got {tuple(cross_entropy.shape)}")
    off_diagonal = ~torch.eye(n_views, dtype=torch.bool, device=cross_entropy.device)
    return cross_entropy[off_diagonal].mean()


def ibot_loss(
    student_logits: torch.Tensor, teacher_probs: torch.Tensor, masks: torch.Tensor, student_temp: float
) -> torch.Tensor:
    """Masked-patch cross-entropy; each image weighs ``1 / #masked``, the sum is divided by the image count.

    Args:
        student_logits: ``(M, K)`` logits of the masked patches, in ``masks.nonzero()`` (row-major) order.
        teacher_probs: ``(M, K)`` Sinkhorn-Knopp targets of the same patches.
        masks: ``(N, P)`` bool, ``M = masks.sum()``.
    """
    per_patch = -(teacher_probs.float() * F.log_softmax(student_logits.float() / student_temp, dim=-1)).sum(
        -1
    )
    return (per_patch * masked_patch_weights(masks)).sum() / masks.shape[0]


def masked_patch_weights(masks: torch.Tensor) -> torch.Tensor:
    """``(M,)`` weight ``1 / #masked patches of its image`` for every masked patch."""
    per_image = 1.0 / masks.sum(dim=-1).clamp(min=1).float()
    return per_image[:, None].expand_as(masks)[masks]


def koleo_loss(features: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Kozachenko-Leonenko entropy estimator ``-mean_i log ||x_i - x_nn(i)||`` of L2-normalised ``(B, D)``."""
    if features.shape[0] < 2:
        raise ValueError(f"KoLeo needs at least 2 samples per process, got {features.shape[0]}")
    x = F.normalize(features.float(), dim=-1, p=2, eps=eps)
    with torch.no_grad():
        similarity = x @ x.t()
        similarity.fill_diagonal_(-2.0)
        nearest = similarity.argmax(dim=1)
    distances = F.pairwise_distance(x, x[nearest], p=2, eps=eps)
    return -torch.log(distances + eps).mean()


def cosine_distance(student: torch.Tensor, teacher: torch.Tensor) -> torch.Tensor:
    """Per-row ``1 - cos(student, teacher)`` over the last dimension (head-free feature distillation)."""
    return 1.0 - F.cosine_similarity(student.float(), teacher.float(), dim=-1)
