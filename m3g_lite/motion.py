"""A motion clip in BEAT2 format, and the paper's per-frame feature vector.

One BEAT2 clip (``smplxflame_30/<id>.npz``, BEAT2 dataset page) is SMPL-X pose
parameters plus FLAME expressions at 30 fps. :class:`Motion` holds it with the
joints unpacked, reads and writes the exact BEAT2 keys, dtypes and shapes, and
builds what M3G consumes (paper, "Problem Formulation"): per frame

    g_t = [ 55 x Rot6D | 100 expressions | 4 foot contacts | 3 translation ]   (437 numbers)

and the split of that vector into the four body parts that each get their own
tokenizer (EMAGE's split, which M3G follows): upper 78, hands 180, lower 61, face 106.

Shapes: T frames, J = 55 joints.
"""
from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import numpy as np

from ._env import release_memory
from .errors import DataError
from .fileio import atomic_write, machine_errors
from .rotations import axis_angle_to_rot6d, rot6d_to_axis_angle, matrix_to_quaternion, quaternion_to_axis_angle, axis_angle_to_matrix
from .skeleton import FOOT_JOINTS, NUM_JOINTS, PARTS, forward_kinematics

__all__ = ["Motion", "FPS", "N_EXPRESSIONS", "N_BETAS", "FEATURE_DIM", "FEATURE_SLICES", "PART_NAMES", "BODY_PARTS", "PART_DIMS",
           "CONTACT_THRESHOLD_M", "part_features", "features_from_parts", "joint_speed"]

FPS = 30  # BEAT2's mocap frame rate; the whole course works at 30 fps
N_EXPRESSIONS = 100  # FLAME-2020 expression coefficients
N_BETAS = 300  # BEAT2 stores 300 shape coefficients
CONTACT_THRESHOLD_M = 0.01  # metres per frame at 30 fps (EMAGE's foot-contact labels)
_BEAT2_KEYS = ("poses", "trans", "betas", "expressions", "mocap_frame_rate")

# The paper's feature layout, in its order: Rot6D of all joints, expressions, contacts, translation.
FEATURE_SLICES = {
    "rot6d": slice(0, NUM_JOINTS * 6),                 # 330
    "expressions": slice(330, 330 + N_EXPRESSIONS),    # 100
    "contacts": slice(430, 434),                       # 4
    "trans": slice(434, 437),                          # 3
}
FEATURE_DIM = 437

# The body parts, written once (EMAGE's parts, Liu et al. CVPR 2024; their joints: skeleton.PARTS). PART_NAMES is
# the order every per-part bundle, config and table lists them in; BODY_PARTS the three the predictor's body
# stream covers (Eq. 10; the face is a stream of its own), in the order of its hint channels.
PART_NAMES: tuple[str, ...] = ("face", "upper", "hands", "lower")
BODY_PARTS: tuple[str, ...] = ("upper", "hands", "lower")
# Per-part feature widths. The paper leaves open which part carries the global translation; m3g_lite follows
# EMAGE and gives translation and foot contacts to "lower".
PART_DIMS = {"face": 6 + N_EXPRESSIONS, "upper": 13 * 6, "hands": 30 * 6, "lower": 9 * 6 + 3 + 4}


# Frames per chunk where a whole long clip at once would hold hundreds of MB of float64 intermediates
# (Motion.joints, Motion.from_features): every frame is computed on its own, so chunks change no number.
_CHUNK = 2048


def _check_array(a, shape, field, path, dtype_kind="f"):
    """Validate one array: shape pattern (None = any length) and finite values."""
    a = np.asarray(a)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        want = "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"
        raise DataError(path, field, f"an array of shape {want}", f"shape {a.shape}")
    if dtype_kind == "f" and not np.issubdtype(a.dtype, np.floating):  # int16 poses would be whole radians
        raise DataError(path, field, "floating-point numbers", f"dtype {a.dtype}")
    if a.size and not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise DataError(path, field, "finite values", f"NaN or inf at index {tuple(int(i) for i in bad)}")
    return a


