"""The instructor's guide, generated from the instructor edition of the notebooks.

``python -m m3g_lite student-edition`` writes it next to the student edition, to
``docs/instructor_guide.md``; the instructor edition of the course site publishes it as ``guide.html``.
Everything in it is read from the notebooks and the checks, so it cannot drift from them:

* the learning goals (each notebook's first cell) and the run time kept in its metadata;
* a time budget for the lesson: reading the prose at 150 words a minute, running the cells, and
  10 minutes per checked exercise (the assumptions are printed with the numbers);
* the figures worth a slide: every figure followed by a takeaway, with its section and the takeaway;
* the mistakes each check catches: for every ``checks.X(...)`` the notebook calls, what the
  student's function must do (the check's docstring) and the hint it prints when the answer is wrong
  (read from :mod:`m3g_lite.checks` itself);
* the answers to the conceptual questions: the notebook's instructor-only cells
  (:data:`m3g_lite.edition.INSTRUCTOR_ONLY`), which the student edition leaves out.
"""
from __future__ import annotations

import ast
import inspect
import json
import re
from pathlib import Path

from .edition import instructor_only
from .paths import NOTEBOOKS, ROOT

__all__ = ["GUIDE", "lesson_info", "check_hints", "lesson_plan", "guide_markdown", "write_guide", "check_guide"]

GUIDE = ROOT / "docs" / "instructor_guide.md"
WORDS_PER_MIN = 150        # reading speed assumed for the prose
MIN_PER_EXERCISE = 10      # class time assumed per checked coding exercise
_CHECK_CALL = re.compile(r"\bchecks\.([a-z_0-9]+)\(")


def check_hints() -> dict[str, tuple[str, str]]:
    """{check name: (what the function must do, the hint printed when it is wrong)} for every check of
    :mod:`m3g_lite.checks`, read from its source (the hint is the string its ``_run`` call passes)."""
    from . import checks

    tree = ast.parse(inspect.getsource(checks))
    out = {}
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef) or node.name.startswith("_"):
            continue
        doc = (ast.get_docstring(node) or "").split("\n\n")[0].replace("\n", " ")
        hint = ""
        for call in ast.walk(node):
            if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "_run" and len(call.args) >= 3:
                try:
                    hint = ast.literal_eval(call.args[2])
                except ValueError:  # a hint built at run time: not quotable here
                    hint = ""
        out[node.name] = (doc, hint)
    return out


def lesson_info(nb: dict, stem: str) -> dict:
    """Title, learning goals and figure count of an executed notebook."""
    first = next((c for c in nb["cells"] if c["cell_type"] == "markdown"), None)
    text = "".join(first["source"]) if first else stem
    title = next((line.lstrip("# ").strip() for line in text.splitlines() if line.startswith("#")), stem)
    goals, grab = [], False
    for line in text.splitlines():
        if "Learning goals" in line:
            grab = True
            continue
        if grab:
            if line.startswith("- "):
                goals.append(line[2:].strip())
            elif line.startswith("  ") and goals:
                goals[-1] += " " + line.strip()
            elif line.strip() and not line.startswith("-"):
                break
    figures = sum(1 for c in nb["cells"] for o in c.get("outputs", []) if {"image/png", "image/gif"} & set(o.get("data", {})))
    run_time = nb.get("metadata", {}).get("m3g_lite", {}).get("run_time", "")  # measured, kept in the notebook
    return {"stem": stem, "title": title, "goals": goals, "figures": figures, "run_time": run_time}


def _text(cell) -> str:
    return "".join(cell["source"])


def _words(md: str) -> int:
    return len(re.findall(r"[A-Za-z0-9']+", re.sub(r"\$[^$]*\$", " ", md)))


