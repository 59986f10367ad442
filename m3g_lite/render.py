"""3D renders of a motion clip: frames, GIF/MP4 files (encoded by :mod:`m3g_lite.video`), notebook animations.

The skeleton is drawn as bones (tubes) and joint spheres coloured by body part
(:data:`m3g_lite.viz.PART_COLORS`) over a checkerboard floor at the feet; the
camera stands in front of the body (on +z, looking toward -z, y up) and
follows the pelvis horizontally when it travels (more than 1 m; a speaker
swaying in place gets a still camera); the checkerboard shows the translation.

Two renderers give frames of the same size:

* VTK through pyvista, offscreen (EGL / Mesa llvmpipe, no display or GPU needed);
* matplotlib 3D (Agg), the fallback where VTK cannot render.

Without a working OpenGL, VTK does not raise: it *segfaults* and kills the
notebook kernel (seen by the project on a machine with neither EGL nor
OSMesa). So :func:`can_render_offscreen` first renders a sphere in a child
process, and VTK is only touched in-process after that child succeeded.
``M3G_LITE_RENDERER=matplotlib`` (or ``pyvista``) overrides the automatic choice.

Shapes: T frames, N rendered frames, H x W pixels, J = 55 joints.
"""
from __future__ import annotations

import base64
import dataclasses
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from .bounds import Whole
from .errors import DataError
from .skeleton import FOOT_JOINTS, REST_JOINTS
from .video import write_animation
from .viz import FLOOR_COLORS, HEAD_RADIUS, JOINT_PART, PART_COLORS, _BONES, head_center, plot_pose

__all__ = ["Camera", "can_render_offscreen", "render_frames", "still_image", "save_animation", "show_animation",
           "render_side_by_side", "check_extent"]

DEFAULT_SIZE = (480, 368)  # (width, height) pixels; multiples of 16 (H.264 macroblocks)
SMALL_SIZE = (320, 240)    # notebook animations: ~10 s stays well under 500 KB
BACKGROUND = (1.0, 1.0, 1.0)
_SOLE_BELOW_FOOT_JOINT = 0.04  # metres from the lowest foot joint down to the floor (the sole)


@dataclasses.dataclass(frozen=True)
class Camera:
    """Where the virtual camera stands, relative to the pelvis (``follow``) or to the clip's centre."""

    distance: float = 4.8    # metres from the look-at point: a raised hand (2.2 m) stays in frame
    elevation: float = 10.0  # degrees above the horizontal
    azimuth: float = 0.0     # degrees about y: 0 = in front (+z), 90 = at the character's left (+x)
    fov: float = 30.0        # vertical field of view, degrees
    target_height: float = 1.0   # look-at point, metres above the floor (a little above mid-body)
    # Keep the pelvis centred horizontally: True, False (fixed camera aimed at the middle of the
    # pelvis path), or "auto": follow only when the pelvis moves more than 1 m; a speaker who
    # stays in place gets a still camera, so the floor does not shift and GIFs stay ~2.5x smaller.
    follow: bool | str = "auto"


# ------------------------------------------------------------ the probe
_PROBE: tuple[bool, str] | None = None
_FALLBACK_SAID = False

_PROBE_CODE = r"""
import pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 48))
p.add_mesh(pv.Sphere(), color="red")
img = p.screenshot(return_img=True)
p.close()
print("RENDER-OK" if img.shape == (48, 64, 3) and img.std() > 0 else f"BLANK {img.shape}")
"""


def _vtk_env() -> dict:
    env = dict(os.environ)
    if sys.platform.startswith("linux"):
        env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # skip the X attempt
    return env


