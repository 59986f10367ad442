"""``bench quantizer`` and ``bench tokenizer``: the two kernels the course teaches, each against its baseline.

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
"""
from __future__ import annotations

import statistics
import time

import torch

from .common import timeit_ms

__all__ = ["TOKENIZER_PARTS", "bench_quantizer", "bench_tokenizer", "format_tokenizer_table"]


def bench_quantizer(n: int = 100_000, K: int = 512, D: int = 128, repeats: int = 7, threads: int = 2,
                    seed: int = 0) -> dict:
    """Time ``VectorQuantizer.nearest`` for n vectors (n, D) vs ``z @ C.T`` with C (K, D)."""
    from ..quantize import QuantizerConfig, VectorQuantizer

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

    from .. import tokenizer as tk
    from ..runtime import time_modules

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

    from ..part_tokenizers import PartTokenizers, part_config, vqvae_part_config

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
