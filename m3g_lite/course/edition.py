"""The student edition: the course notebooks with their exercise solutions replaced by stubs.

``notebooks/`` is the instructor edition: every coding exercise's solution is in
place between two marker lines::

    # SOLUTION: hint shown to the student
    def my_function(x):
        \"\"\"What it does.\"\"\"
        ...the solution...
    # END SOLUTION
    checks.some_check(my_function)

``python -m m3g_lite student-edition`` writes ``student/`` (the same notebooks, the
same relative paths to ``data_samples/``): in every marked block, imports stay,
each ``def`` (and each method of a ``class``) keeps its signature and docstring
and gets the body ``raise NotImplementedError("Exercise: <hint>")``, everything
else in the block goes; the cell's outputs are cleared. Markdown cells that open with
:data:`INSTRUCTOR_ONLY` (the answers to the conceptual questions) are left out. The check call after the
block stays, so a student who runs the cell sees the hint until the function is
written, and then the check's verdict.

A notebook in ``student/`` that differs from what the tool last wrote there (a student's work: the
hashes are kept in ``student/.student-edition.json``) is never overwritten without ``--force``.

``--check`` (what CI runs, through ``tests/test_edition.py``) regenerates the
edition in memory and reports: student notebooks that are missing, stale or
extra; and any cell that differs other than by a stub where a solution was.
"""
from __future__ import annotations

import ast
import copy
import json
import re
from pathlib import Path

from .. import paths

__all__ = ["SOLUTION", "END", "INSTRUCTOR_ONLY", "instructor_only", "stub_source", "student_notebook", "build_student_edition", "check_student_edition",
           "solution_cells", "INSTRUCTOR_DIR", "STUDENT_DIR", "MANIFEST"]

ROOT = paths.ROOT
INSTRUCTOR_DIR, STUDENT_DIR = paths.NOTEBOOKS, paths.STUDENT
SOLUTION = re.compile(r"^(?P<indent>\s*)# SOLUTION(?::\s*(?P<hint>.*?))?\s*$")
# The first line of an instructor-only markdown cell (the answers to the conceptual questions)
INSTRUCTOR_ONLY = "<!-- instructor only: the student edition leaves this cell out -->"
END = re.compile(r"^\s*# END SOLUTION\s*$")
STUB_MARK = "# YOUR CODE: write the body (the instructor edition has a solution here)"


def _stub_block(block: list[str], hint: str, where: str) -> list[str]:
    """The lines of one solution block -> its stub lines."""
    src = "\n".join(block)
    try:
        tree = ast.parse(src)
    except SyntaxError as e:
        raise SyntaxError(f"{where}: the solution block does not parse: {e}") from e
    message = json.dumps(f"Exercise: {hint}" if hint else "Exercise: write this function")
    out: list[str] = []

    def signature_and_doc(node, indent: str) -> list[str]:
        first = (node.decorator_list[0].lineno if node.decorator_list else node.lineno) - 1
        body0 = node.body[0]
        has_doc = isinstance(body0, ast.Expr) and isinstance(getattr(body0, "value", None), ast.Constant) \
            and isinstance(body0.value.value, str)
        end = (body0.end_lineno if has_doc else body0.lineno - 1)
        return block[first:end]

    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out += block[node.lineno - 1:node.end_lineno]
        elif isinstance(node, ast.FunctionDef):
            lines = signature_and_doc(node, "")
            pad = " " * (node.body[0].col_offset)
            out += (["", ""] if out else []) + lines + [f"{pad}{STUB_MARK}", f"{pad}raise NotImplementedError({message})"]
        elif isinstance(node, ast.ClassDef):
            out += ["", ""] if out else []
            methods = [n for n in node.body if isinstance(n, ast.FunctionDef)]
            head_end = (methods[0].decorator_list[0].lineno if methods and methods[0].decorator_list
                        else methods[0].lineno) - 1 if methods else node.end_lineno
            out += block[node.lineno - 1:head_end]
            for k, m in enumerate(methods):
                pad = " " * m.body[0].col_offset
                out += ([""] if k else []) + signature_and_doc(m, "") + [f"{pad}{STUB_MARK}",
                                                                       f"{pad}raise NotImplementedError({message})"]
    while out and not out[-1].strip():
        out.pop()
    return out


