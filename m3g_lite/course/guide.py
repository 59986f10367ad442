"""The instructor's guide, generated from the instructor edition of the notebooks.

``python -m m3g_lite student-edition`` writes it next to the student edition, to
``docs/instructor_guide.md``; the instructor edition of the course site publishes it as ``guide.html``.
Everything in it is read from the notebooks and the checks, so it cannot drift from them:

* session plans (:func:`m3g_lite.course.sessions.session_plans`): notebooks 00-07 as 90-minute sessions,
  each ``##`` section a part with its reading time, the measured run time of its cells, the cells too slow
  to run live, the exercises done in class and as homework, and a cut list per session;
* the learning goals (each notebook's first cell) and the run time kept in its metadata;
* a time budget for the lesson: reading the prose at 150 words a minute, running the cells, and
  10 minutes per checked exercise (the assumptions are printed with the numbers);
* the figures worth a slide: every figure followed by a takeaway, with its section, the takeaway and the
  figure itself (a thumbnail in ``docs/figures/``, :mod:`m3g_lite.course.decks`, which also makes the slide decks);
* the mistakes each check catches: for every ``checks.X(...)`` the notebook calls, what the
  student's function must do (the check's docstring), the wrong answers a class will write and the hint
  the check prints for each (:data:`m3g_lite.course.slips.SLIPS`, which the check recognises by what the answer
  returns), and the general hint for any other wrong answer (read from :mod:`m3g_lite.course.checks` itself);
* the exercises, numbered as the notebook numbers them, with their kind and the check that checks each;
* the answers to the conceptual questions: the notebook's instructor-only cells
  (:data:`m3g_lite.course.edition.INSTRUCTOR_ONLY`), which the student edition leaves out.

The notebooks are read through :mod:`m3g_lite.course.lessons` (exercises, goals, prose, cell times).
"""
from __future__ import annotations

import ast
import inspect
import json
from pathlib import Path

from ..paths import NOTEBOOKS, ROOT
from .decks import figure_file, figure_slides, write_thumbnails
from .edition import instructor_only
from .lessons import CHECK_CALL, cell_text, check_module, exercises, lesson_info, word_count
from .sessions import MIN_PER_EXERCISE, WORDS_PER_MIN, exercise_times, measured, run_min, sessions_markdown, wrong_min
from .slips import SLIPS

__all__ = ["GUIDE", "check_hints", "lesson_plan", "guide_markdown", "guide_figures", "write_guide", "check_guide"]

GUIDE = ROOT / "docs" / "instructor_guide.md"
FIGURES = "figures"        # the guide's pictures: this folder beside the guide (decks.write_thumbnails)


