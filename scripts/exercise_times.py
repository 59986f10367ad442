"""How long each exercise of notebooks 01-07 takes with the instructor edition's solution in place.

The course's promise: every exercise runs in under 2 minutes on 2 cores. This script executes each
instructor notebook top to bottom (nbclient, the m3g_lite kernel, the headless settings of `make test`)
and adds up the wall time of each exercise's own code cells: the cells after the one that poses it
(``**Exercise N · Kind · Title.**``, read by m3g_lite.guide.exercises) up to the next markdown cell. A
predict exercise's own cell only poses the question (the measurement is the lesson's next cell), so its
time is the lesson's. Prints one row per exercise and the slowest; run it on an idle machine and again
with another process on a core (a student's laptop is rarely idle).

    .venv/bin/python scripts/exercise_times.py [notebooks/03_vqvae_tokenizer.ipynb ...]
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import nbformat  # noqa: E402
from nbclient import NotebookClient  # noqa: E402

from m3g_lite.guide import cell_seconds, exercises  # noqa: E402

LIMIT_S = 120.0
HEADLESS = {"MPLBACKEND": "Agg", "VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow", "PYVISTA_OFF_SCREEN": "true",
            "PYVISTA_JUPYTER_BACKEND": "static", "TQDM_DISABLE": "1"}


def main(paths: list[str]) -> int:
    os.environ.update(HEADLESS)
    paths = [Path(p) for p in paths] or sorted((ROOT / "notebooks").glob("0[1-7]*.ipynb"))
    rows = []
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        t0 = time.perf_counter()
        NotebookClient(nb, kernel_name="m3g_lite", timeout=600, record_timing=True,
                       resources={"metadata": {"path": str(path.parent)}}).execute()
        total = time.perf_counter() - t0
        for e in sorted(exercises(nb)[1], key=lambda e: e.number):
            rows.append((path.stem, e.number, e.kind, e.title, sum(cell_seconds(nb.cells[k], missing=float("nan")) for k in e.cells)))
        print(f"{path.stem}: the whole notebook {total:.0f} s", flush=True)
    print(f"\n{'notebook':28s}{'#':>3s}  {'kind':12s}{'seconds':>8s}  title")
    for stem, n, kind, title, s in rows:
        print(f"{stem:28s}{n:>3d}  {kind:12s}{s:8.1f}  {title}")
    slow = max(rows, key=lambda r: r[4])
    print(f"\nslowest: {slow[0]} exercise {slow[1]} ({slow[3]}), {slow[4]:.1f} s; limit {LIMIT_S:.0f} s: "
          f"{'all within it' if slow[4] <= LIMIT_S else 'OVER'} (cores: {os.cpu_count()})")
    return 0 if slow[4] <= LIMIT_S else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
