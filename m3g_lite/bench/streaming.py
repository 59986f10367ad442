"""``bench stream``: streaming generation (:mod:`m3g_lite.stream`) of 60 s of speech in 100 ms chunks.

Figures: the algorithmic latency (target <= 0.5 s), the compute per chunk (target p95 <= 50 ms), at 1 and
2 threads, idle and with one core taken, and the stream's speed against offline generation of the same
speech in the same run.
"""
from __future__ import annotations

import sys
import time

import torch

from .common import CHECKPOINT, HOG, speech_wav

__all__ = ["bench_stream"]


def _stream_figures(model, samples, seconds: float, threads: int, chunk_s: float) -> dict:
    """One stream of ``samples`` at ``threads``: compute per chunk and per step, speed against real time."""
    import numpy as np

    from ..stream import stream_motion

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        stream_motion(model, samples[:16000 * 3], chunk_s=chunk_s)  # warm-up
        t0 = time.perf_counter()
        _, st = stream_motion(model, samples, chunk_s=chunk_s)
        wall = time.perf_counter() - t0
    finally:
        torch.set_num_threads(before)
    ms = np.asarray(st.compute_ms)
    return {"chunk_ms_median": round(float(np.median(ms)), 2), "chunk_ms_p95": round(float(np.percentile(ms, 95)), 2),
            "chunk_ms_max": round(float(ms.max()), 2), "step_ms_median": round(float(np.median(st.steps_ms)), 2),
            "realtime_factor": round(seconds / wall, 1)}


def bench_stream(seconds: float = 60.0, chunk_s: float = 0.1) -> dict:
    """``generate --stream`` without the command: ``seconds`` of corpus speech pushed ``chunk_s`` at a time
    (:func:`m3g_lite.stream.stream_motion`), at 1 and 2 torch threads, on the idle machine and with one core
    taken by another process (:data:`HOG`). Figures: the algorithmic latency (stated, and measured per
    frame with the chunks' own wait), the compute per chunk (median, p95, max; target p95 <= 50 ms for
    100 ms chunks) and per step, and the stream's speed against real time and against offline generation
    of the same speech in the same run (a stream runs one window per 8 frames, offline batches them)."""
    import subprocess
    import tempfile
    from pathlib import Path

    from ..audio import load_audio
    from ..stage2 import m3g_from_checkpoint
    from ..stream import stream_motion

    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "speech.wav"
        speech_wav(seconds, wav)
        samples = load_audio(wav).samples
    model = m3g_from_checkpoint(CHECKPOINT)
    _, run = stream_motion(model, samples[:16000 * 10], chunk_s=chunk_s)
    figures: dict = {"speech_s": seconds, "chunk_s": chunk_s, "lookahead_frames": run.config.lookahead,
                     "latency_s": round(run.latency_s, 3),
                     "measured_latency_s": round(float(run.measured_latency_s()[16:].max()), 3)}
    for load in (0, 1):
        hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(load)]
        try:
            for threads in (1, 2):
                figures.update({f"load{load}.threads{threads}.{k}": v
                                for k, v in _stream_figures(model, samples, seconds, threads, chunk_s).items()})
        finally:
            for h in hogs:
                h.kill()
                h.wait()
    from ..generate import generate_motion
    from ..inputs import speech_inputs

    before = torch.get_num_threads()
    torch.set_num_threads(1)  # offline generation of the same speech at its default 1 thread, from audio alone
    try:
        inputs = speech_inputs((samples, 16000))
        generate_motion(model, inputs.audio, None)  # warm-up
        t0 = time.perf_counter()
        generate_motion(model, inputs.audio, None)
        figures["offline_realtime_factor"] = round(seconds / (time.perf_counter() - t0), 1)
    finally:
        torch.set_num_threads(before)
    figures["stream_over_offline_speed"] = round(figures["load0.threads1.realtime_factor"]
                                                 / figures["offline_realtime_factor"], 3)
    figures["chunk_ms_p95"] = figures["load0.threads1.chunk_ms_p95"]  # the default: 1 thread (generate --stream)
    figures["busy_over_idle_p95"] = round(figures["load1.threads1.chunk_ms_p95"] / figures["chunk_ms_p95"], 2)
    figures["threads2_over_threads1_p95"] = round(figures["load0.threads2.chunk_ms_p95"] / figures["chunk_ms_p95"], 2)
    return figures
