#!/usr/bin/env bash
# Set up the course environment in ./.venv. Called by `make lab` and `make test`;
# safe to run by hand. Idempotent: every step is skipped when already done, so a
# second run takes about a second.
#
# Steps
#   1. .venv with Python 3.11, 3.12 or 3.13 ($PYTHON if set, else the first of
#      python3.11, python3, python3.12, python3.13 in that range; e.g.
#      PYTHON=python3.13 make test).
#   2. pip install -r requirements.txt -c constraints.txt, then the package
#      itself (editable, no deps). Redone only when requirements.txt,
#      constraints.txt or pyproject.toml is newer than the stamp .venv/.installed.
#   3. Register the Jupyter kernel "m3g_lite" ("Python (m3g_lite)") inside the
#      venv (--sys-prefix), with the project's cache folders in its environment.
#   4. Warm the caches in .cache/: numba's compiled librosa functions (the first
#      librosa call otherwise spends ~30 s compiling) and matplotlib's font list.
#      Redone when the stamp .cache/.warmed is older than .venv/.installed.
#
# Cache folders (the same names m3g_lite/_env.py sets by default):
#   NUMBA_CACHE_DIR=.cache/numba  MPLCONFIGDIR=.cache/matplotlib
#   PYVISTA_USERDATA_PATH=.cache/pyvista
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
VENV="${VENV:-$ROOT/.venv}"  # another folder for a second Python, e.g. VENV=.venv313 PYTHON=python3.13
VPY="$VENV/bin/python"
STAMP="$VENV/.installed"
CACHE="$ROOT/.cache"
WARM_STAMP="$CACHE/.warmed"
KERNEL_NAME="m3g_lite"
KERNEL_DISPLAY="Python (m3g_lite)"

export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$CACHE/numba}"
export MPLCONFIGDIR="${MPLCONFIGDIR:-$CACHE/matplotlib}"
export PYVISTA_USERDATA_PATH="${PYVISTA_USERDATA_PATH:-$CACHE/pyvista}"
export MPLBACKEND="${MPLBACKEND:-Agg}"
export PIP_DISABLE_PIP_VERSION_CHECK=1

say() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

# The Pythons the course supports (pyproject.toml's requires-python): 3.11 to 3.13.
in_range() {  # in_range CMD: true if CMD runs and is CPython 3.11, 3.12 or 3.13
    "$1" -c 'import sys; sys.exit(0 if (3, 11) <= sys.version_info[:2] <= (3, 13) else 1)' >/dev/null 2>&1
}

# --- 1. the virtual environment -------------------------------------------
if [[ -x "$VPY" ]]; then
    in_range "$VPY" || die ".venv exists but is not Python 3.11-3.13 ($("$VPY" -V 2>&1)). Remove it (rm -rf .venv) and rerun."
    if [[ -n "${PYTHON:-}" ]] && command -v "$PYTHON" >/dev/null 2>&1 &&
       [[ "$("$VPY" -c 'import sys; print(sys.version_info[:2])')" != "$("$PYTHON" -c 'import sys; print(sys.version_info[:2])' 2>/dev/null)" ]]; then
        die ".venv is $("$VPY" -V 2>&1), but PYTHON=$PYTHON is $("$PYTHON" -V 2>&1). Remove .venv (rm -rf .venv) to rebuild it with $PYTHON."
    fi
else
    CHOSEN=""
    if [[ -n "${PYTHON:-}" ]]; then
        in_range "$PYTHON" || die "PYTHON=$PYTHON is not a CPython 3.11-3.13 ($("$PYTHON" -V 2>&1 || echo 'not found'))."
        CHOSEN="$PYTHON"
    else
        for cand in python3.11 python3 python3.12 python3.13; do
            if command -v "$cand" >/dev/null 2>&1 && in_range "$cand"; then CHOSEN="$cand"; break; fi
        done
    fi
    [[ -n "$CHOSEN" ]] || die "no Python 3.11-3.13 found (tried python3.11, python3, python3.12, python3.13). Install one (Debian 12: apt-get install python3 python3-venv) or set PYTHON=/path/to/python3.x."
    say "creating .venv with $(command -v "$CHOSEN") ($("$CHOSEN" -V 2>&1))"
    "$CHOSEN" -m venv "$VENV"
    rm -f "$STAMP"
fi

# --- 2. packages --------------------------------------------------------------
needs_install=0
if [[ ! -f "$STAMP" ]]; then
    needs_install=1
