"""The attention blocks of the token predictor: SAN, TCAT and their positional encodings.

The paper (Eq. 9, 13, 15) names two attention networks and does not specify either:

- ``SAN``, a *self-attentive network*: a stack of Transformer encoder blocks
  (self-attention, then a feed-forward layer). It reads the body hints, the
  masked motion whose first 8 frames are known.
- ``TCAT``, a *temporal cross-attention Transformer decoder*: Transformer decoder
  blocks (self-attention over the queries, cross-attention from the queries to a
  second sequence, feed-forward). Eq. 9 uses it between the hints and the
  audio-text features, Eq. 13 between the two multi-granular views of one part,
  Eq. 15 between a part's view and the full-body latent.

Choices where the paper is silent (commented where they are made):

- pre-norm blocks (LayerNorm before each sub-layer), GELU, dropout 0.1;
- attention over the whole window, no local mask: a training window is 64
  frames (2.1 s), short enough that "temporal" is carried by the positions;
- positions are *times*, not indices: a token of series i stands for frames
  [2^i n, 2^i (n + 1)), and gets the sinusoidal encoding of its centre frame
  2^i n + (2^i - 1) / 2. Tokens of different granularities covering the same
  instant thus get nearby encodings, and a learned embedding per granularity
  tells them apart (:class:`MultiGranularPositions`).

The attention itself is ``torch.nn.functional.scaled_dot_product_attention``
inside a small :class:`Attention` (projections and heads): the course teaches
what M3G connects, not how softmax(QK^T / sqrt(h)) V is computed. Dropout is on
the residual branches, not on the attention weights (measured: dropping
attention weights cost a fifth of a CPU training step).

Shapes: B batch, T frames (or tokens), S memory length, H width, G granularities, N_i tokens of series i.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from .tokenizer import token_size

__all__ = ["Attention", "sinusoidal", "token_times", "token_positions", "MultiGranularPositions", "EncoderBlock", "DecoderBlock", "SAN", "TCAT"]


def sinusoidal(times: torch.Tensor, width: int) -> torch.Tensor:
    """Fixed sinusoidal encoding of (possibly fractional) frame times: (T,) -> (T, H).

    Channel pairs (sin, cos) at wavelengths from 2 pi to 10000 * 2 pi frames
    (the Transformer's), so any length works, including audio longer than training windows.
    """
    half = width // 2
    freq = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32, device=times.device) / half)  # (H/2,)
    angle = times.float()[:, None] * freq[None]  # (T, H/2)
    out = torch.cat([angle.sin(), angle.cos()], dim=-1)  # (T, 2 (H/2))
    if width % 2:
        out = torch.cat([out, out.new_zeros(len(times), 1)], dim=-1)
    return out


@functools.lru_cache(maxsize=128)
def _positions(n_tokens: int, size: int, width: int, device: str) -> torch.Tensor:
    """``sinusoidal(token_times(n_tokens, size), width)``, computed once per shape: a forward pass asks for the
    same few (generation: 125 calls a minute of speech, 3 % of its time). Made outside inference mode and
    without grad, so the same tensor serves generation and training alike."""
    with torch.inference_mode(False), torch.no_grad():
        return sinusoidal(token_times(n_tokens, size, device), width)


def token_positions(n_tokens: int, size: int, width: int, device=None) -> torch.Tensor:
    """(N, H) the time encoding of a series of ``n_tokens`` tokens of ``size`` frames (read-only, cached)."""
    return _positions(n_tokens, size, width, str(torch.device(device or "cpu")))


def token_times(n_tokens: int, size: int, device=None) -> torch.Tensor:
    """Centre frame of each token of a series with ``size`` frames per token: (N,) float."""
    return torch.arange(n_tokens, dtype=torch.float32, device=device) * size + (size - 1) / 2


class MultiGranularPositions(nn.Module):
    """Positions for G series of one part, concatenated into one sequence.

    ``forward(series)`` takes G tensors (B, N_i, H) and returns their
    concatenation (B, sum N_i, H) with each token's time encoding and its
    granularity embedding added; ``split`` undoes the concatenation.
    """

    def __init__(self, width: int, granularities: int):
        super().__init__()
        self.width = width
        self.level = nn.Embedding(granularities, width)  # which granularity a token belongs to (learned)

    def forward(self, series: Sequence[torch.Tensor]) -> torch.Tensor:
        out = []
        for i, s in enumerate(series):  # s (B, N_i, H)
            pos = token_positions(s.shape[1], token_size(i), self.width, s.device)  # (N_i, H)
            out.append(s + pos[None] + self.level.weight[i])
        return torch.cat(out, dim=1)  # (B, sum N_i, H)

    @staticmethod
    def split(x: torch.Tensor, lengths: Sequence[int]) -> list[torch.Tensor]:
        return list(x.split(list(lengths), dim=1))


class Attention(nn.Module):
    """Multi-head attention: queries x (B, T, H) attend to m (B, S, H) -> (B, T, H)."""

    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.q, self.kv, self.out = nn.Linear(width, width), nn.Linear(width, 2 * width), nn.Linear(width, width)

    def forward(self, x: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
        B, T, H = x.shape
        q = self.q(x).view(B, T, self.heads, -1).transpose(1, 2)  # (B, heads, T, H/heads)
        k, v = self.kv(m).view(B, m.shape[1], 2, self.heads, -1).permute(2, 0, 3, 1, 4)  # 2 x (B, heads, S, H/heads)
        y = F.scaled_dot_product_attention(q, k, v)  # (B, heads, T, H/heads)
        return self.out(y.transpose(1, 2).reshape(B, T, H))


class _FeedForward(nn.Sequential):
    def __init__(self, width: int, ff: int, dropout: float):
        super().__init__(nn.Linear(width, ff), nn.GELU(), nn.Dropout(dropout), nn.Linear(ff, width))


class EncoderBlock(nn.Module):
    """x + SelfAttn(LN x), then + FFN(LN x): one block of :class:`SAN`. (B, T, H) -> (B, T, H)."""

    def __init__(self, width: int, heads: int, ff: int, dropout: float = 0.1):
        super().__init__()
        self.norm1, self.norm2 = nn.LayerNorm(width), nn.LayerNorm(width)  # pre-norm (choice: trains stably)
        self.attn = Attention(width, heads)
        self.ff = _FeedForward(width, ff, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.norm1(x)
        x = x + self.drop(self.attn(h, h))
        return x + self.drop(self.ff(self.norm2(x)))


class DecoderBlock(nn.Module):
    """One block of :class:`TCAT`: self-attention over the queries x, cross-attention from x to
    the memory m, feed-forward; each pre-norm with a residual. x (B, T, H), m (B, S, H) -> (B, T, H)."""

    def __init__(self, width: int, heads: int, ff: int, dropout: float = 0.1):
        super().__init__()
        self.norm_q, self.norm_x, self.norm_m, self.norm_f = (nn.LayerNorm(width) for _ in range(4))
        self.self_attn, self.cross_attn = Attention(width, heads), Attention(width, heads)
        self.ff = _FeedForward(width, ff, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
        h = self.norm_q(x)
        x = x + self.drop(self.self_attn(h, h))
        mem = self.norm_m(m)
        x = x + self.drop(self.cross_attn(self.norm_x(x), mem))
        return x + self.drop(self.ff(self.norm_f(x)))


class SAN(nn.Module):
    """Self-attentive network of Eq. 9 (``h_hints = SAN(g_masked + p_t)``): encoder blocks + final norm."""

    def __init__(self, width: int, heads: int, ff: int, layers: int = 1, dropout: float = 0.1):
        super().__init__()
        self.blocks = nn.ModuleList(EncoderBlock(width, heads, ff, dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, T, H) -> (B, T, H)
        for block in self.blocks:
            x = block(x)
        return self.norm(x)


class TCAT(nn.Module):
    """Temporal cross-attention Transformer decoder (Eq. 9, 13, 15): queries attend to a memory.

    ``TCAT(x, m)``: x (B, T, H) queries, m (B, S, H) memory -> (B, T, H). Positions must
    already be in x and m (the callers add times and granularities).
    """

    def __init__(self, width: int, heads: int, ff: int, layers: int = 1, dropout: float = 0.1):
        super().__init__()
        self.blocks = nn.ModuleList(DecoderBlock(width, heads, ff, dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(width)

    def forward(self, x: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
        for block in self.blocks:
            x = block(x, m)
        return self.norm(x)
