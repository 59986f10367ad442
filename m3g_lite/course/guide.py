"""The instructor's guide, generated from the instructor edition of the notebooks.

``python -m m3g_lite student-edition`` writes it next to the student edition, to
``docs/instructor_guide.md``; the instructor edition of the course site publishes it as ``guide.html``.
Everything in it is read from the notebooks and the checks, so it cannot drift from them:

* session plans (:func:`session_plans`): notebooks 00-07 as 90-minute sessions, each ``##`` section a part
  with its reading time, the measured run time of its cells (the executed notebook's cell timestamps), the
  cells too slow to run live, the exercises done in class and as homework, and a cut list per session;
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

:func:`exercises` reads a notebook's exercises from the two places they appear: the list under
``## Exercises`` (``N. **Kind · Title.**``) and the cell that poses each one (``**Exercise N · Kind ·
Title.**``, followed by the code cells that call its check). :func:`exercise_problems` says where the
two disagree (``tests/test_exercises.py`` runs it on every notebook), so the numbering in the text,
in the checked cells and in the student edition (which keeps both) stays one to one.
"""
from __future__ import annotations

import ast
import inspect
import json
import re
from pathlib import Path
from typing import NamedTuple

from .decks import figure_file, figure_slides, write_thumbnails
from .edition import instructor_only
from .outcomes import CASES, OUTCOMES
from ..paths import NOTEBOOKS, ROOT
from .slips import SLIPS

__all__ = ["GUIDE", "KINDS", "Exercise", "exercises", "exercise_problems", "lesson_info", "check_hints", "lesson_plan",
           "cell_seconds", "EXERCISE_TIMES", "exercise_times", "Part", "lesson_parts", "Session", "session_plans", "guide_markdown", "guide_figures", "write_guide",
           "check_guide"]

GUIDE = ROOT / "docs" / "instructor_guide.md"
FIGURES = "figures"        # the guide's pictures: this folder beside the guide (decks.write_thumbnails)
WORDS_PER_MIN = 150        # reading speed assumed for the prose
MIN_PER_EXERCISE = 10      # class time assumed per checked coding exercise
# Session plans (session_plans): m3g_lite's assumptions, printed with the plans.
SESSION_MIN = 90           # one teaching session
OPENING_MIN = 5            # opening and wrap-up of each session, not given to any part
LIVE_MAX_S = 60            # a cell that ran longer than this is shown stored (run before class), not run live
PREDICT_MIN = 3            # class time per predict question: write a number, run the cell, compare
CUT_MIN = 10               # each session's cut list frees at least this much (when its parts allow it)
# each exercise's measured run time, with the solution and with one wrong attempt first (scripts/exercise_times.py)
EXERCISE_TIMES = ROOT / "results" / "exercise_times.jsonl"
_CHECK_CALL = re.compile(r"\b(?:checks|outcomes)\.([a-z_0-9]+)\(")
_ASK_CALL = re.compile(r"\bpredict\.ask\(\s*\"([a-z_0-9]+)\"")
KINDS = ("Build", "Predict", "Investigate")  # the three kinds of exercise every notebook 01-07 has
_KIND = "|".join(KINDS)
_EX_ITEM = re.compile(rf"^(\d+)\. \*\*({_KIND}) · (.+?)\*\*")                # in the list under ## Exercises
_EX_HEAD = re.compile(rf"^\*\*Exercise (\d+) · ({_KIND}) · (.+?)\*\*", re.M)  # a line of the cell that poses it
_ANY_HEAD = re.compile(r"^\*\*Exercise ([0-9]+[a-z]?)\b(.*)$", re.M)


class Exercise(NamedTuple):
    number: int
    kind: str            # one of KINDS
    title: str
    calls: tuple         # checks.<name> / outcomes.<name>, or "predict:<question>", called by its cells
    cells: tuple = ()    # indices of its code cells (those after the cell that poses it, to the next markdown)


def _home(name: str) -> str:
    """The module a check lives in: 'outcomes' for the investigate checks, else 'checks'."""
    return "outcomes" if any(name in names for names in OUTCOMES.values()) else "checks"


