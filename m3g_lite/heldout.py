"""A held-out test set with power: the corpus generator at another seed, made on demand and cached.

The shipped corpus (``data_samples/``, seed 0) holds out 4 test clips, 69 s: too few to tell most
rows of an evaluation apart. :func:`heldout_set` makes a second corpus with the same generator
(:func:`m3g_lite.corpus.make_samples`) at another seed, whose every clip (train, val and test rows
of its own split file alike) is new text, new speech timing and new motion that no checkpoint has
seen, and evaluates on all of it. It takes about 10 s to make and 40 MB on disk, so it is cached
(under ``.cache/heldout/``, gitignored) and never committed; ``results/`` files say which seed and how
many minutes they used (:func:`describe`).

Choices m3g_lite makes (the paper evaluates on BEAT2's own test split, which it cannot do here):

- the same four speakers and styles as the training corpus (the predictor has one embedding per
  training speaker, so an unseen speaker would measure something else);
- 16 minutes (``HELDOUT_MINUTES``; the issue asks for at least 15 of test speech), seed 1
  (``HELDOUT_SEED``: the first seed that is not the training corpus's).

Shapes: T frames.
"""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .data import Beat2Folder, Clip
from .errors import DataError
from .evaluate import GROUND_TRUTH, METRIC_TABLE, RIDGE, TRAINING_MEAN, evaluate_methods, summarize, with_detectable
from .fileio import append_jsonl, read_jsonl
from .seedstats import detectable_difference  # re-exported: notebook 07 names it here

__all__ = ["HELDOUT_SEED", "HELDOUT_MINUTES", "HeldOut", "heldout_set", "heldout_folder", "describe",
           "PER_TRAINING_SEED", "ONCE", "evaluate_training_seeds", "summarize_training_seeds", "detectable_difference",
           "fgd_small_sample", "tokenizer_ceiling", "swap_part", "fgd_by_part", "face_gain_effect"]

HELDOUT_SEED = 1        # the training corpus is seed 0 (data_samples/)
HELDOUT_MINUTES = 16.0  # at least 15 minutes of test speech (issue 30); 63 clips of 16-24 s


class HeldOut(NamedTuple):
    folder: Path
    seed: int
    minutes: float
    clips: list[Clip]     # every clip of the folder, sorted by id
    wavs: list[Path]      # their wav files (what evaluate.score reads the onsets from)

    @property
    def seconds(self) -> float:
        return sum(len(c) for c in self.clips) / 30.0


def heldout_folder(seed: int = HELDOUT_SEED, minutes: float = HELDOUT_MINUTES, root: Path | None = None) -> Path:
    """Where the held-out corpus of (seed, minutes) is cached: ``.cache/heldout/seed<seed>_<minutes>min``."""
    from ._env import cache_dir

    return Path(root or cache_dir() / "heldout") / f"seed{int(seed)}_{minutes:g}min"


