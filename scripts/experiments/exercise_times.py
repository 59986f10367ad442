"""How long each exercise of notebooks 01-07 takes: with the instructor's solution, and with one wrong attempt first.

The course's promise: every exercise runs in under 2 minutes on 2 cores. This script executes each
instructor notebook top to bottom (nbclient, the m3g_lite kernel, the headless settings of `make test`),
with one wrong attempt run just before each exercise's own cells, as a student's first try:

* a build exercise: the exercise's function replaced by the first wrong answer its check recognises
  (:data:`m3g_lite.course.slips.SLIPS`, the slip the guide lists first), then the exercise's check cells, which
  print that slip's hint; then the solution's cells, as the notebook holds them;
* an investigate exercise: its cells run once more before (a first configuration that does not yet pass
  costs what the passing one costs: the same training, the same measurement);
* a predict exercise: nothing more (a wrong guess costs no run; its time is the lesson cell's).

An exercise's own cells are the cells after the one that poses it (``**Exercise N · Kind · Title.**``,
read by m3g_lite.course.guide.exercises) up to the next markdown cell; their time is the wall time nbclient
records for each. Prints one row per exercise and the slowest, and with ``--results`` appends the rows
(one per exercise, with the machine's cores and load) to a JSON-lines file, which the instructor's guide
reads for its exercise budgets (results/exercise_times.jsonl). Run it on an idle machine and again with
another process on a core (``--label busy``): a student's laptop is rarely idle.

    .venv/bin/python scripts/experiments/exercise_times.py [--results results/exercise_times.jsonl] [--label idle]
                                               [notebooks/03_vqvae_tokenizer.ipynb ...]
"""
from __future__ import annotations

import argparse
import ast
import copy
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import nbformat  # noqa: E402
from nbclient import NotebookClient  # noqa: E402

from m3g_lite.fileio import append_jsonl  # noqa: E402
from m3g_lite.course.lessons import cell_seconds, exercises  # noqa: E402
from m3g_lite.course.slips import SLIPS  # noqa: E402

LIMIT_S = 120.0
HEADLESS = {"MPLBACKEND": "Agg", "VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow", "PYVISTA_OFF_SCREEN": "true",
            "PYVISTA_JUPYTER_BACKEND": "static", "TQDM_DISABLE": "1"}
WRONG = "m3g_lite_wrong_attempt"  # metadata key of the inserted cells


def _checked_name(code: str, check: str) -> str | None:
    """The name of the student's function in ``checks.<check>(NAME, ...)`` (None where it is not a plain name)."""
    for node in ast.walk(ast.parse(code)):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == check
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "checks" and node.args
                and isinstance(node.args[0], ast.Name)):
            return node.args[0].id
    return None


def _check_statements(code: str, check: str) -> str:
    """The top-level statements of ``code`` that call ``checks.<check>``, as written."""
    tree = ast.parse(code)
    return "\n".join(ast.get_source_segment(code, st) for st in tree.body
                     if f"checks.{check}(" in (ast.get_source_segment(code, st) or ""))


def wrong_attempt(nb, e) -> tuple[list, str]:
    """The cells of exercise ``e``'s wrong first attempt, and what it is."""
    own = [nb.cells[k] for k in e.cells]
    if e.kind == "Build":
        for call in e.calls:
            home, _, check = call.partition(".")
            if home != "checks" or check not in SLIPS:
                continue
            runs = [c for c in own if f"checks.{check}(" in c.source]
            name = next((n for c in runs if (n := _checked_name(c.source, check))), None)
            if name:
                slip = SLIPS[check][0]
                # the slip in place of the student's function, then the check call(s) alone (a solution cell
                # often defines the function and checks it in one cell: its definition would undo the swap)
                calls = "\n".join(_check_statements(c.source, check) for c in runs)
                cell = nbformat.v4.new_code_cell(f"from m3g_lite.course import checks\nfrom m3g_lite.course.slips import slip as _slip\n"
                                                 f"{name} = _slip({check!r}, {slip.name!r}).wrong\n{calls}")
                cell.metadata["hint"] = slip.hint  # the check must print it (kept in the row)
                return [cell], f"slip '{slip.name}' ({slip.what})"
        return [], "no slip listed"
    if e.kind == "Investigate":
        return [copy.deepcopy(c) for c in own], "its cells run once more"
    return [], "a wrong guess (no run)"


