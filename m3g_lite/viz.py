"""Figures for the course: joint curves, motion speed against audio, skeleton poses.

Everything here is matplotlib, so it works on any machine (3D renders with VTK
live in :mod:`m3g_lite.render`). One colour per body part, :data:`PART_COLORS`,
is used by every figure and render, so "orange = hands" holds across the course.
The parts are the four that M3G tokenizes separately (paper, "Multi-Granular
Tokenizer", after EMAGE's split).

The speed figure shows what gesture-generation papers mean by *rhythm*: motion
"beats" are local minima of joint speed (the moments a stroke stops), and
BEAT-style metrics compare them with audio onsets (BEAT, Liu et al. ECCV 2022).

Conventions: time in seconds on every x axis; positions in metres; the
skeleton is drawn y-up, facing the viewer (its left on the viewer's right).
Shapes: T frames, J = 55 joints.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import DataError
from .motion import joint_speed  # noqa: F401 (re-exported: the notebooks plot it from here)
from .skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, PARTS

__all__ = ["PART_COLORS", "AUDIO_COLOR", "JOINT_PART", "plot_joint_curves", "plot_speed_audio",
           "plot_pose", "skeleton_frames_matplotlib", "joint_speed", "motion_beats", "PoseArtists", "head_center"]

# One colour per body part (colour-blind-safe Okabe-Ito hues), used by every figure and render.
PART_COLORS: dict[str, str] = {
    "upper": "#0072B2",  # blue
    "hands": "#E69F00",  # orange
    "lower": "#009E73",  # green
    "face": "#CC79A7",   # pink
}
AUDIO_COLOR = "#555555"   # waveform grey
ONSET_COLOR = "#D55E00"   # vermillion: audio onsets
BEAT_COLOR = "#000000"    # black: motion beats
FLOOR_COLORS = ("#E4E4E4", "#CACACA")  # checkerboard tiles

# The part each joint belongs to. The eyes (23, 24) are in no part; they are drawn with the face.
JOINT_PART: tuple[str, ...] = tuple(
    next((name for name, idx in PARTS.items() if j in idx), "face") for j in range(NUM_JOINTS)
)
_FINGER_JOINTS = frozenset(PARTS["hands"])
_LINESTYLES = ("-", "--", ":", "-.")
_AUDIO_SR = 16000  # m3g_lite.audio works at 16 kHz


# ------------------------------------------------------------------ helpers
def _joint_index(j) -> int:
    if isinstance(j, (int, np.integer)):
        if not 0 <= int(j) < NUM_JOINTS:
            raise ValueError(f"joint index must be in [0, {NUM_JOINTS}), got {j}")
        return int(j)
    if j not in JOINT_NAMES:
        raise ValueError(f"unknown joint {j!r}; names are m3g_lite.skeleton.JOINT_NAMES")
    return JOINT_NAMES.index(j)


def _smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along time (edge-padded), no scipy needed."""
    if sigma <= 0 or len(x) < 3:
        return x
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    return np.convolve(np.pad(x, r, mode="edge"), k, mode="valid")


def motion_beats(speed: np.ndarray, sigma: float = 2.0) -> np.ndarray:
    """Frame indices of motion beats: strict local minima of the smoothed speed (T,).

    A gesture stroke ends where the hands stop, so speed minima mark the
    kinematic beats that BEAT-style alignment scores compare with audio onsets.
    ``sigma`` (frames) smooths mocap jitter away first; a still clip has no beats.
    """
    s = _smooth(np.asarray(speed, dtype=np.float64), sigma)
    if len(s) < 3:
        return np.zeros(0, dtype=int)
    inner = (s[1:-1] < s[:-2]) & (s[1:-1] <= s[2:])
    return np.flatnonzero(inner) + 1


def _load_audio_any(audio, sr: int | None = None) -> tuple[np.ndarray, int]:
    """Audio as (mono float32 samples, sample rate) from a path, an array or (samples, sr).

    Paths and arrays go through :func:`m3g_lite.audio.load_audio` (16 kHz mono);
    a bare array is taken to be at ``sr`` (default 16 kHz, the course's rate).
    """
    from .audio import load_audio

    if isinstance(audio, tuple) and len(audio) == 2 and np.isscalar(audio[1]):
        audio, sr = audio
    if isinstance(audio, (str, Path)):
        return tuple(load_audio(audio))
    return tuple(load_audio(np.asarray(audio), sr=int(sr or _AUDIO_SR)))


