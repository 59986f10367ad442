"""What each granularity carries, printed: the tables of :mod:`m3g_lite.granularity`'s four measurements,
and the notebook's one call (:func:`carry_table`) that runs all four on a folder's held-out clips.

Every table is deterministic text (no timings), so a notebook's stored output is compared by nbval.
Ratios print as ``x1.23``; a level with no frames as ``-``.

Shapes: B windows, L window frames, G granularities.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch

from .granularity import (COLUMNS, CumulativeReport, FreezeReport, SeriesStats, _annotations_of, _check_parts,
                          _motions, cumulative_decoding, freeze_effect, part_input_dependence, series_usage)
from .metrics import JRMSE_UNITS, PAPER_SCALE, format_jrmse
from .motion import Motion
from .part_tokenizers import PartTokenizers
from .tokenizer import token_size

__all__ = ["CarryTable", "carry_table", "format_input_dependence", "format_series_usage", "format_freeze_effect",
           "format_cumulative", "format_carry_table"]


# ---- the printed tables ---------------------------------------------------------------------------------

def _x(r: float) -> str:
    return "-" if math.isnan(r) else f"x{r:.2f}"


def _size(s: int) -> str:
    return f"{s} frame{'s' if s > 1 else ''}"


def _columns(report) -> tuple[str, ...]:
    return COLUMNS if report.annotated_clips else COLUMNS[:1]


def _header(report, what: str) -> list[str]:
    frames = next(iter(report.frames.values()))["all"]
    note = (f"{report.annotated_clips} annotated: columns by the level of the part's gestures"
            if report.annotated_clips else "no annotations: no breakdown by gesture level")
    return [what, f"({report.clips} clips, {frames} frames; {note})"]


def _level_cells(row, cols) -> str:
    return "".join(f"{_x(row.ratio if c == 'overall' else row.by_level[c]):>9s}" for c in cols)


def _frame_line(report, part: str, cols, lead: str = "") -> str:
    counts = report.frames[part]
    return "  " + f"{'frames':16s}" + lead + "".join(f"{counts['all' if c == 'overall' else c]:>9d}" for c in cols)


def format_freeze_effect(report: FreezeReport) -> str:
    """One block per part: rows = frozen series (frames per token), columns = overall and gesture levels."""
    cols = _columns(report)
    lines = _header(report, "Freeze effect: JRMSE with one series frozen to its most frequent token\n"
                            "/ JRMSE with every token real (above x1: the series carried information)")
    for part in report.full:
        lines += ["", format_jrmse(part, report.full[part]) + " with every token real",
                  "  " + f"{'frozen series':16s}" + "".join(f"{c:>9s}" for c in cols)]
        for r in (r for r in report.rows if r.part == part):
            lines.append("  " + f"{_size(r.frames_per_token):16s}" + _level_cells(r, cols))
        lines.append(_frame_line(report, part, cols))
    return "\n".join(lines)


def format_cumulative(report: CumulativeReport) -> str:
    """One block per part: rows = steps (real series so far), the JRMSE and its ratio to the full one."""
    cols = _columns(report)
    lines = _header(report, "Coarse-to-fine decoding: every series frozen, then real tokens given back\n"
                            "from the coarsest series on (ratios: JRMSE / JRMSE with every token real)")
    for part in report.full:
        exp = int(round(math.log10(PAPER_SCALE[part])))
        lines += ["", f"{part}: JRMSE (x1e{exp}, {JRMSE_UNITS[part]}) as series (frames per token) get real tokens",
                  "  " + f"{'real series':16s}" + f"{'JRMSE':>9s}" + "".join(f"{c:>9s}" for c in cols)]
        for r in report.steps(part):
            label = "+".join(str(s) for s in r.real_sizes) or "none (frozen)"
            lines.append("  " + f"{label:16s}" + f"{r.error / PAPER_SCALE[part]:>9.3f}" + _level_cells(r, cols))
        lines.append(_frame_line(report, part, cols, lead=" " * 9))
    return "\n".join(lines)


def format_series_usage(stats: Sequence[SeriesStats]) -> str:
    """Rows = series of each part: tokens, distinct codes, perplexity, most frequent code and its share."""
    lines = ["Code use per series (one codebook shared by a part's series)",
             f"  {'part':6s} {'tokens of':10s}{'tokens':>8s}{'distinct':>10s}{'perplexity':>12s}"
             f"{'top code':>10s}{'top share':>11s}"]
    for s in stats:
        lines.append(f"  {s.part:6s} {_size(s.frames_per_token):10s}{s.tokens:>8d}{s.distinct:>10d}"
                     f"{s.perplexity:>12.2f}{s.top_token:>10d}{s.top_share:>11.1%}")
    return "\n".join(lines)


def _dep(v: float) -> str:
    return f"{v:.3f}" if not v < 0.01 else f"{v:.1e}"  # small values keep their first digits


def format_input_dependence(ratios: Mapping[str, Sequence[float]], windows: int | None = None) -> str:
    """Rows = series (frames per token), columns = parts: rms(f_i - mean f_i) / rms(mean f_i)."""
    parts = list(ratios)
    G = max(len(v) for v in ratios.values())
    lines = ["Input dependence of the encoder outputs: rms over windows of (f_i - mean f_i) / rms(mean f_i)"
             + ("" if windows is None else f", {windows} windows"),
             "(about 0.01 or less: the series' latent is the same for every input, a position code)",
             "  " + f"{'tokens of':10s}" + "".join(f"{p:>9s}" for p in parts)]
    for i in range(G):
        cells = "".join(f"{_dep(ratios[p][i]):>9s}" if i < len(ratios[p]) else f"{'-':>9s}" for p in parts)
        lines.append("  " + f"{_size(token_size(i)):10s}" + cells)
    return "\n".join(lines)


# ---- the notebook's one call ----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class CarryTable:
    parts: tuple[str, ...]
    clip_ids: tuple[str | None, ...]
    input_dependence: Mapping[str, list[float]] | None  # None: fewer than 2 windows
    windows: int
    usage: tuple[SeriesStats, ...]
    freeze: FreezeReport
    cumulative: CumulativeReport

    def __str__(self) -> str:
        return format_carry_table(self)


def format_carry_table(table: CarryTable) -> str:
    """All four views, one after the other (deterministic text: no timings)."""
    dep = (format_input_dependence(table.input_dependence, table.windows) if table.input_dependence is not None
           else "Input dependence: n/a (fewer than 2 windows)")
    return "\n\n".join([dep, format_series_usage(table.usage), format_freeze_effect(table.freeze),
                        format_cumulative(table.cumulative)])


def _held_out(root, annotations):
    """A folder's held-out clips {id: Motion} (as :func:`m3g_lite.stage1.tokenizer_data` picks them) and,
    with ``annotations="auto"``, their primitives shifted to the held-out frames."""
    from .stage1 import tokenizer_data
    from .data import Beat2Folder

    data = tokenizer_data(root)
    motions = dict(zip(data.eval_ids, data.eval_motions))
    if annotations != "auto":
        return motions, annotations
    found, folder = {}, Beat2Folder(root)
    for cid, m in motions.items():
        prims = _annotations_of(root, 0, cid)
        if prims is None:
            continue
        # A folder without a test/val split holds out the END of each clip: shift its gestures to that part.
        offset = len(Motion.load(folder.paths(cid).npz)) - len(m)
        found[cid] = [{**g, "start": max(g["start"] - offset, 0), "end": g["end"] - offset,
                       "length": g["end"] - g["start"]} for g in prims if g["end"] - offset > 0]
    return motions, found


def carry_table(tok: PartTokenizers, data, parts=("upper", "hands"), annotations="auto",
                window: int = 64) -> CarryTable:
    """What each granularity carries, on a folder's held-out clips (or on given clips), in one call.

    ``data``: a BEAT2-layout folder (its test split, else val, else the last 20 %
    of each clip, as the tokenizer ablation holds out) or clips as for
    :func:`freeze_effect`. ``annotations="auto"``: a folder's own
    ``annotations/`` when it has one, none for clips; otherwise as
    :func:`freeze_effect` takes them. Input dependence uses windows of
    ``window`` frames (at most the shortest clip) cut back to back from the clips.
    ``print(carry_table(...))`` prints the tables.
    """
    parts = _check_parts(tok, parts)
    if isinstance(data, (str, Path)):
        motions, annotations = _held_out(data, annotations)
    else:
        motions, annotations = data, (None if annotations == "auto" else annotations)
    clips = _motions(motions)
    L = min(window, min(len(m) for _, m in clips))
    feats = [torch.from_numpy(m.to_features()) for _, m in clips]
    wins = [f[s:s + L] for f in feats for s in range(0, len(f) - L + 1, L)]  # B x (L, 437)
    dep = {p: part_input_dependence(tok, p, torch.stack(wins)) for p in parts} if len(wins) >= 2 else None
    usage = tuple(s for p in parts for s in series_usage(tok, motions, p))
    return CarryTable(parts, tuple(cid for cid, _ in clips), dep, len(wins), usage,
                      freeze_effect(tok, motions, parts, annotations),
                      cumulative_decoding(tok, motions, parts, annotations))