@dataclasses.dataclass
class Motion:
    """One clip. ``poses`` (T, 55, 3) local axis-angle (rad), ``expressions`` (T, 100),
    ``trans`` (T, 3) metres (y up), ``betas`` (300,), ``fps`` (30)."""

    poses: np.ndarray
    expressions: np.ndarray
    trans: np.ndarray
    betas: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_BETAS, np.float32))
    fps: int = FPS
    gender: str = "neutral"
    source: str | None = None  # the file it came from, for error messages

    def __post_init__(self):
        p = self.source
        poses = np.asarray(self.poses)
        if poses.ndim == 2 and poses.shape[1] == NUM_JOINTS * 3:
            poses = poses.reshape(-1, NUM_JOINTS, 3)
        self.poses = _check_array(poses, (None, NUM_JOINTS, 3), "poses", p).astype(np.float32)
        T = len(self.poses)
        self.expressions = _check_array(self.expressions, (T, N_EXPRESSIONS), "expressions", p).astype(np.float32)
        self.trans = _check_array(self.trans, (T, 3), "trans", p).astype(np.float64)
        self.betas = _check_array(np.asarray(self.betas).ravel(), (None,), "betas", p).astype(np.float32)
        if self.fps != FPS:
            raise DataError(p, "mocap_frame_rate", f"{FPS} fps (use Motion.load(path, resample=True))", str(self.fps))

    # ----------------------------------------------------------------- basics
    def __len__(self) -> int:
        return len(self.poses)

    @property
    def duration(self) -> float:
        """Seconds."""
        return len(self) / self.fps

    def slice(self, start: int, stop: int) -> "Motion":
        """Frames [start, stop) as a new clip."""
        return dataclasses.replace(self, poses=self.poses[start:stop], expressions=self.expressions[start:stop],
                                   trans=self.trans[start:stop])

    @classmethod
    def concat(cls, pieces: "list[Motion]", betas=None) -> "Motion":
        """Clips one after the other as one clip (``betas``: default the first piece's)."""
        if len(pieces) == 1 and betas is None:
            return pieces[0]
        return cls(poses=np.concatenate([m.poses for m in pieces]), expressions=np.concatenate(
            [m.expressions for m in pieces]), trans=np.concatenate([m.trans for m in pieces]),
            betas=pieces[0].betas if betas is None else betas)

    @classmethod
    def rest(cls, n_frames: int) -> "Motion":
        """A clip standing still in the rest pose (handy for tests and exercises)."""
        return cls(np.zeros((n_frames, NUM_JOINTS, 3)), np.zeros((n_frames, N_EXPRESSIONS)), np.zeros((n_frames, 3)))

    # ------------------------------------------------------------ BEAT2 npz io
    @classmethod
    def load(cls, path: str | Path, resample: bool = False) -> "Motion":
        """Read a BEAT2 ``.npz``; every problem is a :class:`DataError` naming file and field.

        A clip at another frame rate is refused unless ``resample=True``, which
        resamples it to 30 fps (rotations by quaternion slerp, the rest linearly).
        """
        path = Path(path)
        if not path.is_file():
            raise DataError(path, "file", "a BEAT2 motion .npz", "a folder" if path.is_dir() else
                            "not a regular file (a pipe or a device)" if path.exists() else "no such file")
        with machine_errors(path), open(path, "rb") as f:  # a file this user may not read: named
            magic = f.read(6)
        if magic[:4] != b"PK\x03\x04" and magic != b"\x93NUMPY":  # neither a zip (npz) nor an npy
            raise DataError(path, "file", "a BEAT2 .npz archive (numpy savez)", f"a file starting {magic!r}, not numpy's")
        try:
            data = np.load(path, allow_pickle=False)
        except Exception as e:  # zip errors, truncated files
            raise DataError(path, "file", "a readable .npz (numpy savez)", f"{type(e).__name__}: {e}") from None
        if not isinstance(data, np.lib.npyio.NpzFile):  # a single array (.npy) under an .npz name
            raise DataError(path, "file", "a BEAT2 .npz archive of named arrays (numpy savez)",
                            f"one array of shape {np.shape(data)} (a .npy file)")
        with data:
            missing = [k for k in _BEAT2_KEYS if k not in data.files]
            if missing:
                raise DataError(path, missing[0], f"the BEAT2 keys {list(_BEAT2_KEYS)}", f"missing {missing}; keys {data.files}")
            arrays = {}
            for k in (*_BEAT2_KEYS, "gender"):  # only what is used: another key may hold anything
                if k in data.files:
                    try:
                        arrays[k] = data[k]
                    except ValueError:  # an object array: numpy would need pickle, which is never allowed here
                        raise DataError(path, k, "an array of numbers or text", "pickled Python objects "
                                        "(refused: loading them would run code from the file)") from None
        fps_arr = arrays["mocap_frame_rate"]
        try:
            fps_f = float(np.asarray(fps_arr).reshape(-1)[0])
        except (ValueError, IndexError, TypeError):
            raise DataError(path, "mocap_frame_rate", "an integer frame rate", repr(fps_arr)) from None
        if not np.isfinite(fps_f) or fps_f <= 0 or abs(fps_f - round(fps_f)) > 1e-6:  # 29.97 is not 29
            raise DataError(path, "mocap_frame_rate", "a whole number of frames per second", repr(fps_f))
        fps = int(round(fps_f))
        poses = _check_array(arrays["poses"], (None, NUM_JOINTS * 3), "poses", path)
        gender = str(arrays["gender"]) if "gender" in arrays else "neutral"
        kw = dict(expressions=arrays["expressions"], trans=arrays["trans"], betas=arrays["betas"], gender=gender, source=str(path))
        if fps != FPS:
            if not resample:
                raise DataError(path, "mocap_frame_rate", f"{FPS} (pass resample=True to convert)", str(fps))
            T = len(poses)
            _check_array(kw["expressions"], (T, N_EXPRESSIONS), "expressions", path)
            _check_array(kw["trans"], (T, 3), "trans", path)
            return cls(**_resample(poses.reshape(-1, NUM_JOINTS, 3), np.asarray(kw.pop("expressions")),
                                   np.asarray(kw.pop("trans")), fps, FPS), **kw)
        return cls(poses=poses, **kw)

    def save(self, path: str | Path, compressed: bool = True) -> Path:
        """Write BEAT2 keys, dtypes and shapes, atomically (never a half-written file).

        ``compressed`` uses ``np.savez_compressed``: the same keys and arrays for
        every reader (``np.load`` handles both), about half the bytes.
        """
        path = Path(path)
        T = len(self)
        arrays = dict(
            poses=self.poses.reshape(T, NUM_JOINTS * 3).astype(np.float32),
            trans=self.trans.astype(np.float64),
            betas=np.pad(self.betas[:N_BETAS], (0, max(0, N_BETAS - self.betas.size))).astype(np.float32),  # BEAT2 stores 300
            expressions=self.expressions.astype(np.float64),
            mocap_frame_rate=np.array(self.fps),  # 0-d int64, as in BEAT2
            model=np.array("smplx2020"),
            gender=np.array(self.gender),
        )
        with atomic_write(path, "wb", suffix=".npz") as f:
            _write_npz(f, arrays, compressed)
        return path

    # ---------------------------------------------------------- derived views
    def joints(self, rest_joints=None) -> np.ndarray:
        """(T, 55, 3) joint positions in metres (forward kinematics on m3g_lite's skeleton), 2048 frames at a
        time (each frame on its own: the same numbers, with flat memory for a long clip)."""
        T, C = len(self), _CHUNK
        if T <= C:
            return forward_kinematics(self.poses.astype(np.float64), self.trans, rest_joints=rest_joints)
        out = np.empty((T, NUM_JOINTS, 3), np.float64)  # filled in place: no second copy of a long clip's joints
        for a in range(0, T, C):
            out[a:a + C] = forward_kinematics(self.poses[a:a + C].astype(np.float64), self.trans[a:a + C],
                                              rest_joints=rest_joints)
            release_memory()  # each chunk's intermediates go back before the next one's (see m3g_lite._env)
        return out

    def foot_contacts(self, joints: np.ndarray | None = None) -> np.ndarray:
        """(T, 4) float32 in {0, 1}: L ankle, R ankle, L foot, R foot (as EMAGE's labels).

        Contact where the joint moves less than 1 cm to the next frame; the last
        frame has no next frame and takes the previous frame's value.
        """
        j = self.joints() if joints is None else joints
        feet = j[:, list(FOOT_JOINTS)]  # (T, 4, 3)
        if len(feet) < 2:
            return np.ones((len(feet), 4), np.float32)
        step = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)  # (T-1, 4) metres per frame
        contact = (step < CONTACT_THRESHOLD_M).astype(np.float32)
        return np.concatenate([contact, contact[-1:]], axis=0)

    def to_features(self) -> np.ndarray:
        """(T, 437) float32: Rot6D (330) | expressions (100) | contacts (4) | trans (3)."""
        T = len(self)
        rot6d = axis_angle_to_rot6d(self.poses.astype(np.float64)).reshape(T, NUM_JOINTS * 6)
        return np.concatenate([rot6d, self.expressions, self.foot_contacts(), self.trans], axis=1).astype(np.float32)

    @classmethod
    def from_features(cls, features: np.ndarray, betas=None, fps: int = FPS) -> "Motion":
        """Inverse of :meth:`to_features` (contacts are dropped: they are recomputed from FK)."""
        f = _check_array(features, (None, FEATURE_DIM), "features", None)
        T = len(f)
        d6 = f[:, FEATURE_SLICES["rot6d"]].reshape(T, NUM_JOINTS, 6)
        # 2048 frames at a time: the conversion's intermediates (55 rotations a frame, float64) would otherwise
        # take about 700 MB for 10 minutes; each rotation is converted on its own, so the result is the same
        poses = np.concatenate([rot6d_to_axis_angle(d6[a:a + _CHUNK].astype(np.float64)) for a in range(0, T, _CHUNK)]) \
            if T else rot6d_to_axis_angle(d6.astype(np.float64))
        kw = {} if betas is None else {"betas": betas}
        return cls(poses=poses, expressions=f[:, FEATURE_SLICES["expressions"]],
                   trans=f[:, FEATURE_SLICES["trans"]], fps=fps, **kw)

    def parts(self) -> dict[str, np.ndarray]:
        """Per-part feature arrays, see :func:`part_features`."""
        return part_features(self.to_features())


