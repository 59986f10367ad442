#!/usr/bin/env bash
# The tokenizer tables of notebook 04 (paper Tables 2-4 in miniature), resumable: every finished run
# appends its rows to results/tokenizer_sweep_*.jsonl and a rerun skips what is there, so the sweep
# can be stopped (Ctrl-C, a lost session) and started again. Seed 0 of the VQ-VAE and seed 1 of the
# MGVQ-VAE (G=4) are the shipped checkpoints (scripts/recipes/train_checkpoints.sh trains exactly those).
# One CPU thread per run: results reproduce bit for bit at a fixed thread count.
# Measured cost at 1 thread: see the "seconds" field of each row.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
PY=${PY:-.venv/bin/python}
STEPS=${STEPS:-1500}
SAVE=${SAVE:-.cache/sweep}
common=(--data data_samples --steps "$STEPS" --batch-size 32 --threads 1 --json --save-dir "$SAVE")
# Table 4: VQ-VAE against MGVQ-VAE, 5 seeds (the claim the course tests hardest) ...
"$PY" -m m3g_lite ablate-tokenizer "${common[@]}" --variants vqvae mgvqvae --granularities 4 --seeds 5 \
    --results results/tokenizer_sweep_variants.jsonl > /dev/null
# ... then Eq. 6 (two readings), the plain sum and the decoder, 3 seeds ...
"$PY" -m m3g_lite ablate-tokenizer "${common[@]}" --variants eq6-compensated eq6-literal plain-sum tcn-decoder --granularities 4 \
    --seeds 3 --results results/tokenizer_sweep_variants.jsonl > /dev/null
# ... and Table 2: the number of granularities, 3 seeds.
"$PY" -m m3g_lite ablate-tokenizer "${common[@]}" --variants mgvqvae --granularities 1 2 3 5 --seeds 3 \
    --results results/tokenizer_sweep_granularity.jsonl > /dev/null
# Per kept run: does every token series carry information? (freeze ratios on the test and val clips;
# the rule that picks the shipped MGVQ-VAE seed reads the val rows, m3g_lite.experiments.sweep_health)
"$PY" -m m3g_lite sweep-health --save-dir "$SAVE" --data data_samples --results results/tokenizer_sweep_health.jsonl \
    > /dev/null
