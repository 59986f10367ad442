"""``bench generate`` and ``bench busy``: what a student waits for when generating, idle and on a busy machine.

``generate``: end-to-end generation with the shipped M3G checkpoint, wav -> npz (audio features,
predictor, decoding and writing included), for 60 s of corpus speech and for 10 minutes, at 1 thread
as the verb (and 60 s at 2 threads, for the ratio); the first call is timed separately. Each run is a
fresh process so its peak memory is its own. Target: at least 300x faster than real time for 60 s (the
reference implementation, EMAGE, does about 24x on a GPU: Liu et al., CVPR 2024), 10 minutes within
600 MB. Also the command line from the shell (:func:`cold_cli`: a fresh ``python -m m3g_lite generate``
for 60 s of speech against a bare ``import torch``; target 1.5 s), and the predictor's training step per
component (``m3g_lite.stage2.step_profile``).

``busy``: the same generation (60 s of speech) on a machine that is busy with other work, 0, 1 or 2
processes each holding a core, at 1 and 2 torch threads, with OpenMP's idle threads spinning (torch's
default) or sleeping (m3g_lite's default, set in ``m3g_lite._env``). Target: with one core taken,
``generate``'s default (1 thread, sleeping) at most 1.3x its time on the idle machine; the second thread's
cost or gain on the same machine (2 threads over 1) is printed next to it.
"""
from __future__ import annotations

import json
import statistics
import sys
import time

import torch

from .common import CHECKPOINT, DATA_SAMPLES, HOG, speech_wav

__all__ = ["generate_worker", "cold_cli", "bench_generate", "bench_busy"]


def generate_worker(seconds: float, repeats: int, threads: int, flops: bool = False) -> dict:
    """One length of ``bench generate``, meant for a fresh process (:func:`bench_generate` starts one per run).

    ``flops``: also count the floating-point operations of one generation (``FlopCounterMode``; convolutions
    and matrix products, which are nearly all of them) and the rate the predictor and decoders ran at: how
    far a speed target is from what these kernels can do on the machine."""
    import resource
    import tempfile
    from pathlib import Path

    from ..generate import generate_file, generate_motion
    from ..inputs import speech_inputs
    from ..stage2 import m3g_from_checkpoint

    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        wav, out = Path(tmp) / "speech.wav", Path(tmp) / "out.npz"
        speech_wav(seconds, wav)
        t0 = time.perf_counter()
        model = m3g_from_checkpoint(CHECKPOINT)
        load_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        gen, _ = generate_file(wav, out, model=model)
        first = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # one call, as the command makes it
        times, model_s = [], []
        for _ in range(repeats):
            del gen  # not two results alive at once
            t0 = time.perf_counter()
            gen, _ = generate_file(wav, out, model=model)
            times.append(time.perf_counter() - t0)
            model_s.append(gen.seconds)
        stages: dict[str, list[float]] = {"features": [], "windows": [], "decode": [], "write": []}
        for _ in range(repeats):  # generate_file's three steps, each timed (the same calls)
            t0 = time.perf_counter()
            inputs = speech_inputs(wav, min_frames=2 ** (model.config.predictor.granularities - 1))
            t1 = time.perf_counter()
            g = generate_motion(model, inputs.audio, inputs.words)
            t2 = time.perf_counter()
            g.motion.save(out, compressed=False)
            stages["features"].append(t1 - t0)
            stages["windows"].append(g.stages["windows"])
            stages["decode"].append(g.stages["decode"])
            stages["write"].append(time.perf_counter() - t2)
        counted = {}
        if flops:
            from torch.utils.flop_counter import FlopCounterMode

            with FlopCounterMode(display=False) as fc:
                generate_motion(model, inputs.audio, inputs.words)
            gflop = fc.get_total_flops() / 1e9
            counted = {"model_gflop": round(gflop, 3),
                       "model_gflop_per_s": round(gflop / statistics.median(model_s), 1)}
    best = statistics.median(times)
    return {"speech_s": seconds, "wall_s": round(best, 3), "realtime_factor": round(seconds / best, 1),
            "predictor_and_decoder_s": round(statistics.median(model_s), 3), "first_call_s": round(first, 2),
            "load_checkpoint_s": round(load_s, 2), "windows": gen.windows, "peak_rss_mb": round(peak, 1),
            **{f"stage_{k}_s": round(statistics.median(v), 4) for k, v in stages.items()}, **counted}


def cold_cli(seconds: float = 60.0, repeats: int = 3) -> dict:
    """The command a student types, timed from the shell: ``python -m m3g_lite generate`` on ``seconds`` of
    speech in a fresh process each time (median of ``repeats``, after one untimed run that fills the OS's
    file cache), against a bare ``python -c "import torch"``. That floor also pays for Python's cycle collector
    walking torch's objects at exit, which the command skips (``m3g_lite/__main__.py``: about 0.5 s here), so
    the command's cost over torch's own import is a little more than the difference."""
    import subprocess
    import tempfile
    from pathlib import Path

    def wall(cmd: list[str]) -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        return time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        wav, out = Path(tmp) / "speech.wav", Path(tmp) / "out.npz"
        speech_wav(seconds, wav)
        cli = [sys.executable, "-m", "m3g_lite", "generate", str(wav), "-o", str(out)]
        wall(cli)
        cold = statistics.median(wall(cli) for _ in range(repeats))
        floor = statistics.median(wall([sys.executable, "-c", "import torch"]) for _ in range(repeats))
    return {"cold_cli_s": round(cold, 2), "torch_import_s": round(floor, 2),
            "cold_cli_over_torch_import": round(cold / floor, 2)}


