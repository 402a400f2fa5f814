"""DINO/iBOT prototype heads (DINOv3 layout: MLP -> L2-normalised bottleneck -> bias-free prototype layer)."""

from __future__ import annotations

import torch
from torch import nn


class DINOHead(nn.Module):
    """``Linear-GELU-[Linear-GELU]*(n_layers-2)-Linear`` bottleneck, L2 normalisation, prototype logits."""

    def __init__(
        self, in_dim: int, n_prototypes: int, hidden_dim: int, bottleneck_dim: int, n_layers: int = 3
    ):
        super().__init__()
        if n_layers < 1:
            raise ValueError(f"n_layers must be >= 1, got {n_layers}")
        dims = [in_dim] + [hidden_dim] * (n_layers - 1) + [bottleneck_dim]
        layers: list[nn.Module] = []
        for index, (dim_in, dim_out) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
            layers.append(nn.Linear(dim_in, dim_out))
            if index < n_layers - 1:
                layers.append(nn.GELU())
        self.mlp = nn.Sequential(*layers)
        self.last_layer = nn.Linear(bottleneck_dim, n_prototypes, bias=False)
        for module in self.modules():
            if isinstance(module, nn.Linear):
                nn.init.trunc_normal_(module.weight, std=0.02)
                if module.bias is not None:
                    nn.init.zeros_(module.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        bottleneck = nn.functional.normalize(self.mlp(x), dim=-1, p=2)
        return self.last_layer(bottleneck)


class PrototypeHeads(nn.Module):
    """The DINO head (CLS tokens) and the separate iBOT head (patch tokens) of the student or the teacher."""

    def __init__(
        self,
        in_dim: int,
        n_prototypes: int,
        ibot_n_prototypes: int,
        hidden_dim: int,
        bottleneck_dim: int,
        n_layers: int,
    ):
        super().__init__()
        self.dino = DINOHead(in_dim, n_prototypes, hidden_dim, bottleneck_dim, n_layers)
        self.ibot = DINOHead(in_dim, ibot_n_prototypes, hidden_dim, bottleneck_dim, n_layers)

    def ema_update_(self, source: PrototypeHeads, momentum: float) -> None:
        """``self = momentum * self + (1 - momentum) * source`` (teacher heads follow the student heads)."""
        ema_update_(self, source, momentum)


@torch.no_grad()
def ema_update_(target: nn.Module, source: nn.Module, momentum: float) -> None:
    """``target = momentum * target + (1 - momentum) * source``, parameter by parameter (an EMA teacher)."""
    for own, followed in zip(target.parameters(), source.parameters(), strict=True):
        own.lerp_(followed.detach(), 1.0 - momentum)
