"""Build the course notebooks from their plain-text sources, and run them to store outputs.

Sources live in ``notebooks/src/NAME.py`` in the "percent" format (readable
diffs, easy review): a line ``# %%`` starts a code cell, ``# %% [markdown]``
a markdown cell whose lines are prefixed by ``# ``. Tags for nbval go on the
cell's first line as usual (``# NBVAL_IGNORE_OUTPUT``).

    python scripts/build_notebooks.py            # every notebook
    python scripts/build_notebooks.py 01         # those whose name starts with 01

Converting drops stored outputs; ``make notebooks`` converts and then runs
every notebook in place (``make refresh-notebooks``) in the same headless
settings as ``make test``, so the stored outputs are those nbval compares.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]
SRC, OUT = ROOT / "notebooks" / "src", ROOT / "notebooks"


def parse_percent(text: str) -> list:
    cells, kind, lines = [], None, []

    def flush():
        if kind is None:
            return
        body = "\n".join(lines).strip("\n")
        if kind == "markdown":
            body = "\n".join(line[2:] if line.startswith("# ") else line.lstrip("#") for line in body.splitlines())
            cells.append(nbformat.v4.new_markdown_cell(body))
        elif body.strip():
            cells.append(nbformat.v4.new_code_cell(body))

    for line in text.splitlines():
        if line.startswith("# %%"):
            flush()
            kind, lines = ("markdown" if "[markdown]" in line else "code"), []
        elif kind is not None:
            lines.append(line)
    flush()
    return cells


def build(src: Path) -> Path:
    nb = nbformat.v4.new_notebook()
    nb.cells = parse_percent(src.read_text())
    nb.metadata["kernelspec"] = {"name": "m3g_lite", "display_name": "Python (m3g_lite)", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    out = OUT / f"{src.stem}.ipynb"
    for cell in nb.cells:  # ids stable across rebuilds keep diffs small
        cell.pop("id", None)
    nb.nbformat, nb.nbformat_minor = 4, 4
    tmp = out.with_suffix(".ipynb.tmp")
    nbformat.write(nb, str(tmp))
    tmp.replace(out)
    return out


def strip_widget_state(path: Path) -> None:
    """Drop the stored widget state (large, machine-specific; nbval does not need it) from a run notebook."""
    nb = nbformat.read(str(path), as_version=4)
    nb.metadata.pop("widgets", None)
    tmp = path.with_suffix(".ipynb.tmp")
    nbformat.write(nb, str(tmp))
    tmp.replace(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", help="notebook name prefixes (default: all)")
    ap.add_argument("--strip-widgets", nargs="+", metavar="IPYNB", help="only strip widget state from these notebooks")
    args = ap.parse_args(argv)
    if args.strip_widgets:
        for path in args.strip_widgets:
            strip_widget_state(Path(path))
        return 0
    sources = sorted(SRC.glob("*.py"))
    if args.names:
        sources = [s for s in sources if any(s.stem.startswith(n) for n in args.names)]
    for src in sources:
        print(f"wrote {build(src).relative_to(ROOT)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