def _literal(node) -> str:
    """A string expression's text; an f-string's fields become '...'."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else "..." for v in node.values)
    return ""


def check_hints() -> dict[str, tuple[str, str]]:
    """{check name: (what the function must do, the hint printed when it is wrong)} for every check of
    :mod:`m3g_lite.course.checks` and :mod:`m3g_lite.course.outcomes`, read from their source: a build check's hint is the
    string its ``_run`` call passes; an outcome check's hints are the strings it assigns to ``hint`` (one per
    way of missing the goal, joined by ' / ')."""
    from . import checks, outcomes

    out = {}
    for module in (checks, outcomes):
        for node in ast.parse(inspect.getsource(module)).body:
            if not isinstance(node, ast.FunctionDef) or node.name.startswith("_") or node.name in outcomes.CASES:
                continue
            doc = (ast.get_docstring(node) or "").split("\n\n")[0].replace("\n", " ")
            hints = []
            for call in ast.walk(node):
                if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "_run" and len(call.args) >= 3:
                    try:
                        hints.append(ast.literal_eval(call.args[2]))
                    except ValueError:  # a hint built at run time: not quotable here
                        pass
                if isinstance(call, ast.Assign) and any(getattr(t, "id", "") == "hint" for t in call.targets):
                    v = call.value.body if isinstance(call.value, ast.IfExp) else call.value
                    hints.append(_literal(v))
            out[node.name] = (doc, " / ".join(h for h in hints if h))
    return out


def lesson_plan(nb: dict, stem: str, hints: dict | None = None) -> dict:
    """What the guide says of one notebook (a dict of plain values)."""
    hints = check_hints() if hints is None else hints
    info = lesson_info(nb, stem)
    cells = nb["cells"]
    answers, used = [], []
    for c in cells:
        src = cell_text(c)
        if c["cell_type"] == "markdown":
            if instructor_only(c):
                answers.append(src.split("\n", 1)[1].strip() if "\n" in src else "")
            continue
        used += [m for m in CHECK_CALL.findall(src) if m in hints and m not in used]
    slides = figure_slides(nb, stem)
    prose = sum(word_count(cell_text(c)) for c in cells if c["cell_type"] == "markdown" and not instructor_only(c))
    return {**info, "slides": slides, "answers": answers, "checks": [(n, *hints[n]) for n in used],
            "exercises": sorted(exercises(nb)[1], key=lambda e: e.number),
            "reading_min": round(prose / WORDS_PER_MIN), "prose_words": prose}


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
    out += sessions_markdown(notebooks_dir)
    times = exercise_times()
    for p in paths:
        plan = lesson_plan(json.loads(p.read_text()), p.stem, hints)
        n_ex = sum(e.kind != "Predict" for e in plan["exercises"]) or len(plan["checks"])
        wrong = sum(wrong_min(times, p.stem, e) for e in plan["exercises"] if e.kind != "Predict")
        total = round(plan["reading_min"] + run_min(plan["run_time"]) + MIN_PER_EXERCISE * n_ex + wrong)
        out += [f"## {plan['title']} (`notebooks/{p.name}`)", "", "**Learning goals**", ""]
        out += [f"- {g}" for g in plan["goals"]] or ["- (none listed)"]
        out += ["", f"**Time:** about {total} min in class: reading {plan['reading_min']} min "
                f"({plan['prose_words']} words), running {plan['run_time'] or 'not measured'}, "
                f"{n_ex} checked exercise{'s' if n_ex != 1 else ''} x {MIN_PER_EXERCISE} min"
                + (f", one wrong attempt's run before each solution {wrong * 60:.0f} s (measured)" if times else "")
                + ".", ""]
        if plan["slides"]:
            out += ["**Figures worth a slide** (section: the takeaway under the figure; the figure as the executed "
                    "notebook stores it, smaller; on the instructor site each session's deck shows them full size)", ""]
            for fig in plan["slides"]:
                out += [f"{fig.number}. *{fig.section}*: {fig.takeaway}", "",
                        f"   ![{p.stem}, figure {fig.number}]({FIGURES}/{figure_file(fig)})", ""]
        if plan["exercises"]:
            out += ["**Exercises** (numbered as in the notebook and the student edition)", ""]
            out += [f"{e.number}. *{e.kind}*: {e.title}"
                    + (f" (`{', '.join(c for c in e.calls if not c.startswith('predict:'))}`)" if e.kind != "Predict" else
                       " (inside the lesson, `m3g_lite.course.predict`)")
                    + (f": {m}" if (m := measured(times, p.stem, e)) else "") for e in plan["exercises"]]
            out.append("")
        if plan["checks"]:
            out += ["**What the checks catch** (the check, what the function must do, and the hint it prints "
                    "when the answer is wrong: for a build exercise, the wrong answers a class will write, each "
                    "with the hint the check prints when it recognises that one, then the hint for any other)", ""]
            number = {c.split(".", 1)[1]: e.number for e in plan["exercises"] for c in e.calls if "." in c}
            for n, doc, hint in plan["checks"]:
                head = f"- `{check_module(n)}.{n}`" + (f" (exercise {number[n]})" if n in number else "") + f": {doc}"
                known = SLIPS.get(n, ()) if check_module(n) == "checks" else ()
                if known:  # a build check: the slips it recognises, then its general hint
                    out.append(f"{head} Wrong answers and the hint each gets:")
                    out += [f"  - {s.what}: *{s.hint}*" for s in known]
                    out += [f"  - any other wrong answer: *{hint}*"] if hint else []
                else:
                    out.append(head + (f" Hint on a wrong answer: *{hint}*" if hint else ""))
            out.append("")
        if plan["answers"]:
            body = "\n\n".join(a.replace("**Answers to the conceptual questions** (instructor edition)", "").strip()
                               for a in plan["answers"])
            out += ["**Answers to the conceptual questions**", "", body, ""]
    return "\n".join(out).rstrip() + "\n"


def guide_figures(notebooks_dir=NOTEBOOKS) -> list:
    """The figures the guide shows (:class:`m3g_lite.course.decks.FigureSlide`), in the guide's order."""
    return [f for p in sorted(Path(notebooks_dir).glob("*.ipynb")) for f in figure_slides(json.loads(p.read_text()), p.stem)]


def write_guide(path=GUIDE, notebooks_dir=NOTEBOOKS) -> Path:
    """The guide (Markdown) and its pictures (``figures/`` beside it, each figure's thumbnail)."""
    from ..fileio import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_thumbnails(path.parent / FIGURES, guide_figures(notebooks_dir))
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
    folder = path.parent / FIGURES
    return [f"{folder / figure_file(f)}: missing (run python -m m3g_lite student-edition)"
            for f in guide_figures(notebooks_dir) if not (folder / figure_file(f)).is_file()]

