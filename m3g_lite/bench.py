"""Micro-benchmarks behind ``python -m m3g_lite bench NAME [--json]``.

Each benchmark is a function returning a flat dict of figures, registered in
:data:`BENCHES`; later parts of the course add their own. Timings are medians
of several repeats after warm-up, at the course's 2 torch threads, and every
benchmark that makes a claim compares against a baseline measured in the same
run (so a slower or busier machine changes both numbers, not the ratio).

``quantizer``: nearest-code search of Eq. 4 (M3G paper) for 1e5 vectors of
width 128 against 512 codes, against the bare matrix product of the same
shapes (``z @ C.T``). The search is that product plus ``||c||^2`` and an argmin,
so its cost should stay within about twice the product's (target ratio <= 2).

``tokenizer``: training throughput (frames per second per optimizer step) of
the VQ-VAE baseline and the MGVQ-VAE with G = 4, all four body parts, side by side.

``generate``: end-to-end generation with the shipped M3G checkpoint, wav ->
npz (audio features, predictor, decoding and writing included), for 60 s of
corpus speech and for 10 minutes; the first call (librosa's numba JIT) is timed
separately. Each length runs in a fresh process so its peak memory is its own.
Target: at least 200x faster than real time for 60 s (the reference
implementation, EMAGE, does about 24x on a GPU: FACTS.md section 8). Also the
predictor's training step per component (``m3g_lite.stage2.step_profile``).
"""
from __future__ import annotations

import json
import statistics
import sys
import time
from typing import Callable

import torch

from ._env import PACKAGE_DIR

DATA_SAMPLES = PACKAGE_DIR.parent / "data_samples"                     # the course checkout's corpus
CHECKPOINT = PACKAGE_DIR.parent / "checkpoints" / "predictor_m3g.pt"   # the shipped M3G model

__all__ = ["BENCHES", "HEADLINES", "format_summary", "bench_quantizer", "bench_tokenizer", "bench_generate", "generate_worker", "format_figures", "main_bench", "timeit_ms"]


def timeit_ms(*fns: Callable[[], object], repeats: int = 7, warmup: int = 2) -> list[float]:
    """Median wall time of each ``fn()`` in milliseconds, after ``warmup`` untimed calls
    (first calls pay for allocation and lazy initialisation). The functions are
    timed in turn within each repeat, so a burst of load on a shared machine hits
    all of them alike."""
    for _ in range(warmup):
        for fn in fns:
            fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [statistics.median(ts) * 1e3 for ts in times]


def bench_quantizer(n: int = 100_000, K: int = 512, D: int = 128, repeats: int = 7, threads: int = 2,
                    seed: int = 0) -> dict:
    """Time ``VectorQuantizer.nearest`` for n vectors (n, D) vs ``z @ C.T`` with C (K, D)."""
    from .quantize import QuantizerConfig, VectorQuantizer

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        g = torch.Generator().manual_seed(seed)
        z = torch.randn(n, D, generator=g)                        # (N, D)
        vq = VectorQuantizer(QuantizerConfig(codebook_size=K, dim=D)).eval()
        with torch.no_grad():
            vq.codebook.copy_(torch.randn(K, D, generator=g))     # (K, D), spread like the data
            C = vq.codebook.detach()
            s, m = timeit_ms(lambda: vq.nearest(z), lambda: z @ C.T, repeats=repeats)
    finally:
        torch.set_num_threads(before)
    return {"search_ms": round(s, 2), "matmul_ms": round(m, 2), "search_over_matmul": round(s / m, 3),
            "n": n, "K": K, "D": D, "threads": threads}


def bench_tokenizer(batch: int = 32, frames: int = 64, repeats: int = 5, threads: int = 2, seed: int = 0) -> dict:
    """Training throughput of the VQ-VAE baseline and the MGVQ-VAE (G = 4), all four parts.

    One optimizer step (forward, Eq. 7 loss, backward, Adam) on a batch of
    ``batch`` windows of ``frames`` frames; figures are frames per second of
    training (batch x frames / step time), the two models measured in one run.
    """
    import warnings

    from .tokenizer import PartTokenizers, part_config, vqvae_part_config

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(seed)
        x = {"features": torch.randn(batch, frames, 437)}  # (B, T, 437); speed does not depend on values
        steps = []
        for make in (vqvae_part_config, part_config):
            model = PartTokenizers(make)
            opt = torch.optim.Adam(model.parameters(), 3e-4)

            def step(model=model, opt=opt):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # unfitted statistics: irrelevant for timing
                    loss = model.loss(x).total
                opt.zero_grad()
                loss.backward()
                opt.step()

            steps.append((step, sum(p.numel() for p in model.parameters())))
        (vq_ms, mg_ms) = timeit_ms(steps[0][0], steps[1][0], repeats=repeats, warmup=2)
    finally:
        torch.set_num_threads(before)
    n = batch * frames
    return {"vqvae_step_ms": round(vq_ms, 1), "mgvqvae_step_ms": round(mg_ms, 1),
            "vqvae_frames_per_s": round(n / vq_ms * 1e3), "mgvqvae_frames_per_s": round(n / mg_ms * 1e3),
            "mgvqvae_over_vqvae_time": round(mg_ms / vq_ms, 2), "vqvae_params": steps[0][1],
            "mgvqvae_params": steps[1][1], "batch": batch, "frames": frames, "threads": threads}


