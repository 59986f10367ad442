"""Arms: from a wrist target per frame to shoulder, elbow, wrist and finger rotations.

Gestures are easiest to write where a person would describe them: "the hand
goes forward at chest height", "both hands move apart". So every arm
gesture (``gestures.py``) is a curve of an *arm pose*, 27 numbers per frame:

    [ wrist target (out, up, fwd) | twist flex dev | swivel | hand (20) ]

- the wrist target is in metres relative to the arm's shoulder, in the chest
  frame (spine3), mirrored per side so "out" is away from the body for both
  arms: a gesture written once works for either hand and follows the torso;
- twist turns the forearm (positive = palm up), flex bends the hand toward
  the palm, dev toward the thumb, all radians;
- swivel (radians-ish, >0 swings the elbow outward) tunes the IK pole;
- the hand vector is the finger curls and spreads of ``hands.py``.

:func:`solve_arms` keeps the wrist in front of the torso (never through it),
then runs the two-bone IK of ``curves.two_bone_ik`` with the elbow pointing
back, down and out, and composes the forearm twist and the hand rotations.

Shapes: T frames; an arm pose is (T, 27).
"""
from __future__ import annotations

import numpy as np

from ..skeleton import JOINT_NAMES, REST_JOINTS
from .curves import axis_rotation, fk, smooth_max, two_bone_ik, unit
from .hands import HAND_DIM, finger_rotations, wrist_axes

__all__ = ["ARM_DIM", "POS", "TWIST", "FLEX", "DEV", "SWIVEL", "HAND", "arm_pose", "solve_arms", "SIDES",
           "WRIST_LIMITS"]

ARM_DIM = 7 + HAND_DIM
POS, TWIST, FLEX, DEV, SWIVEL, HAND = slice(0, 3), 3, 4, 5, 6, slice(7, 7 + HAND_DIM)
SIDES = ("left", "right")
SIGN = {"left": 1.0, "right": -1.0}   # x of the character's left is +x
WRIST_LIMITS = {"twist": (-1.3, 1.6), "flex": (-0.9, 1.1), "dev": (-0.45, 0.35)}  # radians
_J = {name: JOINT_NAMES.index(name) for name in JOINT_NAMES}
_REST = np.asarray(REST_JOINTS, dtype=np.float64)


def arm_pose(pos, twist: float = 0.0, flex: float = 0.0, dev: float = 0.0, swivel: float = 0.0, hand=None) -> np.ndarray:
    """One arm pose vector (27,) from its parts (hand defaults to zeros: a flat hand)."""
    v = np.zeros(ARM_DIM)
    v[POS] = pos
    v[TWIST], v[FLEX], v[DEV], v[SWIVEL] = twist, flex, dev, swivel
    if hand is not None:
        v[HAND] = hand
    return v


def _keep_in_front(q: np.ndarray) -> np.ndarray:
    """Chest-frame wrist positions (T, 3), pushed forward out of the torso and kept off the other arm.

    The torso is modelled as a rounded slab: near the midline (|x| < 0.25 m) and between the
    hips and the collar bones, the wrist must be at least ~18 cm in front of spine3.
    """
    q = q.copy()
    x, y = q[:, 0], q[:, 1]
    across = np.clip(1.0 - (np.maximum(np.abs(x) - 0.06, 0) / 0.19) ** 2, 0.0, 1.0)  # 1 at the midline
    height = np.clip(1.0 - (np.maximum(np.abs(y + 0.15) - 0.25, 0) / 0.12) ** 2, 0.0, 1.0)  # y in [-0.4, 0.1]
    z_min = 0.18 * across * height
    q[:, 2] = smooth_max(q[:, 2], z_min, 0.012)
    return q


def solve_arms(local: np.ndarray, trans: np.ndarray, poses: dict[str, np.ndarray], elbow_out: float = 0.0) -> None:
    """Fill the arm and finger joints of ``local`` (T, 55, 3, 3) in place from arm poses.

    ``local`` must already hold the pelvis, spine and collar rotations; ``poses`` maps
    "left"/"right" to (T, 27) arm poses.
    """
    G, p = fk(local, trans, upto=18)  # spine3 (9), collars (13, 14), shoulders' positions (16, 17)
    G_chest, p_chest = G[:, _J["spine3"]], p[:, _J["spine3"]]
    for side in SIDES:
        s = SIGN[side]
        pose = poses[side]
        sh, el, wr = _J[f"{side}_shoulder"], _J[f"{side}_elbow"], _J[f"{side}_wrist"]
        collar = _J[f"{side}_collar"]
        rel = pose[:, POS] * np.array([s, 1.0, 1.0])                       # (T, 3) mirrored
        q = _keep_in_front(_REST[sh] - _REST[_J["spine3"]] + rel)          # chest frame, from spine3
        # the hand never crosses the midline by more than 4 cm
        q[:, 0] = s * smooth_max(s * q[:, 0], -0.04, 0.01)
        target = p_chest + (G_chest @ q[:, :, None])[:, :, 0]
        out = 0.3 + elbow_out + pose[:, SWIVEL]
        pole_local = unit(np.stack([s * out, -0.45 * np.ones_like(out), -0.75 * np.ones_like(out)], -1))
        pole = (G_chest @ pole_local[:, :, None])[:, :, 0]
        up_l, low_l, _ = two_bone_ik(p[:, sh], target, pole, _REST[el] - _REST[sh], _REST[wr] - _REST[el],
                                     np.array([0.0, 0.0, 1.0]), G[:, collar])
        ax = wrist_axes(side)
        twist = np.clip(pose[:, TWIST], *WRIST_LIMITS["twist"])
        flex = np.clip(pose[:, FLEX], *WRIST_LIMITS["flex"])
        dev = np.clip(pose[:, DEV], *WRIST_LIMITS["dev"])
        local[:, sh] = up_l
        local[:, el] = low_l @ axis_rotation(ax["twist"], twist)
        local[:, wr] = axis_rotation(ax["flex"], flex) @ axis_rotation(ax["dev"], dev)
        for j, R in finger_rotations(pose[:, HAND], side).items():
            local[:, j] = R