def can_render_offscreen(timeout: float = 60) -> tuple[bool, str]:
    """Can VTK render offscreen here? ``(ok, reason)``, probed once per process.

    Renders a sphere with pyvista in a *child* process: a missing OpenGL makes
    VTK segfault, which would otherwise kill the caller (a notebook kernel).
    A crash, a blank image, an import error or a timeout gives ``(False, why)``.
    """
    global _PROBE
    if _PROBE is not None:
        return _PROBE
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE_CODE], env=_vtk_env(), capture_output=True,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        _PROBE = (False, f"the VTK probe did not finish within {timeout:g} s")
        return _PROBE
    if r.returncode == 0 and "RENDER-OK" in r.stdout:
        _PROBE = (True, "VTK renders offscreen")
    elif r.returncode < 0:
        name = signal.Signals(-r.returncode).name if -r.returncode in signal.valid_signals() else str(-r.returncode)
        # The Debian packages are the fix on Linux only (macOS and Windows wheels use the system's OpenGL).
        hint = "; install libegl1 libegl-mesa0 libgl1-mesa-dri or libosmesa6" if sys.platform.startswith("linux") else ""
        _PROBE = (False, f"VTK crashed ({name}): no usable OpenGL{hint}")
    else:
        lines = (r.stderr.strip() or r.stdout.strip() or f"exit code {r.returncode}").splitlines()
        _PROBE = (False, f"VTK probe failed: {lines[-1][:200]}")
    return _PROBE


def _choose_backend(backend: str) -> str:
    """'pyvista' or 'matplotlib' for backend 'auto' | 'pyvista' | 'matplotlib' (prints once why it fell back)."""
    global _FALLBACK_SAID
    if backend == "auto":
        backend = os.environ.get("M3G_LITE_RENDERER", "auto").strip().lower() or "auto"
    if backend not in ("auto", "pyvista", "matplotlib"):
        raise ValueError(f"backend must be 'auto', 'pyvista' or 'matplotlib', got {backend!r}")
    if backend == "matplotlib":
        return backend
    ok, why = can_render_offscreen()
    if ok:
        return "pyvista"
    if not _FALLBACK_SAID:
        print(f"render: using matplotlib instead of VTK ({why})")
        _FALLBACK_SAID = True
    return "matplotlib"


# -------------------------------------------------------------- scene
def _check_size(size) -> tuple[int, int]:
    w, h = (int(v) for v in size)
    if w <= 0 or h <= 0 or w % 16 or h % 16:
        raise ValueError(f"size (width, height) must be positive multiples of 16 (video codecs need it), got {size}")
    return w, h


def _floor_height(joints: np.ndarray) -> float:
    """Floor y (m): just under the lowest foot joint of the whole clip."""
    return float(joints[:, list(FOOT_JOINTS), 1].min() - _SOLE_BELOW_FOOT_JOINT)


def _eye(root, floor_y: float, cam: Camera):
    """Camera position and look-at point (model coordinates) for a pelvis position ``root``."""
    target = np.array([root[0], floor_y + cam.target_height, root[2]])
    el, az = np.radians(cam.elevation), np.radians(cam.azimuth)
    offset = cam.distance * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    return target + offset, target


def _rgb(hex_color: str) -> tuple[int, int, int]:
    h = hex_color.lstrip("#")
    return tuple(int(h[i:i + 2], 16) for i in (0, 2, 4))


