#!/usr/bin/env bash
# The shipped tokenizer checkpoints (checkpoints/*.pt): exactly how they were made.
# Run from the repository root in the course environment (make setup first).
# Each prints its held-out JRMSE per part and its training time.
# Both were trained with their four parts as one model (--joint), before each part of a bundle trained on its
# own (m3g_lite.stage1.train_parts, the default since).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
PY=${PY:-.venv/bin/python}
STEPS=${STEPS:-1500}
THREADS=${THREADS:-1}
"$PY" -m m3g_lite train-tokenizer --data data_samples --variant vqvae --steps "$STEPS" --batch-size 32 \
    --threads "$THREADS" --seed 0 --joint --ship -o checkpoints/tokenizer_vqvae.pt
# The MGVQ-VAE ships seed 1: seeds are tried in order and the first whose every token series of the
# upper body and the hands carries information on the VAL clips ships (m3g_lite.experiments.sweep_health.healthy_seeds;
# freezing any series must raise the part's JRMSE by >= 5 %). In seed 0 the hands' 8-frame series died
# (x1.00, input dependence 0.02). The same runs are seed 0 and 1 of scripts/experiments/tokenizer_sweep.sh.
"$PY" -m m3g_lite train-tokenizer --data data_samples --variant mgvqvae --granularities 4 --steps "$STEPS" \
    --batch-size 32 --threads "$THREADS" --seed 1 --joint --ship -o checkpoints/tokenizer_mgvqvae.pt