def part_features(features: np.ndarray) -> dict[str, np.ndarray]:
    """(T, 437) -> {"upper": (T, 78), "hands": (T, 180), "lower": (T, 61), "face": (T, 106)}.

    lower = its 9 joints' Rot6D, then translation (3), then contacts (4);
    face = jaw Rot6D (6), then the 100 expressions. The eyes belong to no part.
    """
    f = np.asarray(features)
    rot = f[..., FEATURE_SLICES["rot6d"]].reshape(f.shape[:-1] + (NUM_JOINTS, 6))  # (..., J, 6)
    flat = lambda idx: rot[..., list(idx), :].reshape(f.shape[:-1] + (-1,))
    return {
        "upper": flat(PARTS["upper"]),
        "hands": flat(PARTS["hands"]),
        "lower": np.concatenate([flat(PARTS["lower"]), f[..., FEATURE_SLICES["trans"]], f[..., FEATURE_SLICES["contacts"]]], -1),
        "face": np.concatenate([flat(PARTS["face"]), f[..., FEATURE_SLICES["expressions"]]], -1),
    }


def features_from_parts(parts: dict[str, np.ndarray]) -> np.ndarray:
    """Inverse of :func:`part_features`; joints of no part (the eyes) get the identity rotation."""
    lead = next(iter(parts.values())).shape[:-1]
    rot = np.zeros(lead + (NUM_JOINTS, 6), np.float32)
    rot[..., :] = (1, 0, 0, 0, 1, 0)  # identity in Rot6D (rows)
    out = np.zeros(lead + (FEATURE_DIM,), np.float32)
    for name in PART_NAMES:
        if name not in parts:
            raise DataError(None, name, f"part features for all of {list(PART_DIMS)}", f"parts {list(parts)}")
        x = np.asarray(parts[name])
        if x.shape[-1] != PART_DIMS[name]:
            raise DataError(None, name, f"width {PART_DIMS[name]}", f"width {x.shape[-1]}")
        n = len(PARTS[name])
        rot[..., list(PARTS[name]), :] = x[..., : n * 6].reshape(lead + (n, 6))
    out[..., FEATURE_SLICES["rot6d"]] = rot.reshape(lead + (-1,))
    low = np.asarray(parts["lower"])
    out[..., FEATURE_SLICES["trans"]] = low[..., 54:57]
    out[..., FEATURE_SLICES["contacts"]] = low[..., 57:61]
    out[..., FEATURE_SLICES["expressions"]] = np.asarray(parts["face"])[..., 6:]
    return out


