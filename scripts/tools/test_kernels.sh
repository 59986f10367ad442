#!/usr/bin/env bash
# The tests another CPU would fail first, run here with that CPU's kernels forced (scripts/tools/cpu_kernels.py):
#   1. the comparisons of two implementations (tests/test_audio.py, tests/test_stream.py), whose tolerances
#      scripts/experiments/kernel_tolerances.py measured under these settings;
#   2. nbval of the notebooks that train live (00 prints the environment; 02-04 train quantizers and
#      tokenizers), whose stored outputs print CPU-dependent numbers behind "≈" and assert the verdict.
# Usage: bash scripts/tools/test_kernels.sh SETTING [pytest args]   (SETTING: avx2, sse42, native)
# Called by `make kernels` and .ci/run; run it from the repository root with the course environment built.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
SETTING=${1:?usage: scripts/tools/test_kernels.sh SETTING [pytest args]}
shift
PY=${PY:-.venv/bin/python}
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$PWD/.cache/numba}"
export MPLCONFIGDIR="${MPLCONFIGDIR:-$PWD/.cache/matplotlib}"
export PYVISTA_USERDATA_PATH="${PYVISTA_USERDATA_PATH:-$PWD/.cache/pyvista}"
# The headless settings of `make test`, so the notebooks' stored outputs are the ones nbval expects.
export CI="${CI:-true}" VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow PYVISTA_OFF_SCREEN=true \
    PYVISTA_JUPYTER_BACKEND=static TQDM_DISABLE=1 OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
NOTEBOOKS=(notebooks/00_setup.ipynb notebooks/02_vector_quantization.ipynb notebooks/03_vqvae_tokenizer.ipynb
           notebooks/04_multi_granular_tokens.ipynb)

eval "$("$PY" scripts/tools/cpu_kernels.py --env "$SETTING")"
# The variables are read when each library loads: check in a fresh process that they took effect.
echo "[kernels $SETTING] $("$PY" scripts/tools/cpu_kernels.py --expect "$SETTING")"
"$PY" -m pytest tests/test_audio.py tests/test_stream.py -q -p no:cacheprovider "$@"
MPLBACKEND=module://matplotlib_inline.backend_inline "$PY" -m pytest --nbval "${NOTEBOOKS[@]}" \
    --nbval-current-env --nbval-sanitize-with tests/nbval_sanitize.cfg --nbval-cell-timeout 600 --nbval-kernel-startup-timeout 180 \
    -p no:cacheprovider -q "$@"
echo "[kernels $SETTING] passed"
