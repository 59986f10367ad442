"""What each token series contributes in frequency: a view of the granularities that needs no annotations.

The paper's picture is that coarse tokens carry long, slow gestures and fine tokens short, quick ones.
Gesture labels can test it only where a corpus has them (:mod:`m3g_lite.granularity`'s carry table).
This module asks the decoder instead. For one part and each series i of its tokenizer, the
*contribution* of series i is the decoded motion from the real tokens minus the decoded motion with
series i frozen to its most frequent token (:func:`m3g_lite.granularity.freeze_series`): what series
i's information changes in the output. Its power spectrum over time (Welch's method, summed over the
part's Rot6D channels, pooled over clips) says at which frequencies that change lives; its **spectral
centroid** (the power-weighted mean frequency) is one number per series, its median frequency another.
If coarse series carry slow motion, the centroid falls as the token covers more frames. Any folder of
clips works: the corpus's or BEAT2's.

Choices m3g_lite makes (the paper has no such measurement): Welch segments of 256 frames (8.5 s,
0.12 Hz resolution) with half overlap, a Hann window and each segment's mean removed (freezing a
series also shifts the mean pose, a 0 Hz offset that is not motion); the Rot6D channels only
(rotations, one unit; the lower body's translation and contacts are left out); the data's own
spectrum (each clip's Rot6D) printed beside as the reference.

The hypothesis tested with power (issue 31), fixed before its runs (``scripts/experiments/spectrum_seeds.py``): per part
and seed, the slope of log(centroid) on log2(frames per token) over the G series (least squares); H0: the
mean slope over seeds is 0; the test: Student's one-sample t-test of the seeds' slopes, two-sided, at 5 %
(:func:`centroid_slope_test`). A negative mean slope that the test finds means coarser series carry
slower motion; anything else, that the data do not show it.

Shapes: T frames, C channels, F frequencies, G series.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from .granularity import freeze_series
from .seedstats import log2_slope
from .part_tokenizers import PartTokenizers

__all__ = ["SEGMENT", "SeriesSpectrum", "series_spectrum", "median_frequency", "centroid", "format_series_spectrum",
           "centroid_slope", "SlopeTest", "centroid_slope_test"]

SEGMENT = 256  # Welch segment, frames (m3g_lite's choice: 8.5 s at 30 fps, 0.12 Hz resolution)


class SeriesSpectrum(NamedTuple):
    part: str
    freqs: np.ndarray          # (F,) Hz
    power: np.ndarray          # (G, F) power of each series' contribution, summed over channels, pooled over clips
    data_power: np.ndarray     # (F,) the same for the data itself (each clip minus its mean)
    frames_per_token: tuple[int, ...]  # 2^i for each series
    frames: int                # frames pooled

    @property
    def medians(self) -> list[float]:
        """Median frequency (Hz) of each series' contribution."""
        return [median_frequency(self.freqs, p) for p in self.power]

    @property
    def centroids(self) -> list[float]:
        """Spectral centroid (Hz, the power-weighted mean frequency) of each series' contribution."""
        return [centroid(self.freqs, p) for p in self.power]

    @property
    def data_median(self) -> float:
        return median_frequency(self.freqs, self.data_power)

    @property
    def data_centroid(self) -> float:
        return centroid(self.freqs, self.data_power)


def median_frequency(freqs: np.ndarray, power: np.ndarray) -> float:
    """The frequency below which half of ``power`` lies (linear interpolation between bins); nan for none."""
    c = np.cumsum(power)
    if c[-1] <= 0:
        return float("nan")
    return float(np.interp(0.5 * c[-1], c, freqs))


def centroid(freqs: np.ndarray, power: np.ndarray) -> float:
    """The power-weighted mean frequency; nan for no power."""
    total = power.sum()
    return float((freqs * power).sum() / total) if total > 0 else float("nan")


