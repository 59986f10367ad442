"""Metrics of the paper's tables: reconstruction (JRMSE) and generation (FGD, BC, Diversity, face MSE, LVD).

Every metric takes :class:`~m3g_lite.motion.Motion` objects (or lists of them)
and returns a float in its own unit. :data:`PAPER_SCALE` (here, for JRMSE) and
:data:`m3g_lite.evaluate.METRIC_TABLE` (for the generation columns) say what that
unit is and how the paper's tables scale it, and ``format_jrmse`` /
``evaluate.format_metric`` print both, because EMAGE's users report mistaking the
table's x1e-1 / x1e-8 for the numbers themselves (PantoMatrix issue tracker).

Generation metrics (the field's definitions: BEAT, Liu et al. ECCV 2022; EMAGE, Liu et al. CVPR 2024):

- ``fgd(real, generated)``: Frechet distance between the two sets' feature
  vectors from :mod:`m3g_lite.feature_net` (m3g_lite's own auto-encoder,
  trained on ``data_samples``), ``|mu1 - mu2|^2 + Tr(S1 + S2 - 2 (S1 S2)^(1/2))``
  with 1e-6 added to the covariances' diagonals. The matrix square root is taken
  stably: ``Tr((S1 S2)^(1/2)) = Tr((A S2 A)^(1/2))`` with ``A = S1^(1/2)``, and
  ``A S2 A`` is symmetric positive semi-definite, so both roots come from
  ``eigh`` with negative round-off eigenvalues clipped to 0 (no complex parts to
  drop, unlike ``scipy.linalg.sqrtm`` on the non-symmetric ``S1 S2``). Unit:
  squared feature units of *our* network: comparable only with FGDs from it.
- ``beat_consistency(motion, audio)``: how close motion beats fall to audio
  onsets, in [0, 1] (higher is better); defined at :func:`beat_consistency`.
- ``diversity(motion)``: L1div, mean over frames of the L1 distance (metres,
  summed over joints and axes) of the root-relative pose to the clip's mean pose.
- ``face_mse``, ``face_lvd``: on the jaw rotation (axis-angle, rad) and the 100
  FLAME expression coefficients, **not on FLAME mesh vertices** as in the paper
  (the FLAME model is licensed and not shipped), so their values are not
  comparable with the paper's x1e-8 / x1e-5 vertex figures.

JRMSE (paper, Tables 2 and 4: "joints' rotation Mean Square Error", per body
part). The paper does not say in which rotation representation the error is
taken, nor how it is normalised. m3g_lite's choice, used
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

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .motion import PART_NAMES, Motion, part_features
from .rotations import axis_angle_to_matrix, geodesic_distance
from .skeleton import PARTS

__all__ = ["TABLE_PARTS", "jrmse", "jrmse_all", "mean_angle_deg", "PAPER_SCALE", "JRMSE_UNITS", "format_jrmse",
           "frechet_distance", "fgd", "beat_consistency", "motion_beats", "audio_onsets", "beat_score", "diversity", "face_mse", "face_lvd",
           "BC_SIGMA_S", "BC_SKIP_S", "FACE_CHANNELS", "ChannelErrors", "channel_errors"]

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


TABLE_PARTS: tuple[str, ...] = (*PART_NAMES, "global")  # the columns of every reconstruction table: parts + translation


def jrmse_all(gt: Motion, pred: Motion) -> dict[str, float]:
    """{part of TABLE_PARTS: JRMSE}."""
    return {p: jrmse(gt, pred, p) for p in TABLE_PARTS}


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


# ---- generation metrics -------------------------------------------------------------------------

BC_SIGMA_S = 0.3   # seconds: the Gaussian width of beat consistency (EMAGE's evaluation)
BC_SKIP_S = 2.0    # seconds skipped at each end of a clip
BC_ORDER = 3       # a motion beat is a minimum over +-3 frames (a 7-frame neighbourhood)
BC_MIN_SPEED = 0.1  # ... where the normalised speed exceeds this


def _motions(x) -> list[Motion]:
    return [x] if isinstance(x, Motion) else list(x)


def frechet_distance(a: np.ndarray, b: np.ndarray, eps: float = 1e-6) -> float:
    """Frechet distance between Gaussians fitted to feature sets a (N, F) and b (M, F), computed stably."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or min(len(a), len(b)) < 2:
        raise ValueError(f"frechet_distance: need two (N >= 2, F) feature sets of one width, got {a.shape}, {b.shape}")
    mu1, mu2 = a.mean(0), b.mean(0)
    I = np.eye(a.shape[1])
    S1, S2 = np.cov(a, rowvar=False) + eps * I, np.cov(b, rowvar=False) + eps * I

    def sqrt_psd(S):  # symmetric PSD square root via eigh, round-off negatives clipped
        w, V = np.linalg.eigh((S + S.T) / 2)
        return (V * np.sqrt(np.clip(w, 0, None))) @ V.T

    A = sqrt_psd(S1)
    tr_cross = np.sqrt(np.clip(np.linalg.eigvalsh(A @ S2 @ A), 0, None)).sum()  # Tr((S1 S2)^(1/2))
    return float(max(0.0, ((mu1 - mu2) ** 2).sum() + np.trace(S1) + np.trace(S2) - 2 * tr_cross))


def fgd(real, generated, net=None) -> float:
    """FGD between two clips or lists of clips (features of :mod:`m3g_lite.feature_net`)."""
    from .feature_net import shipped_feature_net

    net = net or shipped_feature_net()
    return frechet_distance(net.features(_motions(real)), net.features(_motions(generated)))