def _make(folder: Path, seed: int, minutes: float) -> None:
    """Write the corpus into a temporary sibling folder, then rename it: a run stopped half-way leaves no
    half corpus where the next run would take it for a whole one."""
    from .corpus import make_samples

    if seed == 0:
        raise DataError(folder, "seed", "a seed other than 0 (seed 0 is the training corpus, data_samples/)", seed)
    tmp = folder.with_name(folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    make_samples(tmp, seed=seed, minutes=minutes, overwrite=False, with_slice=False)
    tmp.rename(folder)


def heldout_set(seed: int = HELDOUT_SEED, minutes: float = HELDOUT_MINUTES, folder: Path | None = None) -> HeldOut:
    """The held-out corpus of (seed, minutes), made first if it is not cached; every clip loaded."""
    from .stage2 import checked_clip

    folder = Path(folder) if folder is not None else heldout_folder(seed, minutes)
    if not (folder / "train_test_split.csv").exists():
        _make(folder, seed, minutes)
    f = Beat2Folder(folder)
    ids = f.ids()
    if not ids:
        raise DataError(folder / "train_test_split.csv", "id", "at least one clip", "none")
    clips = [checked_clip(f.load(i)) for i in ids]
    return HeldOut(folder, int(seed), float(minutes), clips, [c.wav_path for c in clips])


def describe(h: HeldOut) -> dict:
    """What a results file stores about the set: enough to make it again."""
    from .paths import portable

    return {"folder": portable(h.folder), "generator_seed": h.seed, "minutes_asked": h.minutes,
            "clips": len(h.clips), "seconds": round(h.seconds, 1),
            "made_by": f"python -m m3g_lite make-samples DIR --seed {h.seed} --minutes {h.minutes:g} (every clip evaluated)"}


# ---- the evaluation over training seeds ------------------------------------------------------------
# Rows that depend on the predictor's training seed, run for every trained pair (M3G, single-granular), and
# rows that do not (the data, the tokenizer, the closed-form floors), run once. "M3G unfiltered" is left
# out: it is the M3G row without the low-pass, which notebook 07 studies on the shipped checkpoint.
PER_TRAINING_SEED = ("M3G", "M3G argmax", "single-granular", "mismatched audio")
ONCE = (GROUND_TRUTH, "reconstruction", "random tokens", RIDGE, TRAINING_MEAN)


def evaluate_training_seeds(pairs: dict[int, tuple], held: HeldOut, train_clips: list[Clip], gen_seeds: int = 5,
                            results=None, log=lambda msg: None) -> list[dict]:
    """Every row of :data:`PER_TRAINING_SEED` for each training seed of ``pairs`` ({seed: (M3G checkpoint,
    single-granular checkpoint)}) and the rows of :data:`ONCE`, on every clip of ``held`` at ``gen_seeds``
    generation seeds; each row gains ``train_seed`` (None for the rows run once).

    ``results``: a JSON-lines file each finished training seed appends its rows to, in one write; a
    training seed already in it is not run again (stop and resume).
    """
    from .stage2 import m3g_from_checkpoint

    done = read_jsonl(results) if results is not None else []
    have = {r["train_seed"] for r in done}
    rows = list(done)
    for s, (m3g_path, sg_path) in sorted(pairs.items()):
        if s in have:
            continue
        model, baseline = m3g_from_checkpoint(m3g_path), m3g_from_checkpoint(sg_path)
        new = evaluate_methods(held.clips, held.wavs, model, baseline, gen_seeds, PER_TRAINING_SEED, log=log)
        new = [{**r, "train_seed": s} for r in new]
        if None not in have:  # the rows run once: with the first training seed that runs
            once = evaluate_methods(held.clips, held.wavs, model, None, gen_seeds, ONCE, log=log,
                                    train_clips=train_clips)
            new += [{**r, "train_seed": None} for r in once]
            have.add(None)
        if results is not None:
            append_jsonl(results, new)
        rows += new
        have.add(s)
    return rows


def summarize_training_seeds(rows: list[dict], reference: str = "M3G") -> dict:
    """The table over training seeds. Each (row, training seed) is first averaged over its generation seeds,
    so a row's n is its number of training seeds (1 for the rows run once, whose ± is then 0) and its
    ± and Welch's p are over training seeds; each column of each row gets ``detectable``, the smallest
    difference from ``reference`` its seeds could detect (:func:`detectable_difference`).

    Returns {"summary": [...] (as :func:`m3g_lite.evaluate.summarize`, so format_table prints it),
    "per_training_seed": {row: {seed: {column: mean over generation seeds}}}, "sync_gap_vs_truth":
    {seed: M3G's Sync gap / the ground truth's}}.
    """
    cols = list(METRIC_TABLE)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["train_seed"]), []).append(r)
    collapsed, per_seed = [], {}
    for (method, s), rs in groups.items():
        means = {c: float(np.mean([r[c] for r in rs])) for c in cols if all(c in r for r in rs)}
        collapsed.append({"method": method, "seed": s, **means})
        per_seed.setdefault(method, {})[str(s)] = means
    summary = with_detectable(summarize(collapsed, reference=reference), reference)
    truth = per_seed.get(GROUND_TRUTH, {}).get("None", {}).get("Sync gap")
    ratio = {s: (v["Sync gap"] / truth if truth else None) for s, v in per_seed.get(reference, {}).items()}
    return {"summary": summary, "per_training_seed": per_seed, "sync_gap_vs_truth": ratio}


def fgd_small_sample(held: HeldOut, models: dict, vocab, k: int = 4, draws: int = 200, seed: int = 0) -> dict:
    """How often an evaluation on ``k`` clips ranks two models as the whole held-out set does, on FGD.

    ``models``: {name: M3G} (two of them). Each model generates every clip once (generation seed 0, the
    ``evaluate`` default policy); then ``draws`` random sets of ``k`` clips (without replacement, numpy seed
    ``seed``) are scored with the same features. Returns {"full": {name: FGD on every clip}, "k", "draws",
    "first_lower": fraction of the draws where the first model's FGD is the lower, "quantiles": {name:
    [5 %, 50 %, 95 %] of its FGD over the draws}}. The course's test split has k = 4 clips.
    """
    from .evaluate import generate_for
    from .feature_net import shipped_feature_net
    from .metrics import frechet_distance

    if len(models) != 2:
        raise ValueError(f"fgd_small_sample: two models to rank, got {len(models)}")
    net = shipped_feature_net()
    gt = [net.features(c.motion) for c in held.clips]
    gen = {n: [net.features(generate_for(m, c, vocab, 0)) for c in held.clips] for n, m in models.items()}
    cat = np.concatenate
    full = {n: frechet_distance(cat(gt), cat(g)) for n, g in gen.items()}
    rng = np.random.default_rng(seed)
    values = {n: [] for n in models}
    for _ in range(draws):
        idx = rng.choice(len(held.clips), k, replace=False)
        for n, g in gen.items():
            values[n].append(frechet_distance(cat([gt[i] for i in idx]), cat([g[i] for i in idx])))
    a, b = list(models)
    return {"full": full, "k": k, "draws": draws,
            "first_lower": float(np.mean(np.array(values[a]) < np.array(values[b]))),
            "quantiles": {n: [float(q) for q in np.quantile(v, [0.05, 0.5, 0.95])] for n, v in values.items()}}