def _title(t: str) -> str:
    return t.strip().rstrip(".").strip()


def exercises(nb: dict) -> tuple[list[tuple[int, str, str]], list[Exercise]]:
    """(the list under ``## Exercises`` as (number, kind, title), the posed exercises in cell order)."""
    cells = nb["cells"]
    listed, posed = [], []
    for k, c in enumerate(cells):
        if c["cell_type"] != "markdown":
            continue
        src = _text(c)
        if any(line.startswith("## Exercises") for line in src.splitlines()):
            listed += [(int(m[1]), m[2], _title(m[3])) for m in map(_EX_ITEM.match, src.splitlines()) if m]
        head = _EX_HEAD.search(src)
        if head:
            calls, own = [], []
            for k2 in range(k + 1, len(cells)):
                c2 = cells[k2]
                if c2["cell_type"] == "markdown":
                    break
                own.append(k2)
                code = _text(c2)
                calls += [f"{_home(n)}.{n}" for n in _CHECK_CALL.findall(code) if n not in CASES]
                calls += [f"predict:{q}" for q in _ASK_CALL.findall(code)]
            posed.append(Exercise(int(head[1]), head[2], _title(head[3]), tuple(dict.fromkeys(calls)), tuple(own)))
    return listed, posed


def exercise_problems(nb: dict, stem: str) -> list[str]:
    """Where a notebook's exercises are not numbered one to one, miss a kind, or go unchecked ([] if none)."""
    from .checks import CHECKS

    listed, posed = exercises(nb)
    out = []
    numbers = [n for n, _, _ in listed]
    if numbers != list(range(1, len(numbers) + 1)):
        out.append(f"{stem}: the exercise list is numbered {numbers}, not 1..{len(numbers)}")
    for c in nb["cells"]:  # a posed exercise the strict pattern did not read (a number such as 2b, a kind left out)
        for m in _ANY_HEAD.finditer(_text(c) if c["cell_type"] == "markdown" else ""):
            if not _EX_HEAD.match(m[0]):
                out.append(f"{stem}: 'Exercise {m[1]}' is not posed as '**Exercise N · Kind · Title.**' (Kind: {', '.join(KINDS)})")
    by_number = {}
    for e in posed:
        if e.number in by_number:
            out.append(f"{stem}: exercise {e.number} is posed twice")
        by_number[e.number] = e
    for n, kind, title in listed:
        e = by_number.get(n)
        if e is None:
            out.append(f"{stem}: exercise {n} ({kind} · {title}) is listed but no cell poses it")
        elif (e.kind, e.title) != (kind, title):
            out.append(f"{stem}: exercise {n} is listed as '{kind} · {title}' but posed as '{e.kind} · {e.title}'")
    for n in sorted(set(by_number) - set(numbers)):
        out.append(f"{stem}: exercise {n} is posed but not listed under ## Exercises")
    for kind in KINDS:
        if not any(k == kind for _, k, _ in listed):
            out.append(f"{stem}: no {kind} exercise")
    checked = set()
    for e in posed:
        checks_called = [c for c in e.calls if not c.startswith("predict:")]
        if e.kind == "Predict" and not any(c.startswith("predict:") for c in e.calls):
            out.append(f"{stem}: exercise {e.number} (Predict) asks nothing: its next code cell must call predict.ask")
        if e.kind != "Predict" and not checks_called:
            out.append(f"{stem}: exercise {e.number} ({e.kind}) calls no check")
        checked |= {c.split(".", 1)[1] for c in checks_called}
    key = stem.split("_")[0]
    registered = set(CHECKS.get(key, ())) | set(OUTCOMES.get(key, ()))
    if checked != registered:
        out.append(f"{stem}: its exercises call {sorted(checked)}, checks.CHECKS and outcomes.OUTCOMES list "
                   f"{sorted(registered)}")
    return out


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
    answers, used = [], []
    for c in cells:
        src = _text(c)
        if c["cell_type"] == "markdown":
            if instructor_only(c):
                answers.append(src.split("\n", 1)[1].strip() if "\n" in src else "")
            continue
        used += [m for m in _CHECK_CALL.findall(src) if m in hints and m not in used]
    slides = figure_slides(nb, stem)
    prose = sum(_words(_text(c)) for c in cells if c["cell_type"] == "markdown" and not instructor_only(c))
    return {**info, "slides": slides, "answers": answers, "checks": [(n, *hints[n]) for n in used],
            "exercises": sorted(exercises(nb)[1], key=lambda e: e.number),
            "reading_min": round(prose / WORDS_PER_MIN), "prose_words": prose}


