"""The student edition: stubs where solutions were, kept in sync, runnable up to the first stub."""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import nbformat
import pytest

from m3g_lite.course.edition import (STUDENT_DIR, build_student_edition, check_student_edition, solution_cells,
                              stub_source, student_notebook)

ROOT = Path(__file__).resolve().parent.parent


def small_notebook() -> dict:
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_markdown_cell("# A lesson\n**Learning goals**\n- one"),
        nbformat.v4.new_code_cell("x = 2\nprint(x)", outputs=[nbformat.v4.new_output("stream", text="2\n")]),
        nbformat.v4.new_code_cell(
            "# SOLUTION: add the two numbers\nimport math\n\n\ndef add(a, b):\n    \"\"\"a + b.\"\"\"\n"
            "    return a + b\n# END SOLUTION\n\nprint(add(1, 2))",
            outputs=[nbformat.v4.new_output("stream", text="3\n")], execution_count=3),
        nbformat.v4.new_code_cell(
            "# SOLUTION: divide by the kernel size\nclass Half:\n    def __call__(self, x):\n        return x / 2\n"
            "# END SOLUTION\nprint(Half()(4))", outputs=[nbformat.v4.new_output("stream", text="2.0\n")]),
    ]
    return json.loads(nbformat.writes(nb))


def test_generator_replaces_each_solution_by_a_stub_and_clears_its_outputs():
    nb = small_notebook()
    st = student_notebook(nb, "small")
    assert solution_cells(nb) == [2, 3]
    assert st["cells"][1] == nb["cells"][1]  # other cells untouched, outputs kept
    for k, hint in ((2, "add the two numbers"), (3, "divide by the kernel size")):
        src = st["cells"][k]["source"]
        assert f'raise NotImplementedError("Exercise: {hint}")' in src
        assert "return" not in src and st["cells"][k]["outputs"] == [] and st["cells"][k]["execution_count"] is None
    assert "import math" in st["cells"][2]["source"] and 'def add(a, b):\n    """a + b."""' in st["cells"][2]["source"]
    assert "class Half:\n    def __call__(self, x):" in st["cells"][3]["source"]
    assert nb["cells"][2]["outputs"]  # the instructor notebook is not modified
    ns = {}
    with pytest.raises(NotImplementedError, match="add the two numbers"):
        exec(st["cells"][2]["source"], ns)


def test_unbalanced_markers_are_errors():
    with pytest.raises(ValueError, match="without '# END SOLUTION'"):
        stub_source("# SOLUTION: x\ndef f():\n    return 1\n", "cell 7")
    with pytest.raises(ValueError, match="without '# SOLUTION'"):
        stub_source("x = 1\n# END SOLUTION\n", "cell 7")


def test_sync_check_fails_when_a_solution_changes(tmp_path):
    src, out = tmp_path / "notebooks", tmp_path / "student"
    src.mkdir()
    nb = small_notebook()
    (src / "lesson.ipynb").write_text(json.dumps(nb))
    build_student_edition(src, out)
    assert check_student_edition(src, out) == []
    nb["cells"][2]["source"] = "".join(nb["cells"][2]["source"]).replace("def add(a, b):", "def add(a, b, c=0):")
    (src / "lesson.ipynb").write_text(json.dumps(nb))
    problems = check_student_edition(src, out)
    assert problems and "cell 2" in problems[0] and "stale" in problems[0]
    (src / "other.ipynb").write_text(json.dumps(small_notebook()))
    assert any("other.ipynb: missing" in p for p in check_student_edition(src, out))


def test_the_committed_student_edition_is_up_to_date():
    assert check_student_edition() == [], "run: python -m m3g_lite student-edition"


def test_every_coding_exercise_has_a_stub_and_a_check():
    from m3g_lite.course.checks import CHECKS

    for key, names in CHECKS.items():
        path = next((ROOT / "notebooks").glob(f"{key}_*.ipynb"))
        nb = json.loads(path.read_text())
        cells = solution_cells(nb)
        assert len(cells) >= 2, f"{path.name}: fewer than two coding exercises"
        sources = ["".join(nb["cells"][k]["source"]) for k in cells]
        for name in names:
            assert any(f"checks.{name}(" in s for s in sources), f"{path.name}: no solution cell calls checks.{name}"


STUDENT_NOTEBOOKS = sorted(p.name for p in STUDENT_DIR.glob("*.ipynb")
                           if solution_cells(json.loads((ROOT / "notebooks" / p.name).read_text())))


