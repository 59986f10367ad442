"""Micro-benchmarks behind ``python -m m3g_lite bench NAME [--json]``.

Each benchmark is a function returning a flat dict of figures, registered in
:data:`BENCHES`; later parts of the course add their own. Timings are medians
of several repeats after warm-up, at the thread count of the verb they time (2 for
training, 1 for generation), and every benchmark that makes a claim compares
against a baseline measured in the same run (so a slower or busier machine
changes both numbers, not the ratio).

``quantizer``: nearest-code search of Eq. 4 (M3G paper) for 1e5 vectors of
width 128 against 512 codes, against the bare matrix product of the same
shapes (``z @ C.T``). The search is that product plus ``||c||^2`` and an argmin,
so its cost should stay within about twice the product's (target ratio <= 2).

``tokenizer``: training throughput (frames per second per optimizer step) of
the VQ-VAE baseline and the MGVQ-VAE with G = 4, all four body parts, side by
side, and where a step goes: FLOPs of forward + backward (``FlopCounterMode``)
and milliseconds per component (encoders, quantizer, decoders, loss terms,
backward, optimizer). The MGVQ-VAE runs G encoders and G decoders, so it must
cost more; the claim is that it costs no more *per FLOP*: (time ratio) / (FLOP
ratio), MGVQ over VQ, target <= 1.2.

``generate``: end-to-end generation with the shipped M3G checkpoint, wav ->
npz (audio features, predictor, decoding and writing included), for 60 s of
corpus speech and for 10 minutes, at 1 thread as the verb (and 60 s at 2 threads, for the
ratio); the first call is timed separately. Each run is a fresh process so its peak memory is its own. Target: at least 300x
faster than real time for 60 s (the reference implementation, EMAGE, does about
24x on a GPU: Liu et al., CVPR 2024), 10 minutes within 600 MB. Also the command
line from the shell (:func:`cold_cli`: a fresh ``python -m m3g_lite generate`` for
60 s of speech against a bare ``import torch``; target 1.5 s), and the predictor's
training step per component (``m3g_lite.stage2.step_profile``).

``stream``: streaming generation (:mod:`m3g_lite.stream`) of 60 s of speech in 100 ms chunks: the
algorithmic latency (target <= 0.5 s), the compute per chunk (target p95 <= 50 ms), at 1 and 2 threads, idle
and with one core taken.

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
from typing import Callable

import torch

from ._env import PACKAGE_DIR

DATA_SAMPLES = PACKAGE_DIR.parent / "data_samples"                     # the course checkout's corpus
CHECKPOINT = PACKAGE_DIR.parent / "checkpoints" / "predictor_m3g.pt"   # the shipped M3G model

__all__ = ["BENCHES", "HEADLINES", "TABLES", "TOKENIZER_PARTS", "format_summary", "bench_quantizer", "bench_tokenizer",
           "bench_generate", "generate_worker", "bench_busy", "bench_stream", "format_figures", "format_tokenizer_table",
           "main_bench", "timeit_ms"]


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


# Components of one tokenizer training step, in the order they run (bench_tokenizer's table).
TOKENIZER_PARTS = ("encoders", "quantizer", "decoders", "loss_geodesic", "loss_l1", "forward_other", "backward",
                   "optimizer")


def _tokenizer_step_flops(model, x: dict) -> dict[str, float]:
    """FLOPs of one training step's forward + backward (``FlopCounterMode``), total and per component.

    ``forward`` / ``backward`` / ``total``: one counted ``model.loss(x).total.backward()`` (Adam's
    elementwise update counts 0 FLOPs). FlopCounterMode's own per-module table is exact for forward
    ops but not for backward ones: a module whose input needs no gradient (every encoder: it reads
    the data) never sees its backward end, so every later backward FLOP is booked to it too. So
    each component is counted on its own instead: the encoder, quantizer and decoder calls of the
    step are recorded (forward pre-hooks) and replayed under FlopCounterMode, forward then
    ``backward(inputs=...)`` w.r.t. its parameters and the inputs that needed a gradient in the
    step (the same backward ops; the gradients are dropped afterwards; ``autograd.grad`` would do,
    but FlopCounterMode's module tracker refuses it). The replay runs in eval mode, which here only
    keeps the quantizer's codebook tricks (no counted FLOPs) from running twice. Keys
    ``{component}.forward`` / ``.backward`` for encoders, quantizer, decoders and ``loss_and_other``
    (the step minus those three: loss terms and glue).
    """
    import warnings

    from torch.utils.flop_counter import FlopCounterMode

    groups = {"encoders": [], "quantizer": [], "decoders": []}  # component -> modules
    for tok in model.tokenizers.values():
        groups["encoders"] += list(tok.encoders)
        groups["quantizer"].append(tok.quantizer)
        groups["decoders"] += list(tok.decoders)
    calls: list[tuple[str, torch.nn.Module, tuple]] = []
    handles = [m.register_forward_pre_hook(lambda m, args, name=name: calls.append((name, m, args)))
               for name, mods in groups.items() for m in mods]
    counter = FlopCounterMode(display=False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unfitted statistics: irrelevant for counting
            with counter:
                loss = model.loss(x).total
                fwd = counter.get_total_flops()
                loss.backward()
    finally:
        for h in handles:
            h.remove()
    model.zero_grad(set_to_none=True)
    total = counter.get_total_flops()
    flops = {"total": float(total), "forward": float(fwd), "backward": float(total - fwd)}
    flops.update({f"{k}.{d}": 0.0 for k in groups for d in ("forward", "backward")})
    was = model.training
    model.eval()
    try:
        for name, mod, args in calls:
            args = [a.detach().requires_grad_(a.requires_grad) if torch.is_tensor(a) else a for a in args]
            c = FlopCounterMode(display=False)
            with c:
                out = mod(*args)
                f = c.get_total_flops()
                outs = [o for o in (out if isinstance(out, tuple) else (out,)) if torch.is_tensor(o) and o.requires_grad]
                wrt = [a for a in args if torch.is_tensor(a) and a.requires_grad]
                wrt += [q for q in mod.parameters() if q.requires_grad]
                torch.autograd.backward(outs, [torch.ones_like(o) for o in outs], inputs=wrt)
            flops[f"{name}.forward"] += f
            flops[f"{name}.backward"] += c.get_total_flops() - f
    finally:
        model.train(was)
        model.zero_grad(set_to_none=True)  # what the replays accumulated
    for d in ("forward", "backward"):
        flops[f"loss_and_other.{d}"] = flops[d] - sum(flops[f"{k}.{d}"] for k in groups)
    return flops


def _tokenizer_step_profile(runs, x: dict, repeats: int) -> list[dict[str, float]]:
    """Milliseconds per component of one training step of each ``(model, optimizer)`` in ``runs``
    (median over ``repeats`` steps after one warm-up; the models take turns within each repeat, as
    in :func:`timeit_ms`, so a burst of load hits them alike).

    Method: wall clock (``perf_counter``) at the boundaries of the real step, no profiler. The
    forward pieces are timed by forward pre/post hooks on every part's encoders, quantizer and
    decoders, and by timing wrappers put in place of ``m3g_lite.tokenizer``'s ``geodesic_loss``,
    ``_l1`` and ``F.l1_loss`` (the path term) for the duration; ``forward_other`` is the rest of
    the forward (feature slicing and normalisation, padding, cat/split, the sum of Eq. 5,
    bincounts). ``backward`` and ``optimizer`` (``step`` + ``zero_grad``) are timed around their
    calls. Why not ``torch.profiler`` with ``record_function`` regions: it adds some microseconds
    to every op, and these convs are small (tens to hundreds of microseconds), so its overhead
    would inflate the components made of many small ops (the MGVQ's coarse levels) more than the
    others, which is the comparison this bench makes. The hooks cost one ``perf_counter`` call per
    module call (about 40 a step). CPU ops are synchronous, so wall time is the op's time.
    """
    import types
    import warnings

    from . import tokenizer as tk
    from .runtime import time_modules

    toks = [tok for model, _ in runs for tok in model.tokenizers.values()]  # one model runs at a time
    spent, remove_hooks = time_modules({"encoders": [e for t in toks for e in t.encoders],
                                        "quantizer": [t.quantizer for t in toks],
                                        "decoders": [d for t in toks for d in t.decoders]})

    def timed(fn, name):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t0
        return wrapper

    originals = (tk.geodesic_loss, tk._l1, tk.F)
    f_proxy = types.SimpleNamespace(**{k: getattr(tk.F, k) for k in dir(tk.F) if not k.startswith("__")})
    f_proxy.l1_loss = timed(tk.F.l1_loss, "loss_l1")  # only the tokenizer module sees the wrapper
    tk.geodesic_loss, tk._l1, tk.F = timed(tk.geodesic_loss, "loss_geodesic"), timed(tk._l1, "loss_l1"), f_proxy
    rows: list[list[dict]] = [[] for _ in runs]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unfitted statistics: irrelevant for timing
            for r in range(repeats + 1):  # the first is a warm-up
                for (model, opt), kept in zip(runs, rows):
                    spent.clear()
                    t0 = time.perf_counter()
                    loss = model.loss(x).total
                    t1 = time.perf_counter()
                    loss.backward()
                    t2 = time.perf_counter()
                    opt.step()
                    opt.zero_grad()
                    t3 = time.perf_counter()
                    row = {k: spent[k] for k in TOKENIZER_PARTS[:5]}
                    row.update(forward_other=(t1 - t0) - sum(row.values()), backward=t2 - t1, optimizer=t3 - t2,
                               step_total=t3 - t0)
                    if r:
                        kept.append(row)
    finally:
        remove_hooks()
        tk.geodesic_loss, tk._l1, tk.F = originals
    return [{k: statistics.median(row[k] for row in kept) * 1e3 for k in kept[0]} for kept in rows]


def bench_tokenizer(batch: int = 32, frames: int = 64, repeats: int = 5, threads: int = 2, seed: int = 0) -> dict:
    """Training throughput of the VQ-VAE baseline and the MGVQ-VAE (G = 4), all four parts, and where it goes.

    One optimizer step (forward, Eq. 7 loss, backward, Adam) on a batch of
    ``batch`` windows of ``frames`` frames; figures are frames per second of
    training (batch x frames / step time), the two models measured in one run.

    Cost model: FLOPs of one step's forward + backward (``FlopCounterMode``; Adam's
    elementwise updates count 0), their ratio MGVQ / VQ, and ``time_over_flop_ratio``
    = (time ratio) / (FLOP ratio): above 1 the multi-granular model spends more time
    per FLOP than the baseline (target <= 1.2). ``{model}`` below is ``vqvae`` or
    ``mgvqvae``: per component (:data:`TOKENIZER_PARTS`) ``{model}_ms.{part}``
    (:func:`_tokenizer_step_profile`, from separate, hooked steps: ``{model}_ms.step_total``
    is their total), and ``{model}_gflop.{part}.forward`` / ``.backward`` for encoders,
    quantizer, decoders and loss_and_other (:func:`_tokenizer_step_flops`).
    """
    import warnings

    from .tokenizer import PartTokenizers, part_config, vqvae_part_config

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        torch.manual_seed(seed)
        x = {"features": torch.randn(batch, frames, 437)}  # (B, T, 437); speed does not depend on values
        steps, models = [], []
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
            models.append((model, opt))
        (vq_ms, mg_ms) = timeit_ms(steps[0][0], steps[1][0], repeats=repeats, warmup=2)
        # After the warm-up: the first step's k-means codebook init is not part of a steady step.
        flops = [_tokenizer_step_flops(m, x) for m, _ in models]
        profiles = _tokenizer_step_profile(models, x, repeats)
    finally:
        torch.set_num_threads(before)
    n = batch * frames
    time_ratio, flop_ratio = mg_ms / vq_ms, flops[1]["total"] / flops[0]["total"]
    figures = {"vqvae_step_ms": round(vq_ms, 1), "mgvqvae_step_ms": round(mg_ms, 1),
               "vqvae_frames_per_s": round(n / vq_ms * 1e3), "mgvqvae_frames_per_s": round(n / mg_ms * 1e3),
               "mgvqvae_over_vqvae_time": round(time_ratio, 2), "vqvae_params": steps[0][1],
               "mgvqvae_params": steps[1][1], "batch": batch, "frames": frames, "threads": threads,
               "vqvae_flops": int(flops[0]["total"]), "mgvqvae_flops": int(flops[1]["total"]),
               "vqvae_gflop": round(flops[0]["total"] / 1e9, 3), "mgvqvae_gflop": round(flops[1]["total"] / 1e9, 3),
               "mgvqvae_over_vqvae_flops": round(flop_ratio, 3),
               "time_over_flop_ratio": round(time_ratio / flop_ratio, 3),
               "vqvae_gflop_per_s": round(flops[0]["total"] / vq_ms / 1e6, 2),
               "mgvqvae_gflop_per_s": round(flops[1]["total"] / mg_ms / 1e6, 2)}
    for label, prof, fl in zip(("vqvae", "mgvqvae"), profiles, flops):
        figures.update({f"{label}_ms.{k}": round(v, 2) for k, v in prof.items()})
        figures.update({f"{label}_gflop.{k}": round(v / 1e9, 4) for k, v in fl.items() if k != "total"})
    return figures


def format_tokenizer_table(figures: dict) -> str:
    """The per-component table of ``bench tokenizer``: milliseconds (forward pieces, backward, optimizer)
    and GFLOPs of each model side by side, the ``backward`` FLOPs split by component below it."""
    def cell(v, fmt):
        return "" if v is None else format(v, fmt)

    def ratio(a, b):
        return f"{b / a:.2f}" if a and b is not None else ""

    flop_key = {"encoders": "encoders.forward", "quantizer": "quantizer.forward", "decoders": "decoders.forward",
                "forward_other": "loss_and_other.forward", "backward": "backward"}
    rows = [("component", "vq ms", "mgvq ms", "ratio", "vq GFLOP", "mgvq GFLOP", "ratio")]
    for k in TOKENIZER_PARTS + ("step_total",):
        a, b = figures.get(f"vqvae_ms.{k}"), figures.get(f"mgvqvae_ms.{k}")
        fk = flop_key.get(k)
        if k == "step_total":
            fa, fb = figures.get("vqvae_gflop"), figures.get("mgvqvae_gflop")
        elif fk is not None:
            fa, fb = figures.get(f"vqvae_gflop.{fk}"), figures.get(f"mgvqvae_gflop.{fk}")
        else:
            fa = fb = None
        rows.append((k, cell(a, ".2f"), cell(b, ".2f"), ratio(a, b), cell(fa, ".3f"), cell(fb, ".3f"),
                     ratio(fa, fb)))
        if k == "backward":  # its FLOPs by component (the time is not split)
            for c in ("encoders", "quantizer", "decoders", "loss_and_other"):
                fa, fb = figures.get(f"vqvae_gflop.{c}.backward"), figures.get(f"mgvqvae_gflop.{c}.backward")
                rows.append((f"  {c}", "", "", "", cell(fa, ".3f"), cell(fb, ".3f"), ratio(fa, fb)))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  " + "  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    lines.insert(1, "  " + "  ".join("-" * x for x in w))
    lines.append(f"  time ratio {figures.get('mgvqvae_over_vqvae_time')} / FLOP ratio "
                 f"{figures.get('mgvqvae_over_vqvae_flops')} = {figures.get('time_over_flop_ratio')} (target <= 1.2)")
    return "\n".join(lines)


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

    from .generate import generate_motion, speech_inputs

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
    best = statistics.median(times)
    return {"speech_s": seconds, "wall_s": round(best, 3), "realtime_factor": round(seconds / best, 1),
            "predictor_and_decoder_s": round(statistics.median(model_s), 3), "first_call_s": round(first, 2),
            "load_checkpoint_s": round(load_s, 2), "windows": gen.windows, "peak_rss_mb": round(peak, 1),
            **{f"stage_{k}_s": round(statistics.median(v), 4) for k, v in stages.items()}}


def cold_cli(seconds: float = 60.0, repeats: int = 3) -> dict:
    """The command a student types, timed from the shell: ``python -m m3g_lite generate`` on ``seconds`` of
    speech in a fresh process each time (median of ``repeats``, after one untimed run that fills the OS's
    file cache), against the floor no fresh process can beat here: ``python -c "import torch"``."""
    import subprocess
    import tempfile
    from pathlib import Path

    def wall(cmd: list[str]) -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        return time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        wav, out = Path(tmp) / "speech.wav", Path(tmp) / "out.npz"
        _speech_wav(seconds, wav)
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
                f"print(json.dumps(generate_worker({length}, {repeats}, {n})))")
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
    from .stage2 import predictor_data, step_profile, m3g_from_checkpoint
    from .train import collate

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


def _stream_figures(model, samples, seconds: float, threads: int, chunk_s: float) -> dict:
    """One stream of ``samples`` at ``threads``: compute per chunk and per step, speed against real time."""
    import numpy as np

    from .stream import stream_motion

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
    taken by another process (:data:`_HOG`). Figures: the algorithmic latency (stated, and measured per
    frame with the chunks' own wait), the compute per chunk (median, p95, max; target p95 <= 50 ms for
    100 ms chunks) and per step, and the stream's speed against real time and against offline generation
    of the same speech in the same run (a stream runs one window per 8 frames, offline batches them)."""
    import subprocess
    import tempfile
    from pathlib import Path

    from .audio import load_audio
    from .stage2 import m3g_from_checkpoint
    from .stream import stream_motion

    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "speech.wav"
        _speech_wav(seconds, wav)
        samples = load_audio(wav).samples
    model = m3g_from_checkpoint(CHECKPOINT)
    _, run = stream_motion(model, samples[:16000 * 10], chunk_s=chunk_s)
    figures: dict = {"speech_s": seconds, "chunk_s": chunk_s, "lookahead_frames": run.config.lookahead,
                     "latency_s": round(run.latency_s, 3),
                     "measured_latency_s": round(float(run.measured_latency_s()[16:].max()), 3)}
    for load in (0, 1):
        hogs = [subprocess.Popen([sys.executable, "-c", _HOG]) for _ in range(load)]
        try:
            for threads in (1, 2):
                figures.update({f"load{load}.threads{threads}.{k}": v
                                for k, v in _stream_figures(model, samples, seconds, threads, chunk_s).items()})
        finally:
            for h in hogs:
                h.kill()
                h.wait()
    from .generate import generate_motion, speech_inputs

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


# A process holding one core the way another job does: one thread of matrix products. (Real jobs can be
# harsher: with this project's two 1-thread training runs on the 2 cores, 18 s of speech took 25 s at 2
# spinning threads; two of these hogs cost about 4.6x.)
_HOG = "import torch; torch.set_num_threads(1); a = torch.randn(256, 256)\nwhile True: a @ a"


def bench_busy(seconds: float = 60.0, repeats: int = 3, loads=(0, 1, 2)) -> dict:
    """Generation on a machine busy with other work, as a student's laptop is: for 0, 1 and 2 busy
    processes (each one thread of matrix products, :data:`_HOG`), the wall time of ``generate`` at 1 and 2 torch
    threads, with OpenMP's waiting threads spinning (torch's default, "ACTIVE") or sleeping ("PASSIVE",
    m3g_lite's, :mod:`m3g_lite._env`). Ratios are to the same setting on the idle machine (load 0)."""
    import os
    import subprocess

    figures: dict = {"speech_s": seconds, "cpus": os.cpu_count()}
    for load in loads:
        hogs = [subprocess.Popen([sys.executable, "-c", _HOG]) for _ in range(load)]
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


# name -> function returning a flat dict of figures; other modules add theirs here.
BENCHES: dict[str, Callable[[], dict]] = {"quantizer": bench_quantizer, "tokenizer": bench_tokenizer,
                                          "generate": bench_generate, "busy": bench_busy, "stream": bench_stream}


def format_figures(name: str, figures: dict) -> str:
    """A two-column text table of one benchmark's figures, then its own table where it has one
    (:data:`TABLES`)."""
    width = max(len(k) for k in figures)
    lines = [f"bench {name}"] + [f"  {k:<{width}}  {v}" for k, v in figures.items()]
    if name in TABLES:
        lines += ["", TABLES[name](figures)]
    return "\n".join(lines)


# name -> function rendering a benchmark's figures as an extra table (printed by format_figures)
TABLES: dict[str, Callable[[dict], str]] = {"tokenizer": format_tokenizer_table}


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


# the figure each benchmark is judged by, and its target (set by the project; see the module docstring)
HEADLINES = {"quantizer": ("search_over_matmul", "<= 2"), "tokenizer": ("time_over_flop_ratio", "<= 1.2"),
             "generate": ("realtime_factor", ">= 300"),
             "stream": ("chunk_ms_p95", "<= 50 (latency_s <= 0.5)"),
             # one of two cores taken: generate's default (1 thread, sleeping) at most 1.3x its time on the idle machine
             "busy": ("load1.passive.threads1_over_idle", "<= 1.3")}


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