def _run_min(run_time: str) -> int:
    """Minutes in a run-time string such as 'about 2 min' or '< 30 s' (at least 1)."""
    m = re.search(r"(\d+(?:\.\d+)?)\s*(min|s)\b", run_time or "")
    if not m:
        return 1
    v = float(m.group(1))
    return max(1, round(v if m.group(2) == "min" else v / 60))


def exercise_times(path=EXERCISE_TIMES, label: str | None = None) -> dict:
    """(notebook stem, exercise number) -> its measured row (``solution_s``, the run time of the exercise's
    cells with the solution; ``wrong_attempt_s``, one wrong attempt run first, and what it was): of the
    machine states measured (an idle machine, a busy one: the row's ``label``), the slowest, so a budget holds
    on a student's laptop that is doing something else; ``label``: that state's rows only. {} where the file is
    missing: the budgets then count no wrong attempt."""
    from ..fileio import read_jsonl

    out: dict = {}
    for r in read_jsonl(path) if Path(path).is_file() else []:
        if label is not None and r.get("label") != label:
            continue
        key, cost = (r["notebook"], r["exercise"]), r["solution_s"] + r["wrong_attempt_s"]
        if key not in out or cost >= out[key]["solution_s"] + out[key]["wrong_attempt_s"]:
            out[key] = r
    return out


def _wrong_min(times: dict, stem: str, e) -> float:
    return times.get((stem, e.number), {}).get("wrong_attempt_s", 0.0) / 60


class Part(NamedTuple):
    """One ``## `` section of a notebook, as a session plan counts it."""
    stem: str
    section: str
    reading_min: float
    live_s: float             # measured run time of the cells run live (each <= LIVE_MAX_S)
    stored: tuple             # (code cell number, seconds) of the cells shown stored (> LIVE_MAX_S)
    in_class: tuple           # Exercise: build and predict exercises, done in class
    homework: tuple           # Exercise: investigate exercises
    class_min: float          # reading + live running + the in-class exercises


def cell_seconds(cell, missing: float = 0.0) -> float:
    """A code cell's measured run time (its execution timestamps, kept in the executed notebook);
    ``missing`` where the cell holds none (never executed, or executed without timing)."""
    from datetime import datetime

    t = cell.get("metadata", {}).get("execution", {})
    a, b = t.get("iopub.execute_input"), t.get("shell.execute_reply")
    if not a or not b:
        return missing
    return max(0.0, (datetime.fromisoformat(b.replace("Z", "+00:00"))
                     - datetime.fromisoformat(a.replace("Z", "+00:00"))).total_seconds())