def tokenizer_ceiling(held: HeldOut, tokenizers: dict) -> list[dict]:
    """Each tokenizer's own reconstruction of every held-out clip, scored as generation is: the best any
    predictor on that tokenizer could reach. ``tokenizers``: {name: PartTokenizers}; each is scored decoded with
    the low-pass generation uses (``DECODE_SIGMA``) and without it (the paper's decoding). Rows as
    :func:`m3g_lite.evaluate.score`'s, with "tokenizer" and "decode_sigma"."""
    from .evaluate import score
    from .smoothing import DECODE_SIGMA

    gt = [c.motion for c in held.clips]
    rows = []
    for name, tok in tokenizers.items():
        for sigma in (DECODE_SIGMA, 0.0):
            gen = [tok.reconstruct(m, sigma=sigma) for m in gt]
            r = score(gt, gen, held.wavs)
            rows.append({"tokenizer": name, "decode_sigma": sigma,
                         **{k: v for k, v in r.items() if k in METRIC_TABLE}})
    return rows


def swap_part(base, other, part: str):
    """``base`` with one body part's joints taken from ``other`` (same length): the part's axis-angles (its
    joints of :data:`m3g_lite.skeleton.PARTS`), and with them the translation for "lower" and the expression
    coefficients for "face"; "none" swaps the joints no part owns (the eyes). A Motion."""
    import dataclasses

    from .skeleton import NUM_JOINTS, PARTS

    joints = [j for j in range(NUM_JOINTS) if not any(j in js for js in PARTS.values())] if part == "none" \
        else list(PARTS[part])
    poses = base.poses.copy()
    poses[:, joints] = other.poses[:, joints]
    return dataclasses.replace(base, poses=poses, trans=other.trans if part == "lower" else base.trans,
                               expressions=other.expressions if part == "face" else base.expressions)


def fgd_by_part(held: HeldOut, tokenizer, sigma: float = 0.0) -> dict:
    """What FGD's feature network reacts to in a tokenizer's reconstruction: FGD against the held-out clips of
    the clips with *one* part replaced by its reconstruction (:func:`swap_part`, for each part and for the
    joints of no part), of the whole reconstruction, and of the clips low-passed as generation decodes
    (``DECODE_SIGMA``: what smoothing alone costs). ``tokenizer``: a PartTokenizers, decoded at ``sigma``.
    Returns {row: FGD}; the rows' parts do not add up exactly (FGD is not additive), but the largest one
    says where the distance lives."""
    import torch

    from .feature_net import shipped_feature_net
    from .metrics import frechet_distance
    from .motion import PART_NAMES, Motion
    from .smoothing import DECODE_SIGMA, smooth_time

    net = shipped_feature_net()
    gt = [c.motion for c in held.clips]
    rec = [tokenizer.reconstruct(m, sigma=sigma) for m in gt]
    real = np.concatenate([net.features(m) for m in gt])

    def fgd(motions) -> float:
        return float(frechet_distance(real, np.concatenate([net.features(m) for m in motions])))

    def low_passed(m):
        f = smooth_time(torch.from_numpy(m.to_features()), DECODE_SIGMA).numpy()
        return Motion.from_features(f, betas=m.betas)

    out = {f"{p} only": fgd([swap_part(g, r, p) for g, r in zip(gt, rec)]) for p in (*PART_NAMES, "none")}
    out["every part"] = fgd(rec)
    out["ground truth low-passed"] = fgd([low_passed(m) for m in gt])
    return out


def face_gain_effect(held: HeldOut, model, vocab) -> dict:
    """The face MSE over every held-out clip of ``model`` read out with its channel gains (as generation does)
    and without them (the plain expected code, :func:`m3g_lite.face_readout.without_gains`): {"gains",
    "plain"}. Generation seed 0: the face does not depend on it."""
    from .evaluate import generate_for
    from .face_readout import without_gains
    from .metrics import face_mse

    gt = [c.motion for c in held.clips]
    return {name: face_mse(gt, [generate_for(m, c, vocab, 0) for c in held.clips])
            for name, m in (("gains", model), ("plain", without_gains(model)))}

