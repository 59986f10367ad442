"""BVH export: any :class:`~m3g_lite.motion.Motion` as a Biovision hierarchy, the format every animation
tool opens (Blender, Maya, MotionBuilder, ...) without the SMPL-X add-on or a licensed model file.

What the file holds (stated here, in its CHANNELS lines, and in the README):

- The 55 SMPL-X joints of :mod:`m3g_lite.skeleton`, in its order, each under its parent; the pelvis is the
  root. Each joint's OFFSET is its rest position minus its parent's, in metres, on m3g_lite's rest skeleton
  (:data:`~m3g_lite.skeleton.REST_JOINTS`) or on the joints you give (``rest_joints``: your SMPL-X model's
  joints for its betas, (55, 3)). A joint without children ends in an ``End Site`` half its own bone long
  (a tool draws the last bone with it; it moves nothing).
- Axes as in BEAT2 / SMPL-X: Y up, metres. (Blender's BVH importer turns Y-up into its Z-up by itself.)
- The root has 6 channels, the others 3. Root position = rest pelvis + ``trans`` (its OFFSET is 0), so the
  numbers are the pelvis's world position.
- Rotations: each joint's local rotation (the matrix of its axis-angle), as Euler angles in degrees in the
  channel order ``Zrotation Xrotation Yrotation``: R = Rz(z) Rx(x) Ry(y), rotations about the parent's
  axes composed in the order listed (the BVH convention). Written with 6 decimals (1e-6 degree), so joint
  positions read back agree with :func:`m3g_lite.skeleton.forward_kinematics` to far below a millimetre.
- ``Frame Time``: 1 / fps (30 fps for every Motion).

    from m3g_lite.bvh import write_bvh
    write_bvh(Motion.load("clip.npz"), "clip.bvh")      # python -m m3g_lite export clip.npz -o clip.bvh
"""
from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np

from .errors import DataError
from .fileio import atomic_write, load_numpy
from .skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, REST_JOINTS

__all__ = ["EULER_ORDER", "write_bvh", "bvh_text", "rest_joints_of", "euler_from_axis_angle"]

EULER_ORDER = "ZXY"  # the CHANNELS order of every joint (a common mocap order; any order is exact)


def euler_from_axis_angle(poses: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle (radians) -> (..., 3) Euler angles in degrees, (z, x, y) with R = Rz Rx Ry."""
    from scipy.spatial.transform import Rotation

    flat = np.asarray(poses, np.float64).reshape(-1, 3)
    with warnings.catch_warnings():  # x = +-90 deg (gimbal lock): scipy warns, the angles still give R exactly
        warnings.simplefilter("ignore", UserWarning)
        angles = Rotation.from_rotvec(flat).as_euler(EULER_ORDER, degrees=True)  # upper case: intrinsic
    return angles.reshape(np.shape(poses))


def _children() -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in range(NUM_JOINTS)]
    for j in range(1, NUM_JOINTS):
        kids[PARENTS[j]].append(j)
    return kids


def _hierarchy(rest: np.ndarray) -> str:
    kids = _children()
    rot = " ".join(f"{axis}rotation" for axis in EULER_ORDER)
    out = io.StringIO()

    def joint(j: int, depth: int):
        pad = "  " * depth
        offset = np.zeros(3) if j == 0 else rest[j] - rest[PARENTS[j]]
        out.write(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {JOINT_NAMES[j]}\n{pad}{{\n")
        out.write(f"{pad}  OFFSET {offset[0]:.6f} {offset[1]:.6f} {offset[2]:.6f}\n")
        out.write(f"{pad}  CHANNELS {'6 Xposition Yposition Zposition ' if j == 0 else '3 '}{rot}\n")
        for k in kids[j]:
            joint(k, depth + 1)
        if not kids[j]:
            tip = 0.5 * offset  # along the joint's own bone; it only gives the last bone a length
            out.write(f"{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {tip[0]:.6f} {tip[1]:.6f} {tip[2]:.6f}\n"
                      f"{pad}  }}\n")
        out.write(f"{pad}}}\n")

    joint(0, 0)
    return out.getvalue()


def _order() -> list[int]:
    """The joints in the order the hierarchy lists them (depth first): the order of each frame's channels."""
    kids, order, stack = _children(), [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    return order


def rest_joints_of(rest_joints=None) -> np.ndarray:
    """(J, 3) float64 rest joints: m3g_lite's skeleton (None), an array, or a .npy file (errors name it)."""
    if rest_joints is None:
        return np.asarray(REST_JOINTS, np.float64)
    source = None
    if isinstance(rest_joints, (str, Path)):
        source = rest_joints
        expected = f"a .npy of ({NUM_JOINTS}, 3) joint positions in metres (np.save)"
        rest_joints = load_numpy(source, expected)  # a pickle, a text file: refused in the project's words
        if isinstance(rest_joints, np.lib.npyio.NpzFile):  # an archive of named arrays, not one array
            names = rest_joints.files
            rest_joints.close()
            raise DataError(source, "file", expected, f"an .npz archive of {len(names)} arrays {names[:5]}; save "
                                                      "the one array with np.save")
    rest = np.asarray(rest_joints)
    if rest.shape != (NUM_JOINTS, 3) or not np.issubdtype(rest.dtype, np.floating) or not np.isfinite(rest).all():
        raise DataError(source, "array", f"({NUM_JOINTS}, 3) finite joint positions in metres (float)",
                        f"{rest.shape} {rest.dtype}")
    return rest.astype(np.float64)


def bvh_text(motion, rest_joints=None) -> str:
    """The whole BVH file of ``motion`` as text (see the module docstring for every convention).
    ``rest_joints``: None (m3g_lite's skeleton), a (55, 3) array or a .npy path (:func:`rest_joints_of`)."""
    rest = rest_joints_of(rest_joints)
    T = len(motion)
    if T == 0:
        raise DataError(motion.source, "poses", "at least one frame to export", "0 frames")
    order = _order()
    angles = euler_from_axis_angle(motion.poses[:, order])                     # (T, J, 3) degrees, depth-first
    root = rest[0] + np.asarray(motion.trans, np.float64)                     # (T, 3) pelvis, metres
    frames = np.concatenate([root, angles.reshape(T, -1)], axis=1)            # (T, 3 + 3J)
    body = io.StringIO()
    np.savetxt(body, frames, fmt="%.6f")
    return (f"HIERARCHY\n{_hierarchy(rest)}MOTION\nFrames: {T}\nFrame Time: {1.0 / motion.fps:.7f}\n"
            + body.getvalue())


def write_bvh(motion, path: str | Path, rest_joints=None) -> Path:
    """Write ``motion`` to ``path`` (.bvh) atomically (a failed write leaves an existing file as it was)."""
    path = Path(path)
    if path.suffix.lower() != ".bvh":
        raise DataError(path, "output", "a .bvh path", repr(path.suffix or "no extension"))
    text = bvh_text(motion, rest_joints)
    with atomic_write(path, "w") as f:
        f.write(text)
    return path
