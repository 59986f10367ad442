"""Praat TextGrids, the word timings of BEAT2: read, checked, written.

BEAT2 gives each clip's words as a Praat TextGrid from a forced aligner, tier "words" (empty text = silence)
and tier "phones" (BEAT2 dataset page). :func:`read_textgrid` reads both of Praat's text formats (the long
one and the short one) into :class:`TextGrid` ({tier: intervals} plus the file's own time span), refusing
what is not one with a :class:`m3g_lite.errors.DataError` that names the line; :func:`write_textgrid` writes
the long format (the corpus generator's); :func:`word_tier` picks the words tier; :func:`check_duration` says
whether a TextGrid and its audio agree. What the words become per motion frame is :mod:`m3g_lite.text`'s.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import NamedTuple

from .errors import DataError
from .fileio import atomic_write

__all__ = ["Interval", "Tiers", "TextGrid", "read_textgrid", "write_textgrid", "word_tier", "check_duration"]

Interval = tuple[float, float, str]   # (start s, end s, text); a point is (t, t, mark)
Tiers = dict[str, list[Interval]]     # {tier name: intervals in time order}


class TextGrid(dict):
    """What :func:`read_textgrid` returns: the tiers ({name: intervals}, compared as a plain dict) and the
    file's own time span, ``xmin`` / ``xmax`` of its header (Praat's: every tier covers it)."""

    def __init__(self, tiers: Tiers, xmin: float = 0.0, xmax: float | None = None):
        super().__init__(tiers)
        self.xmin = float(xmin)
        self.xmax = float(xmax) if xmax is not None else max((iv[1] for ivs in tiers.values() for iv in ivs), default=0.0)


_EPS = 1e-6   # seconds: aligners print rounded floats, so tiny overlaps are not errors


# ----------------------------------------------------------------------------- TextGrid
# Both Praat text formats are the same sequence of values -- strings, numbers
# and <flags> -- the long one merely adds labels ("xmin =", "intervals [3]:").
# So one tokenizer serves both: it keeps values and drops labels.
_TOKEN = re.compile(r'"(?P<str>(?:[^"]|"")*)"'       # "text", "" is an escaped quote
                    r'|(?P<flag><\w+>)'
                    r'|\[\d*\]'                          # item [1]: -- an index, not a value
                    r'|(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)'
                    r'|(?P<word>[^\s"=:?\[\]]+)')         # a bare word: a label, or garbage
# the label words of the long format; any other bare word is kept, so that
# "xmin = abc" reports 'abc' instead of silently shifting every later value
_LABELS = {"File", "type", "Object", "class", "xmin", "xmax", "tiers", "size", "item",
           "intervals", "points", "name", "text", "mark", "number", "time"}


class _Tok(NamedTuple):
    kind: str    # "str" | "num" | "flag" | "word" (an unquoted non-label)
    value: str
    line: int


def _tokens(text: str) -> list[_Tok]:
    out, line, pos = [], 1, 0
    for m in _TOKEN.finditer(text):
        line += text.count("\n", pos, m.start())
        pos = m.start()
        kind = m.lastgroup
        if kind == "word" and m.group(kind) in _LABELS:
            continue
        if kind is not None:
            value = m.group(kind).replace('""', '"') if kind == "str" else m.group(kind)
            out.append(_Tok(kind, value, line))
    return out


def _decode(raw: bytes) -> str:
    """Praat writes UTF-8, or UTF-16 with a byte-order mark for non-ASCII text."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        return raw.decode("utf-16")
    return raw.decode("utf-8-sig", errors="replace")


class _Reader:
    """Walks the token list; every error names the file, the field and the line."""

    def __init__(self, path: Path, toks: list[_Tok]):
        self.path, self.toks, self.i = path, toks, 0

    def _next(self, field: str, expected: str) -> _Tok:
        if self.i >= len(self.toks):
            raise DataError(self.path, field, expected, got="end of file (truncated?)")
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def num(self, field: str) -> float:
        tok = self._next(field, "a number")
        if tok.kind != "num":
            raise DataError(self.path, field, "a number", got=f"{tok.value!r} (line {tok.line})")
        return float(tok.value)

    def string(self, field: str) -> str:
        tok = self._next(field, "a quoted string")
        if tok.kind != "str":
            raise DataError(self.path, field, "a quoted string", got=f"{tok.value!r} (line {tok.line})")
        return tok.value

    def count(self, field: str) -> int:
        x = self.num(field)
        if x != int(x) or x < 0:
            raise DataError(self.path, field, "a count (integer >= 0)", got=repr(x))
        return int(x)


