"""Why the MGVQ-VAE does not beat the VQ-VAE on the hands (notebook 04, section 6): width or budget?

Hands-only tokenizers of both variants, trained on data_samples' train split and scored (JRMSE) on its
test clips, in three settings: the shipped one (width 40, 1500 steps), twice the width (80), twice the
steps (3000). If both variants gain much from either, the hands column of the sweep measures a shared
limit, not the granularities. Resumable: each finished run appends one row to the results file, and a
rerun skips the runs already there. One torch thread: rows reproduce bit for bit.

    .venv/bin/python scripts/hands_capacity.py [--seeds 1] [--results results/tokenizer_hands_capacity.jsonl]
    # the test at power: twice the steps, 5 seeds (about 12 minutes of one core per seed)
    .venv/bin/python scripts/hands_capacity.py --settings "steps x2" --seeds 5 --results results/tokenizer_hands_steps.jsonl
"""
import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from m3g_lite.ablation import evaluate_tokenizers  # noqa: E402
from m3g_lite.fileio import append_jsonl  # noqa: E402
from m3g_lite.stage1 import tokenizer_data, train_tokenizers  # noqa: E402
from m3g_lite.train import TrainConfig  # noqa: E402

SETTINGS = {"shipped": (40, 1500), "width x2": (80, 1500), "steps x2": (40, 3000)}  # name: (hidden, steps)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data_samples")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--results", default="results/tokenizer_hands_capacity.jsonl")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS),
                    help="which settings to run (default: all)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    path = Path(args.results)
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
    done = {(r["variant"], r["setting"], r["seed"]) for r in rows}
    data = tokenizer_data(args.data)
    for seed in range(args.seeds):
        for setting, (hidden, steps) in ((k, SETTINGS[k]) for k in args.settings):
            for variant in ("vqvae", "mgvqvae"):
                if (variant, setting, seed) in done:
                    continue
                t0 = time.perf_counter()
                cfg = TrainConfig(steps=steps, batch_size=32, seed=seed, threads=1, log_every=steps // 10)
                tok, _ = train_tokenizers(data, variant, 4, ("hands",), cfg, overrides={"hidden": hidden})
                score = evaluate_tokenizers(tok, data.eval_motions)["hands"]["jrmse"]
                row = {"variant": variant, "setting": setting, "hidden": hidden, "steps": steps, "seed": seed,
                       "jrmse": score, "seconds": round(time.perf_counter() - t0, 1)}
                append_jsonl(path, [row])  # one whole line per run: a kill loses at most this run
                print(f"{variant:8s} {setting:9s} seed {seed}: hands JRMSE {score / 1e-2:.3f} x1e-2 "
                      f"({row['seconds']:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