def motion_beats(motion: Motion, joint_speed_mean: np.ndarray | None = None) -> list[np.ndarray]:
    """Per upper-body joint, the motion beats in seconds: minima of the joint's speed (over +-3
    frames) where its speed, divided by its mean training speed, exceeds 0.1."""
    from scipy.signal import argrelextrema

    from .feature_net import bc_joints, shipped_feature_net

    if joint_speed_mean is None:
        joint_speed_mean = shipped_feature_net().joint_speed_mean.numpy()
    speed = np.linalg.norm(np.diff(bc_joints(motion), axis=0), axis=-1) * motion.fps  # (T-1, J)
    speed = speed / np.maximum(joint_speed_mean, 1e-6)
    beats = []
    for j in PARTS["upper"]:
        idx = argrelextrema(speed[:, j], np.less, order=BC_ORDER)[0]
        beats.append(idx[speed[idx, j] > BC_MIN_SPEED] / motion.fps)
    return beats


def audio_onsets(audio, sr: int | None = None) -> np.ndarray:
    """Onset times (s) of ``audio`` as BC uses them: a wav path, or samples at ``sr`` (default 16 kHz)."""
    from .audio import SAMPLE_RATE, load_audio, onset_times

    if isinstance(audio, str) or hasattr(audio, "__fspath__"):
        samples = load_audio(audio)[0]
    else:  # samples, at 16 kHz unless ``sr`` says otherwise
        samples = load_audio(np.asarray(audio), sr=sr or SAMPLE_RATE)[0]
    return onset_times(samples)


def beat_score(beats: Sequence[np.ndarray], onsets: np.ndarray, duration_s: float) -> float:
    """BC from per-joint motion beats and audio onsets (both in seconds): onsets outside
    [2 s, duration - 2 s] are skipped; a joint without beats scores 0."""
    onsets = np.asarray(onsets)
    onsets = onsets[(onsets >= BC_SKIP_S) & (onsets <= duration_s - BC_SKIP_S)]
    if onsets.size == 0:
        raise ValueError(f"beat_consistency: no audio onsets between {BC_SKIP_S} s and {duration_s - BC_SKIP_S:.1f} s")
    scores = []
    for b in beats:
        if b.size == 0:
            scores.append(0.0)
            continue
        d = np.abs(onsets[:, None] - b[None]).min(1)  # (onsets,) seconds to the nearest beat
        scores.append(float(np.exp(-d ** 2 / (2 * BC_SIGMA_S ** 2)).mean()))
    return float(np.mean(scores))


def beat_consistency(motion: Motion, audio, sr: int | None = None, joint_speed_mean=None) -> float:
    """BC (the paper's "Beat Align"): for every audio onset between 2 s and the end minus 2 s,
    ``exp(-d^2 / (2 * 0.3^2))`` with d the seconds to the nearest motion beat of a joint, averaged
    over onsets and then over the 13 upper-body joints (as EMAGE's evaluation). ``audio``: a path, or samples
    at ``sr`` (default 16 kHz). A joint without any motion beat scores 0; a clip without onsets is an error."""
    return beat_score(motion_beats(motion, joint_speed_mean), audio_onsets(audio, sr), len(motion) / motion.fps)


def diversity(motion) -> float:
    """L1div: mean over frames of sum |pose - mean pose| of root-relative joints (metres); a list of
    clips gives the frame-weighted mean."""
    total, frames = 0.0, 0
    for m in _motions(motion):
        j = m.joints()
        j = j - j[:, :1]  # root-relative
        total += np.abs(j - j.mean(0)).sum(axis=(1, 2)).sum()
        frames += len(m)
    return float(total / frames)


def _face(m: Motion) -> np.ndarray:
    return np.concatenate([m.poses[:, 22], m.expressions], axis=1).astype(np.float64)  # (T, 3 + 100)


def face_mse(gt, pred) -> float:
    """Mean squared error over frames and the 103 jaw + expression channels (not FLAME vertices)."""
    pairs = list(zip(_motions(gt), _motions(pred)))
    err = [((_face(a) - _face(b)) ** 2).sum() for a, b in pairs if _pair(a, b)]
    return float(sum(err) / sum(len(a) * 103 for a, _ in pairs))


# The face channels face_mse reads: the jaw's axis-angle, then the 100 expression coefficients (the corpus
# drives the first 12: m3g_lite.corpus.face.N_USED).
FACE_CHANNELS = ("jaw x", "jaw y", "jaw z", *(f"expr {i}" for i in range(100)))


class ChannelErrors(NamedTuple):
    names: tuple[str, ...]         # FACE_CHANNELS
    errors: dict[str, np.ndarray]  # row -> (103,) mean squared error per channel over every frame

    def total(self, row: str) -> float:
        """The row's face MSE (:func:`face_mse`: the mean over the 103 channels)."""
        return float(self.errors[row].mean())


def channel_errors(truth: list, rows: dict[str, list]) -> ChannelErrors:
    """Face MSE per channel (notebook 06, section 5a) of each row ({name: motions, one per clip of ``truth``})."""
    gt = np.concatenate([_face(m) for m in truth])  # (sum T, 103)
    errors = {}
    for name, motions in rows.items():
        if len(motions) != len(truth):
            raise ValueError(f"channel_errors: row {name!r} has {len(motions)} motions for {len(truth)} clips")
        errors[name] = ((np.concatenate([_face(m) for m in motions]) - gt) ** 2).mean(0)
    return ChannelErrors(FACE_CHANNELS, errors)


def face_lvd(gt, pred) -> float:
    """L1 difference of frame-to-frame changes, mean over frames and the 103 channels (not vertices)."""
    pairs = list(zip(_motions(gt), _motions(pred)))
    err = [np.abs(np.diff(_face(a), axis=0) - np.diff(_face(b), axis=0)).sum() for a, b in pairs if _pair(a, b)]
    return float(sum(err) / sum((len(a) - 1) * 103 for a, _ in pairs))
