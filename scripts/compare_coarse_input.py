"""Notebook 06's comparison of the two readings of Eq. 16's up(q_{i+1}) (PredictorConfig.coarse_input).

The shipped predictor (checkpoints/predictor_m3g.pt, scripts/train_predictor.sh) reads "soft": each finer
head sees the coarser head's softmax scores, while generation samples the coarse tokens afterwards.
This trains the same run with "chosen" (each finer head sees the token chosen above it: teacher-forced in
training, sampled coarse to fine in generation), 1000 steps, seed 0, one thread (about 11 minutes), into
.cache/exp/ (kept: a rerun reuses it), then scores it like `evaluate`'s M3G rows (5 generation seeds,
paired columns included) and its held-out token accuracy like notebook 06's table, and writes
results/coarse_input_chosen.json (through a temporary file).

    .venv/bin/python scripts/compare_coarse_input.py [--scheduled-sampling 0.25]

``--scheduled-sampling S``: the same "chosen" run with PredictorConfig.scheduled_sampling = S (in training,
a share S of the coarse tokens the finer heads see are the model's own samples), into
.cache/exp/predictor_m3g_chosen_ss<S>.pt and results/coarse_input_chosen_ss<S>.json.
"""
import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from m3g_lite.evaluate import held_out, evaluate_methods, summarize  # noqa: E402
from m3g_lite.fileio import atomic_write  # noqa: E402
from m3g_lite.stage2 import (ablation_config, m3g_from_checkpoint, majority_accuracy, predictor_data,  # noqa: E402
                             token_accuracy, train_predictor)
from m3g_lite.stage1 import tokenizers_from_checkpoint  # noqa: E402
from m3g_lite.train import TrainConfig, load_checkpoint, save_checkpoint  # noqa: E402

def main() -> int:
    import dataclasses

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheduled-sampling", type=float, default=0.0)
    args = ap.parse_args()
    tag = f"_ss{args.scheduled_sampling:g}" if args.scheduled_sampling else ""
    CK = ROOT / ".cache" / "exp" / f"predictor_m3g_chosen{tag}.pt"
    OUT = ROOT / "results" / f"coarse_input_chosen{tag}.json"
    torch.set_num_threads(1)
    data = predictor_data(ROOT / "data_samples")
    t0 = time.perf_counter()
    if CK.exists():
        model = m3g_from_checkpoint(CK)
    else:
        cfg = TrainConfig(steps=1000, batch_size=32, seed=0, threads=1)
        config = dataclasses.replace(ablation_config("full"), coarse_input="chosen",
                                     scheduled_sampling=args.scheduled_sampling)
        model, _ = train_predictor(data, tokenizers_from_checkpoint(ROOT / "checkpoints" / "tokenizer_mgvqvae.pt"),
                                   config, cfg, checkpoint=CK, progress=False)
        ck = load_checkpoint(CK)
        save_checkpoint(CK, model, None, ck.step, ck.history, train_config=cfg)
    train_seconds = load_checkpoint(CK).history[-1].get("seconds") if load_checkpoint(CK).history else None
    held, wavs = held_out(ROOT / "data_samples")
    rows = evaluate_methods(held.test, wavs, model, None, 5, ("M3G", "M3G argmax"))
    acc = {s: token_accuracy(model, data.val, speech=s) for s in ("own", "silence", "mismatched")}
    acc["majority"] = majority_accuracy(model, data.train, data.val)
    out = {"checkpoint": str(CK.relative_to(ROOT)), "coarse_input": model.config.predictor.coarse_input,
           "scheduled_sampling": model.config.predictor.scheduled_sampling,
           "steps": load_checkpoint(CK).step, "train_seconds": train_seconds, "seeds": 5, "results": rows,
           "summary": summarize(rows), "token_accuracy": acc, "seconds": round(time.perf_counter() - t0, 1)}
    with atomic_write(OUT, "w") as f:
        f.write(json.dumps(out))
    print(f"wrote {OUT.relative_to(ROOT)} ({out['seconds']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
