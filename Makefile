# The course's two commands (see README.md):
#   make lab    set up .venv if needed, then open JupyterLab on notebooks/
#   make test   set up .venv if needed, then run the unit tests and every notebook (nbval)
# Helpers: make setup | make refresh-notebooks | make clean-cache | make help
#
# Set-up lives in scripts/tools/setup_env.sh (idempotent: about a second when done).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

# The environment's folder and Python: `make test PYTHON=python3.13 VENV=$(CURDIR)/.venv313` keeps a
# second one beside the first (scripts/tools/setup_env.sh reads both).
VENV ?= $(CURDIR)/.venv
export VENV
ifdef PYTHON
export PYTHON
endif
PY := $(VENV)/bin/python
CACHE := $(CURDIR)/.cache

# Cache folders, kept between runs in the gitignored .cache/ (same names as
# m3g_lite/_env.py). NUMBA_CACHE_DIR matters most: without it every fresh
# process spends ~30 s compiling librosa's numba code.
export NUMBA_CACHE_DIR := $(CACHE)/numba
export MPLCONFIGDIR := $(CACHE)/matplotlib
export PYVISTA_USERDATA_PATH := $(CACHE)/pyvista
export PYDEVD_DISABLE_FILE_VALIDATION := 1
# OpenMP's idle threads sleep instead of spinning (m3g_lite/_env.py says why): here too, because the
# tests import torch before m3g_lite can set it.
export OMP_WAIT_POLICY ?= PASSIVE

# Extra arguments for JupyterLab, e.g. make lab LAB_ARGS="--no-browser --port 8899"
LAB_ARGS ?=
# Extra arguments for both pytest runs, e.g. make test PYTEST_ARGS="-x -q"
PYTEST_ARGS ?=
# Processes the tests and notebooks run in (pytest-xdist), one file or notebook per process at a time
# (--dist loadfile: a notebook's cells stay in order in one kernel). 2 halves make test's wall-clock on a
# 2-core machine; TEST_WORKERS=0 runs everything in one process, as before.
TEST_WORKERS ?= 2
XDIST := $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

NBVAL_FLAGS := --nbval-current-env --nbval-sanitize-with tests/nbval_sanitize.cfg \
               --nbval-cell-timeout 600 --nbval-kernel-startup-timeout 180 -p no:cacheprovider

.PHONY: help setup lab test nbval kernels notebooks refresh-notebooks clean-cache

help:
	@echo "make lab          set up .venv (first time ~2-3 min), open JupyterLab on notebooks/"
	@echo "make test         set up .venv, run unit tests (pytest tests) and all notebooks (nbval)"
	@echo "make setup        only the set-up (scripts/tools/setup_env.sh)"
	@echo "make notebooks    bring notebooks/*.ipynb in line with notebooks/src/*.py (jupytext) and run them"
	@echo "make refresh-notebooks  re-run all notebooks in place in the test environment (NOTEBOOKS=... for some)"
	@echo "make nbval NB=... nbval on some notebooks only"
	@echo "make kernels KERNELS=avx2  the numerics tests and the live-training notebooks with another CPU's kernels forced"
	@echo "make clean-cache  delete .cache/ (numba, matplotlib, pyvista caches)"

setup:
	@bash scripts/tools/setup_env.sh

# A person's JupyterLab: on-screen rendering allowed, the Jupyter backend of
# pyvista left to its default (interactive). The course kernel is the default
# for new notebooks.
# JupyterLab refuses to run as root unless told (containers, CI machines).
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root)
lab: export PYVISTA_OFF_SCREEN := false
lab: setup
	$(VENV)/bin/jupyter lab --ServerApp.root_dir="$(CURDIR)" \
	    --LabApp.default_url=/lab/tree/notebooks \
	    --MappingKernelManager.default_kernel_name=m3g_lite $(ROOT_FLAG) $(LAB_ARGS)

