#!/usr/bin/env bash
# The shipped tokenizer checkpoints (checkpoints/*.pt): exactly how they were made.
# Run from the repository root in the course environment (make setup first).
# Each prints its held-out JRMSE per part and its training time.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${PY:-.venv/bin/python}
STEPS=${STEPS:-1500}
THREADS=${THREADS:-1}
"$PY" -m m3g_lite train-tokenizer --data data_samples --variant vqvae --steps "$STEPS" --batch-size 32 \
    --threads "$THREADS" --seed 0 --ship -o checkpoints/tokenizer_vqvae.pt
"$PY" -m m3g_lite train-tokenizer --data data_samples --variant mgvqvae --granularities 4 --steps "$STEPS" \
    --batch-size 32 --threads "$THREADS" --seed 0 --ship -o checkpoints/tokenizer_mgvqvae.pt
