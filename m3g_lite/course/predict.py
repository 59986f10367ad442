"""Predict, then run: a student writes down what a cell will show before running it.

Inside a notebook's flow, before a number or a figure::

    from m3g_lite.course import predict
    predict.ask("collapse", "Of the 32 codes, how many will still win a point after 300 steps of plain "
                "gradient updates?", lo=0, hi=32)
    my_prediction = None  # <- your number, before you run the next cell

and after the cell that measures it::

    predict.reveal("collapse", my_prediction, measured=runs["plain"]["live"][-1])

``reveal`` records the prediction and the measurement, prints them side by side (and how far apart),
and says plainly when no prediction was written (``None``): nothing is graded, the point is to
commit to a number first. The printed text depends only on the two values, so under nbval (where
the prediction is left at ``None``) the stored output is the same every run. :func:`summary` lists
what was predicted in this session, for a student's own record.
"""
from __future__ import annotations

from typing import NamedTuple

__all__ = ["Question", "Record", "ask", "reveal", "records", "summary", "asked"]


class Question(NamedTuple):
    name: str
    text: str
    lo: float | None
    hi: float | None


class Record(NamedTuple):
    question: Question
    predicted: float | None
    measured: float


_QUESTIONS: dict[str, Question] = {}
_RECORDS: dict[str, Record] = {}


def asked() -> dict[str, Question]:
    """The questions asked so far in this session, by name."""
    return dict(_QUESTIONS)


def ask(name: str, text: str, lo: float | None = None, hi: float | None = None) -> Question:
    """Pose a question (printed), with the range a sensible answer lies in. Returns it."""
    if lo is not None and hi is not None and not lo < hi:
        raise ValueError(f"predict.ask({name!r}): the range needs lo < hi, got {lo}, {hi}")
    q = Question(name, text, lo, hi)
    _QUESTIONS[name] = q
    span = "" if lo is None or hi is None else f" (a number from {lo:g} to {hi:g})"
    print(f"Predict before you run the next cell{span}: {text}\nWrite it into my_prediction.")
    return q


def _number(value, what: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"predict.reveal: {what} must be a number, got {value!r}") from None


def reveal(name: str, prediction, measured) -> None:
    """Compare ``prediction`` (a number, or None when none was written) with what the cell ``measured``."""
    if name not in _QUESTIONS:
        raise KeyError(f"predict.reveal({name!r}): no such question; run its predict.ask cell first")
    q = _QUESTIONS[name]
    m = _number(measured, "the measured value")
    p = None if prediction is None else _number(prediction, "my_prediction")
    if p is not None and q.lo is not None and q.hi is not None and not q.lo <= p <= q.hi:
        raise ValueError(f"predict.reveal({name!r}): your prediction {p:g} is outside the question's range "
                         f"{q.lo:g}..{q.hi:g}")
    _RECORDS[name] = Record(q, p, m)  # summary() lists it; nothing returned, so a cell shows only the text
    if p is None:
        print(f"measured: {m:g}. (No prediction written: set my_prediction before running, then run again.)")
    else:
        off = abs(p - m)
        rel = "" if m == 0 else f", {off / abs(m):.0%} of the measured value"
        print(f"you predicted {p:g}, measured {m:g}: off by {off:g}{rel}")


def records() -> dict[str, Record]:
    """What was revealed in this session, by question name."""
    return dict(_RECORDS)


def summary() -> list[str]:
    """One line per question revealed in this session: the question, the prediction, the measurement."""
    return [f"{r.question.name}: predicted {'-' if r.predicted is None else f'{r.predicted:g}'}, "
            f"measured {r.measured:g}" for r in _RECORDS.values()]
