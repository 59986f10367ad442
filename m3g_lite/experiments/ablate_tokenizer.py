"""Comparing tokenizers on any BEAT2-layout folder: the paper's Tables 2 and 4 in miniature.

The verb ``ablate-tokenizer`` (and notebooks 03-04) use this module: every variant of
:data:`m3g_lite.stage1.VARIANTS` (training and loading live there, and are imported from there) at
several seeds, scored by JRMSE per part (:mod:`m3g_lite.metrics`) over all held-out
frames, summarised as mean ± std with Welch's test against the MGVQ-VAE.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from ..fileio import append_jsonl, read_jsonl
from ..metrics import TABLE_PARTS, jrmse, mean_angle_deg
from ..seedstats import seed_summary
from ..motion import Motion
from ..stage1 import TOKENIZER_STEPS, VARIANTS, tokenizer_data, train_tokenizers
from ..part_tokenizers import PART_NAMES, PartTokenizers
from ..train import TrainConfig

__all__ = ["evaluate_tokenizers", "run", "summarize", "format_summary"]


def evaluate_tokenizers(tok: PartTokenizers, motions: list[Motion]) -> dict[str, dict[str, float]]:
    """{part: {"jrmse": ..., "angle_deg": ...}} over all frames of ``motions`` (frame-weighted means)."""
    out: dict[str, dict[str, list]] = {}
    for m in motions:
        rec = tok.reconstruct(m)
        w = len(m)
        for p in tok.parts:
            d = out.setdefault(p, {"jrmse": [], "angle_deg": [], "w": []})
            d["jrmse"].append(jrmse(m, rec, p))
            d["angle_deg"].append(mean_angle_deg(m, rec, p))
            d["w"].append(w)
        if "lower" in tok.parts:  # the translation rides with the lower body (m3g_lite's choice)
            d = out.setdefault("global", {"jrmse": [], "angle_deg": [], "w": []})
            d["jrmse"].append(jrmse(m, rec, "global"))
            d["angle_deg"].append(float("nan"))
            d["w"].append(w)
    return {p: {k: float(np.average(v, weights=d["w"])) for k, v in d.items() if k != "w"} for p, d in out.items()}


def series_health(tok: PartTokenizers, motions: list[Motion]) -> dict[str, dict[str, list[float]]]:
    """{part: {"perplexity": [...], "usage": [...]}} per token series, over the tokens of ``motions``."""
    from ..granularity import series_usage

    out = {}
    for p in tok.parts:
        stats = series_usage(tok, motions, p)
        K = tok[p].config.codebook_size
        out[p] = {"perplexity": [round(s.perplexity, 3) for s in stats],
                  "usage": [round(s.distinct / K, 4) for s in stats]}
    return out


def run(root, parts=PART_NAMES, granularities=(4,), variants=VARIANTS,
        steps: int = TOKENIZER_STEPS, seeds: int = 3, batch_size: int = 32, threads: int = 1,
        log=print, results: str | Path | None = None, save_dir: str | Path | None = None) -> dict:
    """Train and evaluate every (variant, G, seed); one row per part. The JSON the verb prints.

    ``vqvae`` is single-granular, so it runs once per seed whatever ``granularities`` says.
    Runs go seed by seed (all variants of seed 0 first), so a sweep stopped early is still
    balanced; at a given seed every variant sees the same batches in the same order (the data
    order is a function of the seed alone, m3g_lite.train.epoch_batches) and starts from the same
    torch seed. ``results``: a JSON-lines file that every finished run appends its rows to; runs
    already in it (same variant, G, seed, steps, parts) are skipped, so a sweep can be stopped and
    resumed. ``save_dir``: keep each run's tokenizers as ``<variant>_G<g>_seed<s>.pt`` there.
    """
    torch.set_num_threads(threads)
    data = tokenizer_data(root)
    path = Path(results) if results is not None else None
    rows = [r for r in read_jsonl(path) if r.get("steps") == steps and r.get("batch_size", batch_size) == batch_size
            ] if path is not None else []
    done = {(r["variant"], r["granularities"], r["seed"]) for r in rows if r["part"] in parts}
    runs = [(v, g, seed) for seed in range(seeds) for v in variants
            for g in ((1,) if v == "vqvae" else tuple(granularities))]
    for variant, g, seed in runs:
        if (variant, g, seed) in done:
            continue
        t0 = time.perf_counter()
        cfg = TrainConfig(steps=steps, batch_size=batch_size, seed=seed, threads=threads, log_every=max(steps // 10, 1))
        ck = None if save_dir is None else Path(save_dir) / f"{variant}_G{g}_seed{seed}.pt"
        # joint: the sweep's rows (results/tokenizer_sweep_*.jsonl) were all trained so; one rule per table
        tok, res = train_tokenizers(data, variant, g, parts, cfg, checkpoint=ck, progress=False, joint=True)
        scores = evaluate_tokenizers(tok, data.eval_motions)
        health = series_health(tok, data.eval_motions)
        secs = time.perf_counter() - t0
        new = []
        for p, s in scores.items():
            new.append({"variant": variant, "granularities": g, "part": p, "seed": seed,
                        "jrmse": s["jrmse"], "angle_deg": s["angle_deg"], "steps": steps, "batch_size": batch_size,
                        "final_loss": float(res.history[-1]["loss"]) if res.history else None,
                        # per token series (1, 2, 4, ... frames), on the held-out clips' tokens
                        "perplexity": health.get(p, {}).get("perplexity"), "usage": health.get(p, {}).get("usage"),
                        "seconds": round(secs, 1)})
        rows += new
        if path is not None:
            append_jsonl(path, new)  # appended whole: a kill loses at most this run
        log(f"{variant:11s} G={g} seed={seed}: " + ", ".join(f"{p} {s['jrmse']:.4g}" for p, s in scores.items())
            + f"  ({secs:.0f} s)")
    rows = [r for r in rows if r["part"] in (*parts, "global") and r["variant"] in variants and r["seed"] < seeds]
    from ..floors import floor_table

    columns = (*parts, "global") if "lower" in parts else tuple(parts)
    return {"data": str(root), "held_out": data.how, "steps": steps, "seeds": seeds, "batch_size": batch_size,
            "threads": threads, "results": rows, "floors": floor_table(data, parts=columns)}


def summarize(results: list[dict], reference=("mgvqvae", 4)) -> list[dict]:
    """Mean ± std over seeds per (variant, G, part), with Welch's t-test and Hedges' g against ``reference``.

    ``g_vs_reference`` > 0: this row's error is larger than the reference's, in pooled stds.
    """
    groups: dict[tuple, list[float]] = {}
    for r in results:
        groups.setdefault((r["variant"], r["granularities"], r["part"]), []).append(r["jrmse"])
    out = []
    for (v, g, p), xs in groups.items():
        ref = groups.get((*reference, p)) if (v, g) != tuple(reference) else None
        s = seed_summary(xs, ref)
        out.append({"variant": v, "granularities": g, "part": p, "n": s.n, "mean": s.mean, "std": s.std,
                    "p_vs_reference": s.p, "g_vs_reference": s.g})
    return out


def format_summary(summary: list[dict], floors: dict | None = None) -> str:
    """Rows = variant (and G), columns = parts, cells = mean ± std in the paper's table scaling.

    ``floors`` ({floor name: {part: JRMSE}}, :func:`m3g_lite.floors.floor_table`) adds the floor rows
    under the variants and a "floor check" row that flags each column whose best variant is not
    clearly below the best floor (such a column cannot rank the variants on this data).
    """
    from ..metrics import PAPER_SCALE

    parts = [p for p in TABLE_PARTS if any(s["part"] == p for s in summary)]
    keys = sorted({(s["variant"], s["granularities"]) for s in summary}, key=lambda k: (VARIANTS.index(k[0]) if k[0] in VARIANTS else 9, k[1]))
    cell = {(s["variant"], s["granularities"], s["part"]): s for s in summary}
    head = f"{'variant':18s}" + "".join(f"{p + f' x1e{int(np.log10(PAPER_SCALE[p]))}':>22s}" for p in parts)
    lines = [head, "-" * len(head)]
    for v, g in keys:
        row = f"{v + f' G={g}':18s}"
        for p in parts:
            s = cell.get((v, g, p))
            if s is None:
                row += f"{'-':>22s}"
                continue
            txt = f"{s['mean'] / PAPER_SCALE[p]:.3f} ± {s['std'] / PAPER_SCALE[p]:.3f}"
            txt += "*" if s["p_vs_reference"] is not None and s["p_vs_reference"] < 0.05 else " "
            row += f"{txt:>22s}"
        lines.append(row)
    if floors:
        from ..floors import best_model_scores, flag_columns, format_floor_rows

        lines.append("-" * len(head))
        lines += format_floor_rows(floors, parts, flags=flag_columns(best_model_scores(summary), floors)).splitlines()
    lines.append("(mean ± std over seeds of JRMSE, see m3g_lite.metrics; * = differs from the reference row, "
                 "Welch's t-test p < 0.05" + ("; floors: m3g_lite.floors, (copied) = the floor copies that part, "
                                              "(oracle) = the floor has seen the clip)" if floors else ")"))
    return "\n".join(lines)
