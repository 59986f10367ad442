"""Smooth curves and rotation tools the animator is built from.

A procedural gesture is a few *key poses* joined by smooth time profiles.
Three kinds of curve do all the work here:

- the minimum-jerk profile ``s(u) = 10u^3 - 15u^4 + 6u^5`` (Flash and Hogan
  1985), the time course of human point-to-point reaching: zero velocity and
  acceleration at both ends, so gestures start and stop without jumps;
- the raised cosine bump ``(1 - cos 2 pi u) / 2``, a stroke that leaves and
  returns (beats, nods, blinks);
- low-pass filtered noise, for the small never-still drift of a living body.

Rotations are *composed* as matrices (``R = R_a @ R_b``), never summed as
axis-angle vectors: two rotations about different axes do not add. The
two-bone inverse kinematics of :func:`two_bone_ik` places an arm (or leg)
so that its end reaches a target with its middle joint toward a pole.

Shapes: T frames; (T, 3, 3) rotation matrices; (T, 3) vectors.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..skeleton import NUM_JOINTS, PARENTS, REST_JOINTS

__all__ = ["minimum_jerk", "bump", "envelope", "keyframes", "smooth_noise", "axis_rotation", "euler_yxz",
           "fk", "two_bone_ik", "smooth_max", "unit"]


def minimum_jerk(u):
    """Minimum-jerk profile from 0 to 1 over u in [0, 1] (clipped outside)."""
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


def bump(u):
    """Raised-cosine bump: 0 at u=0 and u=1, 1 at u=0.5 (0 outside [0, 1])."""
    u = np.asarray(u, dtype=np.float64)
    return np.where((u >= 0) & (u <= 1), 0.5 - 0.5 * np.cos(2 * np.pi * np.clip(u, 0, 1)), 0.0)


def envelope(n: int, rise: int, fall: int) -> np.ndarray:
    """(n,) weight: minimum-jerk rise over ``rise`` frames, 1, minimum-jerk fall over the last ``fall``.

    Frame k is sampled at k + 0.5, so the first and last frames are small but not zero.
    """
    t = np.arange(n) + 0.5
    up = minimum_jerk(t / max(rise, 1))
    down = minimum_jerk((n - t) / max(fall, 1))
    return np.minimum(up, down)


def keyframes(n: int, keys: list[tuple[float, np.ndarray]]) -> np.ndarray:
    """(n, C) curve through key values at phases u in [0, 1], minimum-jerk between keys.

    ``keys``: [(u, value (C,)), ...] sorted by u; before the first key the first value
    holds, after the last the last.
    """
    u = (np.arange(n) + 0.5) / n
    vals = [np.asarray(v, dtype=np.float64) for _, v in keys]
    out = np.repeat(vals[0][None], n, axis=0)
    for (u0, _), (u1, _), v0, v1 in zip(keys[:-1], keys[1:], vals[:-1], vals[1:]):
        s = minimum_jerk((u - u0) / max(u1 - u0, 1e-9))[:, None]
        seg = u >= u0
        out[seg] = (v0 + s * (v1 - v0))[seg]
    return out


def smooth_noise(rng: np.random.Generator, n: int, sigma_frames: float, std: float = 1.0, dims: int = 1) -> np.ndarray:
    """(n, dims) Gaussian-filtered white noise rescaled to standard deviation ``std``.

    ``sigma_frames`` sets the time scale: about ``30 / (2 pi sigma)`` Hz at 30 fps.
    """
    pad = int(4 * sigma_frames) + 1
    x = rng.standard_normal((n + 2 * pad, dims))
    y = gaussian_filter1d(x, sigma_frames, axis=0, mode="nearest")[pad:pad + n]
    # rescale by the filter's theoretical gain, not the sample std (which would depend on n)
    gain = 1.0 / np.sqrt(2.0 * np.sqrt(np.pi) * sigma_frames)
    return y * (std / gain)


def unit(v, eps: float = 1e-12):
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def axis_rotation(axis, angle) -> np.ndarray:
    """Rotation matrices about a unit ``axis`` ((3,) or (..., 3)) by ``angle`` (...) radians (Rodrigues)."""
    angle = np.asarray(angle, dtype=np.float64)
    k = unit(np.broadcast_to(np.asarray(axis, dtype=np.float64), angle.shape + (3,)))
    K = np.zeros(angle.shape + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def euler_yxz(pitch, yaw, roll) -> np.ndarray:
    """R = R_y(yaw) @ R_x(pitch) @ R_z(roll): turn, then nod/lean, then tilt (body axes of SMPL-X:
    x = the character's left, y = up, z = forward; positive pitch leans forward, positive yaw turns
    the face to the character's left, positive roll tilts the top toward the character's right)."""
    return (axis_rotation((0, 1, 0), yaw) @ axis_rotation((1, 0, 0), pitch)) @ axis_rotation((0, 0, 1), roll)


def fk(local: np.ndarray, trans: np.ndarray, upto: int = NUM_JOINTS):
    """Forward kinematics in numpy: local rotations (T, J, 3, 3) -> global rotations and positions.

    Only joints ``0 .. upto-1`` are computed (they come before their children in SMPL-X order).
    Returns G (T, upto, 3, 3), p (T, upto, 3); ``p_0 = rest_0 + trans`` as in SMPL-X.
    """
    rest = np.asarray(REST_JOINTS, dtype=np.float64)
    T = len(local)
    G = np.zeros((T, upto, 3, 3))
    p = np.zeros((T, upto, 3))
    G[:, 0] = local[:, 0]
    p[:, 0] = rest[0] + trans
    for j in range(1, upto):
        q = PARENTS[j]
        G[:, j] = G[:, q] @ local[:, j]
        p[:, j] = p[:, q] + G[:, q] @ (rest[j] - rest[q])
    return G, p


def smooth_max(a, b, width: float):
    """A max(a, b) without a kink: close to the larger where they differ by more than a few ``width``."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return b + width * np.logaddexp(0.0, (a - b) / width)  # softplus: >= max(a, b), smooth


