#!/usr/bin/env bash
# Training seeds 1 and 2 of the shipped predictors' recipe (scripts/recipes/train_predictor.sh is seed 0, the shipped
# checkpoints), for the evaluation over training seeds (scripts/experiments/heldout_evaluation.py). Not shipped: they live
# in .cache/train_seeds/ (gitignored), ~8 min of one core each at 1000 steps. Resumable: --save-every 50
# rewrites each checkpoint as it goes and a rerun continues it; a finished one is marked <file>.done.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
PY=${PY:-.venv/bin/python}
STEPS=${STEPS:-1000}
OUT=${OUT:-.cache/train_seeds}
mkdir -p "$OUT"
for s in ${SEEDS:-1 2}; do
    for tok in mgvqvae vqvae; do
        name=$([[ $tok == mgvqvae ]] && echo m3g || echo vqvae)
        out="$OUT/predictor_${name}_seed$s.pt"
        [[ -f "$out.done" ]] && continue
        "$PY" -m m3g_lite train-predictor --data data_samples --tokenizer "checkpoints/tokenizer_$tok.pt" \
            --steps "$STEPS" --batch-size 32 --threads 1 --seed "$s" --save-every 50 -o "$out" --json > "$out.json"
        touch "$out.done"
    done
done
