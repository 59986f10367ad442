"""The course's one command line: ``python -m m3g_lite VERB [...]``.

One parser; the verbs live in one module per group (``data``, ``train``, ``measure``, ``generate``,
``course``), each a small function that parses nothing itself and calls the library; options that
several verbs share are written once (:mod:`m3g_lite.cli.options`). Verbs that measure or evaluate
take ``--json`` and then print exactly one JSON object. Bad input ends with a one-line error (exit
code 2), not a traceback. The library modules know no command line.
"""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import DataError

__all__ = ["build_parser", "main"]


class Parser(argparse.ArgumentParser):
    """argparse, but a bad flag ends as one line (``error: VERB: argument --x: expected ...``), exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import course, data, generate, measure, train

    parser = Parser(prog="python -m m3g_lite", description="The course's one command line.")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for group in (data, train, measure, generate, course):
        group.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if int(os.environ.get("RANK", "0")) > 0:  # under torchrun only rank 0 reports (every rank trains)
        sys.stdout = open(os.devnull, "w")
    try:
        return int(args.func(args) or 0)
    except DataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # training has saved its checkpoint by now (m3g_lite.train.train)
        print(f"interrupted: {args.verb} stopped; a training verb resumes from its saved checkpoint when run again",
              file=sys.stderr)
        return 130
