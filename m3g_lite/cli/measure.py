"""Measuring verbs: ``ablate-tokenizer``, ``sweep-health`` and ``series-spectrum`` (stage 1), ``evaluate`` and
``ablate-predictor`` (stage 2)."""
from __future__ import annotations

import sys

from ..evaluate import METHODS, PAIRED
from ..experiments.ablate_predictor import ROWS, SWEEP_DIR
from ..paths import CHECKPOINTS, portable
from ..stage1 import TOKENIZER_STEPS, VARIANTS
from ..stage2 import PREDICTOR_STEPS
from ..fileio import strict_json
from . import options
from . import values as V


def _log(args):
    """Progress lines on stderr, none with --json (stdout then holds exactly one JSON object)."""
    return (lambda *_: None) if getattr(args, "json", False) else (lambda msg: print(msg, file=sys.stderr, flush=True))


def _ablate_tokenizer(args) -> int:
    from ..experiments import ablate_tokenizer

    out = ablate_tokenizer.run(args.data, tuple(args.parts), tuple(args.granularities), tuple(args.variants), args.steps,
                       args.seeds, args.batch_size, args.threads, log=_log(args), results=args.results,
                       save_dir=args.save_dir)
    ref = ("mgvqvae", 4 if 4 in args.granularities else args.granularities[-1])
    out["summary"] = ablate_tokenizer.summarize(out["results"], reference=ref)
    out["reference"] = list(ref)
    if args.json:
        print(strict_json(out))
    else:
        print(f"data: {args.data} ({out['held_out']}); {args.steps} steps, {args.seeds} seeds")
        print(ablate_tokenizer.format_summary(out["summary"], out.get("floors")))
    return 0


def _sweep_health(args) -> int:
    import torch

    from ..experiments import sweep_health

    torch.set_num_threads(args.threads)
    rows = sweep_health.run(args.save_dir, args.data, args.results, tuple(args.splits), tuple(args.parts),
                        log=lambda msg: print(msg, file=sys.stderr, flush=True))
    for split in args.splits:
        print(f"{split} split:")
        print(sweep_health.format_summary(sweep_health.summarize(rows, split)))
    return 0


def _series_spectrum(args) -> int:
    import torch

    from ..spectrum import format_series_spectrum, series_spectrum
    from ..stage1 import tokenizer_data, tokenizers_from_checkpoint

    torch.set_num_threads(args.threads)
    tok = tokenizers_from_checkpoint(args.tokenizer)
    data = tokenizer_data(args.data)
    parts = [p for p in args.parts if p in tok.parts]
    spectra = [series_spectrum(tok, data.eval_motions, p) for p in parts]
    if args.json:
        print(strict_json({"data": portable(args.data), "held_out": data.how, "tokenizer": portable(args.tokenizer),
                          "parts": {s.part: {"frames_per_token": list(s.frames_per_token), "centroid_hz": s.centroids,
                                             "median_hz": s.medians, "data_centroid_hz": s.data_centroid,
                                             "data_median_hz": s.data_median, "frames": s.frames} for s in spectra}}))
    else:
        print(f"data: {args.data} ({data.how}); tokenizer {args.tokenizer}")
        for s in spectra:
            print(format_series_spectrum(s))
    return 0