class _VtkScene:
    """One pyvista offscreen plotter, reused for every frame: meshes are replaced in place."""

    BONE_R = {"body": 0.022, "hands": 0.006}    # tube radii, metres
    JOINT_R = {"body": 0.032, "hands": 0.009}   # sphere radii, metres

    def __init__(self, size, floor_y: float, clip_root: np.ndarray, cam: Camera):
        for k, v in _vtk_env().items():
            os.environ.setdefault(k, v)  # the same window class the probe used
        import pyvista as pv

        self.pv, self.cam, self.floor_y = pv, cam, floor_y
        self.plotter = pv.Plotter(off_screen=True, window_size=list(size))
        self.plotter.set_background(BACKGROUND)
        # Bones: one line per (parent, child), grouped body / hands for the two radii.
        self.groups = {}
        for g, parts in (("body", ("upper", "lower", "face")), ("hands", ("hands",))):
            bones = [(a, b, p) for p in parts for a, b in _BONES[p]]
            skel = pv.PolyData(np.asarray(REST_JOINTS, dtype=np.float64),
                               lines=np.array([[2, a, b] for a, b, _ in bones]).ravel())
            skel.cell_data["rgb"] = np.array([_rgb(PART_COLORS[p]) for _, _, p in bones], dtype=np.uint8)
            ids = sorted({b for _, b, _ in bones} | ({0} if g == "body" else set()))
            rgb = np.array([_rgb(PART_COLORS[JOINT_PART[j]]) for j in ids], dtype=np.uint8)
            ball = pv.Sphere(radius=self.JOINT_R[g], theta_resolution=12, phi_resolution=12)
            self.groups[g] = dict(skel=skel, ids=ids, rgb=rgb, ball=ball, tube=pv.PolyData(), balls=pv.PolyData())
        self.head = pv.PolyData()
        self._update(np.asarray(REST_JOINTS, dtype=np.float64))  # non-degenerate meshes before add_mesh
        for grp in self.groups.values():
            for m in (grp["tube"], grp["balls"]):
                self.plotter.add_mesh(m, scalars="rgb", rgb=True, smooth_shading=True, specular=0.2,
                                      show_scalar_bar=False)
        self.plotter.add_mesh(self.head, color=PART_COLORS["face"], smooth_shading=True, specular=0.2)
        # Checkerboard floor fixed in the world, big enough for the whole clip's path.
        lo, hi = clip_root.min(0) - 4.0, clip_root.max(0) + 4.0
        tile = 0.5
        nx, nz = int(np.ceil((hi[0] - lo[0]) / tile)) + 1, int(np.ceil((hi[2] - lo[2]) / tile)) + 1
        x0, z0 = np.floor(lo[0] / tile) * tile, np.floor(lo[2] / tile) * tile
        floor = pv.Plane(center=(x0 + nx * tile / 2, floor_y, z0 + nz * tile / 2), direction=(0, 1, 0),
                         i_size=nx * tile, j_size=nz * tile, i_resolution=nx, j_resolution=nz)
        c = floor.cell_centers().points
        parity = (np.floor(c[:, 0] / tile).astype(int) + np.floor(c[:, 2] / tile).astype(int)) % 2
        floor.cell_data["rgb"] = np.array([_rgb(FLOOR_COLORS[k]) for k in parity], dtype=np.uint8)
        self.plotter.add_mesh(floor, scalars="rgb", rgb=True, show_scalar_bar=False, lighting=False)  # exact tile colours

    def _update(self, joints_t: np.ndarray) -> None:
        pv = self.pv
        for g, grp in self.groups.items():
            grp["skel"].points = joints_t
            grp["tube"].copy_from(grp["skel"].tube(radius=self.BONE_R[g], n_sides=12, capping=True))
            pts = pv.PolyData(joints_t[grp["ids"]])
            pts.point_data["rgb"] = grp["rgb"]
            grp["balls"].copy_from(pts.glyph(geom=grp["ball"], scale=False, orient=False))
        self.head.copy_from(pv.Sphere(radius=HEAD_RADIUS, center=head_center(joints_t), theta_resolution=20,
                                      phi_resolution=20))

    def pose(self, joints_t: np.ndarray, root: np.ndarray) -> None:
        """Put the skeleton in pose ``joints_t`` (J, 3) and the camera on ``root``'s look-at point."""
        self._update(joints_t)
        eye, target = _eye(root, self.floor_y, self.cam)
        self.plotter.camera_position = [tuple(eye), tuple(target), (0.0, 1.0, 0.0)]
        self.plotter.camera.view_angle = self.cam.fov
        self.plotter.reset_camera_clipping_range()

    def frame(self, joints_t: np.ndarray, root: np.ndarray) -> np.ndarray:
        self.pose(joints_t, root)
        self.plotter.render()  # screenshot() alone would not redraw changed meshes
        return np.asarray(self.plotter.screenshot(return_img=True))[..., :3].copy()

    def close(self) -> None:
        self.plotter.close()