def lesson_plan(nb: dict, stem: str, hints: dict | None = None) -> dict:
    """What the guide says of one notebook (a dict of plain values)."""
    hints = check_hints() if hints is None else hints
    info = lesson_info(nb, stem)
    cells = nb["cells"]
    section, slides, answers, used = "", [], [], []
    for k, c in enumerate(cells):
        src = _text(c)
        if c["cell_type"] == "markdown":
            heads = [line[3:].strip() for line in src.splitlines() if line.startswith("## ")]
            section = heads[-1] if heads else section
            if instructor_only(c):
                answers.append(src.split("\n", 1)[1].strip() if "\n" in src else "")
            continue
        used += [m for m in _CHECK_CALL.findall(src) if m in hints and m not in used]
        has_figure = any({"image/png", "image/gif"} & set(o.get("data", {})) for o in c.get("outputs", []))
        after = _text(cells[k + 1]) if k + 1 < len(cells) and cells[k + 1]["cell_type"] == "markdown" else ""
        if has_figure and after.lstrip().startswith("*Takeaway:*"):
            first = after.lstrip().split("\n\n", 1)[0]  # the takeaway's own paragraph, not what follows it
            slides.append((section, " ".join(first.split())[len("*Takeaway:*"):].strip()))
    prose = sum(_words(_text(c)) for c in cells if c["cell_type"] == "markdown" and not instructor_only(c))
    return {**info, "slides": slides, "answers": answers, "checks": [(n, *hints[n]) for n in used],
            "reading_min": round(prose / WORDS_PER_MIN), "prose_words": prose}


def _run_min(run_time: str) -> int:
    """Minutes in a run-time string such as 'about 2 min' or '< 30 s' (at least 1)."""
    m = re.search(r"(\d+(?:\.\d+)?)\s*(min|s)\b", run_time or "")
    if not m:
        return 1
    v = float(m.group(1))
    return max(1, round(v if m.group(2) == "min" else v / 60))


def guide_markdown(notebooks_dir=NOTEBOOKS) -> str:
    """The whole guide as Markdown."""
    hints = check_hints()
    paths = sorted(Path(notebooks_dir).glob("*.ipynb"))
    out = ["# m3g_lite: the instructor's guide", "",
           "Generated from the instructor edition by `python -m m3g_lite student-edition` (do not edit by "
           "hand). Per notebook: what it teaches, a time budget, the figures worth a slide, the mistakes "
           "its checks catch, and the answers to its conceptual questions, which the student edition "
           "leaves out.", "",
           f"Time budgets assume reading at {WORDS_PER_MIN} words a minute and {MIN_PER_EXERCISE} minutes "
           "per checked coding exercise, plus the notebook's run time measured on a 2-core CPU; "
           "discussion and the open exercises come on top.", ""]
    for p in paths:
        plan = lesson_plan(json.loads(p.read_text()), p.stem, hints)
        n_ex = len(plan["checks"])
        total = plan["reading_min"] + _run_min(plan["run_time"]) + MIN_PER_EXERCISE * n_ex
        out += [f"## {plan['title']} (`notebooks/{p.name}`)", "", "**Learning goals**", ""]
        out += [f"- {g}" for g in plan["goals"]] or ["- (none listed)"]
        out += ["", f"**Time:** about {total} min in class: reading {plan['reading_min']} min "
                f"({plan['prose_words']} words), running {plan['run_time'] or 'not measured'}, "
                f"{n_ex} checked exercise{'s' if n_ex != 1 else ''} x {MIN_PER_EXERCISE} min.", ""]
        if plan["slides"]:
            out += ["**Figures worth a slide** (section: the takeaway under the figure)", ""]
            out += [f"{i}. *{sec or 'introduction'}*: {take}" for i, (sec, take) in enumerate(plan["slides"], 1)]
            out.append("")
        if plan["checks"]:
            out += ["**What the checks catch** (the check, what the function must do, the hint it prints "
                    "when the answer is wrong)", ""]
            out += [f"- `checks.{n}`: {doc}" + (f" Hint on a wrong answer: *{hint}*" if hint else "")
                    for n, doc, hint in plan["checks"]]
            out.append("")
        if plan["answers"]:
            body = "\n\n".join(a.replace("**Answers to the conceptual questions** (instructor edition)", "").strip()
                               for a in plan["answers"])
            out += ["**Answers to the conceptual questions**", "", body, ""]
    return "\n".join(out).rstrip() + "\n"


def write_guide(path=GUIDE, notebooks_dir=NOTEBOOKS) -> Path:
    from .fileio import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as f:
        f.write(guide_markdown(notebooks_dir))
    return path


def check_guide(path=GUIDE, notebooks_dir=NOTEBOOKS) -> list[str]:
    """Problems of the committed guide ([] when it is what the notebooks give now)."""
    path = Path(path)
    if not path.exists():
        return [f"{path}: missing (run python -m m3g_lite student-edition)"]
    if path.read_text() != guide_markdown(notebooks_dir):
        return [f"{path}: stale (run python -m m3g_lite student-edition)"]
    return []

