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
truth, reconstruction, argmax, training mean pose) are run once; the
single-granular row under the default policy is deterministic too (its only
series is argmaxed), so its std is 0.
Comparable with the paper: nothing numerically (another dataset, our FGD
network, face metrics on parameters instead of FLAME vertices); comparable
across the rows of one table: everything.

Shapes: T frames.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from . import metrics as M
from .data import Clip
from .errors import DataError
from .floors import training_mean
from .generate import generate_motion
from .smoothing import DECODE_SIGMA
from .motion import Motion
from .paths import CHECKPOINTS
from .predictor import M3G
from .seedstats import seed_summary

__all__ = ["METHODS", "TRAINING_MEAN", "METRICS", "PAIRED", "HIGHER_IS_BETTER", "score", "paired_gap_test", "generate_for", "random_tokens_motion",
           "evaluate_methods", "summarize", "format_table", "test_clips", "CHECKPOINTS"]

METRICS = ("FGD", "BC", "Diversity", "MSE", "LVD")
# Paired columns (m3g_lite.pairing; not in the paper): do the motions follow *their own* speech, and how
# jerky are they? Sync: lag-0 correlation of the gesturing joints' speed with the clip's onset envelope;
# Sync gap: Sync minus the mean correlation with the other test clips' audio (matched minus mismatched);
# BC excess: BC minus BC against the same audio shifted by 2-4 s (the BC that jitter cannot raise);
# Accel: mean joint acceleration over the ground truth's (1 = as smooth as the data).
PAIRED = ("Sync", "Sync gap", "BC excess", "Accel")
PAIRED_UNITS = {"Sync": "Pearson r", "Sync gap": "difference of Pearson r", "BC excess": "difference of BC",
                "Accel": "ratio to ground truth"}
TRAINING_MEAN = "training mean pose"  # the floor row: needs the training motions, printed last by format_table
METHODS = ("ground truth", "reconstruction", "M3G", "M3G unfiltered", "M3G argmax", "single-granular",
           "random tokens", "mismatched audio", TRAINING_MEAN)
DETERMINISTIC = ("ground truth", "reconstruction", "M3G argmax", TRAINING_MEAN)  # run once, whatever ``seeds``
HIGHER_IS_BETTER = {"FGD": False, "BC": True, "Diversity": True, "MSE": False, "LVD": False,
                    "Sync": True, "Sync gap": True, "BC excess": True, "Accel": None}  # None: 1 (the data's own value) is best