def two_bone_ik(root, target, pole, rest_upper, rest_lower, rest_bend, G_parent,
                max_reach: float = 0.985, min_reach: float = 0.3):
    """Analytic two-bone IK (shoulder-elbow-wrist, hip-knee-ankle).

    root, target, pole: (T, 3) world root position, end target, direction the middle
    joint should point to; rest_upper / rest_lower: (3,) rest bone vectors; rest_bend:
    (3,) direction the lower bone swings toward when the joint flexes, in the rest pose
    (forward for an elbow, backward for a knee); G_parent: (T, 3, 3) global rotation of
    the root joint's parent. The reach is clipped to [min_reach, max_reach] of the chain
    length, which keeps the middle joint off its singular straight pose.

    Returns (local_upper, local_lower) (T, 3, 3) and the reached end position (T, 3).
    """
    l1, l2 = float(np.linalg.norm(rest_upper)), float(np.linalg.norm(rest_lower))
    dv = target - root
    d = np.linalg.norm(dv, axis=-1)
    u = dv / np.maximum(d, 1e-9)[:, None]
    dc = np.clip(d, max(min_reach * (l1 + l2), abs(l1 - l2) + 1e-3), max_reach * (l1 + l2))
    v = pole - (pole * u).sum(-1, keepdims=True) * u
    v = unit(v)
    cos_a = np.clip((l1 ** 2 + dc ** 2 - l2 ** 2) / (2 * l1 * dc), -1, 1)[:, None]
    sin_a = np.sqrt(1 - cos_a ** 2)
    u1 = cos_a * u + sin_a * v           # upper bone direction
    b1 = sin_a * u - cos_a * v           # the way the lower bone bends, perpendicular to u1
    h = np.cross(u1, b1)                 # hinge axis
    end = root + dc[:, None] * u
    u2 = unit(end - (root + l1 * u1))    # lower bone direction
    a0 = unit(rest_upper)
    b0 = unit(rest_bend - np.dot(rest_bend, a0) * a0)
    h0 = np.cross(a0, b0)
    M_rest = np.stack([a0, b0, h0], axis=-1)                       # columns
    M_des = np.stack([u1, b1, h], axis=-1)                         # (T, 3, 3)
    G_up = M_des @ M_rest.T
    f0 = unit(rest_lower)
    h0b = unit(h0 - np.dot(h0, f0) * f0)
    M2_rest = np.stack([f0, np.cross(h0b, f0), h0b], axis=-1)
    M2_des = np.stack([u2, np.cross(h, u2), h], axis=-1)
    G_low = M2_des @ M2_rest.T
    local_upper = np.swapaxes(G_parent, -1, -2) @ G_up
    local_lower = np.swapaxes(G_up, -1, -2) @ G_low
    return local_upper, local_lower, end
