# The course's own CI on a fork: the same script the course's CI runs (.ci/run: Debian packages, `make test`,
# the forced-kernel runs, Python 3.13 through the pip-only set-up), in a Debian 12 container as root, as there.
# Checked by actionlint in `make test` (tests/test_workflow.py).
name: course

on:
  push:
    branches: [main]
  pull_request:
  workflow_dispatch:

permissions:
  contents: read

concurrency:
  group: course-${{ github.ref }}
  cancel-in-progress: true

jobs:
  ci:
    name: unit tests and nbval (Debian 12, CPU)
    runs-on: ubuntu-latest
    timeout-minutes: 120
    container: debian:12
    env:
      CI: "true"
      # PyPI's Linux torch is a CUDA build of several GB; PyTorch's CPU index has the same release as a CPU wheel.
      PIP_EXTRA_INDEX_URL: https://download.pytorch.org/whl/cpu
    steps:
      - name: git for the checkout
        run: apt-get update -q && apt-get install -y -q --no-install-recommends git ca-certificates
      - uses: actions/checkout@v4
      - name: mark the checkout safe for git (the container runs as root on a runner-owned folder)
        run: git config --global --add safe.directory "$GITHUB_WORKSPACE"
      - name: keep pip's and the course's caches between runs
        uses: actions/cache@v4
        with:
          path: |
            ~/.cache/pip
            .cache
          key: course-${{ hashFiles('requirements.txt', 'constraints.txt', 'pyproject.toml') }}
      - name: .ci/run
        run: bash .ci/run

  pip-only:
    name: set-up without make (Python ${{ matrix.python }}, ${{ matrix.os }})
    runs-on: ${{ matrix.os }}
    timeout-minutes: 90
    strategy:
      fail-fast: false
      matrix:
        # Windows and macOS are where the pip-only path matters most, but no run there has been seen yet:
        # add windows-latest / macos-latest here once a fork has watched them pass.
        os: [ubuntu-latest]
        python: ["3.12", "3.13"]
    env:
      PIP_EXTRA_INDEX_URL: https://download.pytorch.org/whl/cpu
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - name: pip install -e ".[course,test]" -c constraints.txt
        run: python -m pip install -e ".[course,test]" -c constraints.txt
      - name: the doctor says what this machine lacks
        run: python -m m3g_lite doctor
      - name: the course kernel starts
        run: python -m m3g_lite lab --check
      - name: unit tests that need no system tools (those tests skip with their reason)
        run: python -m pytest tests -m "not slow" -q -p no:cacheprovider