def _write_npz(f, arrays: dict, compressed: bool) -> None:
    """``np.savez`` with a fixed zip timestamp, so the same clip gives the same bytes.

    (``np.savez`` stamps each member with the current time; a corpus regenerated
    with the same seed must be byte-identical.) Any ``np.load`` reads the result.
    """
    method = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
    with zipfile.ZipFile(f, "w", compression=method) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _resample(poses, expressions, trans, fps_in: int, fps_out: int) -> dict:
    """Resample a clip in time: quaternion slerp for rotations, linear for the rest."""
    T = len(poses)
    t_out = np.arange(int(np.floor((T - 1) * fps_out / fps_in)) + 1) * fps_in / fps_out  # in input frames
    i0 = np.minimum(np.floor(t_out).astype(int), T - 1)
    i1 = np.minimum(i0 + 1, T - 1)
    w = (t_out - i0)[:, None]
    q = matrix_to_quaternion(axis_angle_to_matrix(poses.astype(np.float64)))  # (T, J, 4)
    q0, q1 = q[i0], q[i1]
    dot = (q0 * q1).sum(-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)  # shortest arc
    dot = np.abs(dot).clip(max=1.0)
    omega = np.arccos(dot)
    so = np.sin(omega)
    wq = w[:, None]
    lin = so < 1e-6
    a = np.where(lin, 1 - wq, np.sin((1 - wq) * omega) / np.where(lin, 1, so))
    b = np.where(lin, wq, np.sin(wq * omega) / np.where(lin, 1, so))
    qs = a * q0 + b * q1
    qs /= np.linalg.norm(qs, axis=-1, keepdims=True)
    lerp = lambda x: (1 - w) * x[i0] + w * x[i1]
    return dict(poses=quaternion_to_axis_angle(qs), expressions=lerp(expressions), trans=lerp(trans))


def joint_speed(joints: np.ndarray, fps: float = 30) -> np.ndarray:
    """(T, J, 3) positions (m) -> (T, J) speed in m/s (central differences)."""
    if len(joints) < 2:
        return np.zeros(joints.shape[:2])
    vel = np.gradient(joints, axis=0) * fps  # (T, J, 3) m/s
    return np.linalg.norm(vel, axis=-1)
