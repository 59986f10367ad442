"""Which upper-body configs keep every token series alive after notebook 04's exercise-4 budget (300 steps)?

For each config below and seeds 0-4: train the upper body as outcomes.coarse_series_alive does (batch 32, one
thread, the corpus; 300 steps, the check's budget, or --steps), then measure on the held-out clips each series' perplexity and its
freeze ratio (m3g_lite.granularity.freeze_effect). Rows are appended to results/exercise4_configs.jsonl (a
rerun skips the (config, seed) pairs there), so the check's thresholds rest on measured numbers.

    .venv/bin/python scripts/experiments/exercise4_configs.py [--steps 300] [--configs NAME ...]   # 300 steps: ~15 s a run
"""
import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.granularity import freeze_effect, series_usage  # noqa: E402
from m3g_lite.course.outcomes import LITERAL_RECIPE  # noqa: E402
from m3g_lite.stage1 import tokenizer_data  # noqa: E402
from m3g_lite.part_tokenizers import PartTokenizers, part_config  # noqa: E402
from m3g_lite.train import TrainConfig, train  # noqa: E402

CURES = {"reset_dead_codes": True, "codebook_init": "kmeans"}
CONFIGS = {  # name -> overrides of part_config("upper")
    "literal": LITERAL_RECIPE,
    "literal + codebook cures": {**LITERAL_RECIPE, **CURES},
    "compensated + cures": {**LITERAL_RECIPE, **CURES, "scaled_init": "compensated"},
    "compensated + cures + dropout": {**LITERAL_RECIPE, **CURES, "scaled_init": "compensated", "drop_fine": 0.5},
    "unscaled + cures": {**LITERAL_RECIPE, **CURES, "scaled": False},
    "unscaled + cures + dropout": {**LITERAL_RECIPE, **CURES, "scaled": False, "drop_fine": 0.5},
    "shipped defaults": {},
}
OUT = ROOT / "results" / "exercise4_configs.jsonl"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    args = ap.parse_args()
    torch.set_num_threads(1)
    done = {(r["config"], r["seed"], r["steps"]) for r in read_jsonl(OUT)} if OUT.exists() else set()
    data = tokenizer_data(ROOT / "data_samples")
    for seed in range(5):
        for name in args.configs:
            over = CONFIGS[name]
            if (name, seed, args.steps) in done:
                continue
            cfg = part_config("upper", **over)
            t0 = time.perf_counter()
            torch.manual_seed(seed)
            tok = PartTokenizers(lambda part: cfg, parts=("upper",))
            tok.fit_stats([c.motion.to_features() for c in data.train.clips])
            train(tok, data.train, None, TrainConfig(steps=args.steps, batch_size=32, seed=seed, threads=1,
                                                     device="cpu", log_every=args.steps), progress=False)
            usage = series_usage(tok, data.eval_motions, "upper")
            report = freeze_effect(tok, data.eval_motions, ("upper",))
            row = {"config": name, "overrides": over, "seed": seed, "steps": args.steps,
                   "perplexity": [round(u.perplexity, 3) for u in usage],
                   "freeze": [round(report.row("upper", i).ratio, 4) for i in range(cfg.granularities)],
                   "seconds": round(time.perf_counter() - t0, 1)}
            append_jsonl(OUT, [row])
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