def read_textgrid(path: str | Path) -> TextGrid:
    """Read a Praat TextGrid (long or short text format) into {tier: [(start, end, text)]} (a :class:`TextGrid`,
    which also keeps the header's xmin / xmax).

    Interval tiers give their intervals; point tiers ("TextTier") give (t, t, mark).
    Texts are returned as written (BEAT2: "" for silence). Raises DataError for a
    missing or empty file, a wrong header, no tiers, a non-numeric time, an
    interval ending before it starts, and overlapping or unordered intervals.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file", "an existing TextGrid file", got="no such file")
    text = _decode(path.read_bytes())
    if not text.strip():
        raise DataError(path, "file", "a Praat TextGrid", got="an empty file")
    r = _Reader(path, _tokens(text))
    header = [t.value for t in r.toks[:2]]
    if header not in (["ooTextFile", "TextGrid"], ["ooTextFile short", "TextGrid"]):  # the second: older Praat
        raise DataError(path, "header", 'File type = "ooTextFile" and Object class = "TextGrid"',
                        got=repr(text.strip().splitlines()[0][:80]))
    r.i = 2
    xmin, xmax = r.num("xmin"), r.num("xmax")
    if not (math.isfinite(xmin) and math.isfinite(xmax) and xmax >= xmin):
        raise DataError(path, "xmax", "finite header times with xmax >= xmin", got=f"xmin={xmin}, xmax={xmax}")
    flag = r._next("tiers?", "<exists> or <absent>")
    if flag.kind != "flag":
        raise DataError(path, "tiers?", "<exists> or <absent>", got=f"{flag.value!r} (line {flag.line})")
    n_tiers = r.count("size") if flag.value == "<exists>" else 0
    if n_tiers == 0:
        raise DataError(path, "tiers", "at least one tier", got="none")

    tiers: Tiers = {}
    for k in range(1, n_tiers + 1):
        cls = r.string(f"item [{k}] class")
        name = r.string(f"item [{k}] name")
        if cls not in ("IntervalTier", "TextTier"):
            raise DataError(path, f"tier '{name}' class", '"IntervalTier" or "TextTier"', got=repr(cls))
        if name in tiers:
            raise DataError(path, f"tier '{name}'", "unique tier names", got="a second tier of that name")
        r.num(f"tier '{name}' xmin")
        r.num(f"tier '{name}' xmax")
        n = r.count(f"tier '{name}' size")
        items: list[Interval] = []
        for j in range(1, n + 1):
            field = f"tier '{name}' {'interval' if cls == 'IntervalTier' else 'point'} [{j}]"
            if cls == "IntervalTier":
                start, end, label = r.num(field + " xmin"), r.num(field + " xmax"), r.string(field + " text")
            else:
                start = end = r.num(field + " number")
                label = r.string(field + " mark")
            if not (math.isfinite(start) and math.isfinite(end)):
                raise DataError(path, field, "finite times", got=f"{start}, {end}")
            if end < start:
                raise DataError(path, field, "xmax >= xmin", got=f"xmin={start}, xmax={end}")
            if items and start < items[-1][1] - _EPS:
                prev = items[-1]
                raise DataError(path, field, f"to start at or after the previous one ends ({prev[1]} s): "
                                "intervals in time order, not overlapping", got=f"xmin={start}")
            items.append((start, end, label))
        tiers[name] = items
    return TextGrid(tiers, xmin, xmax)


def _fmt(x: float) -> str:
    return repr(float(x))  # shortest text that reads back to the same float


def _quote(s: str) -> str:
    return '"' + s.replace('"', '""') + '"'


def write_textgrid(path: str | Path, tiers: Tiers, xmax: float | None = None) -> Path:
    """Write Praat's long text format atomically.

    A tier whose items are all points (start == end) is written as a point tier
    ("TextTier"); any other as an "IntervalTier", with gaps (and the stretch
    up to ``xmax``) filled by empty-text intervals because Praat requires an
    interval tier to cover [xmin, xmax]. So ``read_textgrid(write_textgrid(t))
    == t`` for tiers that already cover [0, xmax]. ``xmax`` defaults to the
    latest end time.
    """
    path = Path(path)
    if not tiers:
        raise DataError(path, "tiers", "at least one tier to write", got="none")
    last = max((iv[1] for ivs in tiers.values() for iv in ivs), default=0.0)
    xmax = last if xmax is None else float(xmax)
    if xmax < last - _EPS:
        raise DataError(path, "xmax", f">= the latest end time {last}", got=repr(xmax))
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "",
             "xmin = 0 ", f"xmax = {_fmt(xmax)} ", "tiers? <exists> ", f"size = {len(tiers)} ", "item []: "]
    for k, (name, items) in enumerate(tiers.items(), start=1):
        items = sorted((float(s), float(e), str(t)) for s, e, t in items)
        is_points = bool(items) and all(s == e for s, e, _ in items)
        lines += [f"    item [{k}]:", f'        class = "{"TextTier" if is_points else "IntervalTier"}" ',
                  f"        name = {_quote(name)} ", "        xmin = 0 ", f"        xmax = {_fmt(xmax)} "]
        if is_points:
            lines.append(f"        points: size = {len(items)} ")
            for j, (t, _, mark) in enumerate(items, start=1):
                lines += [f"        points [{j}]:", f"            number = {_fmt(t)} ",
                          f"            mark = {_quote(mark)} "]
            continue
        filled, t = [], 0.0
        for s, e, label in items:
            if s < t - _EPS or e < s:
                raise DataError(path, f"tier '{name}'", "non-overlapping intervals with end >= start",
                                got=f"({s}, {e}, {label!r}) after an interval ending at {t}")
            if s > t + _EPS:
                filled.append((t, s, ""))
            filled.append((s, e, label))
            t = e
        if xmax > t + _EPS or not filled:
            filled.append((t, xmax, ""))
        lines.append(f"        intervals: size = {len(filled)} ")
        for j, (s, e, label) in enumerate(filled, start=1):
            lines += [f"        intervals [{j}]:", f"            xmin = {_fmt(s)} ",
                      f"            xmax = {_fmt(e)} ", f"            text = {_quote(label)} "]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def word_tier(tiers: Tiers, path: str | Path | None = None) -> list[Interval]:
    """The word intervals of a TextGrid: its "words" tier (BEAT2's name), or its only tier. A TextGrid with
    several tiers and none named "words" is an error naming them: taking the first could read phones as words."""
    if "words" in tiers:
        return tiers["words"]
    if len(tiers) == 1:
        return next(iter(tiers.values()))
    raise DataError(path, "tiers", "a tier named 'words' (or a single tier)", f"tiers {list(tiers)}")


def check_duration(tiers: Tiers, duration_s: float, path: str | Path | None = None,
                   tol_s: float = 1 / 30) -> float:
    """Raise DataError if the TextGrid ends more than ``tol_s`` (one 30-fps frame)
    before or after the audio; return the signed difference in seconds. Its end is the header's ``xmax``
    where the tiers come from a file (:class:`TextGrid`: trailing silence may have no interval), else the
    latest interval end."""
    end = tiers.xmax if isinstance(tiers, TextGrid) else max((iv[1] for ivs in tiers.values() for iv in ivs), default=0.0)
    diff = end - float(duration_s)
    if abs(diff) > tol_s:
        raise DataError(path, "xmax", f"within {tol_s:.4f} s of the audio duration {duration_s:.3f} s",
                        got=f"{end:.3f} s ({'longer' if diff > 0 else 'shorter'} by {abs(diff):.3f} s)")
    return diff