else
    for f in requirements.txt constraints.txt pyproject.toml; do
        if [[ "$f" -nt "$STAMP" ]]; then needs_install=1; say "$f changed since the last install"; fi
    done
fi
if (( needs_install )); then
    say "pip install -r requirements.txt -c constraints.txt"
    t0=$SECONDS
    "$VPY" -m pip install --progress-bar off -q -r requirements.txt -c constraints.txt
    say "pip install -e . --no-deps"
    "$VPY" -m pip install --progress-bar off -q -e . --no-deps
    "$VPY" -m pip check || die "pip check found broken or conflicting requirements (see above)"
    # A CUDA build works on a CPU too, but it is a ~3 GB download: say so loudly.
    "$VPY" - <<'PY'
import torch
if torch.version.cuda is None:
    print(f"[setup] torch {torch.__version__} (CPU build)")
else:
    print(f"[setup] WARNING: torch {torch.__version__} is a CUDA build (CUDA {torch.version.cuda}); "
          "the course only needs the CPU build")
PY
    rm -f "$WARM_STAMP"
    touch "$STAMP"
    say "packages installed in $((SECONDS - t0)) s"
else
    say "packages up to date (.venv/.installed is newer than requirements.txt, constraints.txt, pyproject.toml)"
fi

# --- 3. Jupyter kernel --------------------------------------------------------
KERNEL_JSON="$VENV/share/jupyter/kernels/$KERNEL_NAME/kernel.json"
if (( needs_install )) || [[ ! -f "$KERNEL_JSON" ]] || ! grep -qF "\"$CACHE/numba\"" "$KERNEL_JSON"; then
    say "registering Jupyter kernel '$KERNEL_NAME' (\"$KERNEL_DISPLAY\") in .venv"
    # The kernel's environment points at the project caches, so notebooks opened
    # in JupyterLab reuse the warmed numba cache. PYDEVD_DISABLE_FILE_VALIDATION
    # silences debugpy's "frozen modules" notice on Python 3.11.
    "$VPY" -m ipykernel install --sys-prefix --name "$KERNEL_NAME" --display-name "$KERNEL_DISPLAY" \
        --env NUMBA_CACHE_DIR "$CACHE/numba" \
        --env MPLCONFIGDIR "$CACHE/matplotlib" \
        --env PYVISTA_USERDATA_PATH "$CACHE/pyvista" \
        --env PYDEVD_DISABLE_FILE_VALIDATION 1 >/dev/null
else
    say "Jupyter kernel '$KERNEL_NAME' already registered"
fi

# --- 4. caches ----------------------------------------------------------------
mkdir -p "$NUMBA_CACHE_DIR" "$MPLCONFIGDIR" "$PYVISTA_USERDATA_PATH"
if [[ ! -f "$WARM_STAMP" || "$STAMP" -nt "$WARM_STAMP" ]]; then
    say "warming librosa's numba cache and matplotlib's font cache (~20-30 s the first time)"
    t0=$SECONDS
    # A synthetic click track written to a temporary wav: never librosa.example(),
    # which downloads.
    "$VPY" - <<'PY'
import os, tempfile
import numpy as np
import soundfile as sf
import librosa
import matplotlib
import matplotlib.pyplot as plt  # builds the font list in MPLCONFIGDIR

sr = 16000
t = np.arange(4 * sr) / sr
y = 0.1 * np.sin(2 * np.pi * 220 * t)
y[:: sr // 2] += 0.9  # a click every 0.5 s: something for the onset/beat code to find
with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "warm.wav")
    sf.write(path, y.astype(np.float32), sr)
    y2, sr2 = librosa.load(path, sr=22050)  # resampling on load, as the course does
env = librosa.onset.onset_strength(y=y2, sr=sr2)
onsets = librosa.onset.onset_detect(onset_envelope=env, sr=sr2)
tempo, beats = librosa.beat.beat_track(onset_envelope=env, sr=sr2)
librosa.feature.mfcc(y=y2, sr=sr2, n_mfcc=13)
plt.figure(); plt.plot([0, 1]); plt.close("all")
print(f"[setup] warm-up: {len(onsets)} onsets, {len(beats)} beats found")
PY
    touch "$WARM_STAMP"
    say "caches warmed in $((SECONDS - t0)) s ($NUMBA_CACHE_DIR)"
else
    say "caches already warm"
fi
say "ready: $("$VPY" -V) in .venv"
