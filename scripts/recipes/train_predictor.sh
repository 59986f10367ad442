#!/usr/bin/env bash
# The shipped predictor checkpoints (checkpoints/predictor_m3g.pt, predictor_vqvae.pt): exactly how they were made.
# Needs checkpoints/tokenizer_mgvqvae.pt (scripts/recipes/train_checkpoints.sh). Run from the repository
# root in the course environment; prints held-out token accuracy and the training time.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
PY=${PY:-.venv/bin/python}
STEPS=${STEPS:-1000}
THREADS=${THREADS:-1}
"$PY" -m m3g_lite train-predictor --data data_samples --tokenizer checkpoints/tokenizer_mgvqvae.pt \
    --steps "$STEPS" --batch-size 32 --threads "$THREADS" --seed 0 --ship -o checkpoints/predictor_m3g.pt
# The single-granular baseline (EMAGE-style: the same predictor on the one-token-per-frame VQ-VAE),
# for notebook 07's comparison table.
"$PY" -m m3g_lite train-predictor --data data_samples --tokenizer checkpoints/tokenizer_vqvae.pt \
    --steps "$STEPS" --batch-size 32 --threads "$THREADS" --seed 0 --ship -o checkpoints/predictor_vqvae.pt
