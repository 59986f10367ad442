"""Issue 31's prespecified test of "coarse series carry slow motion", over five seeds (notebook 04).

For each part in --parts and seeds 0-4: train that part's tokenizer alone with the shipped recipe
(part_config defaults, G = 4, 1500 steps, batch 32, one thread, the corpus), keep it in .cache/spectrum_seeds/,
and measure what each series contributes in frequency on the held-out clips (m3g_lite.spectrum.series_spectrum:
the centroid of the spectrum of what freezing the series changes). Rows go to results/spectrum_seeds.jsonl
(a rerun skips the (part, seed) pairs there). The test itself is m3g_lite.spectrum.centroid_slope_test,
fixed before any of these rows existed.

    .venv/bin/python scripts/spectrum_seeds.py [--parts upper hands]   # about 1-2 minutes of one core per run
"""
import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.spectrum import series_spectrum  # noqa: E402
from m3g_lite.stage1 import tokenizer_data  # noqa: E402
from m3g_lite.tokenizer import PartTokenizers, part_config  # noqa: E402
from m3g_lite.train import TrainConfig, load_checkpoint, save_checkpoint, train  # noqa: E402

OUT = ROOT / "results" / "spectrum_seeds.jsonl"
KEEP = ROOT / ".cache" / "spectrum_seeds"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["upper", "hands"])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    done = {(r["part"], r["seed"]) for r in read_jsonl(OUT)} if OUT.exists() else set()
    data = tokenizer_data(ROOT / "data_samples")
    for seed in range(args.seeds):
        for part in args.parts:
            if (part, seed) in done:
                continue
            t0 = time.perf_counter()
            torch.manual_seed(seed)
            tok = PartTokenizers(lambda p: part_config(p), parts=(part,))
            tok.fit_stats([c.motion.to_features() for c in data.train.clips])
            path = KEEP / f"{part}_seed{seed}.pt"
            if path.exists():
                load_checkpoint(path, tok)
            else:
                train(tok, data.train, None, TrainConfig(steps=1500, batch_size=32, seed=seed, threads=1,
                                                         device="cpu", log_every=1500), progress=False)
                path.parent.mkdir(parents=True, exist_ok=True)
                save_checkpoint(path, tok, None, 1500, [])
            s = series_spectrum(tok, data.eval_motions, part)
            row = {"part": part, "seed": seed, "steps": 1500, "frames_per_token": list(s.frames_per_token),
                   "centroid_hz": s.centroids, "median_hz": s.medians, "data_centroid_hz": s.data_centroid,
                   "frames": s.frames, "seconds": round(time.perf_counter() - t0, 1)}
            append_jsonl(OUT, [row])
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