def _onsets(samples: np.ndarray, sr: int) -> np.ndarray:
    """Audio onset times in seconds (librosa, as the BC metric uses them)."""
    from .audio import onset_times

    return np.asarray(onset_times(samples, sr), dtype=np.float64)


def _envelope(samples: np.ndarray, sr: int, bins: int = 2000):
    """Min/max per bin, so a long waveform plots fast and looks the same at any length."""
    n = len(samples)
    if n <= 2 * bins:
        t = np.arange(n) / sr
        return t, samples, samples
    edges = np.linspace(0, n, bins + 1).astype(int)
    lo = np.minimum.reduceat(samples, edges[:-1])
    hi = np.maximum.reduceat(samples, edges[:-1])
    t = (edges[:-1] + edges[1:]) / 2 / sr
    return t, lo, hi


# --------------------------------------------------------------- 2D figures
def plot_joint_curves(motion, joints=("right_shoulder", "right_elbow", "right_wrist"), ax=None,
                      quantity: str = "angle"):
    """Plot one curve per joint over time; returns the Figure.

    quantity: ``"angle"`` local rotation angle |axis-angle| in degrees,
    ``"height"`` joint height y in metres, ``"speed"`` joint speed in m/s.
    Curves are coloured by body part; joints of the same part differ by line style.
    """
    import matplotlib.pyplot as plt

    idx = [_joint_index(j) for j in joints]
    t = np.arange(len(motion)) / motion.fps  # (T,) seconds
    if quantity == "angle":
        values = np.degrees(np.linalg.norm(motion.poses[:, idx], axis=-1))  # (T, n)
        ylabel, title = "rotation angle (deg)", "Local joint rotation angle"
    elif quantity in ("height", "speed"):
        pos = motion.joints()  # (T, J, 3)
        if quantity == "height":
            values, ylabel, title = pos[:, idx, 1], "height y (m)", "Joint height"
        else:
            values, ylabel, title = joint_speed(pos, motion.fps)[:, idx], "speed (m/s)", "Joint speed"
    else:
        raise ValueError(f"quantity must be 'angle', 'height' or 'speed', got {quantity!r}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 3), layout="constrained")
    used: dict[str, int] = {}
    for k, j in enumerate(idx):
        part = JOINT_PART[j]
        style = _LINESTYLES[used.get(part, 0) % len(_LINESTYLES)]
        used[part] = used.get(part, 0) + 1
        ax.plot(t, values[:, k], style, color=PART_COLORS[part], lw=1.8, label=f"{JOINT_NAMES[j]} ({part})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.set_xlim(0, max(t[-1] if len(t) else 0, 1 / motion.fps))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    return ax.figure


def plot_speed_audio(motion, audio=None, words=None, annotations=None, sr: int | None = None,
                     onsets=None):
    """Stacked timeline, shared x axis in seconds; returns the Figure.

    Rows (only those with data): audio waveform with onset markers; motion speed
    (mean upper-body joint speed and both wrists, m/s) with motion beats; word
    timeline; gesture annotations coloured by part.

    audio: path, samples (at ``sr``, default 16 kHz) or (samples, sr).
    words: list of (start_s, end_s, text).
    annotations: list of dicts {label, part, start, end} with start/end in frames.
    onsets: audio onset times (s); computed with m3g_lite.audio when None.
    """
    import matplotlib.pyplot as plt

    rows = (["audio"] if audio is not None else []) + ["speed"] + (["words"] if words else []) \
        + (["gestures"] if annotations else [])
    heights = {"audio": 1.3, "speed": 2.0, "words": 0.7, "gestures": 1.0}
    fig, axes = plt.subplots(len(rows), 1, sharex=True, figsize=(10, 1.2 + 1.3 * sum(heights[r] for r in rows)),
                             gridspec_kw={"height_ratios": [heights[r] for r in rows]}, layout="constrained",
                             squeeze=False)
    ax_of = dict(zip(rows, axes[:, 0]))
    duration = motion.duration

    onset_t = None
    if audio is not None:
        samples, rate = _load_audio_any(audio, sr)
        onset_t = _onsets(samples, rate) if onsets is None else np.asarray(onsets, dtype=np.float64)
        ax = ax_of["audio"]
        t, lo, hi = _envelope(samples, rate)
        ax.fill_between(t, lo, hi, color=AUDIO_COLOR, lw=0.5)
        if onset_t is not None and len(onset_t):
            ax.vlines(onset_t, -1, 1, color=ONSET_COLOR, lw=1, label=f"onsets ({len(onset_t)})")
            ax.legend(loc="upper right", fontsize="small")
        peak = float(np.abs(samples).max()) if len(samples) else 1.0
        ax.set_ylim(-1.05 * max(peak, 1e-3), 1.05 * max(peak, 1e-3))
        ax.set_ylabel("amplitude")
        ax.set_title("Audio waveform" + ("" if onset_t is None else " and onsets"))
        duration = max(duration, len(samples) / rate)

    ax = ax_of["speed"]
    t = np.arange(len(motion)) / motion.fps
    speed = joint_speed(motion.joints(), motion.fps)  # (T, J) m/s
    upper = speed[:, list(PARTS["upper"])].mean(axis=1)
    ax.plot(t, upper, color=PART_COLORS["upper"], lw=2, label="upper body (mean)")
    ax.plot(t, speed[:, JOINT_NAMES.index("left_wrist")], "--", color=PART_COLORS["hands"], lw=1.2, label="left wrist")
    ax.plot(t, speed[:, JOINT_NAMES.index("right_wrist")], ":", color=PART_COLORS["hands"], lw=1.5, label="right wrist")
    beats = motion_beats(upper)
    ax.plot(t[beats], upper[beats], "v", color=BEAT_COLOR, ms=6, ls="none", label=f"motion beats ({len(beats)})")
    if onset_t is not None and len(onset_t):
        ax.vlines(onset_t, 0, 1, transform=ax.get_xaxis_transform(), color=ONSET_COLOR, lw=0.8, alpha=0.35)
    ax.set_ylabel("speed (m/s)")
    ax.set_title("Motion speed and motion beats (speed minima)")
    top = float(max(upper.max(initial=0), speed[:, [20, 21]].max(initial=0)))
    ax.set_ylim(0, 1.35 * top if top > 0 else 1.0)  # head room for the legend
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small", ncol=2)

    if words:
        ax = ax_of["words"]
        for k, (start, end, text) in enumerate(words):
            ax.axvspan(start, end, 0.15, 0.85, color="#DDDDDD" if k % 2 else "#EEEEEE", ec="#999999", lw=0.5)
            ax.text((start + end) / 2, 0.5, str(text), ha="center", va="center", fontsize="small", clip_on=True)
        ax.set_yticks([])
        ax.set_ylabel("words")
        ax.set_title("Transcript (word timings)")
        ax.set_ylim(0, 1)
        duration = max(duration, max(float(w[1]) for w in words))

    if annotations:
        ax = ax_of["gestures"]
        parts = [p for p in PART_COLORS if any(a["part"] == p for a in annotations)]
        unknown = {a["part"] for a in annotations} - set(PART_COLORS)
        if unknown:
            raise DataError(None, "annotations.part", f"one of {list(PART_COLORS)}", str(sorted(unknown)))
        for a in annotations:
            y = parts.index(a["part"])
            s, e = a["start"] / motion.fps, a["end"] / motion.fps
            ax.broken_barh([(s, e - s)], (y - 0.4, 0.8), color=PART_COLORS[a["part"]], alpha=0.85)
            ax.text((s + e) / 2, y, str(a.get("label", "")), ha="center", va="center", fontsize="small",
                    color="white", clip_on=True)
        ax.set_yticks(range(len(parts)), parts)
        ax.set_ylim(-0.6, len(parts) - 0.4)
        ax.set_title("Gesture annotations")

    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 0].set_xlim(0, max(duration, 1 / motion.fps))
    return fig


# --------------------------------------------------------------- 3D skeleton
def _to_mpl(p: np.ndarray) -> np.ndarray:
    """Model (x, y, z) -> matplotlib (x, -z, y): y becomes vertical, the body faces -y_mpl.

    A *rotation* (det +1), not the axis swap (x, z, y), which would mirror the
    body (its left hand would show on the viewer's left). With matplotlib's
    ``azim=-90`` the camera then sits in front of the body.
    """
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def _bones_by_part() -> dict[str, list[tuple[int, int]]]:
    out: dict[str, list[tuple[int, int]]] = {p: [] for p in PART_COLORS}
    for j in range(1, NUM_JOINTS):
        if j in (23, 24):  # eyes are not modelled
            continue
        out[JOINT_PART[j]].append((PARENTS[j], j))
    return out


_BONES = _bones_by_part()


HEAD_RADIUS = 0.09  # metres: a ball for the head (drawn in the face colour), so the facing reads at a glance


def head_center(joints_t: np.ndarray) -> np.ndarray:
    """(..., J, 3) -> (..., 3): the head ball's centre, one radius beyond the head joint along neck -> head."""
    head, neck = joints_t[..., 15, :], joints_t[..., 12, :]
    d = head - neck
    return head + HEAD_RADIUS * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)


