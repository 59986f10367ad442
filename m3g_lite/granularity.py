"""What each granularity of a trained MGVQ-VAE carries, measured on held-out clips.

Paper, "Multi-Granular VQ-VAE" (Eq. 2-5): series i of a part has one token
per 2^i frames (f_i = TCN_i(g), Eq. 2), every series is quantised against the
same codebook (Eq. 3-4) and the G reconstructions are added (Eq. 5). The paper
argues that coarse tokens hold long gestures and fine tokens short ones; this
module checks what a trained bundle really does, four ways:

- :func:`input_dependence`: how much of the encoder output f_i (B, N_i, D)
  changes with the input, against the part of it that is the same for every
  input (the biases). A ratio near 0.01 means series i is a position code: it
  picks the same token whatever the motion, and carries no information.
- :func:`series_usage`: per series, how many codes it uses, its perplexity and
  its most frequent token.
- :func:`freeze_effect`: series i replaced by a constant token (its most
  frequent one, :func:`freeze_series`), every other series and part real.
  Unlike ``MGVQVAE.decode(only=...)``, which drops a series' output entirely,
  freezing keeps what the series adds for every input (its constant offset)
  and removes only what depends on the clip. Reported as the part's JRMSE
  with series i frozen over its JRMSE with every token real (>1: series i
  carried information).
- :func:`cumulative_decoding`: every series frozen, then the real tokens given
  back from the coarsest series to the finest, one step at a time.

Both error reports are broken down by the gesture levels the corpus annotates
for that part (beat 4-8 frames, word 12-30, phrase 27-64, posture 60-168,
:mod:`m3g_lite.corpus.grammar`) plus "none" (frames with no gesture of the
part): if coarse tokens carry postures, freezing the 8-frame series should hurt
posture frames most. Each frame gets one level, that of the shortest gesture
of the part covering it (:func:`level_masks`), so the columns split the frames.
Clips without annotations (a BEAT2 download) get the overall figures only.

Errors are the course's JRMSE (:func:`m3g_lite.metrics.jrmse`) taken per frame:
the mean over the part's channels of squared Rot6D differences (face: its 106
channels; "global": the translation, reported with the "lower" part's series,
which carry it). Ratios are of frame-weighted means over all clips.
:func:`m3g_lite.granularity_report.carry_table` runs everything on a folder's held-out clips and prints it.

Shapes: B windows, T frames, C channels of a part, D latent width, K codebook
size, G granularities, N_i = ceil(T / 2^i) tokens of series i.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from .corpus.grammar import LEVELS, load_annotations
from .errors import DataError
from .motion import FEATURE_DIM, Motion, part_features
from .quantize import perplexity
from .skeleton import PARTS
from .part_tokenizers import PartTokenizers, _evaluating
from .tokenizer import MGVQVAE

__all__ = ["LEVELS", "COLUMNS", "SeriesStats", "FreezeRow", "FreezeReport", "StepRow", "CumulativeReport",
           "input_dependence", "part_input_dependence", "series_usage", "freeze_series", "level_masks",
           "freeze_effect", "cumulative_decoding"]

COLUMNS = ("overall",) + LEVELS + ("none",)  # the columns of every error table


# ---- input dependence of the encoder outputs ------------------------------------------------------

def input_dependence(model: MGVQVAE, x: torch.Tensor) -> list[float]:
    """x (B, T, C) model-side windows, B >= 2 -> per series i: rms(f_i - mean f_i) / rms(mean f_i).

    f_i (B, N_i, D) is encoder i's output (Eq. 2); the mean is over the B windows,
    per position and channel, so it is the part of f_i that does not depend on
    the input. 0/0 (an all-zero latent) gives nan.
    """
    x = torch.as_tensor(x)
    if x.ndim != 3 or x.shape[0] < 2:
        raise ValueError(f"input_dependence: expected (B >= 2, T, C) windows, got shape {tuple(x.shape)}")
    with _evaluating(model):
        latents = model._latents(x.to(next(model.parameters()).device, torch.float32))  # G x (B, N_i, D)
    out = []
    for f in latents:
        f = f.double()
        mean = f.mean(0)  # (N_i, D): the same for every window
        spread = (f - mean).pow(2).mean().sqrt().item()
        offset = mean.pow(2).mean().sqrt().item()
        out.append(spread / offset if offset > 0 else (math.inf if spread > 0 else math.nan))
    return out


def part_input_dependence(tok: PartTokenizers, part: str, windows_features) -> list[float]:
    """:func:`input_dependence` of one part, from whole-body features (B, T, 437) (``tok.to_model`` first)."""
    _check_parts(tok, part)
    feats = torch.as_tensor(windows_features, dtype=torch.float32, device=tok._device())
    if feats.ndim != 3 or feats.shape[-1] != FEATURE_DIM:
        raise ValueError(f"part_input_dependence: expected (B, T, {FEATURE_DIM}) feature windows, "
                         f"got {tuple(feats.shape)}")
    return input_dependence(tok[part], tok.to_model(part, feats))


# ---- code use per series -----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class SeriesStats:
    part: str
    series: int               # i
    frames_per_token: int     # 2^i
    tokens: int               # tokens of this series over all clips
    distinct: int             # codes it used at least once
    perplexity: float         # exp(entropy) of its code histogram (1: one code only)
    top_token: int            # its most frequent code
    top_share: float          # the fraction of its tokens that are top_token


def series_usage(tok: PartTokenizers, motions, part: str) -> list[SeriesStats]:
    """Code statistics of each series of ``part`` over held-out clips (all tokens pooled)."""
    _check_parts(tok, part)
    clips = _motions(motions)
    cfg = tok[part].config
    out = []
    series = [torch.cat(s) for s in zip(*(tok.encode_motion(m)[part] for _, m in clips))]  # G x (sum N_i,)
    for i, s in enumerate(series):
        counts = torch.bincount(s.reshape(-1).cpu(), minlength=cfg.codebook_size)  # (K,)
        top = int(counts.argmax())
        out.append(SeriesStats(part, i, cfg.sizes[i], int(counts.sum()), int((counts > 0).sum()),
                               float(perplexity(counts)), top, float(counts[top] / counts.sum())))
    return out


# ---- freezing a series -------------------------------------------------------------------------------

def freeze_series(tokens_for_part: Sequence[torch.Tensor], i: int, token: int | None = None) -> list[torch.Tensor]:
    """The G series of one part with series i replaced by one constant token.

    ``token`` defaults to series i's most frequent token (the lowest such code
    on a tie): the series then still adds a typical output but no information.
    The other series are returned as they are (the same tensors).
    """
    series = list(tokens_for_part)
    if not 0 <= i < len(series):
        raise ValueError(f"freeze_series: series index must be in [0, {len(series)}), got {i}")
    s = torch.as_tensor(series[i])
    if token is None:
        token = int(torch.bincount(s.reshape(-1)).argmax())
    elif int(token) < 0:
        raise ValueError(f"freeze_series: token must be a code index >= 0, got {token}")
    series[i] = torch.full_like(s, int(token))
    return series


# ---- gesture levels per frame ------------------------------------------------------------------------

def level_masks(primitives: Sequence[Mapping], part: str, n_frames: int,
                exclusive: bool = True) -> dict[str, np.ndarray]:
    """{level or "none": (T,) bool}: the frames of each gesture level of ``part``.

    ``exclusive`` (the default): each frame gets one level, that of the
    *shortest* gesture of ``part`` covering it (equal lengths: the finer
    level), so the masks split the frames and a beat inside a phrase counts as a
    beat, not as both. ``exclusive=False``: a frame counts for every level of a
    gesture covering it (a phrase's frames are nearly all of a speaking clip's).
    "none" marks the frames inside no gesture of ``part``. ``end`` is exclusive;
    gestures reaching past the clip are cut at its end.
    """
    rank = {c: k for k, c in enumerate(LEVELS)}
    mine = [g for g in primitives if g["part"] == part]
    # m3g_lite's choice (the paper annotates nothing): the shortest covering gesture names the frame. A frame's
    # motion is also the sum of the longer gestures under it; "the gesture that moves the part most there" would
    # need each gesture's motion on its own, which a real corpus's annotations cannot give.
    # "length": a gesture's whole duration where the clip was cut inside it (_held_out keeps it)
    mine.sort(key=lambda g: (g.get("length", g["end"] - g["start"]), rank[g["level"]]), reverse=True)  # longest first
    label = np.full(n_frames, -1)
    masks = {c: np.zeros(n_frames, bool) for c in LEVELS}
    for g in mine:
        sl = slice(max(g["start"], 0), min(g["end"], n_frames))
        if exclusive:
            label[sl] = rank[g["level"]]  # a shorter (later) gesture overwrites a longer one
        else:
            masks[g["level"]][sl] = True
    if exclusive:
        masks = {c: label == rank[c] for c in LEVELS}
    masks["none"] = ~np.any([masks[c] for c in LEVELS], axis=0)
    return masks


def _check_primitives(prims, path, field: str) -> list[dict]:
    """Every primitive needs a part, a known level and integer frames 0 <= start < end."""
    if not isinstance(prims, (list, tuple)):
        raise DataError(path, field, "a list of gesture primitives {label, part, level, start, end}",
                        type(prims).__name__)
    for k, g in enumerate(prims):
        where = f"{field}[{k}]"
        if not isinstance(g, Mapping) or any(key not in g for key in ("part", "level", "start", "end")):
            got = f"keys {sorted(g)}" if isinstance(g, Mapping) else type(g).__name__
            raise DataError(path, where, "a primitive with part, level, start and end", got)
        if g["level"] not in LEVELS:
            raise DataError(path, f"{where}.level", f"one of {', '.join(LEVELS)}", repr(g["level"]))
        ok = all(isinstance(g[key], (int, np.integer)) and not isinstance(g[key], bool) for key in ("start", "end"))
        if not ok or not 0 <= g["start"] < g["end"]:
            raise DataError(path, where, "integer frames 0 <= start < end", f"{g['start']!r}, {g['end']!r}")
    return list(prims)


def _annotations_of(annotations, index: int, clip_id: str | None) -> list[dict] | None:
    """The primitives of clip ``index`` / ``clip_id``, or None when it has none (no breakdown then)."""
    if annotations is None:
        return None
    if isinstance(annotations, Mapping):
        key = index if index in annotations else clip_id
        if key is None or key not in annotations:
            return None
        return _check_primitives(annotations[key], None, f"annotations[{key!r}]")
    folder = Path(annotations)
    if not folder.is_dir():
        raise DataError(folder, "annotations", "a folder holding annotations/<clip id>.json, a mapping "
                        "{clip index or id: primitives}, or None", "no such folder")
    path = folder / "annotations" / f"{clip_id}.json"
    if clip_id is None or not path.is_file():  # a BEAT2 folder has no annotations: overall figures only
        return None
    return _check_primitives(load_annotations(path), path, "gestures")


# ---- freeze effect and coarse-to-fine decoding ---------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FreezeRow:
    part: str                      # the part whose error this is ("global": translation, under lower's series)
    series: int                    # i, the frozen series
    frames_per_token: int          # 2^i
    error: float                   # JRMSE with series i frozen (frame-weighted over the clips)
    ratio: float                   # error / JRMSE of the full reconstruction
    by_level: Mapping[str, float]  # level or "none" -> the same ratio on those frames; {} without annotations


@dataclasses.dataclass(frozen=True)
class StepRow:
    part: str
    step: int                        # 0 = every series frozen ... G = every series real
    real_series: tuple[int, ...]     # the series decoded from their real tokens at this step
    real_sizes: tuple[int, ...]      # their frames per token, coarsest first
    error: float
    ratio: float
    by_level: Mapping[str, float]


@dataclasses.dataclass(frozen=True)
class FreezeReport:
    rows: tuple[FreezeRow, ...]
    full: Mapping[str, float]                 # part -> JRMSE with every token real
    frames: Mapping[str, Mapping[str, int]]   # part -> {"all": frames, level or "none": annotated frames}
    clips: int
    annotated_clips: int

    def row(self, part: str, series: int) -> FreezeRow:
        return next(r for r in self.rows if r.part == part and r.series == series)


@dataclasses.dataclass(frozen=True)
class CumulativeReport:
    rows: tuple[StepRow, ...]
    full: Mapping[str, float]
    frames: Mapping[str, Mapping[str, int]]
    clips: int
    annotated_clips: int

    def steps(self, part: str) -> list[StepRow]:
        return [r for r in self.rows if r.part == part]


@dataclasses.dataclass
class _Clip:
    motion: Motion
    fill: dict[str, np.ndarray]         # the clip's own part features (parts the bundle lacks)
    truth: dict[str, np.ndarray]        # measured part -> (T, n) what the JRMSE compares
    tokens: dict[str, list[torch.Tensor]]  # every part's real tokens, G x (N_i,)
    outputs: dict[str, torch.Tensor]    # every part's decoder output from its real tokens, (T, C)
    full: dict[str, np.ndarray]         # measured part -> (T,) per-frame error of the full reconstruction
    masks: dict[str, np.ndarray] | None  # measured part -> (len(COLUMNS) - 1, T) bool; None: not annotated


def _measured(part: str) -> tuple[str, ...]:
    return (part, "global") if part == "lower" else (part,)  # the translation rides with "lower"


def _values(features: np.ndarray, motion: Motion, part: str) -> np.ndarray:
    """(T, n) the channels :func:`m3g_lite.metrics.jrmse` compares for ``part``."""
    if part == "global":
        return motion.trans
    f = part_features(features)[part]
    return f if part == "face" else f[:, :6 * len(PARTS[part])]


def _frame_errors(clip: _Clip, pred: Motion, parts) -> dict[str, np.ndarray]:
    feats = pred.to_features()
    return {p: np.mean((clip.truth[p] - _values(feats, pred, p)) ** 2, axis=1) for p in parts}


def _decode(tok: PartTokenizers, clip: _Clip, part: str, series) -> Motion:
    """The clip with ``part`` decoded from ``series``, every other part from its real tokens."""
    with _evaluating(tok):
        y = tok[part].decode([s[None] for s in series])[0]  # (T, C)
    m = clip.motion
    return tok.motion_from_model({**clip.outputs, part: y}, start_trans=m.trans[0], betas=m.betas, fill=clip.fill)


def _prepare(tok: PartTokenizers, motions, parts, annotations) -> list[_Clip]:
    clips, measured = [], [q for p in parts for q in _measured(p)]
    for index, (clip_id, m) in enumerate(_motions(motions)):
        feats = m.to_features()
        tokens = tok.encode_motion(m)
        with _evaluating(tok):
            outputs = {p: tok[p].decode([s[None] for s in tokens[p]])[0] for p in tok.parts}
        prims = _annotations_of(annotations, index, clip_id)
        masks = None
        if prims is not None:
            masks = {}
            for q in measured:
                lv = level_masks(prims, "lower" if q == "global" else q, len(m))
                masks[q] = np.stack([lv[c] for c in COLUMNS[1:]])
        clip = _Clip(m, part_features(feats), {q: _values(feats, m, q) for q in measured}, tokens, outputs, {}, masks)
        pred = tok.motion_from_model(outputs, start_trans=m.trans[0], betas=m.betas, fill=clip.fill)
        clip.full = _frame_errors(clip, pred, measured)
        clips.append(clip)
    return clips


def _ratio(a: float, b: float) -> float:
    if a == b:
        return 1.0
    return a / b if b > 0 else math.inf


def _summary(clips: list[_Clip], part: str, errors: list[np.ndarray]) -> tuple[float, float, dict[str, float]]:
    """(error, ratio, by_level) of per-frame ``errors`` (one array per clip) against the full reconstruction."""
    e, f = np.concatenate(errors), np.concatenate([c.full[part] for c in clips])
    error = float(e.mean())
    by_level = {}
    idx = [k for k, c in enumerate(clips) if c.masks is not None]
    if idx:
        ea = np.concatenate([errors[k] for k in idx])
        fa = np.concatenate([clips[k].full[part] for k in idx])
        masks = np.concatenate([clips[k].masks[part] for k in idx], axis=1)  # (levels + none, annotated frames)
        by_level = {c: _ratio(float(ea[mk].sum()), float(fa[mk].sum())) if mk.any() else math.nan
                    for c, mk in zip(COLUMNS[1:], masks)}
    return error, _ratio(error, float(f.mean())), by_level


def _frames(clips: list[_Clip], measured) -> dict[str, dict[str, int]]:
    out = {}
    for q in measured:
        counts = {"all": sum(len(c.motion) for c in clips)}
        for k, col in enumerate(COLUMNS[1:]):
            counts[col] = int(sum(c.masks[q][k].sum() for c in clips if c.masks is not None))
        out[q] = counts
    return out


def freeze_effect(tok: PartTokenizers, motions, parts=None, annotations=None) -> FreezeReport:
    """For each part and series i: the part's JRMSE with series i frozen / with every token real.

    ``motions``: a :class:`Motion`, a list of them, or {clip id: Motion}.
    ``annotations``: None, {clip index or id: primitives}, or a folder holding
    ``annotations/<id>.json`` (clip ids from the mapping's keys or the file a
    Motion was loaded from); their frames count from the clip's first frame.
    Clips without any get no level breakdown.
    """
    parts = _check_parts(tok, parts)
    clips = _prepare(tok, motions, parts, annotations)
    rows = []
    for p in parts:
        measured, cfg = _measured(p), tok[p].config
        per_series = []
        for i in range(cfg.granularities):
            got = [_frame_errors(c, _decode(tok, c, p, freeze_series(c.tokens[p], i)), measured) for c in clips]
            per_series.append({q: FreezeRow(q, i, cfg.sizes[i], *_summary(clips, q, [g[q] for g in got]))
                               for q in measured})
        rows += [row[q] for q in measured for row in per_series]  # lower's series, then global's
    return _report(FreezeReport, rows, clips, parts)


def cumulative_decoding(tok: PartTokenizers, motions, parts=None, annotations=None) -> CumulativeReport:
    """Every series frozen to its most frequent token, then real tokens back from the coarsest series on.

    Step k (0..G) decodes series G-k .. G-1 from their real tokens: step 0 is the
    "all frozen" floor, step G the plain reconstruction. Arguments as :func:`freeze_effect`.
    """
    parts = _check_parts(tok, parts)
    clips = _prepare(tok, motions, parts, annotations)
    rows = []
    for p in parts:
        measured, G, sizes = _measured(p), tok[p].config.granularities, tok[p].config.sizes
        per_step = []
        for k in range(G + 1):
            real = tuple(range(G - 1, G - 1 - k, -1))  # the k coarsest series, coarsest first
            got = []
            for c in clips:
                if k == G:  # every series real: the reconstruction itself
                    got.append(c.full)
                    continue
                series = c.tokens[p]
                for i in set(range(G)) - set(real):
                    series = freeze_series(series, i)
                got.append(_frame_errors(c, _decode(tok, c, p, series), measured))
            per_step.append({q: StepRow(q, k, real, tuple(sizes[i] for i in real),
                                        *_summary(clips, q, [g[q] for g in got])) for q in measured})
        rows += [step[q] for q in measured for step in per_step]
    return _report(CumulativeReport, rows, clips, parts)


def _report(cls, rows, clips, parts):
    measured = [q for p in parts for q in _measured(p)]
    full = {q: float(np.concatenate([c.full[q] for c in clips]).mean()) for q in measured}
    return cls(tuple(rows), full, _frames(clips, measured), len(clips), sum(c.masks is not None for c in clips))


# ---- input checks ------------------------------------------------------------------------------------

def _check_parts(tok: PartTokenizers, parts) -> tuple[str, ...]:
    parts = tok.parts if parts is None else (parts,) if isinstance(parts, str) else tuple(parts)
    for p in parts:
        if p not in tok.parts:
            hint = " (the translation, 'global', is reported with 'lower')" if p == "global" else ""
            raise ValueError(f"granularity: part {p!r} is not in this tokenizer bundle; expected one of "
                             f"{list(tok.parts)}{hint}")
    if not parts:
        raise ValueError(f"granularity: expected at least one part of {list(tok.parts)}")
    return parts


def _motions(motions) -> list[tuple[str | None, Motion]]:
    """(clip id or None, Motion) pairs; a clip's id is its mapping key or the stem of the file it came from."""
    if isinstance(motions, Motion):
        motions = [motions]
    pairs = list(motions.items()) if isinstance(motions, Mapping) else \
        [(Path(m.source).stem if getattr(m, "source", None) else None, m) for m in motions]
    if not pairs:
        raise ValueError("granularity: expected at least one motion clip, got none")
    for k, (cid, m) in enumerate(pairs):
        if not isinstance(m, Motion):
            raise ValueError(f"granularity: clip {cid or k} is a {type(m).__name__}, expected an m3g_lite Motion")
        if len(m) == 0:
            raise DataError(m.source, "poses", "a clip of at least 1 frame", "0 frames")
    return pairs
