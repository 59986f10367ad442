"""Evaluation: the paper's Table 1 in miniature, with baselines that say what each number means.

``python -m m3g_lite evaluate --data DIR`` generates motion for every clip of a
folder's test split (else val, else the last 20 % of each clip) and scores it
with :mod:`m3g_lite.metrics`: FGD, BC, Diversity, face MSE, LVD, mean ± std
over generation seeds (the paper: 5 runs). The rows, all computed the same way:

- ``ground truth``: the test motion itself (FGD 0 and MSE 0 by construction;
  its BC and Diversity are the targets);
- ``reconstruction``: the test motion through the M3G checkpoint's tokenizer
  (tokens in, tokens out, decoded with the same low-pass as generation): the best a
  perfect predictor could reach;
- ``M3G``: the multi-granular predictor, tokens chosen as ``generate`` does by
  default (coarser series sampled at temperature 0.8, the finest by argmax);
- ``M3G unfiltered``: the same tokens as ``M3G`` (same seeds), decoded as the paper does, without the
  low-pass of :mod:`m3g_lite.smoothing` that every other decoded row gets (``generate``'s default):
  what the filter alone changes;
- ``M3G argmax``: the same with the most likely token everywhere (temperature 0),
  the only choice the single-granular model has under the default policy, whose
  one series *is* the finest: compare it with that row;
- ``single-granular``: the same predictor on the one-token-per-frame VQ-VAE
  (EMAGE's design; ``checkpoints/predictor_vqvae.pt``);
- ``random tokens``: uniformly random tokens of every part and series, decoded
  by the same tokenizer: the floor of a predictor that has learnt nothing;
- ``mismatched audio``: M3G driven by another test clip's speech (and words),
  scored against this clip: whatever survives is not audio-driven;
- ``ridge from audio``: the learned floor (:func:`m3g_lite.floors.ridge_from_audio`): a ridge
  regression from the audio columns the predictor reads (its ``audio_dim``; onset and amplitude),
  +-6 frames, to the pose and face, fitted on the training clips of the same split, translation
  held at the first frame. The cheapest model that hears the speech: a column where M3G does not
  beat it is flagged under the table (:func:`ridge_check`);
- ``training mean pose``: the training clips' mean pose and face held still for
  the clip's length, at its first position (:func:`m3g_lite.floors.training_mean`),
  printed last: the floor of FGD, Diversity (0: a statue), BC (0: a still body has
  no motion beats), face MSE and LVD, which no model needs a network to reach.

Every row also gets the paired columns of :data:`PAIRED` (:mod:`m3g_lite.pairing`): FGD and
Diversity compare distributions and cannot see whether a motion belongs to its own audio; Sync
and Sync gap can (for "mismatched audio" the Sync gap goes negative: its motion follows the other
clip), BC excess is BC minus its chance level against shifted audio (which jitter cannot raise), and
Accel says how much jerkier than the data the motion is. :func:`paired_gap_test`
tests a row's matched-minus-mismatched gap over clips x seeds.

Generation is seeded by each clip's first 8 ground-truth frames, as in EMAGE's
test protocol, and samples tokens with the default of :mod:`m3g_lite.generate`;
seed k samples with torch seed k. Rows that do not depend on the seed (ground
truth, reconstruction, argmax, ridge from audio, training mean pose) are run once; the
single-granular row under the default policy is deterministic too (its only
series is argmaxed), so its std is 0.
Comparable with the paper: nothing numerically (another dataset, our FGD
network, face metrics on parameters instead of FLAME vertices); comparable
across the rows of one table: everything.

Shapes: T frames.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable

import numpy as np
import torch

from . import metrics as M
from . import pairing as P
from .data import Clip
from .errors import DataError
from .floors import RIDGE_NAME, ridge_from_audio, training_mean
from .ridge import RIDGE_CONTEXT
from .generate import FACE_READOUT, generate_motion
from .smoothing import DECODE_SIGMA
from .motion import Motion
from .paths import CHECKPOINTS
from .bundle import M3G
from .predictor import PredictorConfig
from .seedstats import seed_summary
from .tokenizer import token_lengths

__all__ = ["Metric", "Run", "METRIC_TABLE", "METHODS", "TRAINING_MEAN", "RIDGE", "FLOOR_ROWS", "GROUND_TRUTH",
           "REFERENCE", "AGAINST_TRUTH", "NOT_BETTER", "METRICS", "PAIRED", "HIGHER_IS_BETTER", "format_metric",
           "score", "paired_gap_test", "generate_for", "random_tokens_motion", "fit_floor_rows", "evaluate_methods",
           "summarize", "with_detectable", "beats", "ridge_check", "format_table", "test_clips", "held_out", "CHECKPOINTS"]

@dataclasses.dataclass(frozen=True)
class Metric:
    """One column of the generation tables: how it is scored on a :class:`Run`, its unit, and how tables print it."""
    name: str
    score: Callable[["Run"], float]  # the value for one method on one run
    unit: str
    better: str                      # "higher", "lower", or "one" (1, the data's own value, is best)
    table_scale: float = 1.0         # the course's tables print value / table_scale
    paper_scale: float | None = None  # how the paper's Table 1 prints it; None: not one of its columns (paired)

    @property
    def paired(self) -> bool:
        return self.paper_scale is None


class Run:
    """One method's motions on one run (``gen``, paired with ``gt`` and their audio ``wavs``): what every
    :class:`Metric` scores. The paired columns share one synchrony matrix, computed once."""

    def __init__(self, gt: list[Motion], gen: list[Motion], wavs: list, onsets: list[np.ndarray] | None = None):
        self.gt, self.gen, self.wavs = gt, gen, wavs
        self.onsets = onsets if onsets is not None else [P.onset_envelope(w, n_frames=len(m)) for w, m in zip(wavs, gt)]

    @functools.cached_property
    def synchrony(self) -> np.ndarray | None:
        """(n, n) lag-0 correlation of clip i's speed with clip j's onsets (None for one clip)."""
        return P.synchrony_matrix([P.speed_envelope(g) for g in self.gen], self.onsets) if len(self.gen) > 1 else None

    @functools.cached_property
    def sync(self) -> np.ndarray:
        """(n,) each clip's correlation with its own onsets."""
        if self.synchrony is None:
            return np.array([P.lagged_correlation(P.speed_envelope(self.gen[0]), self.onsets[0], [0])[0]])
        return np.diag(self.synchrony)

    @functools.cached_property
    def gap(self) -> np.ndarray:
        """(n,) matched minus mismatched correlation per clip (NaN for one clip)."""
        return P.matched_gap(self.synchrony) if self.synchrony is not None else np.full(1, np.nan)


