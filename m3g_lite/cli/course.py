"""Course tooling verbs: ``student-edition``, ``site``, ``bench``, ``lab``."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..course.guide import GUIDE
from ..paths import NOTEBOOKS, STUDENT
from . import options
from . import values as V


def _student_edition(args) -> int:
    from ..course.edition import build_student_edition, check_student_edition, solution_cells
    from ..course.guide import check_guide, write_guide

    if args.check:
        problems = check_student_edition(args.source, args.output) + check_guide(args.guide, args.source)
        for p in problems:
            print(p, file=sys.stderr)
        print(f"student edition and guide {'up to date' if not problems else f'have {len(problems)} problem(s)'}: "
              f"{args.output}, {args.guide}")
        return 1 if problems else 0
    written = build_student_edition(args.source, args.output, force=args.force)
    n = sum(len(solution_cells(json.loads((Path(args.source) / p.name).read_text()))) for p in written)
    print(f"wrote {len(written)} student notebooks with {n} stubs to {args.output}")
    print(f"wrote the instructor's guide to {write_guide(args.guide, args.source)}")
    return 0


def _site(args) -> int:
    from ..course.site import build_site

    pages = build_site(args.output, args.edition)
    size = sum(p.stat().st_size for p in pages) / 1e6
    print(f"wrote {len(pages)} pages ({size:.1f} MB) to {args.output}; open {Path(args.output) / 'index.html'}")
    return 0


def _bench(args) -> int:
    from ..bench import main_bench

    return main_bench(args.names, args.json)


def _lab(args) -> int:
    from ..course.lab import check_lab, open_lab

    if args.check:
        print(check_lab(args.passed_on, prefix=args.prefix))
        return 0
    return open_lab(args.passed_on, prefix=args.prefix)


def register(sub) -> None:
    p = sub.add_parser("student-edition", help="write (or --check) the student edition of the notebooks",
                       description="Replace every exercise solution of the instructor notebooks by a stub that "
                                   "raises NotImplementedError with a hint, clear those cells' outputs, leave out "
                                   "the instructor-only answers, and write the instructor's guide. A student "
                                   "notebook that differs from what this verb last wrote (its hashes are in "
                                   "OUTPUT/.student-edition.json) is refused unless --force.")
    p.add_argument("--source", default=str(NOTEBOOKS), type=V.input_folder, help="instructor notebooks (default notebooks/)")
    p.add_argument("-o", "--output", default=str(STUDENT), type=V.output_folder,
                   help="the folder the student edition goes into (default student/)")
    p.add_argument("--guide", default=str(GUIDE), type=V.output_file(".md"),
                   help="where the instructor's guide goes, a .md file (default docs/instructor_guide.md)")
    p.add_argument("--check", action="store_true", help="only check that the written edition and guide are up to date")
    p.add_argument("--force", action="store_true",
                   help="overwrite student notebooks that differ from what student-edition last wrote (a "
                        "student's work; without it they are refused, and nothing is written)")
    p.set_defaults(func=_student_edition)

    p = sub.add_parser("site", help="build the course as a static web site from the executed notebooks",
                       description="A front page and one page per notebook, figures and animations embedded.")
    p.add_argument("-o", "--output", required=True, type=V.output_folder, help="folder to write the site into")
    p.add_argument("--edition", default="instructor", choices=("instructor", "student"))
    p.set_defaults(func=_site)

    from ..bench import BENCHES

    p = sub.add_parser("bench", help="time a piece of the library against a baseline",
                       description="Micro-benchmarks: " + ", ".join(sorted(BENCHES)) + ".")
    p.add_argument("names", nargs="*", metavar="NAME", help=f"any of: {', '.join(sorted(BENCHES))} (default: all)")
    options.json_flag(p)
    p.set_defaults(func=_bench)

    # allow_abbrev=False: every flag this verb does not know goes to JupyterLab as written (no "--c" for --check)
    p = sub.add_parser("lab", allow_abbrev=False, help="open JupyterLab on the notebooks with the course kernel (no make)",
                       description="Register the Jupyter kernel 'm3g_lite' for this Python if it is missing or "
                                   "stale (with the course's cache folders), then open JupyterLab on the clone's "
                                   "notebooks/ with that kernel the default, as `make lab` does. Any other flag "
                                   "goes to JupyterLab (e.g. --no-browser --port 8899; after -- if it is one of "
                                   "this verb's). The set-up without make: python -m pip install -e \".[course]\" "
                                   "-c constraints.txt, then this verb.")
    p.add_argument("--check", action="store_true",
                   help="do everything but start the server: start the course kernel once, import m3g_lite in it, "
                        "print a one-line verdict (exit 2 when it fails)")
    p.add_argument("--prefix", type=V.output_folder, default=None,
                   help="register the kernel under this prefix (as `ipykernel install --prefix`) instead of "
                        "sys.prefix, or the user's folder when sys.prefix is not writable")
    p.set_defaults(func=_lab, passes_on=True)
