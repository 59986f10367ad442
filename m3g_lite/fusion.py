"""Audio and text features, and their fusion (paper, "Audio and Context Feature Fusion", Eq. 8).

    r = audio features from onset o and amplitude a          (T, d)  "rhythmic"
    c = text features from per-frame word embeddings         (T, d)  "content"
    alpha = Softmax(MLP(r, c))                               (T, d)  element-wise
    f = alpha * r + (1 - alpha) * c                          (T, d)

M3G runs this twice, with separate weights, for a face stream and a body
stream ("two independent feature extraction ... workflows", the paper's
"Latent Generation" paragraph): :class:`AudioTextFusion` is one stream.

Choices where the paper is open (commented at the line):

- What the softmax is over. alpha is (T, d) and ``1 - alpha`` weighs c, so
  each element chooses between two sources: the MLP gives two logits per
  element, one for r and one for c, and the softmax is over that pair (it
  equals a sigmoid of their difference). alpha near 1: that channel listens to
  the rhythm at that frame; near 0: to the words.
- Encoders. The raw inputs are 2 numbers (onset, amplitude) and a 50-d GloVe
  vector per frame (the paper uses fastText; m3g_lite ships GloVe 6B 50-d, see
  :mod:`m3g_lite.text`). Each goes through two 1-D convolutions of kernel 5,
  so every frame sees +-4 frames (0.27 s) of context before fusion.
- "w/o text" (Table 3): ``use_text=False`` fixes alpha = 1, so f = r.

Shapes: B batch, T frames, E word-vector width, d fused width.
"""
from __future__ import annotations

from typing import NamedTuple

import torch
from torch import nn

__all__ = ["FeatureEncoder", "FusionOutput", "AudioTextFusion"]


class FeatureEncoder(nn.Module):
    """Per-frame features with temporal context: (B, T, C) -> (B, T, d), two convs of kernel 5."""

    def __init__(self, in_dim: int, width: int, kernel: int = 5):
        super().__init__()
        pad = kernel // 2  # "same" length: frame t sees t-2..t+2 per conv, t-4..t+4 in all
        self.net = nn.Sequential(nn.Conv1d(in_dim, width, kernel, padding=pad), nn.GELU(),
                                 nn.Conv1d(width, width, kernel, padding=pad))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.transpose(1, 2)).transpose(1, 2)  # (B, C, T) -> (B, d, T) -> (B, T, d)


class FusionOutput(NamedTuple):
    fused: torch.Tensor    # (B, T, d) f of Eq. 8
    alpha: torch.Tensor    # (B, T, d) weight of the audio features r (1 - alpha weighs the words c)
    rhythm: torch.Tensor   # (B, T, d) r
    content: torch.Tensor  # (B, T, d) c (zeros without text)


class AudioTextFusion(nn.Module):
    """One stream of Eq. 8: audio (B, T, 2) and word vectors (B, T, E) -> :class:`FusionOutput`."""

    def __init__(self, audio_dim: int = 2, word_dim: int = 50, width: int = 64, use_text: bool = True):
        super().__init__()
        self.width, self.use_text = width, use_text
        self.audio = FeatureEncoder(audio_dim, width)  # r from (onset, amplitude)
        self.text = FeatureEncoder(word_dim, width) if use_text else None  # c from word vectors
        # MLP(r, c): the two are concatenated; 2 logits per channel (r's and c's), softmax over the pair
        self.mlp = nn.Sequential(nn.Linear(2 * width, width), nn.GELU(), nn.Linear(width, 2 * width)) if use_text else None

    def forward(self, audio: torch.Tensor, words: torch.Tensor | None) -> FusionOutput:
        r = self.audio(audio)  # (B, T, d)
        if not self.use_text:  # "w/o text": alpha = 1 everywhere, f = r
            return FusionOutput(r, torch.ones_like(r), r, torch.zeros_like(r))
        if words is None:
            raise ValueError("AudioTextFusion: this stream was built with use_text=True and needs word vectors; "
                             "pass zeros for audio-only input (what m3g_lite.generate does)")
        c = self.text(words)  # (B, T, d)
        logits = self.mlp(torch.cat([r, c], dim=-1)).unflatten(-1, (self.width, 2))  # (B, T, d, 2)
        alpha = logits.softmax(dim=-1)[..., 0]  # (B, T, d): share of r in each element
        return FusionOutput(alpha * r + (1 - alpha) * c, alpha, r, c)
