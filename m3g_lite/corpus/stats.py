"""Realism statistics of a motion clip, comparable with real BEAT2 (one clip measured by the project).

Synthetic motion is only useful for teaching if it moves about as much and as
fast as real motion: a tokenizer tuned on a corpus that is ten times too calm
would learn nothing about BEAT2. :func:`motion_stats` measures a clip the
way the project measured one real BEAT2 clip, and :data:`BEAT2_REFERENCE`
holds those real numbers for side-by-side tables.

Shapes: T frames, J = 55 joints.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import argrelextrema

from ..motion import BODY_PARTS, Motion
from ..rotations import axis_angle_to_matrix
from ..skeleton import PARTS

__all__ = ["motion_stats", "corpus_stats", "BEAT2_REFERENCE"]

# One 63.5 s speaker-2 clip of BEAT2, measured by the project (approximate skeleton: angles exact,
# positions approximate).
BEAT2_REFERENCE = {
    "ang_speed_upper_mean": 0.65, "ang_speed_upper_p95": 2.26,
    "ang_speed_hands_mean": 0.80, "ang_speed_hands_p95": 2.23,
    "ang_speed_lower_mean": 0.44, "ang_speed_lower_p95": 1.31,
    "rot_from_rest_upper": 0.48, "rot_from_rest_hands": 0.40, "rot_from_rest_lower": 0.29,
    "jaw_median": 0.019, "jaw_p95": 0.041,
    "expr_std_first10_min": 0.15, "expr_std_first10_max": 0.39,
    "wrist_speed_median": 0.47, "wrist_speed_p90": 1.17, "wrist_speed_p99": 2.02, "wrist_speed_max": 2.5,
    "motion_beat_interval_median": 19.0,
    "trans_range_x": 0.59, "trans_range_y": 0.23, "trans_range_z": 1.26,
    "foot_contact": 0.86, "max_joint_step": 0.13,
}


def _angular_speed(poses: np.ndarray, fps: int) -> np.ndarray:
    """(T-1, J) rad/s: the angle of R_t^T R_{t+1} per joint."""
    R = axis_angle_to_matrix(poses.astype(np.float64))            # (T, J, 3, 3)
    rel = np.einsum("tjki,tjkl->tjil", R[:-1], R[1:])            # R_t^T R_{t+1}
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    return np.arccos(cos) * fps


def motion_stats(motion: Motion) -> dict:
    """The :data:`BEAT2_REFERENCE` quantities for one clip (same keys)."""
    fps = motion.fps
    w = _angular_speed(motion.poses, fps)
    rest_angle = np.linalg.norm(motion.poses.astype(np.float64), axis=-1)  # (T, J)
    out = {}
    for part in BODY_PARTS:
        idx = list(PARTS[part])
        out[f"ang_speed_{part}_mean"] = float(w[:, idx].mean())
        out[f"ang_speed_{part}_p95"] = float(np.percentile(w[:, idx], 95))
        out[f"rot_from_rest_{part}"] = float(rest_angle[:, idx].mean())
    jaw = rest_angle[:, 22]
    out["jaw_median"], out["jaw_p95"] = float(np.median(jaw)), float(np.percentile(jaw, 95))
    sd = motion.expressions[:, :10].std(0)
    out["expr_std_first10_min"], out["expr_std_first10_max"] = float(sd.min()), float(sd.max())
    j = motion.joints()                                             # (T, J, 3) metres
    step = np.linalg.norm(np.diff(j, axis=0), axis=-1)             # (T-1, J)
    wrist = step[:, [20, 21]] * fps
    out["wrist_speed_median"] = float(np.median(wrist))
    for q in (90, 99):
        out[f"wrist_speed_p{q}"] = float(np.percentile(wrist, q))
    out["wrist_speed_max"] = float(wrist.max())
    gaps = []
    for k in range(2):
        minima = argrelextrema(wrist[:, k], np.less, order=3)[0]   # a 7-frame neighbourhood
        gaps += list(np.diff(minima))
    out["motion_beat_interval_median"] = float(np.median(gaps)) if gaps else float("nan")
    rng = np.ptp(motion.trans, axis=0)
    out["trans_range_x"], out["trans_range_y"], out["trans_range_z"] = (float(r) for r in rng)
    out["foot_contact"] = float(motion.foot_contacts(j).mean())
    out["max_joint_step"] = float(step.max())
    return out


def corpus_stats(motions: list[Motion]) -> dict:
    """Frame-weighted mean of :func:`motion_stats` over clips (ranges: the mean per clip)."""
    stats = [motion_stats(m) for m in motions]
    n = np.array([len(m) for m in motions], dtype=np.float64)
    out = {}
    for k in stats[0]:
        v = np.array([s[k] for s in stats])
        out[k] = float(v.max()) if k in ("max_joint_step", "wrist_speed_max") else float((v * n).sum() / n.sum())
    return out