class PoseArtists:
    """The matplotlib artists of one drawn skeleton; ``update(joints_t)`` moves them (fast animation).

    The view box follows the root (or stays at the first frame's root): ``half_x``
    and ``half_z`` metres either side horizontally, ``height`` metres up from the floor.
    """

    def __init__(self, ax, joints_t, floor_y, follow: bool, half_x: float, half_z: float, height: float, lw: float):
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.ax, self.follow = ax, follow
        self.half_x, self.half_z, self.height = half_x, half_z, height
        self.floor_half_x = half_x  # a full-frame render widens it (and unclips the floor)
        self.lines: dict[str, list] = {}
        self.dots: dict[str, object] = {}
        j = np.asarray(joints_t, dtype=np.float64)
        self.floor_y = float(j[:, 1].min() - 0.04) if floor_y is None or floor_y is False else float(floor_y)
        self.floor = None
        if floor_y is not False:
            self.floor = Poly3DCollection([], edgecolors="none", zorder=0)
            ax.add_collection3d(self.floor)
        for part, bones in _BONES.items():
            width = lw * (0.45 if part == "hands" else 1.0)
            self.lines[part] = [ax.plot([], [], [], color=PART_COLORS[part], lw=width, solid_capstyle="round",
                                        zorder=2)[0] for _ in bones]
            self.dots[part] = ax.plot([], [], [], "o", color=PART_COLORS[part], ls="none",
                                      ms=(0.4 if part == "hands" else 1.2) * lw, zorder=3)[0]
        self.head = ax.plot([], [], [], "o", color=PART_COLORS["face"], ms=5 * lw, ls="none", zorder=4)[0]
        self.center = j[0].copy()
        self.update(j)

    def update(self, joints_t, root=None) -> None:
        """Move the skeleton to ``joints_t`` (J, 3); ``root`` (3,) overrides the view box centre."""
        j = np.asarray(joints_t, dtype=np.float64)
        p = _to_mpl(j)  # (J, 3) matplotlib coordinates
        for part, bones in _BONES.items():
            for line, (a, b) in zip(self.lines[part], bones):
                line.set_data_3d(p[[a, b], 0], p[[a, b], 1], p[[a, b], 2])
            idx = sorted({b for _, b in bones})
            self.dots[part].set_data_3d(p[idx, 0], p[idx, 1], p[idx, 2])
        hc = _to_mpl(head_center(j))
        self.head.set_data_3d([hc[0]], [hc[1]], [hc[2]])
        if root is None:
            root = j[0] if self.follow else self.center  # model coordinates
        root = np.asarray(root, dtype=np.float64)
        if self.floor is not None:
            tiles, colors = _floor_tiles(root, self.floor_y, self.floor_half_x, self.half_z)
            self.floor.set_verts(tiles)
            self.floor.set_facecolor(colors)
        c = _to_mpl(root)
        self.ax.set_xlim(c[0] - self.half_x, c[0] + self.half_x)
        self.ax.set_ylim(c[1] - self.half_z, c[1] + self.half_z)
        self.ax.set_zlim(self.floor_y, self.floor_y + self.height)


