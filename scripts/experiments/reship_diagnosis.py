"""Why the predictor stops following the speech on the TCN-decoder tokenizer (issues 30 and 31; notebook 04).

Issue 31's recipe search found one tokenizer recipe whose every upper and hands series carries information
in 5 of 5 seeds: the "w/o TransTCN" decoders (stage1 variant ``tcn-decoder``). Before it replaces the shipped
tokenizer, the predictor built on it has to pass issue 30's must-shows. Trained with the shipped predictor
recipe (1000 steps, batch 32, one thread) on that tokenizer (seed 0, the recipe of scripts/recipes/train_checkpoints.sh
with ``--variant tcn-decoder --seed 0``), it does not: its motion stops following the speech. This script
measures that and the candidate cures, one row per (predictor row, training seed), on the 16-minute held-out
corpus (m3g_lite.heldout, generator seed 1, every clip), each trained model generating at --gen-seeds
generation seeds with evaluate's default decoding (the low-pass on, as the "M3G" row of the evaluation):

    full         the shipped predictor recipe, unchanged
    frame-audio  + each frame's fused audio added to the body stream (m3g_lite.stage2.DEVIATIONS; Eq. 9 alone
                 lets the body hear the speech through one cross-attention whose queries carry only position)
    step-views   the Eq. 12 TCN views with each scaled conv's Adam step x ks (tcn.INITS "compensated-step": the
                 cure of notebook 04's Eq. 6 finding; does a slowly learning coarse view starve the coarse heads?)
    single-granular frame-audio
                 frame-audio on the shipped VQ-VAE (checkpoints/tokenizer_vqvae.pt): the baseline a re-shipped
                 M3G would be compared with, if frame-audio became the predictor's default
    tcn-hands    the shipped predictor recipe on a bundle whose hands decode with TCNs (the part whose series die
                 under TransTCN) and whose other parts keep the shipped TransTCN decoders, seed 0
    part-recipes the shipped predictor recipe on stage1's ``part-recipes`` bundle at seed 0, each part trained
                 on its own (m3g_lite.stage1.train_parts): the re-ship candidate of issue 31 item 4
    part-recipes-transtcn-face
                 the same with the face's TransTCN decoders (the mgvqvae face): the first candidate, whose face
                 MSE missed issue 30's bar (why part-recipes' face decodes with TCNs)
    tuned-tcn-face
                 part-recipes with part-tuned's hands (TransTCN, dropout 0.75): do the hands' TCN decoders cost
                 the predictor a real voice?
    mgvqvae-alone
                 the shipped recipe (mgvqvae) with each part trained on its own (train-tokenizer without --joint),
                 seed 0: does training the parts alone cost it?
    mgvqvae-joint
                 the shipped recipe and rule (--joint) at seed 0, the seed the rule passed over (its hands'
                 8-frame series is dead): mgvqvae-alone's control at the same tokenizer seed
    mgvqvae-joint seed2 (3, 4)
                 the shipped command (--joint) at tokenizer seeds 2-4: with seed 0 (mgvqvae-joint) and the shipped
                 seed 1 ("shipped"), how often does a draw of the shipped recipe give a predictor that follows a
                 real voice (issue 30's must-show)? The rate that decides whether one seed can ship with no rule

Rows go to results/reship_diagnosis.jsonl (a rerun skips the rows there; the ground truth's own row and each
tokenizer's health row, its series' freeze ratios on the corpus's test and val clips, are written once). Models are kept in .cache/reship_diagnosis/ (the tokenizer too), trained here where missing.

    .venv/bin/python scripts/experiments/reship_diagnosis.py [--rows full frame-audio] [--seeds 0 1 2] [--gen-seeds 3]
        [--real-speech-only | --audio-only | --matched]

``--audio-only`` scores every kept model (and the shipped ones) on the same corpus from its audio alone (no
words: the input the real-speech test gives, whose recordings come without transcripts), one row "audio only
ROW" per model at generation seeds 0 .. --gen-seeds - 1: does a model that loses a real voice lose the corpus's
voices too once their words are gone?

``--matched`` asks whether the levels of a real voice are what the predictors miss: each kept model of --rows x
--seeds (trained here where its cache is gone) and the shipped ones take the real-speech test twice, on the
recordings' own features and with their onset and amplitude remapped by rank onto the training corpus's
(:func:`level_matcher`: the timing kept, the levels the corpus's); one row "corpus levels ROW" per model, and
one "audio rhythm" row: the onset peaks and pauses a second of the real recordings and of the training clips.

Each kept model also gets a "real speech ROW" row: issue 30's real-speech must-show (5 recordings of a real
reader, m3g_lite.experiments.human_speech), next to the shipped recipe's training seeds (row "shipped").
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from m3g_lite.evaluate import METRICS, PAIRED, generate_for, score  # noqa: E402
from m3g_lite.experiments import human_speech  # noqa: E402
from m3g_lite.paths import CHECKPOINTS, portable  # noqa: E402
from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.heldout import heldout_set  # noqa: E402
from m3g_lite.experiments.sweep_health import held_out_clips, run_health  # noqa: E402
from m3g_lite.stage1 import (TOKENIZER_STEPS, tokenizer_data, tokenizers_from_checkpoint,  # noqa: E402
                             train_parts, train_tokenizers, variant_config)
from m3g_lite.part_tokenizers import PartTokenizers  # noqa: E402
from m3g_lite.stage2 import (PREDICTOR_STEPS, ablation_config, m3g_from_checkpoint, predictor_data,  # noqa: E402
                             train_predictor)
from m3g_lite.checkpoint import load_checkpoint
from m3g_lite.train import TrainConfig, train  # noqa: E402

OUT = ROOT / "results" / "reship_diagnosis.jsonl"
KEEP = ROOT / ".cache" / "reship_diagnosis"
FRAME = {"body_audio": "attention+frame"}
ROWS = {"full": ("tcn-decoder", {}), "frame-audio": ("tcn-decoder", FRAME),  # row: (tokenizer, predictor overrides)
        "step-views": ("tcn-decoder", {"tcn_init": "compensated-step"}),
        "single-granular frame-audio": ("vqvae", FRAME), "tcn-hands": ("tcn-hands", {}),
        "part-recipes": ("part-recipes", {}), "part-recipes-transtcn-face": ("part-recipes-transtcn-face", {}),
        "tuned-tcn-face": ("tuned-tcn-face", {}), "mgvqvae-alone": ("mgvqvae-alone", {}),
        "mgvqvae-joint": ("mgvqvae-joint", {}),
        **{f"mgvqvae-joint seed{s}": (f"mgvqvae-joint seed{s}", {}) for s in (2, 3, 4)}}
# tokenizers at another seed than 0: name -> (the tokenizer's recipe name, its training seed)
DRAWS = {f"mgvqvae-joint seed{s}": ("mgvqvae-joint", s) for s in (2, 3, 4)}
# tokenizers whose parts each train on its own (stage1.train_parts): name -> (the variant of the body parts, the face's)
PARTS_ALONE = {"part-recipes": ("part-recipes", "part-recipes"), "part-recipes-transtcn-face": ("part-recipes", "mgvqvae"),
               "tuned-tcn-face": ("tuned-tcn-face", "tuned-tcn-face"), "mgvqvae-alone": ("mgvqvae", "mgvqvae")}
# tokenizers trained as one model (--joint, the sweep's rule and the shipped command's): name -> variant
JOINT = {"tcn-decoder": "tcn-decoder", "mgvqvae-joint": "mgvqvae"}
TOKENIZERS = {"tcn-decoder": "tcn-decoder seed 0", "vqvae": "checkpoints/tokenizer_vqvae.pt",
              "tcn-hands": "TCN hands, TransTCN elsewhere, seed 0",
              "part-recipes": "part-recipes seed 0 (parts alone)",
              "part-recipes-transtcn-face": "part-recipes, TransTCN face, seed 0",
              "tuned-tcn-face": "tuned-tcn-face seed 0 (parts alone)",
              "mgvqvae-alone": "mgvqvae seed 0, parts alone",
              "mgvqvae-joint": "mgvqvae seed 0, trained jointly",
              **{f"mgvqvae-joint seed{s}": f"mgvqvae seed {s}, trained jointly" for s in (2, 3, 4)}}
HANDS_ONLY = KEEP / "tokenizer_tcn-hands_seed0.pt"


def tokenizer_path(name: str) -> Path:
    """The VQ-VAE: the shipped file. Every other tokenizer at seed 0 (or the seed :data:`DRAWS` gives), kept in
    KEEP and trained here where missing: as scripts/recipes/train_checkpoints.sh trains the shipped MGVQ-VAE
    (:data:`JOINT`), or part by part (:data:`PARTS_ALONE`); ``tcn-hands`` as its own bundle."""
    if name == "vqvae":
        return ROOT / "checkpoints" / "tokenizer_vqvae.pt"
    if name == "tcn-hands":  # per part: the hands' decoders as tcn-decoder's, every other part as mgvqvae's
        if not HANDS_ONLY.exists():
            HANDS_ONLY.parent.mkdir(parents=True, exist_ok=True)
            data = tokenizer_data(ROOT / "data_samples")
            cfg = TrainConfig(steps=TOKENIZER_STEPS, batch_size=32, seed=0, threads=1)
            torch.manual_seed(cfg.seed)  # as stage1.train_tokenizers builds a bundle
            tok = PartTokenizers(lambda p: variant_config("tcn-decoder" if p == "hands" else "mgvqvae", p, 4))
            tok.fit_stats([c.motion.to_features() for c in data.train.clips])
            train(tok, data.train, None, cfg, checkpoint=HANDS_ONLY, progress=False)
        return HANDS_ONLY
    name, seed = DRAWS.get(name, (name, 0))
    path = KEEP / f"tokenizer_{name}_seed{seed}.pt"  # train-tokenizer --variant V --seed S [--joint] makes the same file
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        cfg = TrainConfig(steps=TOKENIZER_STEPS, batch_size=32, seed=seed, threads=1)
        data = tokenizer_data(ROOT / "data_samples")
        if name in PARTS_ALONE:
            body, face = PARTS_ALONE[name]
            tok = PartTokenizers(lambda p: variant_config(face if p == "face" else body, p, 4))
            train_parts(tok, data, cfg, checkpoint=path)  # each part built, normalised and trained on its own
        else:
            train_tokenizers(data, JOINT[name], 4, cfg=cfg, checkpoint=path, progress=False, joint=True)
    return path


def trained(row: str, seed: int, data) -> tuple:
    path = KEEP / f"{row.replace(' ', '_')}_seed{seed}.pt"
    if path.exists() and load_checkpoint(path).step == PREDICTOR_STEPS:
        return m3g_from_checkpoint(path), None
    tokenizer, overrides = ROWS[row]
    config = dataclasses.replace(ablation_config("full"), **overrides)
    cfg = TrainConfig(steps=PREDICTOR_STEPS, batch_size=32, seed=seed, threads=1, save_every=100)
    model, res = train_predictor(data, tokenizers_from_checkpoint(tokenizer_path(tokenizer)), config, cfg,
                                 checkpoint=path, progress=False)
    return model, round(res.seconds, 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", nargs="+", default=None, choices=list(ROWS),
                    help="default: every row (with --matched: none, the shipped models alone)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--gen-seeds", type=int, default=3)
    ap.add_argument("--real-speech-only", action="store_true",
                    help="only the real-speech rows, of the models already kept (nothing is trained)")
    ap.add_argument("--audio-only", action="store_true",
                    help="only the audio-only rows (the corpus without its words), of the models already kept")
    ap.add_argument("--matched", action="store_true",
                    help="only the corpus-levels rows: the real-speech test on the voice's own and the corpus's levels")
    args = ap.parse_args()
    torch.set_num_threads(1)
    done = rows_done()
    if args.matched:
        matched(args.rows or [], args.seeds, done)
        return 0
    args.rows = args.rows or list(ROWS)
    if args.real_speech_only:
        real_speech(args.rows, args.seeds, done)
        return 0
    held = heldout_set()
    test_set = f"held-out corpus: generator seed {held.seed}, {len(held.clips)} clips, {held.seconds:.0f} s"
    gt = [c.motion for c in held.clips]
    if args.audio_only:
        if ("audio features", None) not in done:
            audio_features(held)
        audio_only(args.rows, args.seeds, done, held, test_set, args.gen_seeds)
        return 0
    if ("ground truth", None) not in done:
        s = score(gt, gt, held.wavs)
        append_jsonl(OUT, [{"row": "ground truth", "train_seed": None, "test_set": test_set,
                            **{k: s[k] for k in (*METRICS, *PAIRED)}}])
    data = predictor_data(ROOT / "data_samples")
    # Each tokenizer's own health, once: does every upper and hands series carry information (m3g_lite.experiments.sweep_health)?
    for key in dict.fromkeys(ROWS[r][0] for r in args.rows):
        if key == "vqvae" or (f"tokenizer {key}", None) in done:
            continue
        tok = tokenizers_from_checkpoint(tokenizer_path(key))
        health = {split: run_health(tok, held_out_clips(ROOT / "data_samples", split)) for split in ("test", "val")}
        append_jsonl(OUT, [{"row": f"tokenizer {key}", "train_seed": None, "tokenizer": TOKENIZERS[key],
                            "freeze": {sp: {p: h["freeze"] for p, h in hs.items()} for sp, hs in health.items()},
                            "jrmse": {sp: {p: h["jrmse"] for p, h in hs.items()} for sp, hs in health.items()}}])
    for seed in args.seeds:
        for row in args.rows:
            if (row, seed) in done:
                continue
            t0 = time.perf_counter()
            model, train_seconds = trained(row, seed, data)
            per = [score(gt, [generate_for(model, c, data.train.vocab, g) for c in held.clips], held.wavs)
                   for g in range(args.gen_seeds)]
            line = {"row": row, "train_seed": seed, "tokenizer": TOKENIZERS[ROWS[row][0]], "overrides": ROWS[row][1],
                    "steps": PREDICTOR_STEPS, "gen_seeds": args.gen_seeds, "test_set": test_set,
                    "train_seconds": train_seconds, "seconds": round(time.perf_counter() - t0, 1),
                    **{k: float(np.mean([p[k] for p in per])) for k in (*METRICS, *PAIRED)},
                    "sync_gap_per_gen_seed": [p["Sync gap"] for p in per]}
            append_jsonl(OUT, [line])
            print(json.dumps(line), flush=True)
    real_speech(args.rows, args.seeds, rows_done())  # read again: runs beside this one may have written some
    return 0


def rows_done() -> set:
    """(row, training seed) of every row of OUT."""
    return {(r["row"], r["train_seed"]) for r in read_jsonl(OUT)} if OUT.exists() else set()


def real_speech(rows, seeds, done) -> None:
    """Issue 30's real-speech must-show on every kept model (m3g_lite.experiments.human_speech: the shift test
    on 5 recordings of a real reader, 5 generation seeds each; >= 4 of 5 must pass), and on the shipped recipe's
    own training seeds (row "shipped": checkpoints/predictor_m3g.pt, .cache/train_seeds/ where there) and the
    shipped single-granular model's (row "shipped single-granular") for comparison; one row "real speech ROW"
    per model. Skipped, with a line, where the recordings are absent."""
    folder = human_speech.speech_folder()
    if not folder.is_dir():
        print(f"real speech: no recordings in {folder} (see ../shared/real_speech/README); skipped", file=sys.stderr)
        return
    for (row, seed), path in kept_models(rows, seeds, "real speech", done):
        name = f"real speech {row}"
        out = human_speech.run(folder, model=m3g_from_checkpoint(path), log=lambda m: None)
        recs = out["recordings"]
        line = {"row": name, "train_seed": seed, "checkpoint": portable(path), "passed": out["must_show"]["passed"],
                "of": len(recs), **{k: [r[k] for r in recs] for k in ("synchrony", "shifted_p95", "p")},
                "control_passed": out["control_mismatched_motion"]["passed"]}
        append_jsonl(OUT, [line])
        print(json.dumps(line), flush=True)


def level_matcher(clips):
    """The map of the --matched rows: each column the predictors read (onset, amplitude) remapped by its rank
    onto the pooled values of ``clips`` (quantile matching: the frame at the recording's q-th quantile gets the
    corpus's q-th quantile; tied frames share their middle rank), the other columns left as they are. Monotone
    per column, so every onset and pause keeps its time and only the levels change: the recording's quiet share
    and onset contrast become the corpus's."""
    from scipy.stats import rankdata

    ref = [np.sort(np.concatenate([c.audio[:, k] for c in clips]).astype(np.float64)) for k in (0, 1)]

    def remap(audio: np.ndarray) -> np.ndarray:  # (T, C) -> (T, C)
        out = np.array(audio, np.float32, copy=True)
        for k, values in enumerate(ref):
            out[:, k] = np.quantile(values, (rankdata(audio[:, k]) - 0.5) / len(audio))
        return out

    return remap


def audio_rhythm(folder, clips) -> None:
    """What a rank map keeps, measured: the rhythm of the real recordings and of the training clips, mean over
    recordings (clips) of the onset peaks a second (of the whole and of its speaking frames, those not quiet) and
    of the pauses (runs of quiet frames of >= 0.2 s) a second and their mean length. One row "audio rhythm",
    written once (with --matched)."""
    from scipy.signal import find_peaks

    from m3g_lite.motion import FPS

    mean, std = (v[0] for v in shipped_audio_norm())

    def stats(audios) -> dict:
        per = []
        for a in audios:  # (T, >=2): onset, amplitude
            # a peak: a local maximum of the normalised onset above 1 (one std over the training mean), >= 0.1 s
            # (3 frames) from the next: a choice, a rough syllable count
            peaks, _ = find_peaks((a[:, 0] - mean) / std, height=1.0, distance=3)
            quiet = quiet_frames(a)
            edges = np.flatnonzero(np.diff(np.r_[0, quiet.astype(np.int8), 0]))  # starts and ends of quiet runs
            runs = edges[1::2] - edges[::2]
            pauses = runs[runs >= round(0.2 * FPS)]  # a pause: >= 0.2 s quiet (a choice: shorter gaps are stops)
            seconds = len(a) / FPS
            per.append([len(peaks) / seconds, len(peaks) / max((~quiet).sum() / FPS, 1e-9), len(pauses) / seconds,
                        float(pauses.mean()) / FPS if len(pauses) else 0.0])
        m = np.mean(per, axis=0)
        return {"n": len(per), "onset_peaks_per_s": float(m[0]), "onset_peaks_per_speaking_s": float(m[1]),
                "pauses_per_s": float(m[2]), "mean_pause_s": float(m[3])}

    line = {"row": "audio rhythm", "train_seed": None, "real speech": stats(real_speech_audio(folder)),
            "training corpus": stats([c.audio for c in clips])}
    append_jsonl(OUT, [line])
    print(json.dumps(line), flush=True)


def matched(rows, seeds, done) -> None:
    """The "corpus levels ROW" rows (see the module docstring): per model, the real-speech test's passes,
    per-recording synchrony and p on the recordings' own levels and on the corpus's, the same recordings and
    generation seeds. Kept models of ``rows`` x ``seeds`` whose cache is gone are trained again first (the
    recipe is seeded; their "real speech" row says what the first training gave). Skipped where the recordings
    are absent."""
    folder = human_speech.speech_folder()
    if not folder.is_dir():
        print(f"corpus levels: no recordings in {folder}; skipped", file=sys.stderr)
        return
    data = predictor_data(ROOT / "data_samples")
    if ("audio rhythm", None) not in done:
        audio_rhythm(folder, data.train.clips)
    for row in rows:
        for seed in seeds:
            trained(row, seed, data)  # loads a finished kept model, trains a missing one
    # onto the training clips' levels: those the predictors learned from (the held-out corpus is the same
    # generator's: its quiet share, as audio_features counts it, is 42 %, the training clips' 41 %), both
    # columns at once
    remap = level_matcher(data.train.clips)
    for (row, seed), path in kept_models(rows, seeds, "corpus levels", done):
        model = m3g_from_checkpoint(path)
        out = {name: human_speech.run(folder, model=model, log=lambda m: None, audio_map=f)
               for name, f in (("own", None), ("corpus", remap))}
        line = {"row": f"corpus levels {row}", "train_seed": seed, "checkpoint": portable(path),
                **{f"{k}_{name}": ([r[k] for r in o["recordings"]] if k != "passed" else o["must_show"]["passed"])
                   for name, o in out.items() for k in ("passed", "synchrony", "p")}}
        append_jsonl(OUT, [line])
        print(json.dumps(line), flush=True)


def kept_models(rows, seeds, prefix: str, done) -> list[tuple[tuple[str, int], Path]]:
    """((row, training seed), checkpoint) of every finished model without a "PREFIX ROW" row yet: the shipped
    recipe's own training seeds (row "shipped": checkpoints/predictor_m3g.pt, .cache/train_seeds/ where there),
    the shipped single-granular model's, and the kept models of ``rows`` x ``seeds``."""
    models = {("shipped", 0): CHECKPOINTS / "predictor_m3g.pt",
              **{("shipped", s): ROOT / ".cache" / "train_seeds" / f"predictor_m3g_seed{s}.pt" for s in (1, 2)},
              ("shipped single-granular", 0): CHECKPOINTS / "predictor_vqvae.pt",
              **{("shipped single-granular", s): ROOT / ".cache" / "train_seeds" / f"predictor_vqvae_seed{s}.pt"
                 for s in (1, 2)},
              **{(r, s): KEEP / f"{r.replace(' ', '_')}_seed{s}.pt" for r in rows for s in seeds}}
    return [(key, path) for key, path in models.items() if (f"{prefix} {key[0]}", key[1]) not in done
            and path.exists() and load_checkpoint(path).step == PREDICTOR_STEPS]


# a quiet frame: amplitude below 5 % of its recording's loudest frame (a choice of this script, a rough pause count)
QUIET_FRACTION = 0.05


def quiet_frames(audio: np.ndarray) -> np.ndarray:
    """(T, >=2) frame features -> (T,) bool: the quiet frames (:data:`QUIET_FRACTION`)."""
    return audio[:, 1] < QUIET_FRACTION * audio[:, 1].max()


def real_speech_audio(folder) -> list[np.ndarray]:
    """The frame features (T, 5) of the real-speech test's recordings, as that test computes them."""
    from m3g_lite.audio import SAMPLE_RATE
    from m3g_lite.inputs import speech_inputs

    return [speech_inputs((r.samples, SAMPLE_RATE)).audio for r in human_speech.recordings(folder)]


def shipped_audio_norm() -> tuple[np.ndarray, np.ndarray]:
    """The shipped predictor's normalisation of onset and amplitude, (2,) mean and std: the training corpus's,
    the same for every predictor trained on data_samples/."""
    model = m3g_from_checkpoint(CHECKPOINTS / "predictor_m3g.pt")
    return model.audio_mean.double().numpy()[:2], model.audio_std.double().numpy()[:2]


def audio_features(held) -> None:
    """How the real reader's audio differs from the corpus's, as the predictor sees it: per recording (the
    real-speech test's 5) and per held-out clip, the share of quiet frames (:func:`quiet_frames`) and percentiles
    of the onset and amplitude columns after the shipped predictor's normalisation (:func:`shipped_audio_norm`);
    the mean over recordings (clips) of each. One row, written once
    (with --audio-only); skipped where the recordings are absent."""
    folder = human_speech.speech_folder()
    if not folder.is_dir():
        print(f"audio features: no recordings in {folder}; skipped", file=sys.stderr)
        return
    mean, std = shipped_audio_norm()

    def stats(audios) -> dict:
        per = []
        for a in audios:  # (T, >=2): onset, amplitude
            z = (np.asarray(a, np.float64)[:, :2] - mean) / std
            per.append([float(np.mean(quiet_frames(a))),
                        *np.percentile(z[:, 0], [50, 90, 99]), float(np.median(z[:, 1]))])
        m = np.mean(per, axis=0)
        return {"n": len(per), "quiet_share": float(m[0]), "onset_z_p50": float(m[1]), "onset_z_p90": float(m[2]),
                "onset_z_p99": float(m[3]), "amplitude_z_p50": float(m[4])}

    line = {"row": "audio features", "train_seed": None, "real speech": stats(real_speech_audio(folder)),
            "held-out corpus": stats([c.audio for c in held.clips])}
    append_jsonl(OUT, [line])
    print(json.dumps(line), flush=True)


def audio_only(rows, seeds, done, held, test_set: str, gen_seeds: int) -> None:
    """Each kept model on the held-out corpus from its audio alone (``vocab`` None: no words, the real-speech
    test's input), at generation seeds 0 .. gen_seeds - 1; one row "audio only ROW" per model. Its pair with
    the words is the model's corpus row (its first gen_seeds generation seeds: the same motion, as generation is
    seeded), or, for a model without one (the shipped ones), ``with_words_sync_gap_per_gen_seed`` here."""
    gt = [c.motion for c in held.clips]
    vocab = predictor_data(ROOT / "data_samples").train.vocab
    for (row, seed), path in kept_models(rows, seeds, "audio only", done):
        model = m3g_from_checkpoint(path)
        per = [score(gt, [generate_for(model, c, None, g) for c in held.clips], held.wavs) for g in range(gen_seeds)]
        line = {"row": f"audio only {row}", "train_seed": seed, "checkpoint": portable(path), "gen_seeds": gen_seeds,
                "test_set": test_set, **{k: float(np.mean([p[k] for p in per])) for k in (*METRICS, *PAIRED)},
                "sync_gap_per_gen_seed": [p["Sync gap"] for p in per]}
        if (row, seed) not in done:  # no corpus row of this model: its pair with the words, measured here
            line["with_words_sync_gap_per_gen_seed"] = [
                score(gt, [generate_for(model, c, vocab, g) for c in held.clips], held.wavs)["Sync gap"]
                for g in range(gen_seeds)]
        append_jsonl(OUT, [line])
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
