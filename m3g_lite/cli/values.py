"""The command line's validation boundary: argparse types that refuse a bad value where it is parsed.

The ranges themselves live in :mod:`m3g_lite.bounds`, which the library checks too. Each type returns the
parsed value or raises ``argparse.ArgumentTypeError`` with what was expected, so a bad flag ends as one
line naming the flag, the expected value and what was given (argparse adds the flag's name), with exit
code 2, before any work starts.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..bounds import MAX_SEED, SEED, BadValue, Number, Whole

__all__ = ["whole", "number", "seed", "device", "output_file", "output_folder", "results_file", "input_file", "input_folder", "bounded", "MAX_SEED"]


def _argparse_type(bound, name: str):
    """A :mod:`m3g_lite.bounds` range as an argparse type: the same words, raised as argparse expects."""
    def parse(text: str):
        try:
            return bound.parse(text)
        except BadValue as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    parse.__name__ = name
    return parse


def whole(lo: int = 1, hi: int | None = None):
    """A whole number in [lo, hi]."""
    return _argparse_type(Whole(lo, hi), "whole number")


def number(lo: float, hi: float, lo_open: bool = False):
    """A finite number in [lo, hi] (``lo_open``: lo itself excluded)."""
    return _argparse_type(Number(lo, hi, lo_open), "number")


def bounded(bound):
    """A named range of :mod:`m3g_lite.bounds` (e.g. ``bounds.TEMPERATURE``), checked as the library checks it."""
    return _argparse_type(bound, "whole number" if isinstance(bound, Whole) else "number")


seed = bounded(SEED)


def device(text: str) -> str:
    """auto, cpu, cuda or cuda:N, and a CUDA device only where torch sees one."""
    ok = text in ("auto", "cpu", "cuda") or (text.startswith("cuda:") and text[5:].isdigit())
    if not ok:
        raise argparse.ArgumentTypeError(f"expected auto, cpu, cuda or cuda:N, got {text!r}")
    if text.startswith("cuda"):
        import torch

        n = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(text[5:]) if ":" in text else 0
        if index >= n:
            raise argparse.ArgumentTypeError(f"{text}: this machine has {n or 'no'} CUDA device{'s' * (n != 1)} "
                                             "that torch can use (use --device cpu, or auto)")
    return text


def _writable_place(text: str, p: Path) -> None:
    """The nearest existing folder above ``p`` is a folder this user can write in (a file on the way, a
    read-only folder: refused now, not after the work)."""
    parent = p.parent if str(p.parent) else Path(".")
    existing = next((q for q in (parent, *parent.parents) if q.exists()), Path("."))
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {existing} is a file, expected a folder on the way")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot write in {existing} (not a writable folder: "
                                         "permission denied)")


def output_file(*suffixes: str):
    """A file to write: not a folder, its folder existing (or creatable) and writable; ``suffixes`` if given."""
    def parse(text: str) -> Path:
        p = Path(text)
        if suffixes and p.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"expected a {' or '.join(suffixes)} path, got {text!r}")
        if p.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a folder: expected a file name to write")
        if p.exists() and not p.is_file():
            raise argparse.ArgumentTypeError(f"{text}: not a regular file (a pipe or a device), expected a file "
                                             "name to write")
        _writable_place(text, p)
        return p
    parse.__name__ = "output file"
    return parse


def output_folder(text: str) -> Path:
    """A folder to write into: a new one or an existing folder, not a file; this user may write there."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file: expected a folder to write into")
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"{text}: cannot write in it (not a writable folder: permission denied)")
    else:
        _writable_place(text, p / "x")
    return p


def results_file(text: str) -> Path:
    """A results file (JSON lines) to append to and resume from: a .jsonl path, new, or one whose every line
    is a JSON object (not a text file, a binary one or a folder, which would be appended to or misread)."""
    from ..errors import DataError
    from ..fileio import read_jsonl

    p = output_file(".jsonl")(text)
    try:
        read_jsonl(p)
    except DataError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return p


results_file.__name__ = "results file"


def input_file(text: str) -> Path:
    p = Path(text)
    if not p.is_file():
        why = ("a folder, expected a file" if p.is_dir() else
               "not a regular file (a pipe or a device), expected a file" if p.exists() else "no such file")
        raise argparse.ArgumentTypeError(f"{text}: {why}")
    if not os.access(p, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot read it (permission denied)")
    return p


def input_folder(text: str) -> Path:
    p = Path(text)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: " + ("a file, expected a folder" if p.exists() else "no such folder"))
    if not os.access(p, os.R_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot read it (permission denied)")
    return p
