"""Every notebook is paired with its source in notebooks/src/ (jupytext), and the two hold the same cells."""
from __future__ import annotations

from pathlib import Path

import jupytext
import nbformat
import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_every_notebook_has_a_source_and_every_source_a_notebook():
    sources = {p.stem for p in (ROOT / "notebooks" / "src").glob("*.py")}
    assert NOTEBOOKS and sources == {p.stem for p in NOTEBOOKS}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_matches_its_source(path):
    nb = nbformat.read(path, as_version=4)
    assert nb.metadata.get("jupytext", {}).get("formats") == "ipynb,src//py:percent", \
        f"{path.name} is not paired with notebooks/src/{path.stem}.py (jupytext --set-formats ipynb,src//py:percent)"
    src = jupytext.read(ROOT / "notebooks" / "src" / f"{path.stem}.py", fmt="py:percent")
    mine = [(c.cell_type, c.source) for c in nb.cells]
    theirs = [(c.cell_type, c.source) for c in src.cells]
    first = next((i for i, (a, b) in enumerate(zip(mine, theirs)) if a != b), min(len(mine), len(theirs)))
    assert mine == theirs, (f"{path.name} and its source differ from cell {first} on ({len(mine)} vs {len(theirs)} "
                            f"cells): run `jupytext --sync notebooks/src/{path.stem}.py`, then re-execute it")


def test_the_check_sees_an_edit(tmp_path):
    """The comparison can fail: an edited source cell differs from the stored notebook."""
    path = NOTEBOOKS[0]
    text = (ROOT / "notebooks" / "src" / f"{path.stem}.py").read_text().replace("# %%\n", "# %%\nx_edited = 1\n", 1)
    edited = jupytext.reads(text, fmt="py:percent")
    stored = nbformat.read(path, as_version=4)
    assert [c.source for c in edited.cells] != [c.source for c in stored.cells]


def test_run_times_live_in_the_notebooks_and_the_readme_table_agrees():
    """One place per fact: each notebook's measured run time is in its metadata (the site reads it there);
    the README's course table must say the same."""
    import re

    readme = {m.group(1): m.group(2).strip() for m in
              re.finditer(r"^\| `(\w+)` \|(?:[^|]*\|){4}([^|]*)\|", (ROOT / "README.md").read_text(), re.M)}
    stored = {p.stem: nbformat.read(p, as_version=4).metadata.get("m3g_lite", {}).get("run_time") for p in NOTEBOOKS}
    assert all(stored.values()), [k for k, v in stored.items() if not v]
    assert readme == stored