def _bc(r: Run) -> float:
    return float(np.mean([M.beat_consistency(g, w) for g, w in zip(r.gen, r.wavs)]))


def _bc_excess(r: Run) -> float:
    return float(np.mean([P.bc_excess(g, w) for g, w in zip(r.gen, r.wavs)]))


def _accel(r: Run) -> float:
    return P.relative_smoothness(r.gen, r.gt)["accel"]


# Every column of the generation tables, once. The paper's Table 1 (FGD, BC, Diversity, face MSE, LVD):
# BC and Diversity in the paper's units and scaling. FGD depends on the feature network and the face metrics
# are on parameters, not vertices, so their paper scalings would print meaningless digits (a face MSE of
# 0.004 at x1e-8 reads 417453): the course prints those three x1e-3, and says so next to every value.
# Then the paired columns (m3g_lite.pairing; not in the paper): do the motions follow *their own* speech, and
# how jerky are they? Sync: lag-0 correlation of the gesturing joints' speed with the clip's onset envelope;
# Sync gap: Sync minus the mean correlation with the other test clips' audio (matched minus mismatched);
# BC excess: BC minus BC against the same audio shifted by 2-4 s (the BC that jitter cannot raise);
# Accel: mean joint acceleration over the ground truth's (1 = as smooth as the data).
# A new column is one entry here (and its function).
METRIC_TABLE: dict[str, Metric] = {m.name: m for m in (
    Metric("FGD", lambda r: M.fgd(r.gt, r.gen), "squared feature units of m3g_lite's FGD network", "lower", 1e-3, 1e-1),
    Metric("BC", _bc, "dimensionless, 0..1", "higher", 1e-1, 1e-1),
    Metric("Diversity", lambda r: M.diversity(r.gen), "metres (L1 over joints and axes)", "higher", 1.0, 1.0),
    Metric("MSE", lambda r: M.face_mse(r.gt, r.gen),
           "jaw axis-angle + expression coefficients squared, NOT FLAME vertices", "lower", 1e-3, 1e-8),
    Metric("LVD", lambda r: M.face_lvd(r.gt, r.gen), "jaw axis-angle + expression coefficients, NOT FLAME vertices",
           "lower", 1e-3, 1e-5),
    Metric("Sync", lambda r: float(r.sync.mean()), "Pearson r", "higher"),
    Metric("Sync gap", lambda r: float(r.gap.mean()), "difference of Pearson r", "higher"),
    Metric("BC excess", _bc_excess, "difference of BC", "higher"),
    Metric("Accel", _accel, "ratio to ground truth", "one"),
)}
METRICS = tuple(n for n, m in METRIC_TABLE.items() if not m.paired)  # the paper's Table 1 columns
PAIRED = tuple(n for n, m in METRIC_TABLE.items() if m.paired)       # m3g_lite's paired columns
HIGHER_IS_BETTER = {n: {"higher": True, "lower": False, "one": None}[m.better] for n, m in METRIC_TABLE.items()}
TRAINING_MEAN = "training mean pose"  # the floor row: needs the training motions, printed last by format_table
RIDGE = RIDGE_NAME  # the learned floor row: needs the training clips (with audio), printed just above TRAINING_MEAN
FLOOR_ROWS = (RIDGE, TRAINING_MEAN)  # format_table prints them at the bottom, in this order
GROUND_TRUTH = "ground truth"
METHODS = (GROUND_TRUTH, "reconstruction", "M3G", "M3G unfiltered", "M3G argmax", "single-granular",
           "random tokens", "mismatched audio", RIDGE, TRAINING_MEAN)