class _MplScene:
    """The matplotlib fallback: one Agg figure of exactly W x H pixels, artists moved per frame."""

    def __init__(self, size, floor_y: float, first: np.ndarray, cam: Camera):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        w, h = size
        self.size = size
        dpi = 80
        self.fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor=BACKGROUND)
        FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0, 0, 1, 1), projection="3d")
        ax.set_facecolor(BACKGROUND)
        # Matplotlib has no metric camera: a ~2.1 m box around the pelvis at the same elevation/azimuth.
        ax.set_proj_type("persp", focal_length=1 / np.tan(np.radians(cam.fov) / 2))
        self.art = plot_pose(ax, first, floor_y=floor_y, elev=cam.elevation, azim=cam.azimuth,
                             half_width=1.15, aspect=w / h, lw=3.0 * h / 368, zoom=1.6)
        # mplot3d clips to a square axes box; the whole figure is the frame here, so draw unclipped
        # and make the floor wider than the view, so no floor edge shows at the sides.
        for artist in [self.art.floor, self.art.head, *self.art.dots.values(), *sum(self.art.lines.values(), [])]:
            if artist is not None:
                artist.set_clip_on(False)
        self.art.floor_half_x = 2.5 * self.art.half_x
        self.art.update(first)

    def frame(self, joints_t: np.ndarray, root: np.ndarray) -> np.ndarray:
        self.art.update(joints_t, root=root)
        self.fig.canvas.draw()
        img = np.asarray(self.fig.canvas.buffer_rgba())[..., :3]
        w, h = self.size
        out = np.full((h, w, 3), 255, np.uint8)  # pad/crop, in case of rounding in the canvas size
        out[: min(h, img.shape[0]), : min(w, img.shape[1])] = img[:h, :w]
        return out

    def close(self) -> None:
        self.fig.clear()


# What a render can draw: a person on a floor. The floor lies under the lowest foot of the whole clip and the
# camera looks at a point 1 m above it, so a body far above its floor is out of every frame (a blank image);
# the checkerboard covers the pelvis path, so a path of kilometres is millions of tiles.
MAX_HEIGHT_M = 10.0    # lowest foot to highest joint over the clip: a jump or a stage is a few metres
MAX_TRAVEL_M = 1000.0  # the pelvis path's horizontal extent


def check_extent(joints: np.ndarray, source=None) -> None:
    """Refuse a clip a render cannot draw (nothing finite, a body tens of metres above its floor, a path of
    kilometres), naming the file, the extent and the likely cause, instead of drawing a blank image."""
    if not np.isfinite(joints).all():
        raise DataError(source, "trans", "finite joint positions to draw", "NaN or inf")
    height = float(joints[..., 1].max() - _floor_height(joints))
    if height > MAX_HEIGHT_M:
        low = int(joints[:, 0, 1].argmin())
        high = int(joints[:, 0, 1].argmax())
        raise DataError(source, "trans", f"a body within {MAX_HEIGHT_M:g} m of its floor (the lowest foot of the "
                        "clip), which the camera frames", f"{height:.1f} m from the lowest foot to the highest joint "
                        f"(pelvis at {joints[low, 0, 1]:.1f} m in frame {low}, {joints[high, 0, 1]:.1f} m in frame "
                        f"{high}): a translation in other units, or a jump in the data?")
    travel = float(np.ptp(joints[:, 0, [0, 2]], axis=0).max())
    if travel > MAX_TRAVEL_M:
        raise DataError(source, "trans", f"a pelvis path within {MAX_TRAVEL_M:g} m (the floor's checkerboard "
                        "covers it)", f"{travel:.0f} m: a translation in other units?")