def _psd(x: np.ndarray, fps: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, C) -> (F,) frequencies and (F,) Welch power summed over channels (zero-padded to one segment)."""
    from scipy.signal import welch

    if len(x) < SEGMENT:
        x = np.concatenate([x, np.zeros((SEGMENT - len(x), x.shape[1]))])
    f, p = welch(x, fs=fps, window="hann", nperseg=SEGMENT, noverlap=SEGMENT // 2, axis=0, detrend="constant")
    return f, p.sum(axis=1)


@torch.no_grad()
def series_spectrum(tok: PartTokenizers, motions, part: str, fps: int = 30) -> SeriesSpectrum:
    """The spectrum of each series' contribution to ``part`` over ``motions`` (Motions), and the data's.

    Each clip's spectrum is weighted by its frame count when pooled."""
    if part not in tok.parts:
        raise ValueError(f"series_spectrum: the tokenizer has no part {part!r} (it has {list(tok.parts)})")
    model = tok[part]
    cfg = model.config
    rot = np.concatenate([np.arange(a, b) for a, b in cfg.rot_slices])  # the part's Rot6D channels
    was = model.training
    model.eval()
    try:
        power, data, weights, freqs = [], [], [], None
        for m in motions:
            tokens = tok.encode_motion(m)[part]  # G x (N_i,)
            real = model.decode([s[None] for s in tokens])[0].numpy()[:, rot]  # (T, C)
            per = []
            for i in range(cfg.granularities):
                frozen = model.decode([s[None] for s in freeze_series(tokens, i)])[0].numpy()[:, rot]
                freqs, p = _psd((real - frozen).astype(np.float64), fps)
                per.append(p)
            truth = tok.to_model(part, torch.from_numpy(m.to_features()[None]))[0].numpy()[:, rot].astype(np.float64)
            data.append(_psd(truth - truth.mean(0), fps)[1])
            power.append(np.stack(per))
            weights.append(len(m))
    finally:
        model.train(was)
    if not weights:
        raise ValueError("series_spectrum: no motions")
    w = np.asarray(weights, np.float64) / sum(weights)
    return SeriesSpectrum(part, freqs, np.tensordot(w, np.stack(power), axes=1), np.tensordot(w, np.stack(data), axes=1),
                          tuple(cfg.sizes), int(sum(weights)))


def format_series_spectrum(s: SeriesSpectrum) -> str:
    """One line per series: frames per token, the centroid and median frequency of its contribution, and its
    share of the contributions' power; the data's own centroid and median in the head line."""
    total = s.power.sum()
    lines = [f"{s.part} ({s.frames} frames; the data's own motion: centroid {s.data_centroid:.2f} Hz, "
             f"median {s.data_median:.2f} Hz)",
             f"  {'series':>14}  {'centroid':>9}  {'median':>8}  {'power':>6}"]
    for n, c, med, p in zip(s.frames_per_token, s.centroids, s.medians, s.power):
        label = f"{n} frame{'s' if n > 1 else ''}/token"
        lines.append(f"  {label:>14}  {c:6.2f} Hz  {med:5.2f} Hz  {p.sum() / total:6.1%}")
    return "\n".join(lines)


def centroid_slope(centroids, frames_per_token) -> float:
    """The least-squares slope of log(centroid) on log2(frames per token): how the centroid changes per
    doubling of the token's length, as a log ratio (negative: coarser series, slower motion)."""
    return log2_slope(centroids, frames_per_token)


class SlopeTest(NamedTuple):
    part: str
    slopes: list[float]   # one per seed
    mean: float
    std: float            # sample std (ddof 1)
    p: float | None       # two-sided one-sample t-test of the slopes against 0; None with fewer than 2 seeds
    falls_per_seed: int   # seeds whose slope is negative


def centroid_slope_test(rows, part: str) -> SlopeTest:
    """The prespecified test (module docstring) on rows with "part", "centroid_hz" and "frames_per_token"
    (``results/spectrum_seeds.jsonl``), one row per seed."""
    from scipy import stats

    slopes = [centroid_slope(r["centroid_hz"], r["frames_per_token"]) for r in rows if r["part"] == part]
    if not slopes:
        raise ValueError(f"centroid_slope_test: no rows of part {part!r}")
    a = np.asarray(slopes)
    p = float(stats.ttest_1samp(a, 0.0).pvalue) if len(a) >= 2 and a.std() > 0 else None
    return SlopeTest(part, slopes, float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0, p,
                     int((a < 0).sum()))