def stub_source(source: str, where: str = "cell") -> tuple[str, int]:
    """A cell's source -> (its student version, number of solution blocks replaced)."""
    lines, out, n, i = source.split("\n"), [], 0, 0
    while i < len(lines):
        m = SOLUTION.match(lines[i])
        if not m:
            if END.match(lines[i]):
                raise ValueError(f"{where}, line {i + 1}: '# END SOLUTION' without '# SOLUTION'")
            out.append(lines[i])
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not END.match(lines[j]):
            if SOLUTION.match(lines[j]):
                raise ValueError(f"{where}, line {j + 1}: a '# SOLUTION' inside another one")
            j += 1
        if j == len(lines):
            raise ValueError(f"{where}, line {i + 1}: '# SOLUTION' without '# END SOLUTION'")
        hint = (m.group("hint") or "").strip()
        out.append(f"# Exercise{': ' + hint if hint else ''}")
        out += _stub_block(lines[i + 1:j], hint, f"{where}, line {i + 1}")
        n += 1
        i = j + 1
    return "\n".join(out), n


def solution_cells(nb: dict) -> list[int]:
    """Indices of the code cells holding a solution block."""
    return [k for k, c in enumerate(nb["cells"]) if c["cell_type"] == "code"
            and any(SOLUTION.match(line) for line in "".join(c["source"]).split("\n"))]


def instructor_only(cell: dict) -> bool:
    """A markdown cell for the instructor alone (the answers to the conceptual questions): it opens with
    :data:`INSTRUCTOR_ONLY`, and the student edition leaves it out."""
    return cell["cell_type"] == "markdown" and "".join(cell["source"]).lstrip().startswith(INSTRUCTOR_ONLY)


def student_notebook(nb: dict, name: str = "notebook") -> dict:
    """The student version of a notebook (a new dict; the input is not changed)."""
    out = copy.deepcopy(nb)
    for k in solution_cells(nb):
        cell = out["cells"][k]
        src, n = stub_source("".join(cell["source"]), f"{name}, cell {k}")
        cell["source"] = src
        cell["outputs"] = []
        cell["execution_count"] = None
        cell.setdefault("metadata", {})["m3g_lite"] = {"stub": n}
    out["cells"] = [c for c in out["cells"] if not instructor_only(c)]
    out.setdefault("metadata", {})["m3g_lite_edition"] = "student"
    out["metadata"].pop("jupytext", None)  # the instructor notebook's pairing with notebooks/src: not the student's
    return out


def _dumps(nb: dict) -> str:
    return json.dumps(nb, indent=1, ensure_ascii=False, sort_keys=True) + "\n"


def _editions(src_dir: Path) -> dict[str, str]:
    """{file name: student notebook text} for every notebook of ``src_dir`` (a fixed text form)."""
    out = {}
    for p in sorted(Path(src_dir).glob("*.ipynb")):
        nb = json.loads(p.read_text())
        out[p.name] = _dumps(student_notebook(nb, p.name))
    return out


MANIFEST = ".student-edition.json"  # in the output folder: the hash of every notebook this tool wrote there


