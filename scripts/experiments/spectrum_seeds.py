"""Issue 31's prespecified test of "coarse series carry slow motion", over five seeds (notebook 04).

For each part in --parts and seeds 0-4: that part's tokenizer trained alone with recipe --recipe (G = 4,
1500 steps, batch 32, one thread, the corpus), as scripts/experiments/recipe_seeds.py keeps it in
.cache/recipe_seeds/<recipe>/ (trained there the same way where it is missing), and measure what each
series contributes in frequency on the held-out clips (m3g_lite.spectrum.series_spectrum:
the centroid of the spectrum of what freezing the series changes). Rows go to results/spectrum_seeds.jsonl
(a rerun skips the (recipe, part, seed) triples there). The test itself is
m3g_lite.spectrum.centroid_slope_test, fixed before any of these rows existed, for the shipped recipe
(the default here); "tcn-decoder" (issue 31's candidate recipe) was run afterwards.

    .venv/bin/python scripts/experiments/spectrum_seeds.py [--recipe shipped] [--parts upper hands]
    # seconds per kept model, about 1-2 minutes of one core per run to train
"""
import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "experiments"))  # recipe_seeds, beside this script

import torch  # noqa: E402

from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.spectrum import series_spectrum  # noqa: E402
from m3g_lite.stage1 import tokenizer_data  # noqa: E402
from recipe_seeds import RECIPES, kept_or_trained  # noqa: E402

OUT = ROOT / "results" / "spectrum_seeds.jsonl"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", default="shipped", choices=[k for k, v in RECIPES.items() if v[0] == "mgvqvae"])
    ap.add_argument("--parts", nargs="+", default=["upper", "hands"])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    done = {(r["recipe"], r["part"], r["seed"]) for r in read_jsonl(OUT)} if OUT.exists() else set()
    data = tokenizer_data(ROOT / "data_samples")
    for seed in range(args.seeds):
        for part in args.parts:
            if (args.recipe, part, seed) in done:
                continue
            t0 = time.perf_counter()
            tok, _ = kept_or_trained(args.recipe, part, seed, data)
            s = series_spectrum(tok, data.eval_motions, part)
            row = {"recipe": args.recipe, "part": part, "seed": seed, "steps": 1500,
                   "frames_per_token": list(s.frames_per_token),
                   "centroid_hz": s.centroids, "median_hz": s.medians, "data_centroid_hz": s.data_centroid,
                   "frames": s.frames, "seconds": round(time.perf_counter() - t0, 1)}
            append_jsonl(OUT, [row])
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