# Tests run headless and deterministic: Agg for matplotlib, EGL offscreen for
# VTK, pyvista's static (PNG) backend in notebooks.
# Inside notebook kernels matplotlib must stay on the inline backend (what
# JupyterLab uses when the stored outputs are made): under Agg a figure cell
# yields no image output and nbval reports "Missing output fields".
INLINE_MPL := module://matplotlib_inline.backend_inline
NOTEBOOK_DIR ?= notebooks
NOTEBOOKS = $(shell find $(NOTEBOOK_DIR) -name '*.ipynb' -not -path '*/.ipynb_checkpoints/*' 2>/dev/null | sort)

test refresh-notebooks nbval: export MPLBACKEND := Agg
test refresh-notebooks nbval: export VTK_DEFAULT_OPENGL_WINDOW := vtkEGLRenderWindow
test refresh-notebooks nbval: export PYVISTA_OFF_SCREEN := true
test refresh-notebooks nbval: export PYVISTA_JUPYTER_BACKEND := static
test refresh-notebooks nbval: export TQDM_DISABLE := 1

test: setup
	@echo "== unit tests: pytest tests"
	$(PY) -m pytest tests $(XDIST) $(PYTEST_ARGS)
	@echo "== notebooks: pytest --nbval $(NOTEBOOKS)"
	@if [[ -n "$(NOTEBOOKS)" ]]; then \
	    echo "MPLBACKEND=$(INLINE_MPL) $(PY) -m pytest --nbval $(NOTEBOOKS) $(NBVAL_FLAGS) $(XDIST) $(PYTEST_ARGS)"; \
	    MPLBACKEND=$(INLINE_MPL) $(PY) -m pytest --nbval $(NOTEBOOKS) $(NBVAL_FLAGS) $(XDIST) $(PYTEST_ARGS); \
	else \
	    echo "no notebooks in $(NOTEBOOK_DIR) yet: nbval step skipped"; \
	fi

# Another CPU's kernels on this machine (scripts/tools/cpu_kernels.py): the tests that compare two implementations
# and nbval of the notebooks that train live, e.g. make kernels KERNELS="avx2 sse42".
KERNELS ?= avx2
kernels: export MPLBACKEND := Agg
kernels: export VTK_DEFAULT_OPENGL_WINDOW := vtkEGLRenderWindow
kernels: export PYVISTA_OFF_SCREEN := true
kernels: export PYVISTA_JUPYTER_BACKEND := static
kernels: export TQDM_DISABLE := 1
kernels: setup
	@for k in $(KERNELS); do PY="$(PY)" bash scripts/tools/test_kernels.sh "$$k" $(XDIST) $(PYTEST_ARGS); done

# nbval on some notebooks only: make nbval NB=notebooks/01_motion_as_data.ipynb
NB ?= $(NOTEBOOK_DIR)
nbval: setup
	MPLBACKEND=$(INLINE_MPL) $(PY) -m pytest --nbval $(NB) $(NBVAL_FLAGS) $(XDIST) $(PYTEST_ARGS)

# Re-execute every notebook in place, in the same headless environment that
# `make test` compares against, so the stored outputs are the ones nbval expects.
refresh-notebooks: setup
	@for nb in $(NOTEBOOKS); do \
	    echo "== executing $$nb"; \
	    MPLBACKEND=$(INLINE_MPL) $(VENV)/bin/jupyter nbconvert --to notebook --execute --inplace \
	        --ExecutePreprocessor.kernel_name=m3g_lite --ExecutePreprocessor.timeout=600 "$$nb"; \
	    $(PY) scripts/tools/strip_widget_state.py "$$nb"; \
	done

# Each notebook is paired with its source notebooks/src/NAME.py by jupytext (the ipynb's metadata says so;
# JupyterLab saves both). --sync takes the inputs from the newer of the two and keeps the outputs of the
# cells whose code did not change; then every notebook runs to store fresh outputs.
notebooks: setup
	$(VENV)/bin/jupytext --sync notebooks/src/*.py
	$(MAKE) refresh-notebooks

clean-cache:
	rm -rf "$(CACHE)"
