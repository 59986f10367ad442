"""A recording (+ its words) as the predictor's per-frame inputs: the first line of the paper's Figure 1.

::

    wav --librosa--> onset, amplitude (T, 2) (+ 3 band energies)   m3g_lite.audio.frame_features
    transcript --TextGrid or pocketsphinx--> word per frame (T,)   m3g_lite.text / m3g_lite.align

Transcript modes (``SpeechInputs.mode``): "textgrid" (word timings given),
"aligned transcript" (a plain string, aligned offline by pocketsphinx), or
"audio only" (no words, or alignment failed: the "w/o text" input, words all
silence, said in ``notes``). :mod:`m3g_lite.generate` and :mod:`m3g_lite.stream` read them.

Shapes: T frames, N samples.
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import NamedTuple

import numpy as np
import threadpoolctl

from .errors import DataError
from .motion import FPS

__all__ = ["SpeechInputs", "speech_inputs", "silence_note", "SILENCE_RMS"]

SILENCE_RMS = 1e-4  # peak frame amplitude below this: the file is silent


class SpeechInputs(NamedTuple):
    audio: np.ndarray            # (T, 5) onset strength, amplitude, 3 band energies per frame (audio.frame_features)
    words: np.ndarray            # (T,) int64 vocabulary indices (all 0 in audio-only mode)
    intervals: list              # [(start_s, end_s, word)] used ([] in audio-only mode)
    mode: str                    # "textgrid" | "aligned transcript" | "audio only"
    notes: list[str]             # what happened, for the user (alignment failure, silence, ...)
    samples: np.ndarray          # (N,) float32 16 kHz
    source: Path | None


def silence_note(samples: np.ndarray, feats: np.ndarray | None = None) -> list[str]:
    """The note a silent recording (16 kHz samples) gets: its loudest frame below SILENCE_RMS; 0 or 1 notes.
    ``feats``: the recording's frame features where they are already computed (else computed here)."""
    if feats is None:
        from .audio import SAMPLE_RATE, frame_features

        with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
            feats = frame_features(samples, sr=SAMPLE_RATE)  # (T, 2)
    return ["the audio is silent: the speaker will stand nearly still"] if float(feats[:, 1].max()) < SILENCE_RMS else []


@functools.cache
def _shipped_vocab():
    from .text import WordVectors

    return WordVectors.load()  # read once per process (7 ms, 2 % of generating a minute)


def speech_inputs(wav, transcript: str | None = None, textgrid=None, vocab=None, min_frames: int = 8) -> SpeechInputs:
    """Features of a speech file (any rate: resampled to 16 kHz) and its words, per motion frame."""
    from .audio import frame_features, load_audio
    from .textgrid import check_duration, read_textgrid, word_tier
    from .text import word_indices_per_frame

    vocab = vocab or _shipped_vocab()
    path = Path(wav) if isinstance(wav, (str, Path)) else None
    if path is not None and not path.is_file():
        raise DataError(path, "file", "a speech recording (.wav, .flac, ...)", "no such file")
    samples, sr = load_audio(wav) if path is not None else load_audio(*wav)
    # One BLAS thread for the features (their mel filterbank is a matrix product): OpenBLAS's worker threads
    # keep spinning after a call and then compete with torch's for the two cores (measured when the features
    # still came from librosa: generation 0.35 s -> 0.26 s for 60 s).
    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        feats = frame_features(samples, sr=sr, bands=True)  # (T, 5): every predictor reads what it needs
    T = len(feats)
    if T < min_frames:
        raise DataError(path, "duration", f"at least {min_frames} motion frames ({min_frames / FPS:.2f} s) of audio, "
                        "the largest token granularity", f"{len(samples) / sr:.3f} s ({T} frames)")
    notes = silence_note(samples, feats)
    intervals, mode = [], "audio only"
    if textgrid is not None:
        tiers = read_textgrid(textgrid)
        check_duration(tiers, len(samples) / sr, textgrid)
        intervals, mode = word_tier(tiers, textgrid), "textgrid"
    elif transcript is not None and transcript.strip():
        from .align import align_transcript

        al = align_transcript(samples, transcript, sr)
        if al.ok:
            intervals, mode = al.intervals, "aligned transcript"
            notes.append(f"transcript aligned by pocketsphinx ({len(intervals)} words, "
                         f"{al.agreement:.0%} heard by free recognition)")
        else:
            notes.append(f"alignment failed: {al.reason}; generating from audio only")
    else:
        notes.append("no transcript: generating from audio only (the 'w/o text' input)")
    words = word_indices_per_frame(intervals, T, vocab) if intervals else np.zeros(T, np.int64)
    return SpeechInputs(feats, words, list(intervals), mode, notes, samples, path)