def lesson_parts(nb: dict, stem: str, times: dict | None = None) -> list[Part]:
    """An executed notebook cut at its ``## `` headings (what comes before the first is "introduction").
    An in-class build exercise counts MIN_PER_EXERCISE plus one wrong attempt's measured run (``times``:
    :func:`exercise_times`, read here when not given); its solution's run is in the part's live cells."""
    times = exercise_times() if times is None else times
    posed = {e.cells[0] - 1 if e.cells else -1: e for e in exercises(nb)[1]}  # the markdown cell posing each
    parts, section, k0 = [], "introduction", 0
    cells = nb["cells"]
    number = {k: n for n, k in enumerate((k for k, c in enumerate(cells) if c["cell_type"] == "code"), 1)}

    def close(k1):
        chunk = range(k0, k1)
        words = sum(_words(_text(cells[k])) for k in chunk if cells[k]["cell_type"] == "markdown"
                    and not instructor_only(cells[k]))
        code = [(k, cell_seconds(cells[k])) for k in chunk if cells[k]["cell_type"] == "code"]
        live = sum(t for _, t in code if t <= LIVE_MAX_S)
        stored = tuple((number[k], round(t)) for k, t in code if t > LIVE_MAX_S)
        found = [posed[k] for k in chunk if k in posed]
        in_class = tuple(e for e in found if e.kind != "Investigate")
        homework = tuple(e for e in found if e.kind == "Investigate")
        minutes = words / WORDS_PER_MIN + live / 60 + sum(
            PREDICT_MIN if e.kind == "Predict" else MIN_PER_EXERCISE + _wrong_min(times, stem, e) for e in in_class)
        if code or words:
            parts.append(Part(stem, section, round(words / WORDS_PER_MIN, 1), round(live), stored, in_class, homework,
                              round(minutes, 1)))

    for k, c in enumerate(cells):
        heads = [line[3:].strip() for line in _text(c).splitlines() if line.startswith("## ")] \
            if c["cell_type"] == "markdown" else []
        if heads:
            close(k)
            section, k0 = heads[-1], k
    close(len(cells))
    return parts


class Session(NamedTuple):
    number: int
    parts: tuple              # Part, in course order
    minutes: float            # the parts' class minutes plus OPENING_MIN
    cut: tuple                # Part: what to leave out when time runs short (no in-class exercise in it)
    goals: tuple              # (stem, goal) of the notebooks the session starts


def session_plans(notebooks_dir=NOTEBOOKS) -> list[Session]:
    """The course (notebooks 00-07; 08 needs a GPU and is left to the reader) as SESSION_MIN-minute sessions:
    parts in course order, each session filled until the next part would not fit. The cut list takes the
    session's parts without an in-class exercise, largest first (never a notebook's introduction), until
    they free CUT_MIN minutes."""
    parts, goals, times = [], {}, exercise_times()
    for p in sorted(Path(notebooks_dir).glob("0[0-7]*.ipynb")):
        nb = json.loads(p.read_text())
        parts += lesson_parts(nb, p.stem, times)
        goals[p.stem] = lesson_info(nb, p.stem)["goals"]
    sessions, current = [], []

    def close():
        if not current:
            return
        cuttable = sorted((q for q in current if not q.in_class and q.section != "introduction"),
                          key=lambda q: -q.class_min)
        cut, freed = [], 0.0
        for q in cuttable:
            if freed >= CUT_MIN:
                break
            cut.append(q)
            freed += q.class_min
        started = [q.stem for q in current if q.section == "introduction"]
        minutes = round(OPENING_MIN + sum(q.class_min for q in current), 1)
        sessions.append(Session(len(sessions) + 1, tuple(current), minutes, tuple(cut),
                                tuple((st, g) for st in started for g in goals[st])))
        current.clear()

    for q in parts:
        if current and OPENING_MIN + sum(x.class_min for x in current) + q.class_min > SESSION_MIN:
            close()
        current.append(q)
    close()
    return sessions


def _measured(times: dict, stem: str, e) -> str:
    """An exercise's measured runs, in words ("" where not measured)."""
    r = times.get((stem, e.number))
    if r is None or e.kind == "Predict":
        return ""
    return (f"its cells run {r['solution_s']:.0f} s with the solution; one wrong attempt first "
            f"({r['wrong_attempt']}) adds {r['wrong_attempt_s']:.0f} s")