def bench_generate(threads: int = 1, seconds: float = 60.0, long_seconds: float = 600.0) -> dict:
    """wav -> npz speed and memory for ``seconds`` and ``long_seconds`` of speech at ``threads`` (the
    ``generate`` verb's default, 1), the same ``seconds`` at 2 threads for comparison, and the predictor's
    training step per component (batch 32 x 64 frames, at 2 threads as the training verbs)."""
    import subprocess

    figures = {}
    other = 2 if threads == 1 else 1
    for length, repeats, n, prefix in ((seconds, 5, threads, ""), (long_seconds, 2, threads, "long_"),
                                       (seconds, 3, other, f"threads{other}_")):
        code = (f"import json; from m3g_lite.bench import generate_worker; "
                f"print(json.dumps(generate_worker({length}, {repeats}, {n}, flops={not prefix})))")
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if run.returncode:
            raise RuntimeError(f"bench generate ({length} s, {n} threads) failed:\n{run.stderr[-2000:]}")
        got = json.loads(run.stdout.strip().splitlines()[-1])
        if prefix.startswith("threads"):  # the comparison: its speed only
            got = {k: got[k] for k in ("wall_s", "realtime_factor")}
        figures.update({prefix + k: v for k, v in got.items()})
    figures[f"threads{other}_over_threads{threads}"] = round(figures[f"threads{other}_wall_s"] / figures["wall_s"], 2)
    # memory against length, both measured above: what 10 minutes add over 1, per extra minute
    figures["long_peak_over_peak"] = round(figures["long_peak_rss_mb"] / figures["peak_rss_mb"], 2)
    figures["peak_mb_per_extra_minute"] = round((figures["long_peak_rss_mb"] - figures["peak_rss_mb"])
                                                / ((long_seconds - seconds) / 60), 1)
    figures.update(cold_cli(seconds))
    from ..stage2 import predictor_data, step_profile, m3g_from_checkpoint
    from ..train import collate

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        model = m3g_from_checkpoint(CHECKPOINT)
        data = predictor_data(DATA_SAMPLES)
        batch = collate([data.train[i] for i in range(32)])
        figures.update({f"train_step_ms.{k}": v for k, v in step_profile(model, batch).items()})
    finally:
        torch.set_num_threads(before)
    figures["threads"] = threads
    return figures


def bench_busy(seconds: float = 60.0, repeats: int = 3, loads=(0, 1, 2)) -> dict:
    """Generation on a machine busy with other work, as a student's laptop is: for 0, 1 and 2 busy
    processes (each one thread of matrix products, :data:`HOG`), the wall time of ``generate`` at 1 and 2 torch
    threads, with OpenMP's waiting threads spinning (torch's default, "ACTIVE") or sleeping ("PASSIVE",
    m3g_lite's, :mod:`m3g_lite._env`). Ratios are to the same setting on the idle machine (load 0)."""
    import os
    import subprocess

    figures: dict = {"speech_s": seconds, "cpus": os.cpu_count()}
    for load in loads:
        hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(load)]
        try:
            for policy in ("ACTIVE", "PASSIVE"):
                for threads in (1, 2):
                    code = (f"from m3g_lite.bench import generate_worker; "  # a fresh process: the policy is
                            f"print(generate_worker({seconds}, {repeats}, {threads})['wall_s'])")  # read at torch's load
                    env = {**os.environ, "OMP_WAIT_POLICY": policy}
                    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
                    if run.returncode:
                        raise RuntimeError(f"bench busy ({policy}, {threads} threads, load {load}) failed:\n"
                                           f"{run.stderr[-2000:]}")
                    figures[f"load{load}.{policy.lower()}.threads{threads}_s"] = round(
                        float(run.stdout.strip().splitlines()[-1]), 3)
        finally:
            for h in hogs:
                h.kill()
                h.wait()
    for load in loads[1:]:
        for key in [k for k in figures if k.startswith(f"load{load}.")]:
            idle = figures[key.replace(f"load{load}.", f"load{loads[0]}.")]
            figures[key.replace("_s", "_over_idle")] = round(figures[key] / idle, 2)
    for load in loads:  # the default's 2 threads against 1 thread, on the same (busy) machine
        for policy in ("active", "passive"):
            figures[f"load{load}.{policy}.threads2_over_threads1"] = round(
                figures[f"load{load}.{policy}.threads2_s"] / figures[f"load{load}.{policy}.threads1_s"], 2)
    return figures
