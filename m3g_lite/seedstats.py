"""Numbers over seeds: mean ± std, Welch's t-test and Hedges' g against a reference row.

Every table of the course that compares runs (tokenizer sweeps, evaluation methods, generation
ablations) summarises its seeds with :func:`seed_summary`, so the test and the effect size are
computed one way.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["SeedSummary", "seed_summary", "welch_p", "paired_p", "hedges_g", "detectable_difference", "log2_slope"]


class SeedSummary(NamedTuple):
    n: int
    mean: float
    std: float          # sample std (ddof 1); 0 for one seed
    p: float | None     # Welch's two-sided p against the reference; None without one or with < 2 seeds a side
    g: float | None     # Hedges' g of mean - reference mean in pooled stds; None as p


def welch_p(xs: Sequence[float], ref: Sequence[float]) -> float | None:
    """Welch's t-test (unequal variances), two-sided; None with fewer than 2 values a side or no spread at all."""
    from scipy import stats

    if len(xs) < 2 or len(ref) < 2 or (np.std(xs) == 0 and np.std(ref) == 0):
        return None
    with warnings.catch_warnings():  # near-identical samples: scipy warns, the p-value stands
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(xs, ref, equal_var=False).pvalue)


def paired_p(xs: Sequence[float], ys: Sequence[float]) -> float | None:
    """Paired t-test, two-sided, of xs[i] against ys[i] (runs that share seed i: the same data order and the
    same initial random numbers); None with fewer than 2 pairs or no spread in the differences."""
    from scipy import stats

    d = np.asarray(xs, float) - np.asarray(ys, float)
    if len(d) < 2 or np.std(d) == 0:
        return None
    return float(stats.ttest_rel(xs, ys).pvalue)


def hedges_g(xs: Sequence[float], ys: Sequence[float]) -> float:
    """Effect size of mean(xs) - mean(ys) in pooled standard deviations, small-sample corrected (Hedges' g)."""
    nx, ny = len(xs), len(ys)
    pooled = np.sqrt(((nx - 1) * np.var(xs, ddof=1) + (ny - 1) * np.var(ys, ddof=1)) / (nx + ny - 2))
    if pooled == 0:
        return 0.0 if np.mean(xs) == np.mean(ys) else float("inf") * np.sign(np.mean(xs) - np.mean(ys))
    return float((np.mean(xs) - np.mean(ys)) / pooled * (1 - 3 / (4 * (nx + ny) - 9)))


def seed_summary(xs: Sequence[float], ref: Sequence[float] | None = None) -> SeedSummary:
    """``xs`` (one value per seed) summarised, and tested against ``ref`` (the reference row's values) when given."""
    xs = [float(x) for x in xs]
    p = g = None
    if ref is not None and len(xs) > 1 and len(ref) > 1:
        p = welch_p(xs, ref)
        g = hedges_g(xs, ref)
    return SeedSummary(len(xs), float(np.mean(xs)), float(np.std(xs, ddof=1)) if len(xs) > 1 else 0.0, p, g)


def detectable_difference(std_a: float, n_a: int, std_b: float, n_b: int, alpha: float = 0.05,
                          power: float = 0.8) -> float | None:
    """The smallest true difference of means that Welch's two-sided test at ``alpha`` finds with probability
    ``power``, for two rows with these seed stds and counts (the normal-theory formula with Student's t
    quantiles at the Welch-Satterthwaite degrees of freedom). None where neither row has a spread to go on."""
    from scipy import stats

    va = std_a ** 2 / n_a if n_a > 1 else 0.0
    vb = std_b ** 2 / n_b if n_b > 1 else 0.0
    if va + vb == 0:
        return None
    df = (va + vb) ** 2 / ((va ** 2 / (n_a - 1) if va else 0.0) + (vb ** 2 / (n_b - 1) if vb else 0.0))
    return float((stats.t.ppf(1 - alpha / 2, df) + stats.t.ppf(power, df)) * np.sqrt(va + vb))


def log2_slope(values: Sequence[float], frames_per_token: Sequence[float]) -> float:
    """The least-squares slope of log(value) on log2(frames per token): how a per-series quantity changes
    per doubling of the token's length, as a log ratio (NaN for fewer than two series or a value <= 0).
    One statistic per seed for the tests over seeds of notebook 04 (spectral centroids, level preferences)."""
    x = np.log2(np.asarray(frames_per_token, np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log(np.asarray(values, np.float64))
    if len(x) < 2 or not np.all(np.isfinite(y)):
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])
