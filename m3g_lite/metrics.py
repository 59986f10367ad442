"""Metrics of the paper's tables. This module starts with the tokenizers' reconstruction error.

JRMSE (paper, Tables 2 and 4: "joints' rotation Mean Square Error", per body
part). The paper does not say in which rotation representation the error is
taken, nor how it is normalised (FACTS.md section 1). m3g_lite's choice, used
everywhere in the course:

- upper / hands / lower: the mean, over frames, the part's joints and the 6
  numbers, of the squared difference of the **Rot6D** values (the
  representation the tokenizer reads and writes). It is dimensionless: Rot6D
  entries are rotation-matrix entries, in [-1, 1];
- face: the same over the jaw's Rot6D **and** the 100 expression coefficients
  (the face tokenizer's 106 channels);
- global: the mean squared error of the translation, in m^2.

The paper prints face x1e-3 and the others x1e-2; :data:`PAPER_SCALE` holds
those factors and :func:`format_jrmse` prints a value with its unit and scale,
so nobody mistakes 2.97 for 2.97. Our numbers are comparable with each other,
not with the paper's (different data, and a normalisation we had to choose).
For intuition the course also reports :func:`mean_angle_deg`, the mean
geodesic angle between true and reconstructed joint rotations.
"""
from __future__ import annotations

import numpy as np

from .motion import Motion, part_features
from .rotations import axis_angle_to_matrix, geodesic_distance
from .skeleton import PARTS

__all__ = ["jrmse", "jrmse_all", "mean_angle_deg", "PAPER_SCALE", "JRMSE_UNITS", "format_jrmse"]

PAPER_SCALE = {"face": 1e-3, "upper": 1e-2, "hands": 1e-2, "lower": 1e-2, "global": 1e-2}
JRMSE_UNITS = {"face": "Rot6D+expr MSE", "upper": "Rot6D MSE", "hands": "Rot6D MSE", "lower": "Rot6D MSE",
               "global": "m^2"}


def _pair(gt: Motion, pred: Motion) -> int:
    if len(gt) != len(pred):
        raise ValueError(f"jrmse: clips differ in length ({len(gt)} vs {len(pred)} frames)")
    return len(gt)


def jrmse(gt: Motion, pred: Motion, part: str) -> float:
    """Reconstruction error of one part (see the module docstring for the definition)."""
    _pair(gt, pred)
    if part == "global":
        return float(np.mean((gt.trans - pred.trans) ** 2))
    if part not in PARTS:
        raise ValueError(f"jrmse: part must be one of {list(PARTS) + ['global']}, got {part!r}")
    a, b = part_features(gt.to_features())[part], part_features(pred.to_features())[part]  # (T, C)
    # face: all 106 channels (jaw Rot6D + expressions); lower: its Rot6D only (trans is "global", contacts derived)
    n = a.shape[1] if part == "face" else 6 * len(PARTS[part])
    return float(np.mean((a[:, :n] - b[:, :n]) ** 2))


def jrmse_all(gt: Motion, pred: Motion) -> dict[str, float]:
    """{"face", "upper", "hands", "lower", "global"} -> JRMSE."""
    return {p: jrmse(gt, pred, p) for p in ("face", "upper", "hands", "lower", "global")}


def mean_angle_deg(gt: Motion, pred: Motion, part: str) -> float:
    """Mean geodesic angle, in degrees, between true and predicted rotations of a part's joints."""
    _pair(gt, pred)
    idx = list(PARTS[part])
    Ra = axis_angle_to_matrix(gt.poses[:, idx].astype(np.float64))
    Rb = axis_angle_to_matrix(pred.poses[:, idx].astype(np.float64))
    return float(np.degrees(geodesic_distance(Ra, Rb, eps=0.0).mean()))


def format_jrmse(part: str, value: float, std: float | None = None) -> str:
    """'upper 2.972 ± 0.020 (x1e-2, Rot6D MSE)': the value in the paper's table scaling, with its unit."""
    s = PAPER_SCALE[part]
    exp = int(round(np.log10(s)))
    body = f"{value / s:.3f}" + ("" if std is None else f" ± {std / s:.3f}")
    return f"{part} {body} (x1e{exp}, {JRMSE_UNITS[part]})"