def _evaluate(args) -> int:
    import torch

    from ..evaluate import evaluate_methods, format_table, held_out, summarize
    from ..stage2 import m3g_from_checkpoint

    torch.set_num_threads(args.threads)
    data, wavs = held_out(args.data, args.speakers)
    clips, how = data.test, data.how
    model = m3g_from_checkpoint(args.checkpoint)
    # the shipped baseline may be absent (its row is then skipped); a path given on the command line exists
    shipped = CHECKPOINTS / "predictor_vqvae.pt"
    path = args.baseline if args.baseline is not None else (shipped if shipped.exists() else None)
    baseline = m3g_from_checkpoint(path) if path is not None else None
    methods = [m for m in args.methods if m != "single-granular" or baseline is not None]
    # the training clips of the same split (held-out tails: the first 80 % of each clip), with their audio:
    # the training-mean floor takes their motions, the ridge from audio is fitted on them
    rows = evaluate_methods(clips, wavs, model, baseline, args.seeds, methods, log=_log(args),
                            train_clips=data.train.clips)
    summary = summarize(rows)
    out = {"data": portable(args.data), "held_out": how, "checkpoint": portable(args.checkpoint), "seeds": args.seeds,
           "results": rows, "summary": summary}
    if args.json:
        print(strict_json(out))
    else:
        print(f"data: {args.data} ({how}); {args.seeds} seeds; checkpoint {args.checkpoint}")
        print(format_table(summary))
        print(format_table(summary, metrics=PAIRED))
    return 0