def _floor_tiles(root, floor_y: float, half_x: float, half_z: float, tile: float = 0.5):
    """Checkerboard floor squares (matplotlib coordinates) fixed in the world, cut to the
    view box (matplotlib 3D does not clip to the axes limits), so translation shows."""
    lo_x, hi_x, lo_z, hi_z = root[0] - half_x, root[0] + half_x, root[2] - half_z, root[2] + half_z
    tiles, colors = [], []
    for i in range(int(np.floor(lo_x / tile)), int(np.ceil(hi_x / tile))):
        for k in range(int(np.floor(lo_z / tile)), int(np.ceil(hi_z / tile))):
            x0, x1 = max(i * tile, lo_x), min((i + 1) * tile, hi_x)
            z0, z1 = max(k * tile, lo_z), min((k + 1) * tile, hi_z)
            sq = np.array([[x0, floor_y, z0], [x1, floor_y, z0], [x1, floor_y, z1], [x0, floor_y, z1]])
            tiles.append(_to_mpl(sq))
            colors.append(FLOOR_COLORS[(i + k) % 2])
    return tiles, colors


def plot_pose(ax3d, joints_t, floor_y: float | None = None, follow: bool = True, title: str | None = None,
              elev: float = 10.0, azim: float = 0.0, half_width: float = 1.0, aspect: float = 1.0,
              lw: float = 3.0, zoom: float = 1.25) -> PoseArtists:
    """Draw one skeleton frame ``joints_t`` (55, 3) metres on a matplotlib 3D axis.

    Bones are coloured by part; y is drawn vertical, the camera in front of the
    body (``azim`` 0; 90 = from the character's left), ``elev`` degrees above.
    ``floor_y``: floor height (default: just under the lowest joint; False = no floor).
    The view box is ``2 * half_width`` metres tall and deep and ``aspect`` times
    that wide, equal scale on all axes, centred on the root when ``follow``. Returns :class:`PoseArtists` (call ``.update(joints)`` to animate).
    """
    joints_t = np.asarray(joints_t)
    if joints_t.shape != (NUM_JOINTS, 3):
        raise ValueError(f"plot_pose: joints_t must be ({NUM_JOINTS}, 3), got {joints_t.shape}")
    ax3d.set_box_aspect((aspect, 1, 1), zoom=zoom)  # box sides proportional to the limits: equal scale
    ax3d.view_init(elev=elev, azim=azim - 90)  # model azimuth 0 (+z, the front) = matplotlib -90
    ax3d.set_axis_off()
    ax3d.computed_zorder = False  # the floor always behind the body (depth-sorting would hide the feet)
    art = PoseArtists(ax3d, joints_t, floor_y, follow, half_x=half_width * aspect, half_z=half_width,
                      height=2 * half_width, lw=lw)
    if title:
        ax3d.set_title(title)
    return art


def skeleton_frames_matplotlib(motion, frames, ncols: int | None = None, panel_size: float = 2.2,
                               title: str | None = None):
    """Small multiples: one panel per frame index (titled with its time); returns the Figure."""
    import matplotlib.pyplot as plt

    frames = [int(f) for f in frames]
    bad = [f for f in frames if not 0 <= f < len(motion)]
    if bad:
        raise ValueError(f"frames {bad} outside the clip's {len(motion)} frames")
    joints = motion.joints()  # (T, J, 3)
    floor_y = float(joints[:, :, 1].min() - 0.04)
    ncols = ncols or min(len(frames), 6)
    nrows = -(-len(frames) // ncols)
    fig = plt.figure(figsize=(panel_size * ncols, panel_size * 1.05 * nrows + (0.4 if title else 0)), layout="constrained")
    for k, f in enumerate(frames):
        ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
        plot_pose(ax, joints[f], floor_y=floor_y, title=f"t = {f / motion.fps:.2f} s", lw=2.0)
    if title:
        fig.suptitle(title)
    return fig
