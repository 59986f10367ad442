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
- the width is not tuned on a metric but fitted to the data (:mod:`m3g_lite.smoothing_fit`): the sigma
  whose filtered motions of the *training* clips have the training motion's own bandwidth.
- :data:`DECODE_SIGMA`: the generation fit of the shipped M3G (tested in tests/test_smoothing.py), the
  default of :func:`m3g_lite.generate.generate_motion`; 0 decodes as the paper does.

The filter leaves the tokens alone: generation chooses exactly the same tokens with or without it,
and only the decoding differs, so the two can be compared token for token.

Shapes: B batch, T frames, C channels, S grid points.
"""
from __future__ import annotations

import math
import torch
import torch.nn.functional as F

__all__ = ["DECODE_SIGMA", "radius", "smooth_time"]

# Frames: m3g_lite.smoothing_fit.fit_generation_sigma of the shipped checkpoints/predictor_m3g.pt on FIT_CLIPS
# of the corpus's training split (tests/test_smoothing.py refits it and fails if it moves). The same fit on the
# tokenizer's reconstructions alone (fit_reconstruction_sigma) gives 0.625: the predictor's token choices add flicker.
DECODE_SIGMA = 0.75


def radius(sigma: float) -> int:
    """Frames :func:`smooth_time` reads on each side of a frame (0 for ``sigma`` 0): a chunk of a long clip
    low-passed with this many frames of its neighbours gets the same numbers as the whole clip."""
    return max(1, math.ceil(3 * sigma)) if sigma > 0 else 0


def smooth_time(y: torch.Tensor, sigma: float) -> torch.Tensor:
    """(..., T, C) -> (..., T, C): every channel convolved along T with a Gaussian of ``sigma`` frames,
    truncated at 3 sigma and normalised to sum 1; the clip's first and last frames are repeated beyond
    its ends (a constant signal stays constant). ``sigma`` 0 returns ``y`` itself."""
    if sigma < 0 or not math.isfinite(sigma):
        raise ValueError(f"smooth_time: sigma must be a finite number >= 0 (frames), got {sigma}")
    if sigma == 0:
        return y
    r = radius(sigma)
    t = torch.arange(-r, r + 1, dtype=y.dtype, device=y.device)
    k = torch.exp(-0.5 * (t / sigma) ** 2)
    k = k / k.sum()  # (2r + 1,)
    lead, (T, C) = y.shape[:-2], y.shape[-2:]
    x = y.reshape(-1, T, C).transpose(1, 2)  # (B, C, T)
    x = F.pad(x, (r, r), mode="replicate")  # (B, C, T + 2r)
    out = F.conv1d(x, k.view(1, 1, -1).expand(C, 1, -1), groups=C)  # (B, C, T)
    return out.transpose(1, 2).reshape(*lead, T, C)
