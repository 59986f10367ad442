"""Benchmarks behind ``python -m m3g_lite bench NAME [--json]``, one module per kind.

Each benchmark is a function returning a flat dict of figures, registered in
:data:`BENCHES`; later parts of the course add their own. Timings are medians
of several repeats after warm-up, at the thread count of the verb they time (2 for
training, 1 for generation), and every benchmark that makes a claim compares
against a baseline measured in the same run (so a slower or busier machine
changes both numbers, not the ratio).

- :mod:`.kernels`: ``quantizer`` (the nearest-code search of Eq. 4 against a matrix product) and
  ``tokenizer`` (a training step of the MGVQ-VAE against the VQ-VAE's, per FLOP);
- :mod:`.generation`: ``generate`` (speech to npz: speed, memory, the command from the shell) and
  ``busy`` (the same with other processes holding cores);
- :mod:`.streaming`: ``stream`` (latency and compute per chunk of :mod:`m3g_lite.stream`);
- :mod:`.common`: the timer, the corpus speech and the process that holds a core.
"""
from __future__ import annotations

import sys
from typing import Callable

from ..fileio import strict_json
from .common import CHECKPOINT, DATA_SAMPLES, timeit_ms
from .generation import bench_busy, bench_generate, cold_cli, generate_worker
from .kernels import TOKENIZER_PARTS, bench_quantizer, bench_tokenizer, format_tokenizer_table
from .streaming import bench_stream

__all__ = ["BENCHES", "HEADLINES", "TABLES", "TOKENIZER_PARTS", "CHECKPOINT", "DATA_SAMPLES", "format_summary",
           "bench_quantizer", "bench_tokenizer", "bench_generate", "generate_worker", "cold_cli", "bench_busy",
           "bench_stream", "format_figures", "format_tokenizer_table", "main_bench", "timeit_ms"]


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
            print(strict_json({"bench": name, "figures": results[name]}), flush=True)  # no NaN: JSON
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
