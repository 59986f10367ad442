"""The evaluation with power (issue 30, item 4): 3 training seeds x 5 generation seeds on a 16-minute held-out set.

    .venv/bin/python scripts/experiments/heldout_evaluation.py            # resumes; ~2 min a training seed on one core

- the held-out set: the corpus generator at seed 1, 16 minutes, every clip (m3g_lite.heldout), made on demand
  in .cache/heldout/ (about 10 s) and never committed;
- training seed 0: the shipped checkpoints (scripts/recipes/train_predictor.sh); seeds 1 and 2: the same recipe at
  other seeds (scripts/experiments/train_seeds.sh, in .cache/train_seeds/); a seed whose pair is not there is skipped
  and the output says so;
- rows: results/evaluation_heldout.jsonl, one write per training seed (a rerun skips the seeds there);
- summary: results/evaluation_heldout.json (written to a temporary name, then renamed): the table over
  training seeds with each column's smallest detectable difference from M3G, the per-seed means, and
  M3G's Sync gap over the ground truth's per training seed, and how often 4 random clips of the set rank the
  shipped M3G and single-granular models on FGD as all of them do (m3g_lite.experiments.heldout_evaluation.fgd_small_sample), and each
  tokenizer's own reconstruction with and without the low-pass (m3g_lite.experiments.heldout_evaluation.tokenizer_ceiling), and what
  FGD reacts to in each reconstruction, one part at a time (m3g_lite.experiments.heldout_evaluation.fgd_by_part), and each M3G's face
  with and without the read-out's channel gains (m3g_lite.experiments.heldout_evaluation.face_gain_effect).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from m3g_lite.evaluate import PAIRED, format_table  # noqa: E402
from m3g_lite.fileio import atomic_write  # noqa: E402
from m3g_lite.experiments import heldout_evaluation  # noqa: E402
from m3g_lite.experiments.heldout_evaluation import face_gain_effect, fgd_by_part, fgd_small_sample, tokenizer_ceiling  # noqa: E402
from m3g_lite.heldout import HELDOUT_MINUTES, HELDOUT_SEED, describe, heldout_set  # noqa: E402
from m3g_lite.stage2 import m3g_from_checkpoint  # noqa: E402
from m3g_lite.text import WordVectors  # noqa: E402
from m3g_lite.paths import CHECKPOINTS, portable  # noqa: E402
from m3g_lite.stage2 import predictor_data  # noqa: E402


def pairs(seeds_dir: Path, seeds) -> tuple[dict, list[int]]:
    out, missing = {}, []
    for s in seeds:
        if s == 0:
            pair = (CHECKPOINTS / "predictor_m3g.pt", CHECKPOINTS / "predictor_vqvae.pt")
        else:
            pair = tuple(seeds_dir / f"predictor_{n}_seed{s}.pt" for n in ("m3g", "vqvae"))
            if not all(Path(str(p) + ".done").exists() for p in pair):
                missing.append(s)
                continue
        out[s] = pair
    return out, missing


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train-seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--gen-seeds", type=int, default=5)
    ap.add_argument("--seeds-dir", type=Path, default=ROOT / ".cache" / "train_seeds")
    ap.add_argument("--heldout-seed", type=int, default=HELDOUT_SEED)
    ap.add_argument("--minutes", type=float, default=HELDOUT_MINUTES)
    ap.add_argument("--results", type=Path, default=ROOT / "results" / "evaluation_heldout.jsonl")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    held = heldout_set(args.heldout_seed, args.minutes)
    found, missing = pairs(args.seeds_dir, args.train_seeds)
    if missing:
        print(f"training seeds {missing}: no finished checkpoints in {args.seeds_dir} (bash scripts/experiments/train_seeds.sh); "
              "skipped", file=sys.stderr)
    train_clips = predictor_data(ROOT / "data_samples").train.clips  # what the ridge and the mean floor fit on
    rows = heldout_evaluation.run(found, held, train_clips, args.gen_seeds, results=args.results,
                                   log=lambda m: print(m, file=sys.stderr, flush=True))
    out = heldout_evaluation.summarize(rows)
    seeds = sorted({r["train_seed"] for r in rows if r["train_seed"] is not None})
    # How a 4-clip test split (data_samples') ranks the shipped pair on FGD, against the whole set's ranking.
    small = fgd_small_sample(held, {"M3G": m3g_from_checkpoint(CHECKPOINTS / "predictor_m3g.pt"),
                                    "single-granular": m3g_from_checkpoint(CHECKPOINTS / "predictor_vqvae.pt")},
                             WordVectors.load(), k=4, draws=200, seed=0)
    # The tokenizers' own reconstructions: the FGD (and every other column) a perfect predictor would reach.
    ceiling = tokenizer_ceiling(held, {"MGVQ-VAE (G=4)": m3g_from_checkpoint(found[0][0]).tokenizers,
                                       "VQ-VAE (G=1)": m3g_from_checkpoint(found[0][1]).tokenizers}) if 0 in found else []
    # What FGD's feature network reacts to in each reconstruction: one part at a time (paper decoding, sigma 0).
    by_part = {name: fgd_by_part(held, m3g_from_checkpoint(found[0][i]).tokenizers)
               for i, name in enumerate(("MGVQ-VAE (G=4)", "VQ-VAE (G=1)"))} if 0 in found else {}
    # The face read-out's channel gains (m3g_lite.face_readout): each trained M3G's face with and without them.
    gains = {s: face_gain_effect(held, m3g_from_checkpoint(found[s][0]), WordVectors.load()) for s in sorted(found)}
    out = {"heldout": describe(held), "train_data": "data_samples", "training_seeds": seeds,
           "gen_seeds": args.gen_seeds, "checkpoints": {s: [portable(p) for p in found[s]] for s in found},
           "rows": portable(args.results), "fgd_on_4_clips": small,
           "tokenizer_ceiling": ceiling, "fgd_by_part": by_part, "face_gain_effect": gains, **out}
    with atomic_write(args.results.with_suffix(".json"), "w") as f:
        json.dump(out, f, indent=1)
    print(f"held-out set: {out['heldout']['clips']} clips, {out['heldout']['seconds']} s (generator seed "
          f"{held.seed}); training seeds {seeds} x {args.gen_seeds} generation seeds")
    print(format_table(out["summary"]))
    print(format_table(out["summary"], metrics=PAIRED))
    for r in ceiling:
        print(f"reconstruction by {r['tokenizer']}, decode sigma {r['decode_sigma']:g}: FGD {r['FGD'] * 1e3:.3f} x1e-3, "
              f"MSE {r['MSE'] * 1e3:.3f} x1e-3, Accel {r['Accel']:.2f}")
    for name, rows_ in by_part.items():
        print(f"FGD of {name}'s reconstruction, one part at a time (x1e-3): "
              + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in rows_.items()))
    print(f"FGD on 4 of the {len(held.clips)} clips ({small['draws']} draws, shipped pair): M3G lower in "
          f"{small['first_lower']:.0%} of them")
    print("M3G face MSE (x1e-3) with the read-out's channel gains | without, per training seed:",
          {s: f"{v['gains'] * 1e3:.3f} | {v['plain'] * 1e3:.3f}" for s, v in gains.items()})
    print("M3G Sync gap / ground truth's, per training seed:",
          {s: None if v is None else round(v, 2) for s, v in out["sync_gap_vs_truth"].items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