DETERMINISTIC = (GROUND_TRUTH, "reconstruction", "M3G argmax", RIDGE, TRAINING_MEAN)  # run once, whatever ``seeds``
# The row format_table checks against the ridge, per table key: evaluate's M3G, the generation ablation's full model.
REFERENCE = {"method": "M3G", "ablation": "full"}
# Columns the ridge check compares by distance to the ground truth row's value, not by their arrow: BC rises
# with jitter and Diversity with wandering, so "higher" would reward a model for overshooting the data.
AGAINST_TRUTH = ("BC", "Diversity")


def score(gt: list[Motion], gen: list[Motion], wavs: list, onsets: list[np.ndarray] | None = None) -> dict:
    """Every column of :data:`METRIC_TABLE` for one method on one run (FGD over the set, the others over
    clips), with the paired columns' per-clip values ("sync_per_clip", "gap_per_clip") for tests over clips x
    seeds. ``onsets``: each clip's onset envelope (computed from ``wavs`` if None)."""
    run = Run(gt, gen, wavs, onsets)
    return {**{n: m.score(run) for n, m in METRIC_TABLE.items()},
            "sync_per_clip": [float(v) for v in run.sync], "gap_per_clip": [float(v) for v in run.gap]}


def format_metric(name: str, value: float, std: float | None = None) -> str:
    """'BC 7.398 ± 0.010 (x1e-1, dimensionless, 0..1; the paper's table: x1e-1)': the course's table
    scaling, the unit, and the paper's scaling for the same column."""
    m = METRIC_TABLE[name]
    exp = int(round(np.log10(m.table_scale)))
    body = f"{value / m.table_scale:.3f}" + ("" if std is None else f" ± {std / m.table_scale:.3f}")
    scale = f"x1e{exp}, " if exp else ""
    if m.paper_scale is None:
        return f"{name} {body} ({scale}{m.unit}; not in the paper)"
    pexp = int(round(np.log10(m.paper_scale)))
    return f"{name} {body} ({scale}{m.unit}; the paper's table: {'x1e' + str(pexp) if pexp else 'as is'})"