def _ablate_predictor(args) -> int:
    from ..evaluate import format_table, test_clips
    from ..experiments.ablate_predictor import baseline_rows
    from ..experiments import ablate_predictor

    held = None
    if args.heldout_seed is not None:
        from ..heldout import HELDOUT_MINUTES, heldout_set

        held = heldout_set(args.heldout_seed, HELDOUT_MINUTES)  # made first (about 10 s) where it is not cached
    rows = ablate_predictor.run(args.data, args.ablations, args.steps, args.seeds, args.gen_seeds, args.batch_size,
                                   args.threads, args.tokenizer, args.sweep_dir, args.results, heldout=held,
                                   save_dir=args.save_dir, log=_log(args))
    _, _, how = test_clips(args.data)
    if held is not None:
        how = f"every clip of the held-out corpus (generator seed {held.seed}, {len(held.clips)} clips, {held.seconds:.0f} s)"
    baselines = baseline_rows(args.data, heldout=held)  # ground truth, ridge from audio, training mean: no training
    out = {"data": str(args.data), "held_out": how, "steps": args.steps, "seeds": args.seeds,
           "gen_seeds": args.gen_seeds, "batch_size": args.batch_size, "results": rows, "baselines": baselines,
           **ablate_predictor.summarize(rows, baselines)}
    if args.json:
        print(strict_json(out))
    else:
        print(f"data: {args.data} ({how}); {args.steps} steps, {args.seeds} training x {args.gen_seeds} generation seeds")
        print(format_table(out["summary"], key="ablation"))
        print(format_table(out["summary"], key="ablation", metrics=PAIRED))
        for t in out["gap_tests"]:
            print(f"{t['method']}: matched - mismatched {t['mean']:+.3f}, "
                  f"{t['positive']}/{t['n']} positive, p = {t['p']:.2g}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("ablate-tokenizer", help="the paper's tokenizer tables in miniature (mean ± std over seeds)",
                       description="Train every variant x granularity count x seed, evaluate per-part JRMSE on held-out "
                                   "clips, print a table (or with --json every figure).")
    options.data(p)
    options.parts(p)
    options.steps(p, TOKENIZER_STEPS, "optimizer steps per training")
    options.batch_size(p)
    options.threads(p)
    options.json_flag(p)
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    options.granularities(p, many=True)
    options.seeds(p, 3, "seeds per configuration")
    p.add_argument("--results", default=None, type=V.results_file, help="a .jsonl file each finished run appends "
                   "to; runs already in it are skipped (stop and resume a long sweep)")
    p.add_argument("--save-dir", default=None, type=V.output_folder,
                   help="keep every run's tokenizers there as <variant>_G<g>_seed<s>.pt")
    p.set_defaults(func=_ablate_tokenizer)

    p = sub.add_parser("sweep-health", help="per seed of a tokenizer sweep: does every token series carry information?",
                       description="For every checkpoint a sweep kept (<variant>_G<g>_seed<s>.pt): freeze ratio, input "
                                   "dependence and perplexity of each token series on the folder's test and val clips; "
                                   "rows appended to a JSON-lines file (resumable), then summarised over seeds.")
    p.add_argument("--save-dir", required=True, type=V.input_folder, help="the sweep's --save-dir")
    options.data(p, "the BEAT2-layout folder the sweep trained on")
    p.add_argument("--results", required=True, type=V.results_file, help="a .jsonl file the rows are appended to")
    p.add_argument("--splits", nargs="+", default=["test", "val"], choices=["test", "val"])
    options.parts(p, default=("upper", "hands"))
    options.threads(p, default=1)
    p.set_defaults(func=_sweep_health)

    p = sub.add_parser("series-spectrum", help="what each token series contributes in frequency (no annotations needed)",
                       description="For each part and token series: the spectrum of what freezing that series changes "
                                   "in the decoded motion of the folder's held-out clips, its centroid and median "
                                   "frequency, next to the data's own (m3g_lite.spectrum; notebook 04).")
    options.data(p)
    p.add_argument("--tokenizer", default=str(CHECKPOINTS / "tokenizer_mgvqvae.pt"), type=V.input_file,
                   help="tokenizer checkpoint (default: the shipped MGVQ-VAE)")
    options.parts(p, default=("upper", "hands", "lower"))
    options.threads(p, default=1)
    options.json_flag(p)
    p.set_defaults(func=_series_spectrum)

    p = sub.add_parser("evaluate", help="score a predictor checkpoint on a folder's test split (FGD, BC, ...)",
                       description="The paper's Table 1 in miniature: FGD, BC, Diversity, face MSE and LVD, "
                                   "mean ± std over seeds, next to baselines computed the same way.")
    options.data(p)
    p.add_argument("--checkpoint", default=str(CHECKPOINTS / "predictor_m3g.pt"), type=V.input_file,
                   help="M3G checkpoint")
    p.add_argument("--baseline", default=None, type=V.input_file,
                   help="single-granular predictor checkpoint (default: checkpoints/predictor_vqvae.pt, its row "
                        "skipped if that file is absent; a path given must exist)")
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS), metavar="METHOD",
                   help="rows to compute (default: all)")
    options.seeds(p, 3, "generation seeds (paper: 5 runs)")
    options.speakers(p, "evaluate")
    options.threads(p)
    options.json_flag(p)
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("ablate-predictor", help="the paper's Table 3 (and Table 2's generation half) in miniature",
                       description="Train each generation ablation for several training seeds, generate at several "
                                   "generation seeds, and score (FGD, BC, Diversity, MSE, LVD, Sync, Sync gap, Accel; "
                                   "Welch's t-test over training seeds against full).")
    options.data(p)
    p.add_argument("--ablations", nargs="+", default=None, choices=list(ROWS), metavar="ROW",
                   help=f"rows to run (default: all of {list(ROWS)})")
    p.add_argument("--tokenizer", default=str(CHECKPOINTS / "tokenizer_mgvqvae.pt"), type=V.input_file,
                   help="the tokenizer of the predictor-ablation rows")
    p.add_argument("--sweep-dir", default=str(SWEEP_DIR), help="where the tokenizer rows' checkpoints are")
    options.steps(p, PREDICTOR_STEPS, "training steps per model (the shipped predictor's; at 300 it does not yet follow the "
                           "speech, notebook 07)")
    options.seeds(p, 3, "training seeds")
    options.seeds(p, 5, "generation seeds per trained model (paper: 5)", flag="--gen-seeds")
    options.batch_size(p)
    options.threads(p, default=1)
    p.add_argument("--results", default=None, type=V.results_file,
                   help="JSON-lines file (.jsonl) to append finished runs to (resumable)")
    p.add_argument("--heldout-seed", type=int, default=None, metavar="SEED",
                   help="score on every clip of the corpus generator's held-out set at this seed (m3g_lite.heldout; "
                        "1 is the course's) instead of the folder's test split")
    p.add_argument("--save-dir", default=None, type=V.output_folder,
                   help="keep every trained model here and reuse it on a rerun (re-scoring without training)")
    options.json_flag(p)
    p.set_defaults(func=_ablate_predictor)
