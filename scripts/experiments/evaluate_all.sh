#!/usr/bin/env bash
# The results notebook 07 loads: exactly how they were made (run from the repository root).
#   results/evaluation.json             python -m m3g_lite evaluate (Table 1 rows + baselines, 5 generation seeds)
#   results/predictor_ablation.jsonl    python -m m3g_lite ablate-predictor (Table 3 and Table 2's generation
#                                       half: 15 rows x 3 training seeds x 5 generation seeds, 1000 steps
#                                       each: about 11 minutes of one core per model, about 8 hours in all),
#                                       scored on data_samples' 4 test clips
#   results/predictor_ablation_heldout.jsonl   the same rows scored on every clip of the 16-minute held-out corpus
#                                       (m3g_lite.heldout, generator seed 1), each trained model kept in
#                                       .cache/ablation_heldout/ so a later change to the read-out re-scores it
#                                       without training (about 2 minutes a model)
# evaluation.json is written to a temporary name first and renamed, so a failed run loses nothing; the
# ablation appends one finished (row, training seed) at a time and skips those already there, so it can be
# stopped and resumed. Its tokenizer rows (no-transtcn, G=1..5) need the sweep's checkpoints in
# .cache/sweep (bash scripts/experiments/tokenizer_sweep.sh).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
PY=${PY:-.venv/bin/python}
mkdir -p results
"$PY" -m m3g_lite evaluate --data data_samples --seeds "${SEEDS:-5}" --threads "${THREADS:-1}" --json \
    > results/evaluation.json.tmp && mv results/evaluation.json.tmp results/evaluation.json
"$PY" -m m3g_lite ablate-predictor --data data_samples --steps "${STEPS:-1000}" --seeds "${ABL_SEEDS:-3}" \
    --gen-seeds "${SEEDS:-5}" --threads "${THREADS:-1}" --results results/predictor_ablation.jsonl --json > /dev/null
"$PY" -m m3g_lite ablate-predictor --data data_samples --steps "${STEPS:-1000}" --seeds "${ABL_SEEDS:-3}" \
    --gen-seeds "${SEEDS:-5}" --threads "${THREADS:-1}" --heldout-seed 1 --save-dir .cache/ablation_heldout \
    --results results/predictor_ablation_heldout.jsonl --json > /dev/null
