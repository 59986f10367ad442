#!/usr/bin/env bash
# The results notebook 07 loads: exactly how they were made (run from the repository root).
#   results/evaluation.json          python -m m3g_lite evaluate (Table 1 rows + baselines, 5 generation seeds)
#   results/predictor_ablation.json  python -m m3g_lite ablate-predictor (Table 3: 5 configurations x 3 seeds)
# Each file is written to a temporary name first and renamed, so a failed run loses nothing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${PY:-.venv/bin/python}
mkdir -p results
"$PY" -m m3g_lite evaluate --data data_samples --seeds "${SEEDS:-5}" --threads "${THREADS:-1}" --json \
    > results/evaluation.json.tmp && mv results/evaluation.json.tmp results/evaluation.json
"$PY" -m m3g_lite ablate-predictor --data data_samples --steps "${STEPS:-300}" --seeds "${ABL_SEEDS:-3}" \
    --threads "${THREADS:-1}" --json > results/predictor_ablation.json.tmp \
    && mv results/predictor_ablation.json.tmp results/predictor_ablation.json
