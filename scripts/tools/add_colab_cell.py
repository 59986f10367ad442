"""Put the Colab bootstrap (m3g_lite.course.colab.bootstrap_cell) into every notebook and its jupytext source.

    python scripts/tools/add_colab_cell.py [--check] [--notebooks DIR]

For each ``DIR/NAME.ipynb`` (default ``notebooks/``) and its source ``DIR/src/NAME.py`` (percent format) the
bootstrap becomes the first code cell: right after the opening markdown cell (the title and learning
goals, which the site reads), before anything runs. A notebook that already holds a bootstrap (an older
text of it included) gets its text refreshed in place; running the script twice changes nothing the
second time. The cell is stored unexecuted (no outputs, ``execution_count`` None), which is what running it
off Colab gives, so nbval passes without re-executing the notebook.

Everything else stays byte for byte: the notebook is read and written with nbformat, whose output the
course's notebooks already are (a notebook that would not come back identical is refused, never
reformatted), and the source is edited as text, a cell inserted or one cell's lines replaced.
``--check`` writes nothing and exits 1 if a file would change. After a run, rebuild the student edition
(``python -m m3g_lite student-edition``), which copies the cell from here.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # the checkout's m3g_lite, installed or not

from m3g_lite.course.colab import bootstrap_cell, is_bootstrap  # noqa: E402

CELL_START = "# %%"


def insert_at(kinds: list[str]) -> int:
    """Where a new bootstrap goes, given the cell types in order: after an opening markdown cell, else first."""
    return 1 if kinds and kinds[0] == "markdown" else 0


# ---- the notebook ------------------------------------------------------------------------------------------

def _new_cell(source: str) -> nbformat.NotebookNode:
    cell = nbformat.v4.new_code_cell(source)
    cell.pop("id", None)  # the course's notebooks are nbformat 4.4: cells carry no id
    return cell


def notebook_with_bootstrap(text: str, source: str) -> str:
    """The notebook's JSON with the bootstrap added or refreshed (``text`` itself if it already holds it)."""
    nb = nbformat.reads(text, as_version=4)
    if nbformat.writes(nb) + "\n" != text:
        raise ValueError("nbformat would reformat this notebook; refusing to rewrite it")
    found = [k for k, c in enumerate(nb.cells) if c.cell_type == "code" and is_bootstrap(c.source)]
    if found:
        cell = nb.cells[found[0]]
        cell.source, cell.outputs, cell.execution_count = source, [], None
    else:
        nb.cells.insert(insert_at([c.cell_type for c in nb.cells]), _new_cell(source))
    return nbformat.writes(nb) + "\n"


# ---- the jupytext source (percent format) ------------------------------------------------------------------

def _cells(lines: list[str]) -> list[tuple[int, int]]:
    """``(start, end)`` line ranges of the percent cells (the ``# %%`` line to the line before the next one).

    The YAML header before the first ``# %%`` is not a cell. A cell's range includes the blank line jupytext
    puts before the next cell."""
    starts = [k for k, line in enumerate(lines) if line.startswith(CELL_START)]
    return list(zip(starts, starts[1:] + [len(lines)]))


def _kind(line: str) -> str:
    return "markdown" if line.startswith(f"{CELL_START} [markdown]") else "code"


def source_with_bootstrap(text: str, source: str) -> str:
    """The percent-format source with the bootstrap cell added or refreshed."""
    lines = text.splitlines(keepends=True)
    cells = _cells(lines)
    body = [line + "\n" for line in source.split("\n")]
    for start, end in cells:
        if _kind(lines[start]) == "code" and is_bootstrap("".join(lines[start + 1:end])):
            trailing = end
            while trailing > start + 1 and not lines[trailing - 1].strip():
                trailing -= 1  # keep the blank lines that separate it from the next cell
            return "".join(lines[:start + 1] + body + lines[trailing:])
    k = insert_at([_kind(lines[s]) for s, _ in cells])
    at = cells[k][0] if k < len(cells) else len(lines)
    return "".join(lines[:at] + [CELL_START + "\n"] + body + ["\n"] + lines[at:])


# ---- the command -------------------------------------------------------------------------------------------

def pairs(notebooks: Path) -> list[tuple[Path, Path]]:
    """Every ``NAME.ipynb`` of the folder with its ``src/NAME.py`` (a notebook without a source is an error)."""
    out = []
    for nb in sorted(notebooks.glob("*.ipynb")):
        src = notebooks / "src" / f"{nb.stem}.py"
        if not src.is_file():
            raise FileNotFoundError(f"{nb}: no jupytext source {src}")
        out.append((nb, src))
    return out


def refresh(notebooks: Path, check: bool = False, source: str | None = None) -> list[Path]:
    """Add or refresh the bootstrap everywhere; returns the files that changed (or would, with ``check``)."""
    source = bootstrap_cell() if source is None else source
    changed = []
    for nb, src in pairs(notebooks):
        for path, edit in ((nb, notebook_with_bootstrap), (src, source_with_bootstrap)):
            with open(path, encoding="utf-8", newline="") as f:  # newline="": bytes in, the same bytes out
                old = f.read()
            new = edit(old, source)
            if new != old:
                changed.append(path)
                if not check:
                    tmp = path.with_name(path.name + ".tmp")  # written whole, then renamed
                    with open(tmp, "w", encoding="utf-8", newline="") as f:
                        f.write(new)
                    tmp.replace(path)
    return changed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--notebooks", type=Path, default=ROOT / "notebooks", help="folder of the .ipynb files")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file would change")
    args = parser.parse_args(argv)
    changed = refresh(args.notebooks, check=args.check)
    for path in changed:
        print(f"{'would change' if args.check else 'changed'}: {path}")
    if not changed:
        print(f"every notebook in {args.notebooks} holds the current bootstrap cell")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
