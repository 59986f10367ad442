"""The course as 90-minute teaching sessions, from the executed notebooks' measured cell times.

:func:`session_plans`: notebooks 00-07 as sessions, each ``##`` section a part with its reading time, the
measured run time of its cells (the executed notebook's cell timestamps), the cells too slow to run live,
the exercises done in class and as homework, and a cut list per session. The assumptions below are
m3g_lite's (printed with the plans in the instructor's guide, :mod:`m3g_lite.course.guide`); the run
times of the exercises, with the solution and with one wrong attempt first, are measured by
``scripts/experiments/exercise_times.py`` (:data:`EXERCISE_TIMES`).
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import NamedTuple

from ..paths import NOTEBOOKS, ROOT
from .edition import instructor_only
from .lessons import cell_seconds, cell_text, exercises, lesson_info, word_count

__all__ = ["WORDS_PER_MIN", "MIN_PER_EXERCISE", "SESSION_MIN", "EXERCISE_TIMES", "exercise_times", "Part",
           "lesson_parts", "Session", "session_plans", "sessions_markdown"]

WORDS_PER_MIN = 150        # reading speed assumed for the prose
MIN_PER_EXERCISE = 10      # class time assumed per checked coding exercise
SESSION_MIN = 90           # one teaching session
OPENING_MIN = 5            # opening and wrap-up of each session, not given to any part
LIVE_MAX_S = 60            # a cell that ran longer than this is shown stored (run before class), not run live
PREDICT_MIN = 3            # class time per predict question: write a number, run the cell, compare
CUT_MIN = 10               # each session's cut list frees at least this much (when its parts allow it)
# each exercise's measured run time, with the solution and with one wrong attempt first (scripts/experiments/exercise_times.py)
EXERCISE_TIMES = ROOT / "results" / "exercise_times.jsonl"


def run_min(run_time: str) -> int:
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


def wrong_min(times: dict, stem: str, e) -> float:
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
        words = sum(word_count(cell_text(cells[k])) for k in chunk if cells[k]["cell_type"] == "markdown"
                    and not instructor_only(cells[k]))
        code = [(k, cell_seconds(cells[k])) for k in chunk if cells[k]["cell_type"] == "code"]
        live = sum(t for _, t in code if t <= LIVE_MAX_S)
        stored = tuple((number[k], round(t)) for k, t in code if t > LIVE_MAX_S)
        found = [posed[k] for k in chunk if k in posed]
        in_class = tuple(e for e in found if e.kind != "Investigate")
        homework = tuple(e for e in found if e.kind == "Investigate")
        minutes = words / WORDS_PER_MIN + live / 60 + sum(
            PREDICT_MIN if e.kind == "Predict" else MIN_PER_EXERCISE + wrong_min(times, stem, e) for e in in_class)
        if code or words:
            parts.append(Part(stem, section, round(words / WORDS_PER_MIN, 1), round(live), stored, in_class, homework,
                              round(minutes, 1)))

    for k, c in enumerate(cells):
        heads = [line[3:].strip() for line in cell_text(c).splitlines() if line.startswith("## ")] \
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


def measured(times: dict, stem: str, e) -> str:
    """An exercise's measured runs, in words ("" where not measured)."""
    r = times.get((stem, e.number))
    if r is None or e.kind == "Predict":
        return ""
    return (f"its cells run {r['solution_s']:.0f} s with the solution; one wrong attempt first "
            f"({r['wrong_attempt']}) adds {r['wrong_attempt_s']:.0f} s")


def sessions_markdown(notebooks_dir) -> list[str]:
    plans, times = session_plans(notebooks_dir), exercise_times()
    out = ["## Session plans", "",
           f"Notebooks 00-07 as {len(plans)} sessions of {SESSION_MIN} minutes (notebook 08 needs a GPU and is "
           "left to reading). Each part is a `##` section of a notebook, in course order; its minutes are "
           f"reading at {WORDS_PER_MIN} words a minute, the cells run live (their run time measured when the "
           f"stored notebook was executed, on a 2-core CPU), {MIN_PER_EXERCISE} minutes per build exercise plus "
           "the measured run of one wrong attempt before the solution (`scripts/experiments/exercise_times.py`, "
           "`results/exercise_times.jsonl`: the slowest of the machine states measured, a 2-core machine idle or "
           f"with another process on each core), and {PREDICT_MIN} per predict question; {OPENING_MIN} minutes of "
           "each session open and close it. A "
           f"cell that ran longer than {LIVE_MAX_S} s is shown from its stored output (run it before class). "
           "Investigate exercises are homework. The cut list is what to leave out when time runs short: the "
           f"session's parts without an in-class exercise, largest first, until about {CUT_MIN} minutes are freed. "
           "Generated by `m3g_lite.course.sessions.session_plans`: these are measured times and a packing rule, not "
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
        homework = [f"{q.stem.split('_')[0]} exercise {e.number} ({e.title}" + (f"; {m}" if (m := measured(
            times, q.stem, e)) else "") + ")" for q in ses.parts for e in q.homework]
        freed = sum(q.class_min for q in ses.cut)
        out += ["", "Cut list: " + ("; ".join(f"{q.stem.split('_')[0]} '{q.section}' ({q.class_min:.0f} min)"
                                              for q in ses.cut) + f": {freed:.0f} min" if ses.cut
                                    else "nothing without an in-class exercise"), "",
                "Homework: " + ("; ".join(homework) if homework else "the parts cut, if any"), ""]
    return out
