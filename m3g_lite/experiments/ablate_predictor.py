"""Generation ablations: the paper's Table 3 and the lower half of its Table 2, in miniature.

``python -m m3g_lite ablate-predictor --data DIR`` trains predictors and scores what they generate
on the folder's test split, with the columns of :mod:`m3g_lite.evaluate` (FGD, BC, Diversity, face
MSE, LVD) and its paired ones (Sync, Sync gap, Accel). Two kinds of row:

- **predictor ablations** (:data:`m3g_lite.stage2.ABLATIONS`): the full predictor and each of
  Table 3's predictor switches turned off, all on one tokenizer (``tokenizer``: the shipped one by default,
  which results/predictor_ablation*.jsonl were run on; each row names it, ``tokenizer_id``);
- **deviations** (:data:`m3g_lite.stage2.DEVIATIONS`): the full predictor with one of m3g_lite's
  listening changes turned on (a frame-wise audio path into the body stream, seed-frame dropout);
- **tokenizer rows** (:data:`TOKENIZER_ROWS`): the full predictor trained on another tokenizer of
  the sweep (``scripts/experiments/tokenizer_sweep.sh`` keeps them in ``.cache/sweep``): ``no-transtcn`` is
  Table 3's "w/o TransTCN" (the MGVQ-VAE with a plain TCN decoder), ``G=1`` .. ``G=5`` are
  Table 2's generation half (the number of granularities). They are all sweep seed 0, and so is
  ``G=4``: compare ``no-transtcn`` with ``G=4`` (same tokenizer seed, one change), and ``G=4``
  with ``full`` (in the stored rows, whose tokenizer was sweep seed 1) to see what the tokenizer's seed alone does.

Every row decodes its tokens as the paper does (no low-pass: ``decode_sigma=0``, so its Accel column
reads about 2x, where ``evaluate``'s M3G row, filtered, reads about 1.3x). Every row is trained like
the shipped predictor (1000 steps, batch 32; at 300 steps the full model's
motion does not yet follow its speech: its paired columns sit at their floor, notebook 07), at
training seeds 0..seeds-1, and each trained model generates at generation
seeds 0..gen_seeds-1 (the paper: 5 runs). The unit of the Welch test against ``full`` is the
training seed (its generation seeds averaged first): seeds of one model are not independent
models. The paired gap test pools clips x generation seeds x training seeds.

Runs go seed by seed (every row of training seed 0 first), so a run stopped early stays balanced;
``results`` is a JSON-lines file each finished (row, training seed) appends to, and a rerun skips
what is there.

Under the trained rows the table prints three deterministic ones, trained on nothing
(:func:`baseline_rows`, seconds, not saved to ``results``): the ground truth (the target of BC and
Diversity), :mod:`m3g_lite.evaluate`'s learned floor "ridge from audio" (a ridge regression from
the full predictor's audio columns to the pose and face, fitted on the training clips) and the
training-mean statue. A column where ``full`` does not beat the ridge is marked under the table.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..checkpoint import load_checkpoint, weights_id
from ..evaluate import (CHECKPOINTS, GROUND_TRUTH, METRICS, PAIRED, RIDGE, TRAINING_MEAN, fit_floor_rows, generate_for,
                       held_out, paired_gap_test, score, test_clips, with_detectable)
from ..evaluate import summarize as summarize_columns  # this module's own summarize is the ablation's
from ..fileio import append_jsonl, atomic_write, read_jsonl
from ..stage2 import ABLATIONS, DEVIATIONS, PREDICTOR_STEPS

__all__ = ["ROWS", "TOKENIZER_ROWS", "BASELINE_ROWS", "SWEEP_DIR", "run", "load",
           "baseline_rows", "summarize", "significant_differences"]

SWEEP_DIR = Path(".cache/sweep")
# row name -> the sweep checkpoint its predictor is trained on (m3g_lite.experiments.ablate_tokenizer.run's names)
TOKENIZER_ROWS = {
    "no-transtcn": "tcn-decoder_G4_seed0.pt",  # Table 3: w/o TransTCN
    "G=1": "mgvqvae_G1_seed0.pt",  # Table 2, generation half; G=1 is the VQ-VAE bit for bit (notebook 04)
    "G=2": "mgvqvae_G2_seed0.pt",
    "G=3": "mgvqvae_G3_seed0.pt",
    "G=4": "mgvqvae_G4_seed0.pt",
    "G=5": "mgvqvae_G5_seed0.pt",
}

# Every row, in the order a training seed runs them: Table 3's predictor switches, the named deviations
# (m3g_lite.stage2.DEVIATIONS: does the body hear the speech better?), then the tokenizer rows.
ROWS = (*ABLATIONS, *DEVIATIONS, *TOKENIZER_ROWS)
# The deterministic rows printed under the trained ones (baseline_rows): no training, one run each.
BASELINE_ROWS = (GROUND_TRUTH, RIDGE, TRAINING_MEAN)


def load(path, steps: int | None = None, gen_seeds: int | None = None) -> list[dict]:
    """The finished rows of a results file: a (row, training seed) counts once every generation seed
    0..gen_seeds-1 is there (default: as many as the file's most complete run has); a run redone after a
    kill replaces its earlier half. ``steps``: keep only runs of that many training steps."""
    rows = [r for r in read_jsonl(path) if steps is None or r.get("steps") == steps]
    if gen_seeds is None:
        gen_seeds = 1 + max((r["gen_seed"] for r in rows), default=0)
    last = {(r["ablation"], r["seed"], r["gen_seed"]): r for r in rows if r["gen_seed"] < gen_seeds}
    done = {(a, s) for a, s, g in last if g == gen_seeds - 1}
    return [r for (a, s, g), r in last.items() if (a, s) in done]


# The tokenizer every row of results/predictor_ablation*.jsonl without a "tokenizer_id" was trained on:
# checkpoints/tokenizer_mgvqvae.pt as shipped then (mgvqvae, seed 1; checkpoint.weights_id of its weights). A resume
# against another tokenizer is refused, so one results file never mixes two (the first rows named only the file);
# a re-shipped tokenizer starts a new file.
LEGACY_TOKENIZER_ID = "cb1533662702"


def _row_tokenizer(r: dict) -> str | None:
    """The tokenizer id a stored row was trained on (None: a sweep row written before rows named it)."""
    return r.get("tokenizer_id", None if r["ablation"] in TOKENIZER_ROWS else LEGACY_TOKENIZER_ID)


def run(root, rows=None, steps: int = PREDICTOR_STEPS, seeds: int = 3, gen_seeds: int = 5,
        batch_size: int = 32, threads: int = 1, tokenizer=CHECKPOINTS / "tokenizer_mgvqvae.pt",
        sweep_dir=SWEEP_DIR, results: str | Path | None = None, heldout=None,
        save_dir: str | Path | None = None, log=lambda msg: None) -> list[dict]:
    """Train and score every (row, training seed); returns one dict per (row, training seed, generation
    seed): {"ablation", "seed", "gen_seed", "tokenizer", "steps", "train_seconds", "test_set", the METRICS and
    PAIRED columns, per-clip values, "token_accuracy"}.

    ``heldout`` (:func:`m3g_lite.heldout.heldout_set`): score on every clip of that corpus instead of the
    folder's test split ("test_set" says which). ``save_dir``: keep each trained model there
    (``<row>_seed<s>.pt``) and load it instead of training where it is already there, so a later change
    to how generation reads the tokens re-scores the rows without training them again.
    """
    import torch

    from ..errors import DataError
    from ..stage2 import predictor_data, token_accuracy

    rows = list(rows or ROWS)
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        raise ValueError(f"unknown ablation rows {unknown}; choose from {list(ROWS)}")
    tok_paths = {r: Path(sweep_dir) / TOKENIZER_ROWS[r] if r in TOKENIZER_ROWS else Path(tokenizer) for r in rows}
    missing = {r: p for r, p in tok_paths.items() if not p.exists()}
    if missing:  # before any training: a missing sweep checkpoint should not cost an hour first
        r, p = next(iter(missing.items()))
        raise DataError(p, "file", f"the tokenizer of row {r!r} (bash scripts/experiments/tokenizer_sweep.sh writes it)",
                        "no such file")
    tok_ids = {r: weights_id(load_checkpoint(p).model_state) for r, p in tok_paths.items()}
    torch.set_num_threads(threads)
    if heldout is None:
        clips, wavs, how = test_clips(root)
        test_set = f"{Path(root).name} test split: {how}"
    else:
        clips, wavs = heldout.clips, heldout.wavs
        test_set = _heldout_name(heldout)
    path = Path(results) if results is not None else None
    out = load(path, steps, gen_seeds) if path is not None else []
    allowed = {test_set} | ({None} if heldout is None else set())  # None: rows from before rows named their set
    bad = [r for r in out if r.get("test_set") not in allowed]
    if bad:  # one test set per results file: a mixed table would average different clips
        raise DataError(path, "test_set", f"rows scored on {test_set!r}",
                        bad[0].get("test_set") or "rows of the folder's test split")
    stale = [r for r in out if r["ablation"] in tok_ids and _row_tokenizer(r) not in (None, tok_ids[r["ablation"]])]
    if stale:  # one tokenizer per row and file: rows trained on another would be read as this one's
        r = stale[0]
        raise DataError(path, "tokenizer_id", f"rows trained on {tok_paths[r['ablation']]} (weights "
                        f"{tok_ids[r['ablation']]}); write a new results file for another tokenizer",
                        f"row {r['ablation']!r} seed {r['seed']} trained on weights {_row_tokenizer(r)}")
    done = {(r["ablation"], r["seed"]) for r in out}
    data = predictor_data(root)
    vocab = data.train.vocab
    gt = [c.motion for c in clips]
    for s in range(seeds):
        for name in rows:
            if (name, s) in done:
                continue
            model, seconds = _trained(name, s, data, tok_paths[name], tok_ids[name], steps, batch_size, threads,
                                      save_dir)
            acc = token_accuracy(model, data.val)
            new = []
            for g in range(gen_seeds):
                # decode_sigma 0: every row decodes as the paper does. The low-pass of m3g_lite.smoothing
                # changes no token and moves every row's Accel alike; rows run before it existed stay comparable.
                gen = [generate_for(model, c, vocab, g, decode_sigma=0.0) for c in clips]
                new.append({"ablation": name, "seed": s, "gen_seed": g, "tokenizer": tok_paths[name].name,
                            "tokenizer_id": tok_ids[name], "steps": steps, "train_seconds": seconds,
                            "test_set": test_set, "token_accuracy": acc, **score(gt, gen, wavs)})
            out += new
            if path is not None:
                append_jsonl(path, new)  # appended whole: a kill loses at most this (row, seed)
            log(f"{name} seed {s}: " + ", ".join(f"{k} {np.mean([r[k] for r in new]):.4g}" for k in (*METRICS, *PAIRED))
                + f" ({seconds} s)")
    return [r for r in out if r["ablation"] in rows and r["seed"] < seeds]


def _heldout_name(h) -> str:
    return f"held-out corpus: generator seed {h.seed}, {len(h.clips)} clips, {h.seconds:.0f} s"


def _trained(name: str, seed: int, data, tokenizer: Path, tokenizer_id: str, steps: int, batch_size: int,
             threads: int, save_dir) -> tuple:
    """(model, training seconds) of one (row, training seed): loaded from ``save_dir`` where a finished run
    on the same tokenizer (``tokenizer_id``) is kept there, else trained (and kept there, written whole at the
    end, when ``save_dir`` is given)."""
    from ..stage1 import tokenizers_from_checkpoint
    from ..stage2 import ablation_config, m3g_from_checkpoint, train_predictor
    from ..train import TrainConfig

    ck = Path(save_dir) / f"{name}_seed{seed}.pt" if save_dir is not None else None
    done = ck.with_suffix(".json") if ck is not None else None  # written after the checkpoint: the run finished
    note = json.loads(done.read_text()) if done is not None and done.exists() else None
    if note is not None and note.get("tokenizer_id", LEGACY_TOKENIZER_ID) == tokenizer_id and ck.exists() \
            and load_checkpoint(ck).step == steps:  # kept on another tokenizer: trained again, on this one
        return m3g_from_checkpoint(ck), note["train_seconds"]
    config = ablation_config("full" if name in TOKENIZER_ROWS else name)
    cfg = TrainConfig(steps=steps, batch_size=batch_size, seed=seed, threads=threads, log_every=steps)
    if ck is not None:
        ck.parent.mkdir(parents=True, exist_ok=True)
        ck.unlink(missing_ok=True)  # a run killed after its save but before its note: train it again, whole
    model, res = train_predictor(data, tokenizers_from_checkpoint(tokenizer), config, cfg, checkpoint=ck,
                                 progress=False)
    seconds = round(res.seconds, 1)
    if done is not None:
        with atomic_write(done, "w") as f:
            f.write(json.dumps({"row": name, "seed": seed, "steps": steps, "train_seconds": seconds,
                                "tokenizer": Path(tokenizer).name, "tokenizer_id": tokenizer_id}))
    return model, seconds


def baseline_rows(root, rows=BASELINE_ROWS, heldout=None) -> list[dict]:
    """The deterministic rows of the ablation's table on the folder's test split (or every clip of
    ``heldout``), one run each, in the results' layout: {"ablation", "seed": 0, "gen_seed": 0, the METRICS
    and PAIRED columns, per-clip values}.

    The ridge reads the full predictor's audio columns (``ablation_config("full").audio_dim``) and, like
    the training mean, is fitted on the training clips of the same split. A few seconds: nothing trains.
    """
    from ..stage2 import ablation_config

    unknown = [r for r in rows if r not in BASELINE_ROWS]
    if unknown:
        raise ValueError(f"unknown baseline rows {unknown}; choose from {list(BASELINE_ROWS)}")
    data, wavs = held_out(root)
    clips = data.test if heldout is None else heldout.clips
    wavs = wavs if heldout is None else heldout.wavs
    gt = [c.motion for c in clips]
    floors = fit_floor_rows(rows, train_clips=data.train.clips, audio_dim=ablation_config("full").audio_dim)
    out = []
    for name in rows:
        gen = gt if name == GROUND_TRUTH else [floors[name](c) for c in clips]
        out.append({"ablation": name, "seed": 0, "gen_seed": 0, **score(gt, gen, wavs)})
    return out


def summarize(rows: list[dict], baselines: list[dict] | None = None) -> dict:
    """{"summary": mean ± std over training seeds (generation seeds averaged first) with Welch's p against
    "full" and the smallest difference from "full" the seeds could detect (``detectable``), per row;
    "gap_tests": :func:`m3g_lite.evaluate.paired_gap_test` per row over every clip x generation seed x
    training seed}.

    ``baselines`` (:func:`baseline_rows`): deterministic rows appended to the summary (n = 1, std 0,
    no p), not to the gap tests, so the table prints them, and the ridge check, under the trained rows.
    """
    per_model: dict[tuple, list[dict]] = {}
    for r in [*rows, *(baselines or [])]:
        per_model.setdefault((r["ablation"], r["seed"]), []).append(r)
    means = [{"ablation": a, "seed": s, **{m: float(np.mean([r[m] for r in rs])) for m in (*METRICS, *PAIRED)}}
             for (a, s), rs in per_model.items()]
    names = list(dict.fromkeys(r["ablation"] for r in rows))
    gaps = [paired_gap_test(rows, n, key="ablation") for n in names
            if sum(len(r.get("gap_per_clip", [])) for r in rows if r["ablation"] == n) >= 2]
    summary = with_detectable(summarize_columns(means, reference="full", key="ablation"), "full", key="ablation")
    return {"summary": summary, "gap_tests": gaps}


def significant_differences(summary: list[dict], columns=("FGD", "Diversity", "MSE", "LVD", *PAIRED)) -> list[str]:
    """One line per (row, column) of :func:`summarize`'s summary whose Welch p against "full" is below
    0.05, saying which way it goes: better or worse by the column's arrow (Accel: closer to the data's 1).
    BC is left out by default: jitter raises it (notebook 07, section 2), so higher is not better there."""
    from ..evaluate import HIGHER_IS_BETTER

    full = next((e for e in summary if e["ablation"] == "full"), None)
    out = []
    for e in summary if full is not None else []:  # no full row yet: nothing to compare with
        if e["ablation"] == "full":
            continue
        for m in columns:
            p = e.get(m, {}).get("p_vs_full")
            if p is None or p >= 0.05:
                continue
            if HIGHER_IS_BETTER[m] is None:
                improves = abs(np.log(e[m]["mean"])) < abs(np.log(full[m]["mean"]))
            else:
                improves = (e[m]["mean"] > full[m]["mean"]) == HIGHER_IS_BETTER[m]
            out.append(f"{e['ablation']}: {m} significantly {'better' if improves else 'worse'} than full "
                       f"({e[m]['mean']:.4g} vs {full[m]['mean']:.4g}, p = {p:.2g})")
    return out

