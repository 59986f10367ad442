"""Drop the stored widget state from executed notebooks: large, machine-specific, and nbval does not need it.

    python scripts/tools/strip_widget_state.py notebooks/04_multi_granular_tokens.ipynb ...

(``make refresh-notebooks`` calls it after executing each notebook.)
"""
from __future__ import annotations

import sys
from pathlib import Path

import nbformat


def strip_widget_state(path: Path) -> None:
    nb = nbformat.read(str(path), as_version=4)
    nb.metadata.pop("widgets", None)
    tmp = path.with_suffix(".ipynb.tmp")  # written whole, then renamed: an interrupted run loses nothing
    nbformat.write(nb, str(tmp))
    tmp.replace(path)


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        strip_widget_state(Path(arg))
