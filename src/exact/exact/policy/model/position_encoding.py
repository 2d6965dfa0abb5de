"""Fixed sinusoidal position embeddings: 2D for feature maps (DETR), 1D for token sequences (ACT's CVAE).

Each image stream gets the same 2D embedding of its feature-map grid; streams are told apart by a learned
per-stream embedding added in ``exact.policy.model.act``.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from exact.policy.config import PolicyConfig


class SinePositionEmbedding2d(nn.Module):
    """DETR's normalised 2D sine embedding: (h, w) grid -> (1, D, h, w), half the channels for y, half for x.

    Coordinates are normalised to (0, 2*pi] so the embedding does not depend on the image resolution scale.
    """

    def __init__(self, hidden_dim: int, temperature: float = 10000.0) -> None:
        super().__init__()
        if hidden_dim % 4:
            raise ValueError(f'hidden_dim must be a multiple of 4, got {hidden_dim}')
        self.num_feats = hidden_dim // 2
        self.temperature = temperature
        self.scale = 2 * math.pi
        self.eps = 1e-6

    def forward(self, height: int, width: int, device: torch.device | None = None) -> torch.Tensor:
        y = torch.arange(1, height + 1, dtype=torch.float32, device=device)  # (h,)
        x = torch.arange(1, width + 1, dtype=torch.float32, device=device)  # (w,)
        y = y / (y[-1] + self.eps) * self.scale
        x = x / (x[-1] + self.eps) * self.scale
        dim_t = torch.arange(self.num_feats, dtype=torch.float32, device=device)  # (F,)
        dim_t = self.temperature ** (2 * torch.div(dim_t, 2, rounding_mode='floor') / self.num_feats)
        pos_y = y[:, None] / dim_t  # (h, F)
        pos_x = x[:, None] / dim_t  # (w, F)
        pos_y = torch.stack((pos_y[:, 0::2].sin(), pos_y[:, 1::2].cos()), dim=2).flatten(1)  # (h, F)
        pos_x = torch.stack((pos_x[:, 0::2].sin(), pos_x[:, 1::2].cos()), dim=2).flatten(1)  # (w, F)
        pos = torch.cat((pos_y[:, None, :].expand(height, width, -1),
                         pos_x[None, :, :].expand(height, width, -1)), dim=2)  # (h, w, D)
        return pos.permute(2, 0, 1).unsqueeze(0)  # (1, D, h, w)


def sinusoid_table_1d(length: int, dim: int) -> torch.Tensor:
    """Transformer sine table (Vaswani et al.): (length, dim), sin on even, cos on odd channels."""
    position = torch.arange(length, dtype=torch.float64)[:, None]  # (L, 1)
    rate = torch.pow(10000.0, 2 * torch.div(torch.arange(dim), 2, rounding_mode='floor') / dim)  # (dim,)
    table = position / rate  # (L, dim)
    table[:, 0::2] = torch.sin(table[:, 0::2])
    table[:, 1::2] = torch.cos(table[:, 1::2])
    return table.float()


def build_position_encoding(config: PolicyConfig) -> SinePositionEmbedding2d:
    """2D embedding for the image tokens of ``config``."""
    return SinePositionEmbedding2d(config.hidden_dim)
