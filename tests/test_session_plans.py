"""The instructor guide's session plans (m3g_lite.course.sessions.session_plans) on the committed notebooks."""
import json

from m3g_lite.course import sessions as G
from m3g_lite.course.lessons import cell_seconds, exercises
from m3g_lite.paths import NOTEBOOKS


def test_every_part_of_notebooks_00_07_is_planned_once_in_course_order():
    want = [(p.stem, q.section) for p in sorted(NOTEBOOKS.glob("0[0-7]*.ipynb"))
            for q in G.lesson_parts(json.loads(p.read_text()), p.stem)]
    plans = G.session_plans()
    got = [(q.stem, q.section) for s in plans for q in s.parts]
    assert got == want and len(set(got)) == len(got)
    assert not any(q.stem.startswith("08") for s in plans for q in s.parts)


def test_sessions_fit_and_their_cut_lists_free_what_they_promise():
    for s in G.session_plans():
        assert s.minutes <= G.SESSION_MIN or len(s.parts) == 1
        assert s.minutes == round(G.OPENING_MIN + sum(q.class_min for q in s.parts), 1)
        assert all(not q.in_class and q.section != "introduction" and q in s.parts for q in s.cut)
        cuttable = sum(q.class_min for q in s.parts if not q.in_class and q.section != "introduction")
        assert sum(q.class_min for q in s.cut) >= min(G.CUT_MIN, cuttable)


def test_a_part_counts_reading_live_cells_stored_cells_and_its_exercises():
    def md(text):
        return {"cell_type": "markdown", "metadata": {}, "source": text}

    def code(seconds):
        t = {"iopub.execute_input": "2026-01-01T00:00:00.000000Z",
             "shell.execute_reply": f"2026-01-01T00:{int(seconds) // 60:02d}:{int(seconds) % 60:02d}.000000Z"}
        return {"cell_type": "code", "metadata": {"execution": t}, "source": "x = 1", "outputs": []}

    words = " ".join(["word"] * G.WORDS_PER_MIN)  # one minute of reading
    nb = {"cells": [md("# 09 · A lesson\n" + words), code(30),
                    md("## 1. A part\n" + words), code(30), code(90),
                    md("**Exercise 1 · Build · A function.**"), code(6),
                    md("**Exercise 2 · Investigate · A study.**"), code(120)], "metadata": {}}
    intro, part = G.lesson_parts(nb, "09_lesson", times={})
    assert intro.section == "introduction" and intro.live_s == 30 and intro.stored == ()
    assert part.section == "1. A part" and part.stored == ((3, 90), (5, 120))  # code cells 3 and 5 run > LIVE_MAX_S
    assert part.live_s == 36 and [e.number for e in part.in_class] == [1] and [e.number for e in part.homework] == [2]
    assert part.class_min == round(part.reading_min + 36 / 60 + G.MIN_PER_EXERCISE, 1)
    assert cell_seconds({"metadata": {}}) == 0.0  # never executed: no time
    # a measured wrong attempt of the build exercise (scripts/experiments/exercise_times.py) adds its run to the part
    row = {"solution_s": 6.0, "wrong_attempt_s": 48.0, "wrong_attempt": "slip 'x' (a slip)"}
    _, timed = G.lesson_parts(nb, "09_lesson", times={("09_lesson", 1): row, ("09_lesson", 2): row})
    assert timed.class_min == round(part.reading_min + 36 / 60 + G.MIN_PER_EXERCISE + 48 / 60, 1)


def test_exercise_times_keeps_the_slowest_machine_state(tmp_path):
    from m3g_lite.fileio import append_jsonl

    path = tmp_path / "t.jsonl"
    assert G.exercise_times(path) == {}  # not measured: no wrong attempts counted
    base = {"notebook": "09_lesson", "exercise": 1, "solution_s": 1.0, "wrong_attempt": "w"}
    append_jsonl(path, [{**base, "label": "idle", "wrong_attempt_s": 2.0}, {**base, "label": "busy", "wrong_attempt_s": 5.0},
                        {**base, "label": "idle", "wrong_attempt_s": 3.0}])
    assert G.exercise_times(path)[("09_lesson", 1)]["label"] == "busy"  # the budget holds on a busy laptop too
    assert G.exercise_times(path, label="idle")[("09_lesson", 1)]["wrong_attempt_s"] == 3.0



def test_every_exercise_of_notebooks_01_07_is_measured():
    """results/exercise_times.jsonl holds a row for each exercise the notebooks pose now, and each build
    exercise's wrong attempt printed its slip's own hint (scripts/experiments/exercise_times.py checks it as it measures)."""
    times = G.exercise_times()
    posed = [(p.stem, e) for p in sorted(NOTEBOOKS.glob("0[1-7]*.ipynb")) for e in exercises(json.loads(p.read_text()))[1]]
    assert posed and {(stem, e.number) for stem, e in posed} <= set(times)
    for stem, e in posed:
        r = times[(stem, e.number)]
        assert r["solution_s"] >= 0 and r["wrong_attempt_s"] >= 0
        if r["wrong_attempt"].startswith("slip"):
            assert r["slip_hint_printed"] is True, (stem, e.number)
