"""Where the course's files are: one place for every path the package finds by itself.

A checkout holds the package next to ``checkpoints/``, ``data_samples/`` and ``notebooks/``; a
plain install has only the package (and its ``assets/``), so the folders of the checkout may be
missing there and each caller says what it needs when one is.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE_DIR", "ROOT", "ASSETS", "CHECKPOINTS", "DATA_SAMPLES", "NOTEBOOKS", "STUDENT", "portable"]

PACKAGE_DIR = Path(__file__).resolve().parent
ROOT = PACKAGE_DIR.parent               # the checkout (pyproject.toml, README.md)
ASSETS = PACKAGE_DIR / "assets"         # shipped with the package: word vectors
CHECKPOINTS = ROOT / "checkpoints"      # the shipped small checkpoints (scripts/recipes/train_checkpoints.sh)
DATA_SAMPLES = ROOT / "data_samples"    # the course corpus (python -m m3g_lite make-samples)
NOTEBOOKS = ROOT / "notebooks"          # the instructor edition
STUDENT = ROOT / "student"              # the student edition (python -m m3g_lite student-edition)


def portable(path) -> str:
    """``path`` as a results file should store it: relative to the checkout when it lies inside it (so the file
    reads the same on every machine), else as given."""
    p = Path(path)
    try:
        return Path(p.resolve().relative_to(ROOT)).as_posix()
    except ValueError:
        return str(path)