def _render_iter(joints: np.ndarray, frame_ids, size, cam: Camera, backend: str, source=None):
    """(T, J, 3) joints -> the (H, W, 3) uint8 frames of the given indices, one at a time (one scene for
    all of them): a video streams them to its encoder instead of holding the whole clip in memory.
    The size and the clip are checked here, at the call (a generator would check only at its first frame)."""
    w, h = _check_size(size)
    if len(joints) == 0:
        raise DataError(source, "motion", "at least one frame to render", "0 frames")
    check_extent(joints, source)
    return _frames(joints, frame_ids, (w, h), cam or Camera(), backend)


def _frames(joints: np.ndarray, frame_ids, size: tuple[int, int], cam: Camera, backend: str):
    w, h = size
    floor_y = _floor_height(joints)
    roots = joints[:, 0]  # (T, 3) pelvis
    which = _choose_backend(backend)
    follow = cam.follow
    if follow == "auto":
        follow = bool(np.ptp(roots[:, [0, 2]], axis=0).max() > 1.0) if len(roots) else False
    centre = (roots.min(0) + roots.max(0)) / 2  # fixed camera: aim at the middle of the pelvis path
    if which == "pyvista":
        scene = _VtkScene((w, h), floor_y, roots, cam)
    else:
        scene = _MplScene((w, h), floor_y, joints[frame_ids[0] if len(frame_ids) else 0], cam)
    try:
        for t in frame_ids:
            yield scene.frame(joints[t], roots[t] if follow else centre)
    finally:
        scene.close()


def _render(joints: np.ndarray, frame_ids, size, cam: Camera, backend: str, source=None) -> np.ndarray:
    """(T, J, 3) joints -> (N, H, W, 3) uint8 for the given frame indices."""
    frames = _render_iter(joints, frame_ids, size, cam, backend, source)
    w, h = _check_size(size)
    out = np.empty((len(frame_ids), h, w, 3), np.uint8)
    for n, frame in enumerate(frames):
        out[n] = frame
    return out


def render_frames(motion, size=DEFAULT_SIZE, every: int = 1, camera: Camera | None = None,
                  backend: str = "auto") -> np.ndarray:
    """Render frames 0, every, 2*every, ... of ``motion``: (N, H, W, 3) uint8, ``size`` = (W, H).

    backend: ``"auto"`` (VTK if :func:`can_render_offscreen`, else matplotlib, saying why
    once per process), ``"pyvista"`` (VTK, still only after the probe passed: never a crashed
    kernel) or ``"matplotlib"``. Same input, same pixels, run to run.
    """
    Whole(1).check("render_frames: every", every)
    return _render(motion.joints(), list(range(0, len(motion), every)), size, camera or Camera(), backend,
                   getattr(motion, "source", None))


def still_image(motion, frame: int = 0, size=DEFAULT_SIZE, camera: Camera | None = None,
                backend: str = "auto") -> np.ndarray:
    """One rendered frame (H, W, 3) uint8 (floor from the whole clip), for figures and ``plt.imsave``."""
    if not 0 <= frame < len(motion):
        raise ValueError(f"frame {frame} outside the clip's {len(motion)} frames")
    return _render(motion.joints(), [int(frame)], size, camera or Camera(), backend, getattr(motion, "source", None))[0]