def _speech_wav(seconds: float, path) -> None:
    """``seconds`` of corpus speech (the held-out clips, repeated) written to ``path``."""
    import numpy as np

    from .audio import load_audio, write_wav
    from .data import Beat2Folder

    folder = Beat2Folder(DATA_SAMPLES)
    clips = [load_audio(folder.paths(i).wav).samples for i in folder.ids("test")]
    n = int(seconds * 16000)
    reps = -(-n // sum(len(c) for c in clips))
    write_wav(path, np.concatenate(clips * reps)[:n])


def generate_worker(seconds: float, repeats: int, threads: int) -> dict:
    """One length of ``bench generate``, meant for a fresh process (``python -m m3g_lite.bench``)."""
    import resource
    import tempfile
    from pathlib import Path

    from .generate import generate_file
    from .stage2 import m3g_from_checkpoint

    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        wav, out = Path(tmp) / "speech.wav", Path(tmp) / "out.npz"
        _speech_wav(seconds, wav)
        t0 = time.perf_counter()
        model = m3g_from_checkpoint(CHECKPOINT)
        load_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        gen, _ = generate_file(wav, out, model=model)
        first = time.perf_counter() - t0
        times, model_s = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            gen, _ = generate_file(wav, out, model=model)
            times.append(time.perf_counter() - t0)
            model_s.append(gen.seconds)
    best = statistics.median(times)
    return {"speech_s": seconds, "wall_s": round(best, 3), "realtime_factor": round(seconds / best, 1),
            "predictor_and_decoder_s": round(statistics.median(model_s), 3), "first_call_s": round(first, 2),
            "load_checkpoint_s": round(load_s, 2), "windows": gen.windows,
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def bench_generate(threads: int = 2, seconds: float = 60.0, long_seconds: float = 600.0) -> dict:
    """wav -> npz speed and memory for ``seconds`` and ``long_seconds`` of speech, and the
    predictor's training step per component (batch 32 x 64 frames)."""
    import subprocess

    figures = {}
    for length, repeats, prefix in ((seconds, 5, ""), (long_seconds, 2, "long_")):
        code = (f"import json; from m3g_lite.bench import generate_worker; "
                f"print(json.dumps(generate_worker({length}, {repeats}, {threads})))")
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if run.returncode:
            raise RuntimeError(f"bench generate ({length} s) failed:\n{run.stderr[-2000:]}")
        figures.update({prefix + k: v for k, v in json.loads(run.stdout.strip().splitlines()[-1]).items()})
    from .stage2 import predictor_data, step_profile, m3g_from_checkpoint
    from .train import collate

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        model = m3g_from_checkpoint(CHECKPOINT)
        data = predictor_data(DATA_SAMPLES)
        batch = collate([data.train[i] for i in range(32)])
        figures.update({f"train_step_ms.{k}": v for k, v in step_profile(model, batch).items()})
    finally:
        torch.set_num_threads(before)
    figures["threads"] = threads
    return figures


# name -> function returning a flat dict of figures; other modules add theirs here.
BENCHES: dict[str, Callable[[], dict]] = {"quantizer": bench_quantizer, "tokenizer": bench_tokenizer,
                                          "generate": bench_generate}


def format_figures(name: str, figures: dict) -> str:
    """A two-column text table of one benchmark's figures."""
    width = max(len(k) for k in figures)
    lines = [f"bench {name}"] + [f"  {k:<{width}}  {v}" for k, v in figures.items()]
    return "\n".join(lines)


def main_bench(names: list[str] | str, as_json: bool = False) -> int:
    """Run the named benchmarks (none: all). One name prints its table; several print one summary
    table (headline figure and target of each, then all figures); ``as_json`` prints one JSON
    object per benchmark, one per line. Returns an exit code (2 for an unknown name)."""
    names = [names] if isinstance(names, str) else list(names)
    names = names or sorted(BENCHES)  # no name: every benchmark
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        print(f"error: unknown bench {', '.join(unknown)}; known: {', '.join(sorted(BENCHES))}",
              file=sys.stderr)
        return 2
    results = {}
    for name in names:
        results[name] = BENCHES[name]()
        if as_json:
            print(json.dumps({"bench": name, "figures": results[name]}), flush=True)
        elif len(names) == 1:
            print(format_figures(name, results[name]))
    if not as_json and len(names) > 1:
        print(format_summary(results))
    return 0


# the figure each benchmark is judged by, and its target (FACTS.md section 8 and the issues)
HEADLINES = {"quantizer": ("search_over_matmul", "<= 2"), "tokenizer": ("mgvqvae_frames_per_s", "printed"),
             "generate": ("realtime_factor", ">= 200")}


def format_summary(results: dict[str, dict]) -> str:
    """One table for several benchmarks: the headline figure and target of each, then every figure."""
    rows = [("bench", "figure", "value", "target")]
    for name, figs in results.items():
        head, target = HEADLINES.get(name, (None, ""))
        if head in figs:
            rows.append((name, head, str(figs[head]), target))
        rows += [(name, k, str(v), "") for k, v in figs.items() if k != head]
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def add_cli(sub) -> None:
    """Register the ``bench`` verb on the CLI's subparsers (for m3g_lite.cli, should it want it)."""
    p = sub.add_parser("bench", help="time a piece of the library against a baseline",
                       description="Micro-benchmarks: " + ", ".join(sorted(BENCHES)) + ".")
    p.add_argument("names", nargs="*", metavar="NAME", help=f"any of: {', '.join(sorted(BENCHES))} (default: all)")
    p.add_argument("--json", action="store_true", help="print one JSON object per benchmark")
    p.set_defaults(func=lambda args: main_bench(args.names, args.json))
