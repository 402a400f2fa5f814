"""RISE-2's readout transformer: cross-attention layers that pool sparse scene tokens into one readout vector.

RISE-2 appends a zero readout token to the tokens and runs post-norm, cross-attention-only layers whose memory
(keys = tokens + position encoding, values = tokens) stays fixed at the layer-0 tokens; a mask lets the
readout attend everything and the tokens only each other, and the output is the readout row. Since the memory
never changes, the token rows cannot influence the readout: this module computes the readout row alone, which
gives the same output at a fraction of the cost. With ``value_positions`` the token values carry their
position codes too, so the readout says where the tokens it attends to are.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


class ReadoutCrossAttentionLayer(nn.Module):
    """Post-norm: query ← norm(query + attn(query, memory + pos, memory)), then norm(query + FFN(query))."""

    def __init__(self, dim: int, num_heads: int, dim_feedforward: int, dropout: float):
        super().__init__()
        self.attention = nn.MultiheadAttention(dim, num_heads, dropout=dropout, batch_first=True)
        self.feedforward = nn.Sequential(
            nn.Linear(dim, dim_feedforward), nn.ReLU(), nn.Dropout(dropout), nn.Linear(dim_feedforward, dim)
        )
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.dropout1, self.dropout2 = nn.Dropout(dropout), nn.Dropout(dropout)

    def forward(self, query: Tensor, keys: Tensor, values: Tensor, key_padding_mask: Tensor) -> Tensor:
        attended = self.attention(query, keys, values, key_padding_mask=key_padding_mask, need_weights=False)[
            0
        ]
        query = self.norm1(query + self.dropout1(attended))
        return self.norm2(query + self.dropout2(self.feedforward(query)))


class ReadoutTransformer(nn.Module):
    def __init__(
        self,
        dim: int,
        num_heads: int,
        num_layers: int,
        dim_feedforward: int,
        dropout: float,
        value_positions: bool = False,
    ):
        super().__init__()
        self.value_positions = value_positions
        self.readout_position = nn.Embedding(1, dim)
        self.layers = nn.ModuleList(
            ReadoutCrossAttentionLayer(dim, num_heads, dim_feedforward, dropout) for _ in range(num_layers)
        )
        self.norm = nn.LayerNorm(dim)
        for parameter in self.parameters():
            if parameter.dim() > 1:
                nn.init.xavier_uniform_(parameter)

    def forward(self, tokens: Tensor, positions: Tensor, padding_mask: Tensor) -> Tensor:
        """(B, T, d) tokens, (B, T, d) position codes, (B, T) True = padding → (B, d) readout."""
        batch_size, _, dim = tokens.shape
        readout = tokens.new_zeros(batch_size, 1, dim)
        keys = torch.cat([tokens + positions, self.readout_position.weight.expand(batch_size, 1, dim)], dim=1)
        values = torch.cat([tokens + positions if self.value_positions else tokens, readout], dim=1)
        mask = torch.cat([padding_mask, padding_mask.new_zeros(batch_size, 1)], dim=1)
        query = readout
        for layer in self.layers:
            query = layer(query, keys, values, mask)
        return self.norm(query)[:, 0]