def score(gt: list[Motion], gen: list[Motion], wavs: list, onsets: list[np.ndarray] | None = None) -> dict:
    """The metrics of one method on one run: FGD over the set, BC / Diversity / MSE / LVD over clips, and
    the paired columns (:data:`PAIRED`), with their per-clip values ("sync_per_clip", "gap_per_clip") for
    tests over clips x seeds. ``onsets``: each clip's onset envelope (computed from ``wavs`` if None)."""
    from . import pairing as P

    onsets = onsets if onsets is not None else [P.onset_envelope(w, n_frames=len(m)) for w, m in zip(wavs, gt)]
    S = P.synchrony_matrix([P.speed_envelope(g) for g in gen], onsets) if len(gen) > 1 else None
    sync = np.diag(S) if S is not None else np.array([P.lagged_correlation(P.speed_envelope(gen[0]), onsets[0], [0])[0]])
    gap = P.matched_gap(S) if S is not None else np.full(1, np.nan)
    return {"FGD": M.fgd(gt, gen), "BC": float(np.mean([M.beat_consistency(g, w) for g, w in zip(gen, wavs)])),
            "Diversity": M.diversity(gen), "MSE": M.face_mse(gt, gen), "LVD": M.face_lvd(gt, gen),
            "Sync": float(sync.mean()), "Sync gap": float(gap.mean()),
            "BC excess": float(np.mean([P.bc_excess(g, w) for g, w in zip(gen, wavs)])), "Accel": P.relative_smoothness(gen, gt)["accel"],
            "sync_per_clip": [float(v) for v in sync], "gap_per_clip": [float(v) for v in gap]}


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
                 temperature: float | None = None, decode_sigma: float = DECODE_SIGMA) -> Motion:
    """Motion for ``clip`` (its length, its first 8 frames as seed), driven by ``driver``'s speech
    (default: its own), tiled or cropped to the clip's length; ``decode_sigma`` as in
    :func:`m3g_lite.generate.generate_motion`."""
    driver = driver or clip
    T = len(clip)
    reps = -(-T // len(driver))
    audio = np.concatenate([driver.audio] * reps)[:T]
    words = _words(driver, vocab)
    words = None if words is None else np.concatenate([words] * reps)[:T]
    speaker = clip.speaker if clip.speaker in model.config.predictor.speakers else None
    kw = {} if temperature is None else {"temperature": temperature}
    return generate_motion(model, audio, words, speaker=speaker, seed_motion=clip.motion, seed=seed,
                           start_trans=clip.motion.trans[0], decode_sigma=decode_sigma, **kw).motion


def random_tokens_motion(model: M3G, clip: Clip, seed: int, sigma: float = DECODE_SIGMA) -> Motion:
    """Uniformly random tokens of every part and series of the model's tokenizer, decoded (low-passed
    like generation by default)."""
    g = torch.Generator().manual_seed(seed)
    c = model.config.predictor
    T = len(clip)
    tokens = {p: [torch.randint(0, c.codebook_size, (-(-T // 2 ** i),), generator=g) for i in range(c.granularities)]
              for p in c.parts}
    return model.tokenizers.decode_tokens(tokens, start_trans=clip.motion.trans[0], sigma=sigma)


def evaluate_methods(clips: list[Clip], wavs: list, model: M3G, baseline: M3G | None = None, seeds: int = 3,
                     methods=METHODS, vocab=None, log=lambda msg: None, train_motions=None) -> list[dict]:
    """[{"method", "seed", FGD, BC, Diversity, MSE, LVD, the PAIRED columns and their per-clip values,
    "seconds"}, ...] for the given methods.

    ``train_motions``: the training clips' motions of the same data, needed by the
    "training mean pose" row (an error if that row is asked for without them).
    """
    from .text import WordVectors

    from .pairing import onset_envelope

    vocab = vocab or WordVectors.load()
    gt = [c.motion for c in clips]
    onsets = [onset_envelope(w, n_frames=len(m)) for w, m in zip(wavs, gt)]  # each clip's own audio
    floor = None
    if TRAINING_MEAN in methods:  # fitted once, before any row runs, so a missing argument fails at once
        if train_motions is None:
            raise ValueError(f"evaluate_methods: the {TRAINING_MEAN!r} row needs train_motions (the training "
                             "clips' motions); pass them, or leave the row out of methods")
        floor = training_mean(train_motions)
    rows = []
    for method in methods:
        runs = [0] if method in DETERMINISTIC else range(seeds)
        for s in runs:
            t0 = time.perf_counter()
            if method == "ground truth":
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
            elif method == TRAINING_MEAN:
                # A still body: motion_beats finds no beat, and beat_consistency scores a joint
                # without beats 0 (metrics.py), so BC is 0.0 here, not NaN.
                gen = [floor(m) for m in gt]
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
        for m in (*METRICS, *(m for m in PAIRED if all(m in r for r in rs))):
            ref = [r[m] for r in groups.get(reference, [])] if name != reference else None
            s = seed_summary([r[m] for r in rs], ref)
            entry[m] = {"mean": s.mean, "std": s.std, "p_vs_" + reference.replace(" ", "_"): s.p}
        out.append(entry)
    return out


def format_table(summary: list[dict], key: str = "method", metrics=METRICS) -> str:
    """The paper's Table 1 layout: rows = methods, columns FGD, BC, Diversity, MSE, LVD, in its scaling;
    ``metrics=PAIRED`` prints the paired columns instead."""
    def scale(m):
        return M.TABLE_SCALE.get(m, 1.0)

    def title(m):
        return m if scale(m) == 1 else f"{m} x{scale(m):.0e}".replace("e-0", "e-")

    def arrow(m):
        return "1 is best" if HIGHER_IS_BETTER[m] is None else ("higher" if HIGHER_IS_BETTER[m] else "lower") + " is better"

    metrics = [m for m in metrics if all(m in e for e in summary)]
    head = f"{key:<22}" + "".join(f"{title(m):>22}" for m in metrics)
    arrows = f"{'':<22}" + "".join(f"{arrow(m):>22}" for m in metrics)
    lines = [head, arrows]
    # The floor row goes at the bottom, whatever order the rows were computed in.
    summary = [e for e in summary if e[key] != TRAINING_MEAN] + [e for e in summary if e[key] == TRAINING_MEAN]
    for e in summary:
        cells = []
        for m in metrics:
            v, s = e[m]["mean"] / scale(m), e[m]["std"] / scale(m)
            p = next(iter(x for k, x in e[m].items() if k.startswith("p_vs_")), None)
            cells.append(f"{v:.3f} ± {s:.3f}" + ("*" if p is not None and p < 0.05 else " "))  # same width: aligned
        lines.append(f"{e[key]:<22}" + "".join(f"{c:>22}" for c in cells) + f"   (n={e['n']})")
    lines.append("± : std over seeds; * : p < 0.05 (Welch) against the reference row. Units: "
                 + "; ".join(f"{m} {M.UNITS.get(m) or PAIRED_UNITS[m]}" for m in metrics))
    if any(e[key] == TRAINING_MEAN for e in summary):
        lines.append(f"{TRAINING_MEAN}: the floor, the training clips' mean pose and face held still "
                     "(no network; a statue: Diversity 0, no motion beats)")
    return "\n".join(lines)


def test_clips(root, speakers: list[int] | None = None) -> tuple[list[Clip], list, str]:
    """The clips a folder is evaluated on, their audio, and what was held out."""
    data, wavs = _held_out(root, speakers)
    return data.test, wavs, data.how


def _held_out(root, speakers: list[int] | None = None):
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


def _evaluate_verb(args) -> int:
    import json
    import sys

    from .stage2 import m3g_from_checkpoint

    torch.set_num_threads(args.threads)
    log = (lambda *_: None) if args.json else (lambda msg: print(msg, file=sys.stderr, flush=True))
    data, wavs = _held_out(args.data, args.speakers)
    clips, how = data.test, data.how
    model = m3g_from_checkpoint(args.checkpoint)
    baseline = m3g_from_checkpoint(args.baseline) if args.baseline and Path(args.baseline).exists() else None
    methods = [m for m in args.methods if m != "single-granular" or baseline is not None]
    # the training clips of the same split (held-out tails: the first 80 % of each clip)
    rows = evaluate_methods(clips, wavs, model, baseline, args.seeds, methods, log=log,
                            train_motions=[c.motion for c in data.train.clips])
    summary = summarize(rows)
    out = {"data": str(args.data), "held_out": how, "checkpoint": str(args.checkpoint), "seeds": args.seeds,
           "results": rows, "summary": summary}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"data: {args.data} ({how}); {args.seeds} seeds; checkpoint {args.checkpoint}")
        print(format_table(summary))
        print(format_table(summary, metrics=PAIRED))
    return 0


def add_cli(sub) -> None:
    p = sub.add_parser("evaluate", help="score a predictor checkpoint on a folder's test split (FGD, BC, ...)",
                       description="The paper's Table 1 in miniature: FGD, BC, Diversity, face MSE and LVD, "
                                   "mean ± std over seeds, next to baselines computed the same way.")
    p.add_argument("--data", required=True, help="a BEAT2-layout folder")
    p.add_argument("--checkpoint", default=str(CHECKPOINTS / "predictor_m3g.pt"), help="M3G checkpoint")
    p.add_argument("--baseline", default=str(CHECKPOINTS / "predictor_vqvae.pt"),
                   help="single-granular predictor checkpoint (its row is skipped if the file is absent)")
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS), metavar="METHOD",
                   help="rows to compute (default: all)")
    p.add_argument("--seeds", type=int, default=3, help="generation seeds (paper: 5 runs)")
    p.add_argument("--speakers", type=int, nargs="+", default=None, help="evaluate these speaker ids only")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_evaluate_verb)
