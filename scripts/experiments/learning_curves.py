"""Learning curves of the token predictor to 4x the shipped steps, G=4 and G=1 (issue 30: under-training?).

Trains each predictor as scripts/recipes/train_predictor.sh does (batch 32, seed 0, one thread) but to --steps
(default 4000), and at steps 0, 250, 500, 1000, 1500, 2000, 3000, 4000 scores it on the validation split
(never the test split), one JSON line per evaluation appended to results/predictor_learning_curves.jsonl
(m3g_lite.experiments.learning_curves says what each line holds). G=4 (checkpoints/tokenizer_mgvqvae.pt) runs first,
then G=1 (checkpoints/tokenizer_vqvae.pt, the single-granular baseline). About 11 minutes per 1000 steps
on one thread, plus a minute or so per evaluation. Resumable: kill it and run it again; the training
checkpoints are in .cache/learning_curves/ and evaluations already in the results file are skipped.

    nice -n 19 .venv/bin/python scripts/experiments/learning_curves.py
    .venv/bin/python scripts/experiments/learning_curves.py --steps 20 --eval-every 10 \\
        --results /tmp/lc_test.jsonl --cache-dir /tmp/lc_test     # a quick check
"""
import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from m3g_lite.experiments.learning_curves import CurveConfig  # noqa: E402
from m3g_lite.experiments import learning_curves  # noqa: E402

# tokenizer -> the shipped predictor trained on it with the same recipe for 1000 steps (compared at step 1000)
SHIPPED = {"checkpoints/tokenizer_mgvqvae.pt": "checkpoints/predictor_m3g.pt",
           "checkpoints/tokenizer_vqvae.pt": "checkpoints/predictor_vqvae.pt"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tokenizers", nargs="+", default=list(SHIPPED), help="stage 1 checkpoints, in order")
    ap.add_argument("--steps", type=int, default=CurveConfig.steps)
    ap.add_argument("--eval-every", type=int, default=None,
                    help="evaluate at 0, N, 2N, ... instead of the default steps (for a quick check)")
    ap.add_argument("--seed", type=int, default=CurveConfig.seed)
    ap.add_argument("--gen-seeds", type=int, default=len(CurveConfig.gen_seeds), help="generation seeds 0..N-1")
    ap.add_argument("--results", default=CurveConfig.results, help="JSON-lines file (relative to the repository)")
    ap.add_argument("--cache-dir", default=CurveConfig.cache_dir, help="training checkpoints (relative to the repository)")
    args = ap.parse_args()
    if args.eval_every:
        eval_steps = tuple(range(0, args.steps + 1, args.eval_every))
    else:
        eval_steps = tuple(s for s in CurveConfig.eval_steps if s <= args.steps)
    for tok in args.tokenizers:
        cfg = CurveConfig(tokenizer=tok, steps=args.steps, eval_steps=eval_steps, seed=args.seed,
                          gen_seeds=tuple(range(args.gen_seeds)), results=args.results, cache_dir=args.cache_dir,
                          shipped=SHIPPED.get(tok))
        learning_curves.run(cfg, ROOT, log=lambda msg: print(msg, flush=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
