"""Frames to files: a looping GIF, or an H.264 MP4 with the speech as AAC; written atomically.

:mod:`m3g_lite.render` and :mod:`m3g_lite.slides` draw the frames, this module encodes them. Both files
are byte-for-byte repeatable on one machine (one encoder thread, bit-exact flags): nbval compares the
embedded animations of the notebooks.

Shapes: N frames, H x W pixels.
"""
from __future__ import annotations

import tempfile
import wave
from pathlib import Path

import numpy as np

from .fileio import atomic_path
from .viz import _load_audio_any

__all__ = ["gif_delays_ms", "encode_gif", "encode_mp4", "write_animation"]


def gif_delays_ms(n: int, fps: float) -> list[int]:
    """Per-frame delays in whole centiseconds (GIF's unit) whose running sum tracks n / fps.

    33.3 ms frames cannot be stored exactly: a constant 30 ms plays 11 % fast, so
    the delays alternate (e.g. 60/70/70 ms at 15 fps) and the clip keeps its length.
    """
    ends = np.round(np.arange(1, n + 1) * 100.0 / fps).astype(int)  # centiseconds
    cs = np.diff(np.concatenate([[0], ends]))
    return [int(max(2, c)) * 10 for c in cs]  # browsers slow delays under 20 ms down to 100 ms


def encode_gif(frames: np.ndarray, path: Path, fps: float) -> None:
    """Looping GIF, one palette for the whole clip (no dithering: flat colours compress well)."""
    from PIL import Image

    # Palette from a montage of up to 8 frames spread over the clip, so all frames share it.
    pick = frames[np.linspace(0, len(frames) - 1, min(8, len(frames))).astype(int)]
    montage = Image.fromarray(np.concatenate(list(pick), axis=0))
    palette = montage.quantize(colors=64, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=gif_delays_ms(len(frames), fps), optimize=False, disposal=1)


def _write_wav(samples: np.ndarray, sr: int, path: Path) -> None:
    """The MP4's audio track as 16-bit PCM, truncated toward zero. Not :func:`m3g_lite.audio.write_wav`
    (libsndfile rounds): the embedded videos nbval compares byte for byte were made with this one."""
    pcm = (np.clip(samples, -1, 1) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sr)
        w.writeframes(pcm.tobytes())


def encode_mp4(frames: np.ndarray, path: Path, fps: float, audio=None) -> None:
    """H.264 yuv420p (plays everywhere), optional AAC audio cut to the video's length.

    One encoder thread and bit-exact flags: the same frames give the same bytes
    on the same machine (nbval compares embedded videos byte for byte).
    """
    import imageio_ffmpeg

    n, h, w, _ = frames.shape
    with tempfile.TemporaryDirectory(prefix="m3g_mp4_") as tmp:
        audio_path, params = None, []
        if audio is not None:
            samples, sr = _load_audio_any(audio)
            keep = int(round(n / fps * sr))  # trim (or pad with silence) to exactly the video's duration
            samples = np.pad(samples[:keep], (0, max(0, keep - len(samples))))
            audio_path = str(Path(tmp) / "audio.wav")
            _write_wav(samples, sr, Path(audio_path))
            params += ["-c:a", "aac", "-b:a", "64k"]  # no -shortest: it can drop the last video frame
        params += ["-threads", "1", "-preset", "medium", "-crf", "23", "-movflags", "+faststart",
                   "-fflags", "+bitexact", "-flags:v", "+bitexact", "-flags:a", "+bitexact", "-map_metadata", "-1"]
        writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                             quality=None, macro_block_size=16, ffmpeg_log_level="error",
                                             output_params=params, audio_path=audio_path)
        writer.send(None)  # start ffmpeg
        try:
            for f in frames:
                writer.send(np.ascontiguousarray(f))
        finally:
            writer.close()


def write_animation(frames, out: Path, fps: float, audio=None) -> Path:
    """Frames (N, H, W, 3) to ``out`` (.gif, or .mp4 with ``audio``), atomically: a failure keeps the old file."""
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".gif":
            encode_gif(frames, tmp, fps)
        else:
            encode_mp4(frames, tmp, fps, audio)
    return out
