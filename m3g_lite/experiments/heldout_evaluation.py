"""The evaluation on the held-out corpus (:mod:`m3g_lite.heldout`), over training seeds, and what explains it.

``python scripts/experiments/heldout_evaluation.py`` runs it and writes ``results/evaluation_heldout.json``
(notebook 07 reads it):

- :func:`run` (run: one JSON line per method and seed, resumable) and
  :func:`summarize` (summarise: mean ± std over training seeds, Welch's test against M3G,
  the smallest difference each column can detect at these seeds);
- :func:`fgd_small_sample`: FGD on as few clips as the shipped corpus's test split holds, drawn many times;
- :func:`tokenizer_ceiling`: each tokenizer's own reconstruction, the best a predictor on it can score;
- :func:`fgd_by_part` (with :func:`swap_part`): what FGD reacts to, one body part reconstructed at a time;
- :func:`face_gain_effect`: each M3G's face with and without the read-out's channel gains.

Shapes: T frames.
"""
from __future__ import annotations

import numpy as np

from ..data import Clip
from ..evaluate import GROUND_TRUTH, METRIC_TABLE, RIDGE, TRAINING_MEAN, evaluate_methods, with_detectable
from ..evaluate import summarize as summarize_columns  # this module's own summarize is the training seeds'
from ..fileio import append_jsonl, read_jsonl
from ..heldout import HeldOut

__all__ = ["PER_TRAINING_SEED", "ONCE", "run", "summarize", "fgd_small_sample",
           "tokenizer_ceiling", "swap_part", "fgd_by_part", "face_gain_effect"]


# Rows that depend on the predictor's training seed, run for every trained pair (M3G, single-granular), and
# rows that do not (the data, the tokenizer, the closed-form floors), run once. "M3G unfiltered" is left
# out: it is the M3G row without the low-pass, which notebook 07 studies on the shipped checkpoint.
PER_TRAINING_SEED = ("M3G", "M3G argmax", "single-granular", "mismatched audio")
ONCE = (GROUND_TRUTH, "reconstruction", "random tokens", RIDGE, TRAINING_MEAN)


def run(pairs: dict[int, tuple], held: HeldOut, train_clips: list[Clip], gen_seeds: int = 5,
        results=None, log=lambda msg: None) -> list[dict]:
    """Every row of :data:`PER_TRAINING_SEED` for each training seed of ``pairs`` ({seed: (M3G checkpoint,
    single-granular checkpoint)}) and the rows of :data:`ONCE`, on every clip of ``held`` at ``gen_seeds``
    generation seeds; each row gains ``train_seed`` (None for the rows run once).

    ``results``: a JSON-lines file each finished training seed appends its rows to, in one write; a
    training seed already in it is not run again (stop and resume).
    """
    from ..stage2 import m3g_from_checkpoint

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


def summarize(rows: list[dict], reference: str = "M3G") -> dict:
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
    summary = with_detectable(summarize_columns(collapsed, reference=reference), reference)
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
    from ..evaluate import generate_for
    from ..feature_net import shipped_feature_net
    from ..metrics import frechet_distance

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
    from ..evaluate import score
    from ..smoothing import DECODE_SIGMA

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

    from ..skeleton import NUM_JOINTS, PARTS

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

    from ..feature_net import shipped_feature_net
    from ..metrics import frechet_distance
    from ..motion import PART_NAMES, Motion
    from ..smoothing import DECODE_SIGMA, smooth_time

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
    from ..evaluate import generate_for
    from ..face_readout import without_gains
    from ..metrics import face_mse

    gt = [c.motion for c in held.clips]
    return {name: face_mse(gt, [generate_for(m, c, vocab, 0) for c in held.clips])
            for name, m in (("gains", model), ("plain", without_gains(model)))}

