"""A low-pass filter on the decoder's output: motion as smooth as the data, at no cost in error.

Not in the paper (a named deviation of m3g_lite, switchable; see notebook 07). Every tokenizer
of the sweep reconstructs its clips with about twice the data's joint acceleration and four times
its jerk (notebook 04, "How smooth is a reconstruction?"), and generated motion inherits it. The
jitter is a frame-to-frame flicker of the decoded pose, not a worse pose: the reconstruction's
velocity has 95 % of its power below 12 Hz where the data's has it below 6 Hz
(:func:`m3g_lite.pairing.bandwidth_hz`), and blurring the decoder's output over about one frame
removes the excess without raising the reconstruction error. Measured on the corpus test split at
DECODE_SIGMA = 0.75 frames: the shipped MGVQ-VAE's reconstruction goes from 2.06x to 1.13x the data's
acceleration, jerk 3.80x -> 1.29x, speed 1.15x -> 1.01x, upper-body JRMSE 1.157e-3 -> 1.144e-3, hands
1.603e-3 -> 1.605e-3; the shipped M3G's generation (``evaluate``, 5 seeds) from 2.27x to 1.24x, with
Sync and the Sync gap unchanged. A wider blur smooths more and costs error (sigma 2: 0.58x, upper
1.167e-3) and speed.

- :func:`smooth_time`: a Gaussian along time on (..., T, C) tensors (edges: the first and last
  frame repeated), applied to the decoders' model-side outputs (Rot6D, normalised channels, x/z
  velocity) before they become a Motion, so the Rot6D columns are re-orthonormalised after it.
- :func:`fit_sigma`: the width is not tuned on a metric but fitted to the data: the sigma whose
  filtered motions of the *training* clips have the training motion's own bandwidth.
  :func:`fit_generation_sigma` fits it on what it is applied to, the model's generation;
  :func:`fit_reconstruction_sigma` on the tokenizer's reconstructions alone (a narrower width: the
  predictor's token choices add flicker of their own).
- :data:`DECODE_SIGMA`: the generation fit of the shipped M3G (tested in tests/test_smoothing.py), the
  default of :func:`m3g_lite.generate.generate_motion`; 0 decodes as the paper does.

The filter leaves the tokens alone: generation chooses exactly the same tokens with or without it,
and only the decoding differs, so the two can be compared token for token.

Shapes: B batch, T frames, C channels, S grid points.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F

__all__ = ["DECODE_SIGMA", "SIGMA_GRID", "FIT_CLIPS", "smooth_time", "SigmaFit", "fit_sigma", "fit_reconstruction_sigma",
           "fit_generation_sigma"]

# Frames: fit_generation_sigma of the shipped checkpoints/predictor_m3g.pt on FIT_CLIPS of the corpus's
# training split (tests/test_smoothing.py refits it and fails if it moves). The same fit on the tokenizer's
# reconstructions alone (fit_reconstruction_sigma) gives 0.625: the predictor's token choices add flicker.
DECODE_SIGMA = 0.75
FIT_CLIPS = slice(None, None, 3)  # every third training clip (9 of 27, every speaker): the fit costs 9 x 10 generations
SIGMA_GRID: tuple[float, ...] = (0.0, 0.25, 0.5, 0.625, 0.75, 0.875, 1.0, 1.25, 1.5, 2.0)


def smooth_time(y: torch.Tensor, sigma: float) -> torch.Tensor:
    """(..., T, C) -> (..., T, C): every channel convolved along T with a Gaussian of ``sigma`` frames,
    truncated at 3 sigma and normalised to sum 1; the clip's first and last frames are repeated beyond
    its ends (a constant signal stays constant). ``sigma`` 0 returns ``y`` itself."""
    if sigma < 0 or not math.isfinite(sigma):
        raise ValueError(f"smooth_time: sigma must be a finite number >= 0 (frames), got {sigma}")
    if sigma == 0:
        return y
    r = max(1, math.ceil(3 * sigma))
    t = torch.arange(-r, r + 1, dtype=y.dtype, device=y.device)
    k = torch.exp(-0.5 * (t / sigma) ** 2)
    k = k / k.sum()  # (2r + 1,)
    lead, (T, C) = y.shape[:-2], y.shape[-2:]
    x = y.reshape(-1, T, C).transpose(1, 2)  # (B, C, T)
    x = F.pad(x, (r, r), mode="replicate")  # (B, C, T + 2r)
    out = F.conv1d(x, k.view(1, 1, -1).expand(C, 1, -1), groups=C)  # (B, C, T)
    return out.transpose(1, 2).reshape(*lead, T, C)


class SigmaFit(NamedTuple):
    sigma: float                # the grid point whose filtered motions' bandwidth is nearest the data's
    data_hz: float              # mean bandwidth of the reference motions themselves
    grid: tuple[float, ...]     # (S,) the sigmas tried
    filtered_hz: tuple[float, ...]  # (S,) mean bandwidth of the filtered motions at each sigma


def fit_sigma(make: Callable[[float], Sequence], references: Sequence, grid: Sequence[float] = SIGMA_GRID) -> SigmaFit:
    """The grid point sigma whose motions ``make(sigma)`` (paired with ``references``) have, on average,
    the references' own bandwidth (:func:`m3g_lite.pairing.bandwidth_hz`: 95 % of the gesturing joints'
    velocity power)."""
    from .pairing import bandwidth_hz

    references = list(references)
    if not references or not grid:
        raise ValueError(f"fit_sigma: need at least one motion and one sigma, got {len(references)} and {len(grid)}")
    data_hz = float(np.mean([bandwidth_hz(m) for m in references]))
    hz = np.array([np.mean([bandwidth_hz(m) for m in make(sigma)]) for sigma in grid])  # (S,)
    best = int(np.argmin(np.abs(hz - data_hz)))
    return SigmaFit(float(grid[best]), data_hz, tuple(float(g) for g in grid), tuple(float(h) for h in hz))


def fit_reconstruction_sigma(tokenizers, motions: Sequence, grid: Sequence[float] = SIGMA_GRID) -> SigmaFit:
    """:func:`fit_sigma` for ``tokenizers``' reconstructions of ``motions``: the tokenizer's own flicker."""
    motions = list(motions)
    return fit_sigma(lambda sigma: [tokenizers.reconstruct(m, sigma=sigma) for m in motions], motions, grid)


def fit_generation_sigma(model, clips: Sequence, vocab, grid: Sequence[float] = SIGMA_GRID, seed: int = 0) -> SigmaFit:
    """:func:`fit_sigma` for what the filter is applied to: ``model``'s generation for ``clips`` (their
    speech and words, seeded by their first frames as :func:`m3g_lite.evaluate.generate_for` does, at
    generation ``seed``), against the clips' own motion. The same seed draws the same tokens at every
    sigma, so only the filter varies. Pass training clips: the fit never sees the clips the tables are
    scored on."""
    from .evaluate import generate_for

    clips = list(clips)
    return fit_sigma(lambda sigma: [generate_for(model, c, vocab, seed, decode_sigma=sigma) for c in clips],
                     [c.motion for c in clips], grid)
