"""Renders for a slide: the skeleton fills the frame, and the panels' labels read from the back row.

The course's notebook renders keep a wide margin (:class:`m3g_lite.render.Camera`'s default stands
4.8 m away so that any raised hand stays in frame), which leaves the body about two thirds of the
frame's height and a lot of floor: fine in a notebook, small on a projector. Here the camera is fitted
to the clips actually shown:

* :func:`fit_camera`: the distance at which the clips' whole vertical extent over every frame (floor
  to the highest joint, head ball included) fills ``fill`` of the frame height, or their horizontal
  extent fills ``fill`` of its width, whichever is tighter; aimed at the middle of that extent. One
  camera for every panel, so the panels compare at the same scale.
* :func:`slide_frames` / :func:`save_slide`: panels side by side (ground truth | reconstruction |
  generated ...), each labelled in a bold font in a white band above the panels (about 40 px at
  720 p: the body never hides behind a label), over the checkerboard floor, lit by VTK's default lights (no shadows, so nothing dark
  falls across the floor or the other arm on a washed-out projector).
* :func:`save_slide_animation`: the same as a GIF or MP4 (render's encoders: exact GIF frame timing,
  H.264 with the audio muxed in).

Shapes: T frames, N rendered frames, H x W pixels, J = 55 joints, K panels.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .fileio import atomic_path
from .render import Camera, _check_size, _floor_height, check_extent, render_side_by_side
from .viz import HEAD_RADIUS

__all__ = ["SLIDE_SIZE", "FILL", "fit_camera", "slide_frames", "save_slide", "save_slide_animation"]

SLIDE_SIZE = (1280, 720)  # (width, height) of the whole slide image: 16:9, multiples of 16
FILL = 0.85               # share of the frame height (or width) the clips' extent takes
_MARGIN_M = 0.03          # metres added above the head ball and at the sides (joint spheres, tubes)


def _panel_size(size, k: int) -> tuple[int, int]:
    """Each of ``k`` panels' (width, height) in a slide of ``size``: widths rounded down to a multiple of 16."""
    w, h = _check_size(size)
    pw = (w // k) // 16 * 16
    if pw == 0:
        raise ValueError(f"a slide {w} pixels wide has no room for {k} panels")
    return pw, h


def fit_camera(motions, size=SLIDE_SIZE, fill: float = FILL, elevation: float = 5.0, azimuth: float = 0.0,
               fov: float = 30.0) -> Camera:
    """A :class:`Camera` for panels of ``size`` (width, height) at which every clip of ``motions`` fills
    ``fill`` of the frame: its distance from the vertical and horizontal extents of all their frames."""
    if not 0 < fill <= 1:
        raise ValueError(f"fill must be in (0, 1], got {fill}")
    motions = list(motions) if isinstance(motions, (list, tuple)) else [motions]
    w, h = _check_size(size)
    joints = [m.joints() for m in motions]  # each (T, J, 3)
    if any(len(j) == 0 for j in joints):
        raise ValueError("fit_camera: every clip needs at least one frame")
    for m, j in zip(motions, joints):  # a body 300 m above its floor would be a dot in a blank slide
        check_extent(j, getattr(m, "source", None))
    floor = min(_floor_height(j) for j in joints)
    top = max(float(j[:, :, 1].max()) for j in joints) + HEAD_RADIUS + _MARGIN_M
    travels = any(np.ptp(j[:, 0, [0, 2]], axis=0).max() > 1.0 for j in joints)  # render's "auto" rule
    # Horizontal half-extent about the look-at point: the pelvis when the camera follows, else the path's middle.
    half_x = 0.0
    for j in joints:
        centre = j[:, :1, 0] if travels else (j[:, 0, 0].min() + j[:, 0, 0].max()) / 2
        half_x = max(half_x, float(np.abs(j[:, :, 0] - centre).max()) + _MARGIN_M)
    tan_v = np.tan(np.radians(fov) / 2)
    tan_h = tan_v * w / h
    height = top - floor
    distance = max(height / (2 * fill * tan_v), half_x / (fill * tan_h))
    return Camera(distance=float(distance), elevation=elevation, azimuth=azimuth, fov=fov,
                  target_height=float(height / 2), follow=travels)


def _band(size, labels) -> int:
    """Height (pixels, a multiple of 16) of the white band above the panels that holds the labels (0 without)."""
    return 16 * max(1, round(size[1] / 11 / 16)) if labels else 0


def _labelled(frames: np.ndarray, labels, panel_w: int, band: int) -> np.ndarray:
    """(N, H, K w, 3) -> (N, band + H, K w, 3): a white band on top with each panel's label centred in it."""
    from PIL import Image, ImageDraw

    from .render import _label_font

    top = Image.new("RGB", (frames.shape[2], band), (255, 255, 255))
    draw = ImageDraw.Draw(top)
    font = _label_font(int(band * 0.62))
    for k, text in enumerate(labels):
        draw.text((k * panel_w + panel_w / 2, band / 2), str(text), fill=(25, 25, 25), font=font, anchor="mm")
    top = np.broadcast_to(np.asarray(top), (len(frames), band, frames.shape[2], 3))
    return np.concatenate([top, frames], axis=1)


def slide_frames(motions, labels=None, size=SLIDE_SIZE, every: int = 1, camera: Camera | None = None,
                 fill: float = FILL, backend: str = "auto") -> np.ndarray:
    """(N, H, K w, 3) uint8: the clips side by side under a band with their ``labels`` (the body never
    hides behind a label), ``K w`` <= the slide's width, one fitted camera for every panel."""
    motions = list(motions) if isinstance(motions, (list, tuple)) else [motions]
    if labels is not None and len(labels) != len(motions):
        raise ValueError(f"{len(labels)} labels for {len(motions)} clips")
    band = _band(size, labels)
    pw, h = _panel_size(size, len(motions))
    panel = (pw, h - band)
    cam = camera or fit_camera(motions, panel, fill)
    frames = render_side_by_side(motions, None, size=panel, every=every, camera=cam, backend=backend)
    return _labelled(frames, labels, pw, band) if labels else frames


def save_slide(motions, out_path, labels=None, frame: int = 0, size=SLIDE_SIZE, fill: float = FILL,
               backend: str = "auto") -> Path:
    """One frame of the clips side by side as a PNG (written atomically), camera fitted to the whole clips."""
    from PIL import Image

    out = Path(out_path)
    if out.suffix.lower() != ".png":
        raise ValueError(f"{out}: a slide still is written as .png, got {out.suffix or 'no extension'!r}")
    motions = list(motions) if isinstance(motions, (list, tuple)) else [motions]
    n = min(len(m) for m in motions)
    if not 0 <= frame < n:
        raise ValueError(f"frame {frame} outside the clips' {n} frames")
    pw, h = _panel_size(size, len(motions))
    cam = fit_camera(motions, (pw, h - _band(size, labels)), fill)  # fitted to the whole clips, not one frame
    image = slide_frames([m.slice(frame, frame + 1) for m in motions], labels, size, camera=cam, backend=backend)[0]
    with atomic_path(out) as tmp:
        Image.fromarray(image).save(tmp, format="PNG", optimize=True)
    return out


def save_slide_animation(motions, out_path, labels=None, audio=None, size=SLIDE_SIZE, every: int = 1,
                         fill: float = FILL, backend: str = "auto") -> Path:
    """The clips side by side as a looping GIF or an MP4 (with ``audio``: a path or (samples, sr)), under
    their labels, camera fitted; written atomically (:func:`m3g_lite.render.save_animation`'s encoders)."""
    from .video import write_animation

    out = Path(out_path)
    ext = out.suffix.lower()
    if ext not in (".gif", ".mp4"):
        raise ValueError(f"{out}: a slide animation is .gif or .mp4, got {out.suffix or 'no extension'!r}")
    motions = list(motions) if isinstance(motions, (list, tuple)) else [motions]
    frames = slide_frames(motions, labels, size, every=every, fill=fill, backend=backend)
    return write_animation(frames, out, float(motions[0].fps / every), audio)
