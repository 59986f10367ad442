"""A frame scrubber for notebooks: play or drag through a clip, pose and audio in sync.

Frames are rendered once up front (:func:`m3g_lite.render.render_frames`, VTK or
the matplotlib fallback) and shown as PNGs in an ``ipywidgets.Image``; the
waveform (or, without audio, the motion speed) is drawn once too, and the
time cursor is painted onto a copy of that picture, so moving the slider costs
a PNG encode, not a re-render. Works headless (the widgets construct and
update without a browser), but widget output is not text: mark scrubber cells
``# NBVAL_IGNORE_OUTPUT`` for nbval.

Shapes: T frames, N rendered frames, H x W pixels.
"""
from __future__ import annotations

import io
import wave

import numpy as np

from .render import SMALL_SIZE, render_frames
from .skeleton import PARTS
from .viz import AUDIO_COLOR, PART_COLORS, _envelope, _load_audio_any, joint_speed

__all__ = ["FrameScrubber", "scrubber"]

CURSOR_RGB = (213, 94, 0)  # vermillion, like the onset markers of viz


def _png(img: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", compress_level=1)  # fast; these never go to disk
    return buf.getvalue()


def _wav_bytes(samples: np.ndarray, sr: int) -> bytes:
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sr)
        w.writeframes((np.clip(samples, -1, 1) * 32767).astype("<i2").tobytes())
    return buf.getvalue()


class FrameScrubber:
    """Play button + slider over a clip's frames, a 3D pose view and a timeline with a cursor.

    Attributes a notebook (or test) can use: ``play``, ``slider`` (frame index),
    ``image`` (the pose), ``timeline`` (waveform or speed, with the cursor),
    ``audio`` (an ``ipywidgets.Audio`` player or None), ``widget`` (the whole box).
    ``every`` renders every n-th frame only (the slider steps by it).
    """

    def __init__(self, motion, audio=None, size=SMALL_SIZE, every: int = 1, backend: str = "auto"):
        import ipywidgets as W

        self.motion, self.every = motion, int(every)
        self.fps = motion.fps
        self.frames = render_frames(motion, size=size, every=self.every, backend=backend)  # (N, H, W, 3)
        self._png_cache: dict[int, bytes] = {}
        samples = sr = None
        if audio is not None:
            samples, sr = _load_audio_any(audio)
        self._timeline_img, self._x_of_time = self._draw_timeline(samples, sr, width=size[0] * 2, height=size[1])

        last = (len(self.frames) - 1) * self.every
        self.play = W.Play(value=0, min=0, max=last, step=self.every, interval=int(round(1000 * self.every / self.fps)),
                           description="play")
        self.slider = W.IntSlider(value=0, min=0, max=last, step=self.every, description="frame",
                                  continuous_update=True, layout=W.Layout(width="60%"))
        W.jslink((self.play, "value"), (self.slider, "value"))
        self.label = W.Label()
        self.image = W.Image(format="png", width=size[0], height=size[1])
        self.timeline = W.Image(format="png", width=size[0] * 2, height=size[1])
        self.audio = W.Audio(value=_wav_bytes(samples, sr), format="wav", autoplay=False, loop=False) \
            if samples is not None else None
        self.slider.observe(self._on_change, names="value")
        rows = [W.HBox([self.play, self.slider, self.label]), W.HBox([self.image, self.timeline])]
        if self.audio is not None:
            rows.append(self.audio)
        self.widget = W.VBox(rows)
        self.show(0)

    # ---------------------------------------------------------------- drawing
    def _draw_timeline(self, samples, sr, width: int, height: int):
        """Render the waveform (or speed) once; returns (RGB array, time -> pixel column)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 80
        fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        duration = self.motion.duration
        if samples is not None:
            t, lo, hi = _envelope(samples, sr)
            ax.fill_between(t, lo, hi, color=AUDIO_COLOR, lw=0.5)
            ax.set_ylabel("amplitude")
            ax.set_title("Audio")
            duration = max(duration, len(samples) / sr)
        else:
            speed = joint_speed(self.motion.joints(), self.fps)[:, list(PARTS["upper"])].mean(1)
            ax.plot(np.arange(len(speed)) / self.fps, speed, color=PART_COLORS["upper"], lw=1.5)
            ax.set_ylabel("speed (m/s)")
            ax.set_title("Upper-body speed")
        ax.set_xlim(0, max(duration, 1 / self.fps))
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        y0, y1 = fig.bbox.height - ax.bbox.y1, fig.bbox.height - ax.bbox.y0  # axes rows, top-down pixels
        self._rows = (int(np.ceil(y0)), int(np.floor(y1)))
        to_px = ax.transData
        return img, lambda t: float(to_px.transform((t, 0))[0])

    def _timeline_at(self, t: float) -> np.ndarray:
        img = self._timeline_img.copy()
        x = int(round(self._x_of_time(t)))
        r0, r1 = self._rows
        x0, x1 = max(0, x - 1), min(img.shape[1], x + 1)
        img[r0:r1, x0:x1] = CURSOR_RGB
        return img

    def show(self, frame: int) -> None:
        """Display ``frame`` (a motion frame index; rounded down to a rendered one)."""
        n = min(max(int(frame), 0) // self.every, len(self.frames) - 1)
        if n not in self._png_cache:
            self._png_cache[n] = _png(self.frames[n])
        self.image.value = self._png_cache[n]
        t = n * self.every / self.fps
        self.timeline.value = _png(self._timeline_at(t))
        self.label.value = f"t = {t:5.2f} s"
        self.current = n * self.every

    def _on_change(self, change) -> None:
        self.show(change["new"])

    # ------------------------------------------------------- notebook display
    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)


def scrubber(motion, audio=None, size=SMALL_SIZE, every: int = 1, backend: str = "auto") -> FrameScrubber:
    """Build a :class:`FrameScrubber` (display it as a cell's last expression)."""
    return FrameScrubber(motion, audio=audio, size=size, every=every, backend=backend)
