"""Fitting the width of the decode low-pass (:mod:`m3g_lite.smoothing`) to the data's bandwidth.

The width is not tuned on a metric: :func:`fit_sigma` keeps the sigma whose filtered motions of the
*training* clips have the training motion's own bandwidth (:func:`m3g_lite.pairing.bandwidth_hz`: 95 % of
the gesturing joints' velocity power). :func:`fit_generation_sigma` fits it on what the filter is applied
to, the model's generation (this gives :data:`m3g_lite.smoothing.DECODE_SIGMA`);
:func:`fit_reconstruction_sigma` on the tokenizer's reconstructions alone (a narrower width: the
predictor's token choices add flicker of their own).

Shapes: S grid points.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .evaluate import generate_for
from .pairing import bandwidth_hz

__all__ = ["SIGMA_GRID", "FIT_CLIPS", "SigmaFit", "fit_sigma", "fit_reconstruction_sigma", "fit_generation_sigma"]

FIT_CLIPS = slice(None, None, 3)  # every third training clip (9 of 27, every speaker): the fit costs 9 x 10 generations
SIGMA_GRID: tuple[float, ...] = (0.0, 0.25, 0.5, 0.625, 0.75, 0.875, 1.0, 1.25, 1.5, 2.0)


class SigmaFit(NamedTuple):
    sigma: float                # the grid point whose filtered motions' bandwidth is nearest the data's
    data_hz: float              # mean bandwidth of the reference motions themselves
    grid: tuple[float, ...]     # (S,) the sigmas tried
    filtered_hz: tuple[float, ...]  # (S,) mean bandwidth of the filtered motions at each sigma


def fit_sigma(make: Callable[[float], Sequence], references: Sequence, grid: Sequence[float] = SIGMA_GRID) -> SigmaFit:
    """The grid point sigma whose motions ``make(sigma)`` (paired with ``references``) have, on average,
    the references' own bandwidth (:func:`m3g_lite.pairing.bandwidth_hz`: 95 % of the gesturing joints'
    velocity power)."""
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
    clips = list(clips)
    return fit_sigma(lambda sigma: [generate_for(model, c, vocab, seed, decode_sigma=sigma) for c in clips],
                     [c.motion for c in clips], grid)
