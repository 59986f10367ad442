"""Reading an executed notebook of the course: its exercises, learning goals, prose and cell run times.

:func:`exercises` reads a notebook's exercises from the two places they appear: the list under
``## Exercises`` (``N. **Kind · Title.**``) and the cell that poses each one (``**Exercise N · Kind ·
Title.**``, followed by the code cells that call its check). :func:`exercise_problems` says where the
two disagree (``tests/test_exercises.py`` runs it on every notebook), so the numbering in the text,
in the checked cells and in the student edition (which keeps both) stays one to one. The session plans
(:mod:`m3g_lite.course.sessions`) and the guide (:mod:`m3g_lite.course.guide`) read notebooks through it.
"""
from __future__ import annotations

import re
from typing import NamedTuple

from .outcomes import CASES, OUTCOMES

__all__ = ["KINDS", "Exercise", "exercises", "exercise_problems", "lesson_info", "cell_seconds", "CHECK_CALL", "check_module",
           "cell_text", "word_count"]

CHECK_CALL = re.compile(r"\b(?:checks|outcomes)\.([a-z_0-9]+)\(")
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


def check_module(name: str) -> str:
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
        src = cell_text(c)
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
                code = cell_text(c2)
                calls += [f"{check_module(n)}.{n}" for n in CHECK_CALL.findall(code) if n not in CASES]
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
        for m in _ANY_HEAD.finditer(cell_text(c) if c["cell_type"] == "markdown" else ""):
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


def cell_text(cell) -> str:
    return "".join(cell["source"])


def word_count(md: str) -> int:
    return len(re.findall(r"[A-Za-z0-9']+", re.sub(r"\$[^$]*\$", " ", md)))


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
