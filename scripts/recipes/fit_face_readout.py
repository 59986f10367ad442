"""Fit the face read-out's per-channel gains (m3g_lite.face_readout) of M3G checkpoints trained before
train_predictor fitted them, and write them into each checkpoint (its weights and everything else kept).

    .venv/bin/python scripts/recipes/fit_face_readout.py checkpoints/predictor_m3g.pt checkpoints/predictor_vqvae.pt \
        .cache/train_seeds/predictor_*_seed?.pt

Fitted on the training windows of data_samples (the clips every checkpoint here was trained on), a few seconds
each. Prints, per checkpoint, the face MSE on those clips with the plain expected code and with the gains.
"""
import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from m3g_lite.evaluate import generate_for  # noqa: E402
from m3g_lite.face_readout import fit_face_readout  # noqa: E402
from m3g_lite.metrics import face_mse  # noqa: E402
from m3g_lite.stage2 import m3g_from_checkpoint, predictor_data  # noqa: E402
from m3g_lite.checkpoint import rewrite_weights  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+", type=Path)
    ap.add_argument("--data", type=Path, default=ROOT / "data_samples")
    args = ap.parse_args()
    torch.set_num_threads(1)
    data = predictor_data(args.data)
    clips, vocab = data.train.clips, data.train.vocab
    gt = [c.motion for c in clips]
    for path in args.checkpoints:
        model = m3g_from_checkpoint(path)
        fit = fit_face_readout(model, data.train)  # resets the gains to 1 first: the plain expected code
        model.face_gain.fill_(1.0)
        plain = face_mse(gt, [generate_for(model, c, vocab, 0) for c in clips])
        model.face_gain.copy_(torch.tensor(fit["gain"]))
        fitted = face_mse(gt, [generate_for(model, c, vocab, 0) for c in clips])
        rewrite_weights(path, model)
        shrunk = sum(g < 0.95 for g in fit["gain"])
        print(f"{path}: {fit['frames']} training frames, {shrunk} of {len(fit['gain'])} channels shrunk; "
              f"training face MSE {plain * 1e3:.4f} -> {fitted * 1e3:.4f} (x1e-3)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
