"""How jerky is each tokenizer's reconstruction? (notebook 04, section on smoothness; issue: generated
motion is jerkier than the data, and the tokenizer's decoder is where most of it comes from.)

For every tokenizer the sweep kept (``.cache/sweep/<variant>_G<g>_seed<s>.pt``, written by
``scripts/experiments/tokenizer_sweep.sh``), the held-out test clips go through the tokens and back, and each
reconstruction's mean acceleration and jerk of the gesturing joints (m3g_lite.pairing.smoothness) and
mean joint speed are divided by the ground truth's, then averaged over clips (1 = as smooth as the data).
Also the "continuous" reading of the shipped recipe's seeds: the same decoders fed the encoders' latents
without quantisation, which says whether the jitter comes from the codes or from the decoder itself.
Resumable: one JSON line per checkpoint; a rerun skips the files already in the results.

    .venv/bin/python scripts/experiments/reconstruction_smoothness.py [--sweep-dir .cache/sweep]
        [--results results/tokenizer_smoothness.jsonl]
"""
import argparse
import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import torch  # noqa: E402

from m3g_lite import pairing as P  # noqa: E402
from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.stage1 import tokenizer_data, tokenizers_from_checkpoint  # noqa: E402
from m3g_lite.tokenizer import MGVQVAE  # noqa: E402


class _Continuous:
    """Within the block, every MGVQVAE decodes its encoders' latents as they are (no codebook lookup)."""

    def __enter__(self):
        self.enc, self.dec, store = MGVQVAE.encode, MGVQVAE.decode, {}

        def enc(m, x):
            store[id(m)] = m._latents(x)
            return [m.quantizer.encode(f) for f in store[id(m)]]

        def dec(m, indices, only=None):
            return torch.stack(m._decode_levels(store[id(m)], indices[0].shape[-1], only)).sum(0)
        MGVQVAE.encode, MGVQVAE.decode = enc, dec

    def __exit__(self, *exc):
        MGVQVAE.encode, MGVQVAE.decode = self.enc, self.dec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data_samples")
    ap.add_argument("--sweep-dir", default=".cache/sweep")
    ap.add_argument("--results", default="results/tokenizer_smoothness.jsonl")
    args = ap.parse_args()
    torch.set_num_threads(1)
    path = Path(args.results)
    done = {(r["checkpoint"], r["reading"]) for r in read_jsonl(path)}
    gts = tokenizer_data(args.data).eval_motions
    for ck in sorted(Path(args.sweep_dir).glob("*_G*_seed*.pt")):
        variant, g, seed = re.fullmatch(r"(.+)_G(\d+)_seed(\d+)\.pt", ck.name).groups()
        readings = ("tokens", "continuous") if variant in ("vqvae", "mgvqvae") and g in ("1", "4") else ("tokens",)
        for reading in readings:
            if (ck.name, reading) in done:
                continue
            tok = tokenizers_from_checkpoint(ck)
            if reading == "continuous":
                with _Continuous(), torch.no_grad():
                    recs = [tok.reconstruct(m) for m in gts]
            else:
                recs = [tok.reconstruct(m) for m in gts]
            row = {"checkpoint": ck.name, "variant": variant, "granularities": int(g), "seed": int(seed),
                   "reading": reading, **{k: round(v, 4) for k, v in P.relative_smoothness(recs, gts).items()}}
            append_jsonl(path, [row])
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
