"""The SMPL-X skeleton: 55 joints, their parents, body parts, and forward kinematics.

BEAT2 motion is SMPL-X pose parameters: for each of 55 joints a *local*
rotation relative to its parent (SMPL-X, Pavlakos et al. CVPR 2019). Forward
kinematics (FK) turns those into joint positions by walking the tree from the
pelvis:

    G_j = G_parent(j) @ R_j                                 (global rotation)
    p_j = p_parent(j) + G_parent(j) @ (rest_j - rest_parent(j))   (position)

The licensed SMPL-X model is not needed: m3g_lite ships a rest skeleton of its
own (``REST_JOINTS``), hand-measured human proportions in metres, in the SMPL-X
axes convention (T-pose, y up, facing +z, the character's left = +x). Bone
*lengths* therefore differ a little from a real SMPL-X body; rotations are
exact. Where a user has an SMPL-X model file, :func:`rest_joints_from_smplx`
gives the real rest joints for a body shape ``betas``, and FK uses those.

Shapes: T frames, J = 55 joints.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .errors import DataError
from .fileio import load_numpy, npz_entry
from .rotations import axis_angle_to_matrix

__all__ = ["JOINT_NAMES", "PARENTS", "PARTS", "REST_JOINTS", "NUM_JOINTS",
           "forward_kinematics", "bone_lengths", "rest_joints_from_smplx", "FOOT_JOINTS"]

_FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # SMPL-X order (not anatomical!)
JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
    "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "jaw", "left_eye", "right_eye",
    *[f"left_{f}{k}" for f in _FINGERS for k in (1, 2, 3)],
    *[f"right_{f}{k}" for f in _FINGERS for k in (1, 2, 3)],
)
NUM_JOINTS = len(JOINT_NAMES)  # 55

PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
    *[p for base in (20,) for f in range(5) for p in (base, 25 + 3 * f, 26 + 3 * f)],
    *[p for base in (21,) for f in range(5) for p in (base, 40 + 3 * f, 41 + 3 * f)],
)

# Body parts as EMAGE (Liu et al., CVPR 2024) splits them and M3G follows.
# The eyes (23, 24) belong to no part: they are not modelled and stay at zero.
PARTS: dict[str, tuple[int, ...]] = {
    "upper": (3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21),
    "hands": tuple(range(25, 55)),
    "lower": (0, 1, 2, 4, 5, 7, 8, 10, 11),
    "face": (22,),
}

# Joints whose movement defines foot contact: L ankle, R ankle, L foot, R foot.
FOOT_JOINTS: tuple[int, ...] = (7, 8, 10, 11)


def _build_rest() -> np.ndarray:
    """Rest (T-pose) joint positions in metres, model coordinates (pelvis near y = -0.35, like SMPL-X)."""
    body = {  # x = character's left, y = up, z = forward
        "pelvis": (0.000, -0.350, 0.012), "left_hip": (0.060, -0.445, 0.000),
        "right_hip": (-0.060, -0.445, 0.000), "spine1": (0.000, -0.240, -0.010),
        "left_knee": (0.100, -0.830, 0.005), "right_knee": (-0.100, -0.830, 0.005),
        "spine2": (0.000, -0.105, 0.005), "left_ankle": (0.090, -1.235, -0.035),
        "right_ankle": (-0.090, -1.235, -0.035), "spine3": (0.000, -0.050, 0.010),
        "left_foot": (0.115, -1.290, 0.085), "right_foot": (-0.115, -1.290, 0.085),
        "neck": (0.000, 0.160, -0.020), "left_collar": (0.075, 0.075, -0.005),
        "right_collar": (-0.075, 0.075, -0.005), "head": (0.000, 0.250, 0.030),
        "left_shoulder": (0.170, 0.105, -0.020), "right_shoulder": (-0.170, 0.105, -0.020),
        "left_elbow": (0.430, 0.090, -0.035), "right_elbow": (-0.430, 0.090, -0.035),
        "left_wrist": (0.690, 0.095, -0.030), "right_wrist": (-0.690, 0.095, -0.030),
        "jaw": (0.000, 0.215, 0.045), "left_eye": (0.032, 0.285, 0.085),
        "right_eye": (-0.032, 0.285, 0.085),
    }
    # Left-hand fingers: base joint and the two bone lengths after it (x grows outward).
    fingers = {
        "index": ((0.785, 0.085, 0.028), (0.036, 0.024)), "middle": ((0.790, 0.087, 0.004), (0.040, 0.027)),
        "pinky": ((0.766, 0.078, -0.040), (0.026, 0.019)), "ring": ((0.781, 0.083, -0.019), (0.035, 0.025)),
    }
    rest = np.zeros((NUM_JOINTS, 3))
    for name, p in body.items():
        rest[JOINT_NAMES.index(name)] = p
    for side, sx in (("left", 1.0), ("right", -1.0)):
        for f, (base, (l2, l3)) in fingers.items():
            b = np.array(base) * (sx, 1, 1)
            rest[JOINT_NAMES.index(f"{side}_{f}1")] = b
            rest[JOINT_NAMES.index(f"{side}_{f}2")] = b + (sx * l2, -0.002, 0)
            rest[JOINT_NAMES.index(f"{side}_{f}3")] = b + (sx * (l2 + l3), -0.004, 0)
        # The thumb leaves the wrist forward (+z) and outward, not along the arm.
        for k, p in enumerate([(0.722, 0.075, 0.032), (0.748, 0.068, 0.056), (0.770, 0.062, 0.077)], 1):
            rest[JOINT_NAMES.index(f"{side}_thumb{k}")] = np.array(p) * (sx, 1, 1)
    return rest


REST_JOINTS: np.ndarray = _build_rest()  # (J, 3) metres
REST_JOINTS.setflags(write=False)


def bone_lengths(joints):
    """(..., J, 3) positions -> (..., J-1) length of the bone to each non-root joint."""
    parents = list(PARENTS[1:])
    child = joints[..., 1:, :]
    par = joints[..., parents, :]
    d = child - par
    return (d ** 2).sum(-1) ** 0.5


def forward_kinematics(poses, trans=None, rest_joints=None):
    """Joint positions from local axis-angle rotations.

    poses: (T, 55, 3) or (T, 165) axis-angle, radians (numpy or torch).
    trans: (T, 3) global translation in metres, or None for zero.
    rest_joints: (55, 3) rest skeleton; default :data:`REST_JOINTS`.
    Returns (T, 55, 3) positions in metres, the same kind (numpy/torch) as ``poses``.

    The root rotation turns the body about the pelvis, and ``trans`` moves the
    pelvis, as in SMPL-X: ``p_0 = rest_0 + trans``.
    """
    is_numpy = isinstance(poses, np.ndarray)
    p = torch.as_tensor(np.asarray(poses, dtype=np.float64)) if is_numpy else poses
    if p.shape[-1] == 3 * NUM_JOINTS and p.ndim >= 1 and p.shape[-1] != 3:
        p = p.reshape(p.shape[:-1] + (NUM_JOINTS, 3))
    if tuple(p.shape[-2:]) != (NUM_JOINTS, 3):
        raise ValueError(f"forward_kinematics: poses must be (T, 55, 3) or (T, 165), got {tuple(p.shape)}")
    rest = torch.tensor(np.array(REST_JOINTS if rest_joints is None else rest_joints, dtype=np.float64), dtype=p.dtype, device=p.device)
    R = axis_angle_to_matrix(p)  # (..., J, 3, 3) local
    offsets = rest - rest[[max(q, 0) for q in PARENTS]]  # (J, 3); root offset is 0
    G = [R[..., 0, :, :]]
    pos = [rest[0].expand(p.shape[:-2] + (3,))]
    for j in range(1, NUM_JOINTS):
        q = PARENTS[j]
        pos.append(pos[q] + (G[q] @ offsets[j][:, None])[..., 0])
        G.append(G[q] @ R[..., j, :, :])
    out = torch.stack(pos, dim=-2)  # (..., J, 3)
    if trans is not None:
        t = torch.as_tensor(np.asarray(trans, dtype=np.float64)) if isinstance(trans, np.ndarray) else trans
        out = out + t.to(out.dtype)[..., None, :]
    return out.numpy() if is_numpy else out


def rest_joints_from_smplx(model_path: str | Path, betas=None) -> np.ndarray:
    """Rest joints (55, 3) of a real SMPL-X body, for users who have the licensed model.

    Reads an ``SMPLX_*.npz`` model file (``v_template``, ``shapedirs``,
    ``J_regressor``) with numpy: ``J = J_regressor @ (v_template + shapedirs @ betas)``.
    This is the same computation the ``smplx`` package does before its own FK,
    so positions then match SMPL-X's joints. No model file ships with m3g_lite.
    """
    model_path = Path(model_path)
    if not model_path.exists():
        raise DataError(model_path, "file", "an SMPL-X model .npz (download it from smpl-x.is.tue.mpg.de)", "no such file")
    model = load_numpy(model_path, "an SMPL-X model .npz")  # a pickle (.pkl model) refused in the project's words
    if not isinstance(model, np.lib.npyio.NpzFile):
        raise DataError(model_path, "file", "an SMPL-X model .npz", f"one array of shape {np.shape(model)} (a .npy)")
    with model as m:
        for key in ("v_template", "shapedirs", "J_regressor"):
            if key not in m.files:
                raise DataError(model_path, key, "an SMPL-X model array", "missing")
        v = np.asarray(npz_entry(m, "v_template", model_path), dtype=np.float64)
        shapedirs = np.asarray(npz_entry(m, "shapedirs", model_path), dtype=np.float64)  # (V, 3, S)
        jreg = np.asarray(npz_entry(m, "J_regressor", model_path), dtype=np.float64)
    if betas is not None:
        b = np.asarray(betas, dtype=np.float64).ravel()
        n = min(len(b), shapedirs.shape[-1])
        v = v + shapedirs[..., :n] @ b[:n]
    joints = jreg @ v
    if joints.shape[0] < NUM_JOINTS:
        raise DataError(model_path, "J_regressor", f"at least {NUM_JOINTS} joints", str(joints.shape[0]))
    return joints[:NUM_JOINTS]