def _sessions_markdown(notebooks_dir) -> list[str]:
    plans, times = session_plans(notebooks_dir), exercise_times()
    out = ["## Session plans", "",
           f"Notebooks 00-07 as {len(plans)} sessions of {SESSION_MIN} minutes (notebook 08 needs a GPU and is "
           "left to reading). Each part is a `##` section of a notebook, in course order; its minutes are "
           f"reading at {WORDS_PER_MIN} words a minute, the cells run live (their run time measured when the "
           f"stored notebook was executed, on a 2-core CPU), {MIN_PER_EXERCISE} minutes per build exercise plus "
           "the measured run of one wrong attempt before the solution (`scripts/exercise_times.py`, "
           "`results/exercise_times.jsonl`: the slowest of the machine states measured, a 2-core machine idle or "
           f"with another process on each core), and {PREDICT_MIN} per predict question; {OPENING_MIN} minutes of "
           "each session open and close it. A "
           f"cell that ran longer than {LIVE_MAX_S} s is shown from its stored output (run it before class). "
           "Investigate exercises are homework. The cut list is what to leave out when time runs short: the "
           f"session's parts without an in-class exercise, largest first, until about {CUT_MIN} minutes are freed. "
           "Generated by `m3g_lite.course.guide.session_plans`: these are measured times and a packing rule, not "
           "classroom experience; discussion comes on top. Each session has a slide deck, `decks/session_N.html` "
           "of the instructor site (`python -m m3g_lite site -o DIR`; `m3g_lite.course.decks`): the session's notebooks "
           "and goals, the paper's equations each notebook it starts teaches (typeset), every figure of its parts "
           "with its takeaway, and its exercises, homework and cut list. It opens from disk without network "
           "(arrow keys or a click move through it; printing gives one slide per page).", ""]
    for ses in plans:
        stems = list(dict.fromkeys(q.stem for q in ses.parts))
        out += [f"### Session {ses.number}: about {ses.minutes:.0f} min ({', '.join(stems)})", ""]
        if ses.goals:
            out += ["Goals (of the notebooks this session starts):", ""]
            out += [f"- {st.split('_')[0]}: {g}" for st, g in ses.goals] + [""]
        out += ["| notebook | part | reading | run live | shown stored | in class | min |",
                "|---|---|---|---|---|---|---|"]
        for q in ses.parts:
            stored = ", ".join(f"cell {n} ({t} s)" for n, t in q.stored) or "-"
            ex = ", ".join(f"{e.kind.lower()} ex. {e.number}" for e in q.in_class) or "-"
            out.append(f"| {q.stem.split('_')[0]} | {q.section} | {q.reading_min:.0f} min | {q.live_s:.0f} s | "
                       f"{stored} | {ex} | {q.class_min:.0f} |")
        homework = [f"{q.stem.split('_')[0]} exercise {e.number} ({e.title}" + (f"; {m}" if (m := _measured(
            times, q.stem, e)) else "") + ")" for q in ses.parts for e in q.homework]
        freed = sum(q.class_min for q in ses.cut)
        out += ["", "Cut list: " + ("; ".join(f"{q.stem.split('_')[0]} '{q.section}' ({q.class_min:.0f} min)"
                                              for q in ses.cut) + f": {freed:.0f} min" if ses.cut
                                    else "nothing without an in-class exercise"), "",
                "Homework: " + ("; ".join(homework) if homework else "the parts cut, if any"), ""]
    return out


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
    out += _sessions_markdown(notebooks_dir)
    times = exercise_times()
    for p in paths:
        plan = lesson_plan(json.loads(p.read_text()), p.stem, hints)
        n_ex = sum(e.kind != "Predict" for e in plan["exercises"]) or len(plan["checks"])
        wrong = sum(_wrong_min(times, p.stem, e) for e in plan["exercises"] if e.kind != "Predict")
        total = round(plan["reading_min"] + _run_min(plan["run_time"]) + MIN_PER_EXERCISE * n_ex + wrong)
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
                    + (f": {m}" if (m := _measured(times, p.stem, e)) else "") for e in plan["exercises"]]
            out.append("")
        if plan["checks"]:
            out += ["**What the checks catch** (the check, what the function must do, and the hint it prints "
                    "when the answer is wrong: for a build exercise, the wrong answers a class will write, each "
                    "with the hint the check prints when it recognises that one, then the hint for any other)", ""]
            number = {c.split(".", 1)[1]: e.number for e in plan["exercises"] for c in e.calls if "." in c}
            for n, doc, hint in plan["checks"]:
                head = f"- `{_home(n)}.{n}`" + (f" (exercise {number[n]})" if n in number else "") + f": {doc}"
                known = SLIPS.get(n, ()) if _home(n) == "checks" else ()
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

