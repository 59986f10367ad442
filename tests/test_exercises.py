"""Every notebook 01-07 has exercises of the three kinds, all checked, numbered one to one between the list under
'## Exercises' and the cells that pose them (m3g_lite.course.guide.exercise_problems), in both editions."""
import copy
import json

import pytest

from m3g_lite.course.lessons import KINDS, exercise_problems, exercises
from m3g_lite.paths import NOTEBOOKS, STUDENT

COURSE = sorted(p.name for p in NOTEBOOKS.glob("0[1-7]*.ipynb"))


def _nb(path):
    return json.loads(path.read_text())


def test_the_course_has_its_seven_lessons():
    assert len(COURSE) == 8 and "01b_gesture_grammar.ipynb" in COURSE  # 01-07 and 01b


@pytest.mark.parametrize("name", COURSE)
def test_exercises_are_numbered_one_to_one_and_all_checked(name):
    nb = _nb(NOTEBOOKS / name)
    assert exercise_problems(nb, name[:-6]) == []
    listed, posed = exercises(nb)
    assert {k for _, k, _ in listed} == set(KINDS)
    assert sorted(e.number for e in posed) == [n for n, _, _ in listed]


@pytest.mark.parametrize("name", COURSE)
def test_the_student_edition_numbers_them_the_same(name):
    ours, theirs = exercises(_nb(NOTEBOOKS / name)), exercises(_nb(STUDENT / name))
    assert ours[0] == theirs[0]
    assert [(e.number, e.kind, e.title, e.calls) for e in ours[1]] == [(e.number, e.kind, e.title, e.calls)
                                                                        for e in theirs[1]]


def _first(nb, text):
    return next(c for c in nb["cells"] if c["cell_type"] == "markdown" and text in "".join(c["source"]))


def test_drift_is_caught():
    nb = _nb(NOTEBOOKS / "01_motion_as_data.ipynb")
    stem = "01_motion_as_data"

    renumbered = copy.deepcopy(nb)
    cell = _first(renumbered, "**Exercise 2 · Build ·")
    cell["source"] = "".join(cell["source"]).replace("**Exercise 2 · Build ·", "**Exercise 2b · Build ·")
    problems = exercise_problems(renumbered, stem)
    assert any("2b" in p for p in problems) and any("no cell poses it" in p for p in problems)

    retitled = copy.deepcopy(nb)
    cell = _first(retitled, "**Exercise 1 · Build ·")
    cell["source"] = "".join(cell["source"]).replace("Rot6D by hand", "Rot6D, by hand")
    assert any("listed as" in p for p in exercise_problems(retitled, stem))

    no_predict = copy.deepcopy(nb)
    cell = _first(no_predict, "## Exercises")
    cell["source"] = "".join(cell["source"]).replace("3. **Predict ·", "3. **Build ·")
    problems = exercise_problems(no_predict, stem)
    assert any("no Predict exercise" in p for p in problems)

    unchecked = copy.deepcopy(nb)
    k = unchecked["cells"].index(_first(unchecked, "**Exercise 4 · Investigate ·"))
    for c in unchecked["cells"][k + 1:]:
        if c["cell_type"] == "markdown":
            break
        c["source"] = "".join(c["source"]).replace("outcomes.clip_repaired(", "print(")
    problems = exercise_problems(unchecked, stem)
    assert any("calls no check" in p for p in problems)
