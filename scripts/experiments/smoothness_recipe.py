"""Can the tokenizer's recipe make reconstructions as smooth as the data, and at what cost?
(notebook 04, "How smooth is a reconstruction?")

Upper-body and hands MGVQ-VAE (G = 4, the shipped recipe otherwise), trained on data_samples' train
split at seed 1 (the shipped seed) under a few settings, then scored on the test clips: JRMSE of both
parts, and the reconstruction's acceleration and speed of the gesturing joints over the ground truth's
(m3g_lite.pairing.smoothness; 1 = as smooth as the data), and the bandwidth of its joint velocity.
Settings: the shipped one; Eq. 7's acceleration term weighted x3 and x10 (a deviation: the paper
weights every term 1); twice the steps. Resumable: one JSON line per finished setting.

    .venv/bin/python scripts/experiments/smoothness_recipe.py [--results results/tokenizer_smoothness_recipe.jsonl]
"""
import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from m3g_lite import pairing as P  # noqa: E402
from m3g_lite.experiments.ablate_tokenizer import evaluate_tokenizers  # noqa: E402
from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.stage1 import tokenizer_data, train_tokenizers  # noqa: E402
from m3g_lite.train import TrainConfig  # noqa: E402

SETTINGS = {"shipped": (1500, {}), "acc x3": (1500, {"w_acc": 3.0}), "acc x10": (1500, {"w_acc": 10.0}),
            "steps x2": (3000, {})}  # name: (steps, TokenizerConfig overrides)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data_samples")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    ap.add_argument("--results", default="results/tokenizer_smoothness_recipe.jsonl")
    args = ap.parse_args()
    torch.set_num_threads(1)
    path = Path(args.results)
    done = {r["setting"] for r in read_jsonl(path)}
    data = tokenizer_data(args.data)
    gts = data.eval_motions
    for name in args.settings:
        if name in done:
            continue
        steps, over = SETTINGS[name]
        t0 = time.perf_counter()
        cfg = TrainConfig(steps=steps, batch_size=32, seed=1, threads=1, log_every=steps // 10)
        tok, _ = train_tokenizers(data, "mgvqvae", 4, ("upper", "hands"), cfg, overrides=over, joint=True)  # as its rows were made
        recs = [tok.reconstruct(m) for m in gts]
        ev = evaluate_tokenizers(tok, gts)
        rel = P.relative_smoothness(recs, gts)
        row = {"setting": name, "steps": steps, "overrides": over, "seed": 1, "accel": rel["accel"], "speed": rel["speed"],
               "bandwidth_hz": float(np.mean([P.bandwidth_hz(r) for r in recs])),
               "upper": ev["upper"]["jrmse"], "hands": ev["hands"]["jrmse"],
               "seconds": round(time.perf_counter() - t0, 1)}
        append_jsonl(path, [row])
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