def render_side_by_side(motions, labels=None, size=SMALL_SIZE, every: int = 1, camera: Camera | None = None,
                        backend: str = "auto") -> np.ndarray:
    """Several clips rendered next to each other, e.g. original | reconstruction: (N, H, k W, 3) uint8.

    Each panel is ``size`` and gets its label written at the top; clips of
    different lengths are cut to the shortest.
    """
    from PIL import Image as PILImage, ImageDraw

    motions = list(motions)
    n = min(len(m) for m in motions)
    panels = [render_frames(m.slice(0, n), size=size, every=every, camera=camera, backend=backend) for m in motions]
    frames = np.concatenate(panels, axis=2)  # (N, H, k W, 3): panels side by side
    if labels:
        w, h = _check_size(size)
        font = _label_font(max(12, h // 16))  # 15 px in a 240-pixel notebook panel, 45 px on a 720 p slide
        out = []
        for f in frames:
            img = PILImage.fromarray(f)
            draw = ImageDraw.Draw(img)
            for k, text in enumerate(labels):  # centred at the top of its panel, dark on the white background
                draw.text((k * w + w / 2, h // 40 + 2), str(text), fill=(25, 25, 25), font=font, anchor="mt")
            out.append(np.asarray(img))
        frames = np.stack(out)
    return frames


def _label_font(px: int):
    """DejaVu Sans Bold at ``px`` pixels: the font matplotlib ships, so labels look the same on every machine."""
    from matplotlib import font_manager
    from PIL import ImageFont

    path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans", weight="bold"))
    return ImageFont.truetype(path, px)


def save_animation(motion, out_path, audio=None, fps: float | None = None, size=DEFAULT_SIZE, every: int = 1,
                   camera: Camera | None = None, backend: str = "auto", labels=None) -> Path:
    """Render ``motion`` to ``.gif`` (looping) or ``.mp4`` (H.264, with AAC ``audio`` if given).

    ``motion`` may be a list of clips: they play side by side (``labels`` on top).

    audio: a path or (samples, sr); it is cut to the video's length. Ignored for GIFs.
    fps: playback rate, default real time (``motion.fps / every``).
    Written atomically: a failure leaves any existing file untouched.
    """
    out = Path(out_path)
    ext = out.suffix.lower()
    if ext not in (".gif", ".mp4"):
        raise DataError(out, "out", ".gif or .mp4", repr(out.suffix or "no extension"))
    Whole(1).check("save_animation: every", every)
    if isinstance(motion, (list, tuple)):
        fps = float(fps or motion[0].fps / every)
        frames = render_side_by_side(motion, labels, size=size, every=every, camera=camera, backend=backend)
    elif ext == ".mp4":  # streamed to the encoder frame by frame: memory does not grow with the clip
        fps = float(fps or motion.fps / every)
        w, h = _check_size(size)
        ids = list(range(0, len(motion), every))
        frames = _Frames(_render_iter(motion.joints(), ids, size, camera or Camera(), backend, motion.source),
                         len(ids), h, w)
    else:  # a GIF's palette is drawn from frames spread over the whole clip: it needs them all
        fps = float(fps or motion.fps / every)
        frames = render_frames(motion, size=size, every=every, camera=camera, backend=backend)
    return write_animation(frames, out, fps, audio)


class _Frames:
    """Frames to come, with the (N, H, W, 3) shape an array of them would have: what the MP4 encoder reads."""

    def __init__(self, frames, n: int, h: int, w: int):
        self._frames, self.shape = frames, (n, h, w, 3)

    def __iter__(self):
        return iter(self._frames)


def show_animation(motion, audio=None, every: int = 2, size=SMALL_SIZE, camera: Camera | None = None,
                   backend: str = "auto", labels=None):
    """A notebook animation: a looping GIF (``IPython.display.Image``) or, with ``audio``,
    an HTML5 ``<video>`` with sound (base64 MP4). Same input, same bytes (for nbval).
    A list of clips plays side by side, with ``labels``."""
    from IPython.display import HTML, Image

    with tempfile.TemporaryDirectory(prefix="m3g_anim_") as tmp:
        path = Path(tmp) / ("clip.mp4" if audio is not None else "clip.gif")
        save_animation(motion, path, audio=audio, size=size, every=every, camera=camera, backend=backend,
                       labels=labels)
        data = path.read_bytes()
    if audio is None:
        return Image(data=data, format="gif")
    b64 = base64.b64encode(data).decode("ascii")
    w, h = _check_size(size)
    w *= len(motion) if isinstance(motion, (list, tuple)) else 1
    return HTML(f'<video width="{w}" height="{h}" controls loop>'
                f'<source src="data:video/mp4;base64,{b64}" type="video/mp4"></video>')