def _sha256(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()


def _manifest(out_dir: Path) -> dict[str, str]:
    """{notebook name: sha256 of the text written} of the last build into ``out_dir`` ({} before the first)."""
    path = out_dir / MANIFEST
    try:
        written = json.loads(path.read_text()).get("written", {})
    except (FileNotFoundError, ValueError, AttributeError):
        return {}  # none (a folder never built into) or unreadable: no notebook counts as this tool's own
    return {k: v for k, v in written.items() if isinstance(k, str) and isinstance(v, str)}


def _changed(out_dir: Path, names, record: dict[str, str], new: dict[str, str]) -> list[str]:
    """The notebooks of ``names`` in ``out_dir`` that differ from what this tool last wrote there (a student's
    edits): neither what it would write now nor what its manifest records."""
    changed = []
    for name in sorted(names):
        p = out_dir / name
        if not p.is_file():
            continue
        text = p.read_text(errors="replace")
        if text != new.get(name) and _sha256(text) != record.get(name):
            changed.append(name)
    return changed


def build_student_edition(src_dir=INSTRUCTOR_DIR, out_dir=STUDENT_DIR, force: bool = False) -> list[Path]:
    """Write the student edition of every notebook in ``src_dir`` into ``out_dir`` (atomically, per file).

    Nothing a student made is lost: a notebook in ``out_dir`` that differs from what this tool last wrote
    there (the hashes in ``out_dir/.student-edition.json``) is neither overwritten nor removed, and nothing
    is written: a DataError names it (``force``: overwrite it). A notebook this tool never wrote (a
    student's own) is never removed."""
    from ..errors import DataError
    from ..fileio import atomic_write

    out_dir = Path(out_dir)
    editions = _editions(Path(src_dir))
    record = _manifest(out_dir)
    stale = sorted(n for n in (set(p.name for p in out_dir.glob("*.ipynb")) - set(editions)) if n in record)
    changed = _changed(out_dir, [*editions, *stale], record, editions)
    if changed and not force:
        more = f" (and {len(changed) - 1} more: {', '.join(changed[1:])})" if len(changed) > 1 else ""
        raise DataError(out_dir / changed[0], "file", "a student notebook as student-edition last wrote it (it "
                        "would be overwritten)", f"a notebook changed since{more}; move it away, or use --force "
                        "to overwrite")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in editions.items():
        with atomic_write(out_dir / name, "w") as f:
            f.write(text)
        written.append(out_dir / name)
        record[name] = _sha256(text)
    for name in stale:
        (out_dir / name).unlink()  # an instructor notebook was removed or renamed: its edition goes too
        record.pop(name, None)
    with atomic_write(out_dir / MANIFEST, "w") as f:
        f.write(json.dumps({"written": dict(sorted(record.items()))}, indent=1) + "\n")
    return written


def check_student_edition(src_dir=INSTRUCTOR_DIR, out_dir=STUDENT_DIR) -> list[str]:
    """Problems of the committed student edition ([] when it is up to date)."""
    src_dir, out_dir = Path(src_dir), Path(out_dir)
    problems = []
    want = _editions(src_dir)
    have = {p.name for p in out_dir.glob("*.ipynb")} if out_dir.is_dir() else set()
    for name in sorted(set(want) - have):
        problems.append(f"{out_dir / name}: missing (run python -m m3g_lite student-edition)")
    for name in sorted(have - set(want)):
        problems.append(f"{out_dir / name}: no instructor notebook {src_dir / name} any more")
    for name in sorted(set(want) & have):
        text = (out_dir / name).read_text()
        if text == want[name]:
            continue
        full = json.loads((src_dir / name).read_text())
        stud = json.loads(text)
        # compared cell by cell with the instructor cells a student sees (the instructor-only ones left out)
        inst = dict(full, cells=[c for c in full["cells"] if not instructor_only(c)])
        sol = set(solution_cells(inst))
        if len(stud.get("cells", [])) != len(inst["cells"]):
            problems.append(f"{out_dir / name}: {len(stud.get('cells', []))} cells, the instructor edition has "
                            f"{len(inst['cells'])}: stale (run python -m m3g_lite student-edition)")
            continue
        for k, (a, b) in enumerate(zip(inst["cells"], stud["cells"])):
            if k in sol:
                if "NotImplementedError" not in "".join(b["source"]):
                    problems.append(f"{out_dir / name}, cell {k}: a solution cell without its stub")
                elif "".join(b["source"]) != student_notebook(inst, name)["cells"][k]["source"]:
                    problems.append(f"{out_dir / name}, cell {k}: the stub is stale (the solution changed)")
            elif a["source"] != b["source"] or a.get("outputs") != b.get("outputs"):
                problems.append(f"{out_dir / name}, cell {k}: differs from the instructor edition (stale)")
        if not any(p.startswith(f"{out_dir / name}") for p in problems):
            problems.append(f"{out_dir / name}: stale (metadata); run python -m m3g_lite student-edition")
    return problems
