"""DETR-style transformer encoder and decoder (batch first), position embeddings added at every layer.

As in DETR and ACT, position embeddings are added to queries and keys of every attention (not to values),
and the decoder's learned queries enter as ``query_pos`` on a zero target. ``pre_norm`` chooses the layout:
False is DETR/ACT's post-norm (LayerNorm after each residual add; the encoder then has no final norm),
True is pre-norm (LayerNorm before each block and a final LayerNorm), which trains deep stacks more stably.
The decoder always ends with a LayerNorm (DETR), and its output is the output of its LAST layer.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn

from exact.policy.config import PolicyConfig


def _with_pos(x: torch.Tensor, pos: torch.Tensor | None) -> torch.Tensor:
    return x if pos is None else x + pos


def _activation(name: str):
    if name == 'relu':
        return F.relu
    if name == 'gelu':
        return F.gelu
    raise ValueError(f'unknown activation {name!r}')


class EncoderLayer(nn.Module):
    """Self-attention + feed-forward, position added to queries and keys."""

    def __init__(self, dim: int, heads: int, ff_dim: int, dropout: float, activation: str, pre_norm: bool) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.linear1 = nn.Linear(dim, ff_dim)
        self.linear2 = nn.Linear(ff_dim, dim)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)
        self.dropout1 = nn.Dropout(dropout)
        self.dropout2 = nn.Dropout(dropout)
        self.activation = _activation(activation)
        self.pre_norm = pre_norm

    def _ff(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear2(self.dropout(self.activation(self.linear1(x))))

    def forward(self, src: torch.Tensor, pos: torch.Tensor | None = None,
                key_padding_mask: torch.Tensor | None = None) -> torch.Tensor:  # (B, S, D)
        if self.pre_norm:
            x = self.norm1(src)
            q = k = _with_pos(x, pos)
            src = src + self.dropout1(self.self_attn(q, k, x, key_padding_mask=key_padding_mask,
                                                     need_weights=False)[0])
            return src + self.dropout2(self._ff(self.norm2(src)))
        q = k = _with_pos(src, pos)
        src = self.norm1(src + self.dropout1(self.self_attn(q, k, src, key_padding_mask=key_padding_mask,
                                                            need_weights=False)[0]))
        return self.norm2(src + self.dropout2(self._ff(src)))


class DecoderLayer(nn.Module):
    """Self-attention over queries, cross-attention to the encoder memory, feed-forward."""

    def __init__(self, dim: int, heads: int, ff_dim: int, dropout: float, activation: str, pre_norm: bool) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.linear1 = nn.Linear(dim, ff_dim)
        self.linear2 = nn.Linear(ff_dim, dim)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.norm3 = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)
        self.dropout1 = nn.Dropout(dropout)
        self.dropout2 = nn.Dropout(dropout)
        self.dropout3 = nn.Dropout(dropout)
        self.activation = _activation(activation)
        self.pre_norm = pre_norm

    def _ff(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear2(self.dropout(self.activation(self.linear1(x))))

    def forward(self, tgt: torch.Tensor, memory: torch.Tensor, pos: torch.Tensor | None = None,
                query_pos: torch.Tensor | None = None,
                memory_key_padding_mask: torch.Tensor | None = None) -> torch.Tensor:  # (B, K, D)
        if self.pre_norm:
            x = self.norm1(tgt)
            q = k = _with_pos(x, query_pos)
            tgt = tgt + self.dropout1(self.self_attn(q, k, x, need_weights=False)[0])
            x = self.norm2(tgt)
            tgt = tgt + self.dropout2(self.cross_attn(_with_pos(x, query_pos), _with_pos(memory, pos), memory,
                                                      key_padding_mask=memory_key_padding_mask,
                                                      need_weights=False)[0])
            return tgt + self.dropout3(self._ff(self.norm3(tgt)))
        q = k = _with_pos(tgt, query_pos)
        tgt = self.norm1(tgt + self.dropout1(self.self_attn(q, k, tgt, need_weights=False)[0]))
        tgt = self.norm2(tgt + self.dropout2(self.cross_attn(_with_pos(tgt, query_pos), _with_pos(memory, pos),
                                                             memory, key_padding_mask=memory_key_padding_mask,
                                                             need_weights=False)[0]))
        return self.norm3(tgt + self.dropout3(self._ff(tgt)))


class TransformerEncoder(nn.Module):
    """Stack of ``EncoderLayer``: (B, S, D) -> (B, S, D)."""

    def __init__(self, layer: EncoderLayer, num_layers: int, pre_norm: bool) -> None:
        super().__init__()
        self.layers = nn.ModuleList(copy.deepcopy(layer) for _ in range(num_layers))
        self.norm = nn.LayerNorm(layer.norm1.normalized_shape) if pre_norm else nn.Identity()

    def forward(self, src: torch.Tensor, pos: torch.Tensor | None = None,
                key_padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        for layer in self.layers:
            src = layer(src, pos, key_padding_mask)  # (B, S, D)
        return self.norm(src)


class TransformerDecoder(nn.Module):
    """Stack of ``DecoderLayer`` with a final LayerNorm: (B, K, D), memory (B, S, D) -> (B, K, D)."""

    def __init__(self, layer: DecoderLayer, num_layers: int) -> None:
        super().__init__()
        self.layers = nn.ModuleList(copy.deepcopy(layer) for _ in range(num_layers))
        self.norm = nn.LayerNorm(layer.norm1.normalized_shape)

    def forward(self, tgt: torch.Tensor, memory: torch.Tensor, pos: torch.Tensor | None = None,
                query_pos: torch.Tensor | None = None,
                memory_key_padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        for layer in self.layers:
            tgt = layer(tgt, memory, pos, query_pos, memory_key_padding_mask)  # (B, K, D)
        return self.norm(tgt)


class Transformer(nn.Module):
    """Observation encoder + action decoder."""

    def __init__(self, encoder: TransformerEncoder, decoder: TransformerDecoder) -> None:
        super().__init__()
        self.encoder = encoder
        self.decoder = decoder
        for p in self.parameters():
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)

    def forward(self, src: torch.Tensor, pos: torch.Tensor, query_pos: torch.Tensor) -> torch.Tensor:
        """src (B, S, D), pos (B|1, S, D), query_pos (1, K, D) -> decoder output (B, K, D)."""
        memory = self.encoder(src, pos)  # (B, S, D)
        tgt = torch.zeros(src.shape[0], query_pos.shape[1], src.shape[2], dtype=src.dtype, device=src.device)
        return self.decoder(tgt, memory, pos, query_pos)  # (B, K, D)


def _encoder_layer(config: PolicyConfig) -> EncoderLayer:
    return EncoderLayer(config.hidden_dim, config.num_heads, config.ff_dim, config.dropout, config.activation,
                        config.pre_norm)


def build_transformer(config: PolicyConfig) -> Transformer:
    """Encoder (``encoder_layers``) and decoder (``decoder_layers``) of ``config``."""
    decoder_layer = DecoderLayer(config.hidden_dim, config.num_heads, config.ff_dim, config.dropout,
                                 config.activation, config.pre_norm)
    return Transformer(TransformerEncoder(_encoder_layer(config), config.encoder_layers, config.pre_norm),
                       TransformerDecoder(decoder_layer, config.decoder_layers))


def build_cvae_encoder(config: PolicyConfig) -> TransformerEncoder:
    """CVAE encoder over [CLS, joints, action chunk] (``cvae_encoder_layers``, same layer type)."""
    encoder = TransformerEncoder(_encoder_layer(config), config.cvae_encoder_layers, config.pre_norm)
    for p in encoder.parameters():
        if p.dim() > 1:
            nn.init.xavier_uniform_(p)
    return encoder
