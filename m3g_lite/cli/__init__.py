"""The course's one command line: ``python -m m3g_lite VERB [...]``.

One parser; the verbs live in one module per group (``data``, ``train``, ``measure``, ``generate``,
``course``), each a small function that parses nothing itself and calls the library; options that
several verbs share are written once (:mod:`m3g_lite.cli.options`). Verbs that measure or evaluate
take ``--json`` and then print exactly one JSON object. Bad input ends with a one-line error (exit
code 2), not a traceback, and so does a failure of the machine (a full disk, no permission: one line
naming the file; m3g_lite.fileio.machine_error). The library modules know no command line.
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


# verb -> the module that registers it. `main` imports only that module, so a verb pays for its own imports and
# no other's (a fresh `generate` process would otherwise import the corpus generator, scipy, the evaluation and
# the course tooling just to build their parsers). tests/test_cli.py checks this table against the parsers.
GROUPS = {"info": "data", "render": "data", "slide": "data", "export": "data", "doctor": "data", "make-samples": "data",
          "train-tokenizer": "train", "train-predictor": "train", "train-feature-net": "train",
          "ablate-tokenizer": "measure", "sweep-health": "measure", "series-spectrum": "measure", "evaluate": "measure",
          "ablate-predictor": "measure",
          "generate": "generate", "student-edition": "course", "site": "course", "bench": "course", "lab": "course"}
_ORDER = ("data", "train", "measure", "generate", "course")  # the order of `--help`'s verb list


def build_parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The whole parser, or (``verb`` one of :data:`GROUPS`) one with only that verb's group registered."""
    import importlib

    parser = Parser(prog="python -m m3g_lite", description="The course's one command line.")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for name in ((GROUPS[verb],) if verb in GROUPS else _ORDER):
        importlib.import_module(f".{name}", __name__).register(sub)
    return parser


def _machine(e: BaseException) -> str | None:
    """A full disk, a permission, a folder or a file in the way behind ``e``, as the one line of a DataError
    naming the user's file (not a temporary one); None for any other failure (a bug keeps its traceback)."""
    from ..fileio import as_data_error, machine_error, user_path

    found = machine_error(e)
    if found is None:
        return None
    return str(as_data_error(user_path(found.filename) if found.filename else "(no file named)", found))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args, extra = parser.parse_known_args(argv)
    # A verb that hands its unknown flags to another program (`lab`: to JupyterLab) says so with
    # set_defaults(passes_on=True) and gets them in args.passed_on, in their order; "--" may mark where they
    # start. Any other verb refuses them, as parse_args would.
    if extra and not getattr(args, "passes_on", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if "--" in extra:
        extra.remove("--")
    args.passed_on = extra
    if int(os.environ.get("RANK", "0")) > 0:  # under torchrun only rank 0 reports (every rank trains)
        sys.stdout = open(os.devnull, "w")
    try:
        return int(args.func(args) or 0)
    except DataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # the machine's failures (a full disk, a permission) that no helper named: one line too
        said = _machine(e)
        if said is None:
            raise
        print(f"error: {said}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # training has saved its checkpoint by now (m3g_lite.train.train)
        print(f"interrupted: {args.verb} stopped; a training verb resumes from its saved checkpoint when run again",
              file=sys.stderr)
        return 130