def paired_gap_test(rows: list[dict], method: str, key: str = "method") -> dict:
    """Matched minus mismatched synchrony of one method over all its clips x seeds: the mean gap, how many
    of the values are positive, and the one-sided p-value of a one-sample t-test (gap > 0)."""
    from scipy import stats

    gaps = [g for r in rows if r[key] == method for g in r.get("gap_per_clip", [])]
    if len(gaps) < 2:
        raise ValueError(f"paired_gap_test: {method!r} has {len(gaps)} per-clip gaps; run at least 2 clips")
    p = float(stats.ttest_1samp(gaps, 0.0, alternative="greater").pvalue)
    return {"method": method, "n": len(gaps), "mean": float(np.mean(gaps)), "positive": int(np.sum(np.array(gaps) > 0)),
            "p": p}


def _words(clip: Clip, vocab) -> np.ndarray:
    return np.array([vocab.index(w) for w in clip.words], np.int64) if clip.words else None


def generate_for(model: M3G, clip: Clip, vocab, seed: int, driver: Clip | None = None,
                 temperature: float | None = None, decode_sigma: float = DECODE_SIGMA,
                 face_readout: str = FACE_READOUT) -> Motion:
    """Motion for ``clip`` (its length, its first 8 frames as seed), driven by ``driver``'s speech
    (default: its own), tiled or cropped to the clip's length; ``decode_sigma`` and ``face_readout`` as in
    :func:`m3g_lite.generate.generate_motion`. ``vocab`` None: from the audio alone (the "w/o text" input)."""
    driver = driver or clip
    T = len(clip)
    reps = -(-T // len(driver))
    audio = np.concatenate([driver.audio] * reps)[:T]
    words = None if vocab is None else _words(driver, vocab)
    words = None if words is None else np.concatenate([words] * reps)[:T]
    speaker = clip.speaker if clip.speaker in model.config.predictor.speakers else None
    kw = {} if temperature is None else {"temperature": temperature}
    return generate_motion(model, audio, words, speaker=speaker, seed_motion=clip.motion, seed=seed,
                           start_trans=clip.motion.trans[0], decode_sigma=decode_sigma, face_readout=face_readout,
                           **kw).motion


def random_tokens_motion(model: M3G, clip: Clip, seed: int, sigma: float = DECODE_SIGMA) -> Motion:
    """Uniformly random tokens of every part and series of the model's tokenizer, decoded (low-passed
    like generation by default)."""
    g = torch.Generator().manual_seed(seed)
    c = model.config.predictor
    T = len(clip)
    tokens = {p: [torch.randint(0, c.codebook_size, (n,), generator=g) for n in token_lengths(T, c.granularities)]
              for p in c.parts}
    return model.tokenizers.decode_tokens(tokens, start_trans=clip.motion.trans[0], sigma=sigma)


def fit_floor_rows(methods, train_motions=None, train_clips=None, audio_dim: int | None = None) -> dict:
    """{row name: clip -> Motion} for the floor rows (:data:`FLOOR_ROWS`) among ``methods``, each fitted once.

    ``train_clips``: the training clips of the same split (:class:`Clip`, with audio), which the ridge row
    needs; ``train_motions``: the training motions of the training-mean row (default: ``train_clips``'
    motions). ``audio_dim``: how many audio columns the ridge reads, the predictor's
    (``model.config.predictor.audio_dim``; default: the default config's). A row asked for without its
    training data is an error.
    """
    floors = {}
    if TRAINING_MEAN in methods:
        if train_motions is None and train_clips is not None:
            train_motions = [c.motion for c in train_clips]
        if train_motions is None:
            raise ValueError(f"evaluate_methods: the {TRAINING_MEAN!r} row needs train_motions (the training "
                             "clips' motions) or train_clips; pass them, or leave the row out of methods")
        mean = training_mean(train_motions)
        floors[TRAINING_MEAN] = lambda clip: mean(clip.motion)
    if RIDGE in methods:
        if train_clips is None:
            raise ValueError(f"evaluate_methods: the {RIDGE!r} row needs train_clips (the training clips of the "
                             "same split, with their audio); pass them, or leave the row out of methods")
        audio_dim = PredictorConfig().audio_dim if audio_dim is None else audio_dim
        floors[RIDGE] = ridge_from_audio(train_clips, audio_dim=audio_dim)  # the columns the predictor reads
    return floors


def evaluate_methods(clips: list[Clip], wavs: list, model: M3G, baseline: M3G | None = None, seeds: int = 3,
                     methods=METHODS, vocab=None, log=lambda msg: None, train_motions=None,
                     train_clips=None) -> list[dict]:
    """[{"method", "seed", FGD, BC, Diversity, MSE, LVD, the PAIRED columns and their per-clip values,
    "seconds"}, ...] for the given methods.

    ``train_clips``: the training clips of the same split (with audio), needed by the "ridge from
    audio" row; ``train_motions``: their motions, needed by the "training mean pose" row (taken from
    ``train_clips`` if not given). Asking for a row without its training data is an error.
    """
    from .text import WordVectors

    from .pairing import onset_envelope

    # Fitted once, before any row runs, so a missing argument fails at once (and not after the M3G rows).
    floors = fit_floor_rows(methods, train_motions, train_clips,
                            audio_dim=None if model is None else model.config.predictor.audio_dim)
    vocab = vocab or WordVectors.load()
    gt = [c.motion for c in clips]
    onsets = [onset_envelope(w, n_frames=len(m)) for w, m in zip(wavs, gt)]  # each clip's own audio
    rows = []
    for method in methods:
        if method == "mismatched audio" and len(clips) < 2:  # another clip's speech: there is none
            log("mismatched audio: skipped, it needs at least two held-out clips (with one it is the model itself)")
            continue
        runs = [0] if method in DETERMINISTIC else range(seeds)
        for s in runs:
            t0 = time.perf_counter()
            if method == GROUND_TRUTH:
                gen = gt
            elif method == "reconstruction":
                gen = [model.tokenizers.reconstruct(m, sigma=DECODE_SIGMA) for m in gt]
            elif method == "M3G":
                gen = [generate_for(model, c, vocab, s) for c in clips]
            elif method == "M3G unfiltered":
                gen = [generate_for(model, c, vocab, s, decode_sigma=0.0) for c in clips]
            elif method == "M3G argmax":
                gen = [generate_for(model, c, vocab, s, temperature=0.0) for c in clips]
            elif method == "single-granular":
                if baseline is None:
                    continue
                gen = [generate_for(baseline, c, vocab, s) for c in clips]
            elif method == "random tokens":
                gen = [random_tokens_motion(model, c, s) for c in clips]
            elif method == "mismatched audio":
                gen = [generate_for(model, c, vocab, s, driver=clips[(k + 1) % len(clips)]) for k, c in enumerate(clips)]
            elif method in floors:
                # The training mean is a still body: motion_beats finds no beat, and beat_consistency
                # scores a joint without beats 0 (metrics.py), so its BC is 0.0, not NaN.
                gen = [floors[method](c) for c in clips]
            else:
                raise ValueError(f"unknown method {method!r}; choose from {METHODS}")
            rows.append({"method": method, "seed": s, **score(gt, gen, wavs, onsets), "seconds": time.perf_counter() - t0})
            log(f"{method} seed {s}: " + ", ".join(f"{k} {rows[-1][k]:.4g}" for k in METRICS))
    return rows


def summarize(rows: list[dict], reference: str = "M3G", key: str = "method") -> list[dict]:
    """Mean ± std over seeds per method and metric, with Welch's t-test against ``reference``."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r[key], []).append(r)
    out = []
    for name, rs in groups.items():
        entry = {key: name, "n": len(rs)}
        for m in (n for n, metric in METRIC_TABLE.items() if all(n in r for r in rs) or not metric.paired):
            ref = [r[m] for r in groups.get(reference, [])] if name != reference else None
            s = seed_summary([r[m] for r in rs], ref)
            entry[m] = {"mean": s.mean, "std": s.std, "p_vs_" + reference.replace(" ", "_"): s.p}
        out.append(entry)
    return out


def with_detectable(summary: list[dict], reference: str, key: str = "method") -> list[dict]:
    """``summary`` (:func:`summarize`'s) with ``detectable`` in every column of every row: the smallest
    difference from the ``reference`` row that Welch's test at 5 % finds with 80 % power, given the two rows'
    seed spreads and counts (:func:`m3g_lite.seedstats.detectable_difference`; None where neither row has a
    spread). The reference row's own cells get it too: the difference two models like it could show."""
    from .seedstats import detectable_difference

    by = {e[key]: e for e in summary}
    ref = by.get(reference)
    for e in summary:
        for c, cell in e.items():
            if ref is not None and isinstance(cell, dict) and "std" in cell and isinstance(ref.get(c), dict):
                cell["detectable"] = detectable_difference(cell["std"], e["n"], ref[c]["std"], ref["n"])
    return summary


def beats(value: float, other: float, metric: str, truth: float | None = None) -> bool | None:
    """Is ``value`` better than ``other`` on ``metric``? Strictly: a tie does not beat. None if either is NaN.

    By the column's arrow (:class:`Metric`'s ``better``), except: a column of :data:`AGAINST_TRUTH`
    with a ground-truth value ``truth`` is better the closer it is to it, and a "one" column (Accel,
    a ratio) the closer its log is to 0.
    """
    if not (math.isfinite(value) and math.isfinite(other)):
        return None
    better = METRIC_TABLE[metric].better
    if metric in AGAINST_TRUTH and truth is not None and math.isfinite(truth):
        return abs(value - truth) < abs(other - truth)
    if better == "one":
        dist = (lambda v: abs(math.log(v))) if value > 0 and other > 0 else (lambda v: abs(v - 1))
        return dist(value) < dist(other)
    return value > other if better == "higher" else value < other


def ridge_check(summary: list[dict], key: str = "method", reference: str | None = None,
                metrics=METRICS) -> dict[str, bool | None]:
    """{column: does the ``reference`` row beat the :data:`RIDGE` row} over ``summary``'s means (see
    :func:`beats`; BC and Diversity against the :data:`GROUND_TRUTH` row where the summary has one).

    ``reference`` defaults to :data:`REFERENCE` of the key (M3G; the ablation's full). {} when the
    summary lacks either row: nothing to check.
    """
    reference = reference or REFERENCE.get(key)
    by = {e[key]: e for e in summary}
    if reference not in by or RIDGE not in by:
        return {}
    truth = by.get(GROUND_TRUTH)
    return {m: beats(by[reference][m]["mean"], by[RIDGE][m]["mean"], m,
                     truth[m]["mean"] if truth is not None and m in truth else None)
            for m in metrics if m in by[reference] and m in by[RIDGE]}


NOT_BETTER = "not better"  # the ridge check's mark: the reference row does not beat the ridge on that column


def format_table(summary: list[dict], key: str = "method", metrics=METRICS, reference: str | None = None) -> str:
    """The paper's Table 1 layout: rows = methods, columns FGD, BC, Diversity, MSE, LVD, in its scaling;
    ``metrics=PAIRED`` prints the paired columns instead.

    The floor rows (:data:`FLOOR_ROWS`) go at the bottom. With a :data:`RIDGE` row, a check line
    under them marks "not better" in each column where the ``reference`` row (default: M3G; the
    ablation's full) does not beat the ridge (:func:`ridge_check`), and is blank where it does.
    """
    def scale(m):
        return METRIC_TABLE[m].table_scale

    def title(m):
        return m if scale(m) == 1 else f"{m} x{scale(m):.0e}".replace("e-0", "e-")

    def arrow(m):
        better = METRIC_TABLE[m].better
        return "1 is best" if better == "one" else f"{better} is better"

    metrics = [m for m in metrics if all(m in e for e in summary)]
    head = f"{key:<22}" + "".join(f"{title(m):>22}" for m in metrics)
    arrows = f"{'':<22}" + "".join(f"{arrow(m):>22}" for m in metrics)
    lines = [head, arrows]
    # The floor rows go at the bottom, whatever order the rows were computed in: the ridge, then the statue.
    summary = ([e for e in summary if e[key] not in FLOOR_ROWS]
               + [e for f in FLOOR_ROWS for e in summary if e[key] == f])
    for e in summary:
        cells = []
        for m in metrics:
            v, s = e[m]["mean"] / scale(m), e[m]["std"] / scale(m)
            p = next(iter(x for k, x in e[m].items() if k.startswith("p_vs_")), None)
            cells.append(f"{v:.3f} ± {s:.3f}" + ("*" if p is not None and p < 0.05 else " "))  # same width: aligned
        lines.append(f"{e[key]:<22}" + "".join(f"{c:>22}" for c in cells) + f"   (n={e['n']})")
    reference = reference or REFERENCE.get(key)
    check = ridge_check(summary, key, reference, metrics)
    if check:
        marks = [{False: NOT_BETTER, None: "?"}.get(check.get(m), "") for m in metrics]  # True: blank
        lines.append((f"{reference + ' vs ridge':<22}" + "".join(f"{c:>21} " for c in marks)).rstrip())
    lines.append("± : std over seeds; * : p < 0.05 (Welch) against the reference row. Units: "
                 + "; ".join(f"{m} {METRIC_TABLE[m].unit}" for m in metrics))
    names = {e[key] for e in summary}
    if check:
        vs_truth = [m for m in metrics if m in AGAINST_TRUTH]
        how = (f"; {' and '.join(vs_truth)}: closer to the {GROUND_TRUTH}'s value"
               + ("" if GROUND_TRUTH in names else f" (no {GROUND_TRUTH} row here: higher)") if vs_truth else "")
        how += "; Accel: closer to 1" if "Accel" in metrics else ""
        lines.append(f"{reference} vs ridge: '{NOT_BETTER}' where the {reference} row does not beat the {RIDGE} "
                     f"row (the arrow's way{how}; '?': not comparable, NaN)")
    if RIDGE in names:
        lines.append(f"{RIDGE}: the learned floor, a ridge regression from the audio the predictor reads "
                     f"(+-{RIDGE_CONTEXT} frames) to the pose and face, fitted on the training clips (deterministic)")
    if TRAINING_MEAN in names:
        lines.append(f"{TRAINING_MEAN}: the floor, the training clips' mean pose and face held still "
                     "(no network; a statue: Diversity 0, no motion beats)")
    return "\n".join(lines)


def test_clips(root, speakers: list[int] | None = None) -> tuple[list[Clip], list, str]:
    """The clips a folder is evaluated on, their audio, and what was held out."""
    data, wavs = held_out(root, speakers)
    return data.test, wavs, data.how


def held_out(root, speakers: list[int] | None = None):
    """:func:`m3g_lite.stage2.predictor_data` of the folder and the audio of its held-out clips
    (see :func:`test_clips`); ``data.train.clips`` are the training clips of the same split."""
    from .stage2 import predictor_data

    data = predictor_data(root, speakers=speakers)
    wavs = [(c.wav_path if c.wav_path is not None else None) for c in data.test]
    if any(w is None for w in wavs):
        raise DataError(root, "wave16k/", "a wav file for every evaluated clip", "missing")
    if data.split.tails:  # held-out tails: score against their own audio
        from .audio import SAMPLE_RATE, load_audio

        cut = [load_audio(c.wav_path).samples for c in data.test]
        wavs = []
        for c, full in zip(data.test, cut):
            n = len(c) * SAMPLE_RATE // 30
            wavs.append(full[len(full) - n:])
    return data, wavs
