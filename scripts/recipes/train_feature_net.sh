#!/usr/bin/env bash
# The shipped FGD feature network (checkpoints/feature_net.pt): exactly how it was made.
# Run from the repository root in the course environment; prints its training time and held-out error.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
PY=${PY:-.venv/bin/python}
"$PY" -m m3g_lite train-feature-net --data data_samples --steps "${STEPS:-1500}" --threads "${THREADS:-1}" --seed 0 \
    -o checkpoints/feature_net.pt
