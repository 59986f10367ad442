"""What every trainable model's ``loss(batch)`` returns, and the reconstruction losses of the tokenizers (Eq. 7).

:func:`m3g_lite.train.train` trains anything whose ``loss(batch)`` gives a :class:`LossOutput`; the
model modules import it from here, not from the training loop.

Shapes: B batch, T frames, C channels, J joints.
"""
from __future__ import annotations

from typing import NamedTuple

import torch

from .rotations import geodesic_distance, rot6d_to_matrix

__all__ = ["LossOutput", "weighted_l1", "geodesic_loss"]


class LossOutput(NamedTuple):
    total: torch.Tensor                      # () what the optimizer minimises
    terms: dict[str, float | torch.Tensor]   # named scalars to log (parts of total, usage, perplexity, ...)


def weighted_l1(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Mean |pred - target| over (..., C) with channel c weighted by weight[c] (C,): a mean over the kept channels."""
    return ((pred - target).abs() * weight).sum() / (weight.sum().clamp_min(1) * pred[..., 0].numel())


def geodesic_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean geodesic angle (radians) between Rot6D channels (..., 6 J) -> ().

    Both sides go through ``rot6d_to_matrix`` (Gram-Schmidt), so only the
    rotation the 6 numbers stand for counts, not their scale (paper, Eq. 7's L_rec).
    """
    shape = pred.shape[:-1] + (-1, 6)
    R1 = rot6d_to_matrix(pred.reshape(shape))  # (..., J, 3, 3)
    R2 = rot6d_to_matrix(target.reshape(shape))
    return geodesic_distance(R1, R2).mean()