def measure(path: Path) -> tuple[list[dict], float]:
    nb = nbformat.read(path, as_version=4)
    posed = sorted(exercises(nb)[1], key=lambda e: e.cells[0] if e.cells else -1)
    what = {}
    for e in reversed(posed):  # from the end, so earlier indices hold
        cells, what[e.number] = wrong_attempt(nb, e)
        for c in cells:
            c.metadata[WRONG] = e.number
        if cells:
            nb.cells[e.cells[0]:e.cells[0]] = cells
    t0 = time.perf_counter()  # run where the notebook lives: it reads ../data_samples etc.
    NotebookClient(nb, kernel_name="m3g_lite", timeout=900, record_timing=True,
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    total = time.perf_counter() - t0
    wrong_s: dict[int, float] = {}
    hints: dict[int, str] = {}
    printed: dict[int, str] = {}
    for c in nb.cells:
        if c.cell_type == "code" and WRONG in c.metadata:
            n = c.metadata[WRONG]
            wrong_s[n] = wrong_s.get(n, 0.0) + cell_seconds(c, missing=float("nan"))
            hints[n] = c.metadata.get("hint", hints.get(n, ""))
            printed[n] = printed.get(n, "") + "".join(o.get("text", "") for o in c.get("outputs", []))
    rows = []
    for e in sorted(exercises(nb)[1], key=lambda e: e.number):  # read again: the indices after the insertion
        own = [k for k in e.cells if WRONG not in nb.cells[k].metadata]
        rows.append({"notebook": path.stem, "exercise": e.number, "kind": e.kind, "title": e.title,
                     "solution_s": round(sum(cell_seconds(nb.cells[k], missing=float("nan")) for k in own), 2),
                     "wrong_attempt_s": round(wrong_s.get(e.number, 0.0), 2), "wrong_attempt": what[e.number],
                     # a build exercise's slip: did its check print that slip's own hint? (None: no slip run)
                     "slip_hint_printed": (" ".join(hints[e.number].split())[:60] in " ".join(printed[e.number].split()))
                     if hints.get(e.number) else None})
    return rows, total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*")
    ap.add_argument("--results", help="append the rows to this .jsonl")
    ap.add_argument("--label", default="idle", help="the machine's state, e.g. idle or busy (kept in each row)")
    args = ap.parse_args(argv)
    os.environ.update(HEADLESS)
    paths = [Path(p) for p in args.notebooks] or sorted((ROOT / "notebooks").glob("0[1-7]*.ipynb"))
    rows = []
    for path in paths:
        load0 = os.getloadavg()[0]
        got, total = measure(path)
        machine = {"label": args.label, "cores": os.cpu_count(), "load_before": round(load0, 2),
                   "load_after": round(os.getloadavg()[0], 2), "cpu": platform.processor() or platform.machine(),
                   "notebook_s": round(total, 1)}
        got = [{**r, **machine} for r in got]
        rows += got
        if args.results:
            append_jsonl(args.results, got)
        print(f"{path.stem}: the whole notebook, wrong attempts included, {total:.0f} s", flush=True)
    print(f"\n{'notebook':28s}{'#':>3s}  {'kind':12s}{'solution':>9s}{'wrong':>8s}  title (the wrong attempt)")
    for r in rows:
        print(f"{r['notebook']:28s}{r['exercise']:>3d}  {r['kind']:12s}{r['solution_s']:9.1f}{r['wrong_attempt_s']:8.1f}"
              f"  {r['title']} ({r['wrong_attempt']})")
    slow = max(rows, key=lambda r: r["solution_s"] + r["wrong_attempt_s"])
    both = slow["solution_s"] + slow["wrong_attempt_s"]
    print(f"\nslowest, wrong attempt and solution together: {slow['notebook']} exercise {slow['exercise']} "
          f"({slow['title']}), {both:.1f} s; each run within {LIMIT_S:.0f} s: "
          f"{'yes' if max(max(r['solution_s'], r['wrong_attempt_s']) for r in rows) <= LIMIT_S else 'NO'} "
          f"(cores: {os.cpu_count()}, {args.label})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