@pytest.mark.slow  # executes notebooks: 7-85 s each
@pytest.mark.parametrize("name", STUDENT_NOTEBOOKS)
def test_student_edition_runs_up_to_its_first_stub(name):
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.read(STUDENT_DIR / name, as_version=4)
    # the first stub, counted in the student notebook (it lacks the instructor-only answer cells)
    first = next(k for k, c in enumerate(nb.cells) if c.get("metadata", {}).get("m3g_lite", {}).get("stub"))
    os.environ.setdefault("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    client = NotebookClient(nb, kernel_name="python3", timeout=600,
                            resources={"metadata": {"path": str(STUDENT_DIR)}})
    with pytest.raises(CellExecutionError) as err:
        client.execute()
    assert err.value.ename == "NotImplementedError", f"{name}: stopped by {err.value.ename}, not by a stub"
    failed = [k for k, c in enumerate(nb.cells) if c.cell_type == "code"
              and any(o.get("output_type") == "error" for o in c.get("outputs", []))]
    assert failed == [first], f"{name}: the first error is in cell {failed}, the first stub is cell {first}"


# ---- the instructor's guide and the instructor-only answers (m3g_lite.course.guide) --------------------------

def test_instructor_only_cells_stay_out_of_the_student_edition(tmp_path):
    from m3g_lite.course.edition import INSTRUCTOR_ONLY

    nb = small_notebook()
    nb["cells"].insert(2, json.loads(nbformat.writes(nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_markdown_cell(INSTRUCTOR_ONLY + "\n**Answers**\n1. because.")])))["cells"][0])
    st = student_notebook(nb, "small")
    assert len(st["cells"]) == len(nb["cells"]) - 1
    assert not any(INSTRUCTOR_ONLY in "".join(c["source"]) for c in st["cells"])
    src, out = tmp_path / "notebooks", tmp_path / "student"
    src.mkdir()
    (src / "small.ipynb").write_text(json.dumps(nb))
    build_student_edition(src, out)
    assert check_student_edition(src, out) == []  # cell by cell against what a student sees


def test_every_shipped_notebook_answers_its_conceptual_questions_for_the_instructor_only():
    from m3g_lite.course.edition import instructor_only

    for p in sorted((ROOT / "notebooks").glob("*.ipynb")):
        nb = json.loads(p.read_text())
        asked_md = "".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown"
                           and not instructor_only(c))
        # notebooks 01-07 number their questions to discuss Q1, Q2, ...; 00 and 08 mark them *(Conceptual)*
        asked = asked_md.count("*(Conceptual)*") + len(re.findall(r"^- \*\*Q(\d+)\.\*\*", asked_md, re.M))
        answers = "".join("".join(c["source"]) for c in nb["cells"] if instructor_only(c))
        numbered = len([line for line in answers.splitlines() if (line[:1].isdigit() and line[1:3] == ". ")
                        or re.match(r"\*\*Q\d+\.\*\*", line)])
        assert numbered == asked, f"{p.name}: {asked} conceptual questions, {numbered} answers"
        assert re.findall(r"^- \*\*(Q\d+)\.\*\*", asked_md, re.M) == re.findall(r"^\*\*(Q\d+)\.\*\*", answers, re.M)
        student = (STUDENT_DIR / p.name).read_text()
        assert "Answers to the conceptual questions" not in student


def test_the_guide_is_read_from_the_notebooks_and_the_checks(tmp_path):
    from m3g_lite.course.guide import check_guide, check_hints, guide_markdown, write_guide

    hints = check_hints()
    assert set(hints) >= {"rot6d_to_matrix", "nearest_code", "coarse_series_alive", "clip_repaired"}
    assert "first two ROWS" in hints["rot6d_to_matrix"][1]  # the hint the check prints, from its source
    assert "in what unit is trans stored" in hints["clip_repaired"][1]  # an outcome check's hints, from its source
    assert "broken_clip" not in hints  # it hands out an exercise's input: not a check
    text = guide_markdown(ROOT / "notebooks")
    for p in sorted((ROOT / "notebooks").glob("*.ipynb")):
        assert f"(`notebooks/{p.name}`)" in text
        for module, name in set(re.findall(r"\b(checks|outcomes)\.([a-z_0-9]+)\(", p.read_text())):
            if name in hints:
                assert f"`{module}.{name}`" in text, f"{p.name}: {module}.{name} missing from the guide"
    assert text.count("**Answers to the conceptual questions**") == 9  # every notebook with a conceptual question
    assert "**Figures worth a slide**" in text and "## Summary" not in text  # takeaways alone, not what follows
    assert check_guide() == [], "docs/instructor_guide.md is stale: run python -m m3g_lite student-edition"
    stale = write_guide(tmp_path / "g.md", ROOT / "notebooks")
    stale.write_text(stale.read_text() + "edited by hand\n")
    assert check_guide(stale, ROOT / "notebooks") == [f"{stale}: stale (run python -m m3g_lite student-edition)"]
