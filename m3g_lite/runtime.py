"""The one setup call at the top of every notebook: seeds, threads, headless settings; and ``approx``.

CPU results in torch are bitwise reproducible only at a fixed thread count
(measured: 1 vs 2 threads differ at about 1e-7), so the course always runs at the
same count. ``setup`` returns what it set, so a notebook can print it.

Bitwise reproducible holds on one CPU only. Another CPU's kernels (AVX2 instead of AVX-512, NEON on
aarch64) round the same sums differently in the last bit, and a training run amplifies that: after 60
steps the loss differs in the second digit. A notebook prints such a number with :func:`approx` ("≈0.557"):
the student reads it, the test suite does not compare it (tests/nbval_sanitize.cfg masks "≈" numbers), and
the cell asserts the verdict the number supports, which is the same on every CPU.
"""
from __future__ import annotations

import dataclasses
import os
import random

import numpy as np


@dataclasses.dataclass(frozen=True)
class Runtime:
    seed: int
    threads: int
    torch_version: str
    jupyter_backend: str


def _live_backend() -> str:
    """pyvista's interactive Jupyter backend where its packages are installed (they are: requirements.txt)."""
    import importlib.util

    return "trame" if importlib.util.find_spec("trame") and importlib.util.find_spec("trame_vtk") else "static"


def _offline_trame() -> None:
    """Keep the live 3D view offline. Every trame server that pyvista starts also starts trame-vtklocal (a
    dependency of trame-pyvista), which downloads VTK's WebAssembly build (tens of MB, from gitlab.kitware.com)
    unless a folder is named in ``VTK_WASM_DIR_OVERRIDE``; offline, the failed download prints a traceback
    into the cell. The course's views are rendered by the kernel (pyvista's trame backend), not by that
    WebAssembly build, so an empty folder of the course's cache is named: nothing is downloaded, and trame-vtklocal
    prints one line ("Using wasm_dir: ...") instead. A folder a person set is left alone."""
    if os.environ.get("VTK_WASM_DIR_OVERRIDE"):
        return
    from ._env import cache_dir

    folder = cache_dir() / "vtk-wasm-offline"
    folder.mkdir(parents=True, exist_ok=True)
    os.environ["VTK_WASM_DIR_OVERRIDE"] = str(folder)


def setup(seed: int = 0, threads: int = 2, headless: bool | None = None) -> Runtime:
    """Seed python/numpy/torch, fix torch's thread count, configure plotting and 3D rendering.

    headless: use the ``static`` pyvista Jupyter backend and matplotlib's inline
    PNGs (what nbval, CI and the course site need). Default: headless when ``CI`` or
    ``PYVISTA_OFF_SCREEN`` is set, i.e. under ``make test``. Otherwise (``make lab``) the
    3D views of :mod:`m3g_lite.view3d` are live: pyvista's ``trame`` backend, or
    ``PYVISTA_JUPYTER_BACKEND`` where a person set it.
    """
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    if headless is None:
        headless = bool(os.environ.get("CI")) or os.environ.get("PYVISTA_OFF_SCREEN", "").lower() == "true"
    backend = "static" if headless else os.environ.get("PYVISTA_JUPYTER_BACKEND") or _live_backend()
    os.environ["PYVISTA_JUPYTER_BACKEND"] = backend
    if not headless:
        _offline_trame()
    try:
        import matplotlib

        matplotlib.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "figure.max_open_warning": 50,
                                    "axes.spines.top": False, "axes.spines.right": False})
    except ImportError:  # matplotlib is a dependency; tolerate its absence for library-only use
        pass
    return Runtime(seed=seed, threads=torch.get_num_threads(), torch_version=torch.__version__.split("+")[0],
                   jupyter_backend=backend)


APPROX = "\u2248"  # ≈: the sign that the number after it varies with the CPU (tests/nbval_sanitize.cfg)


def approx(x: float, spec: str = ".3g") -> str:
    """``x`` formatted with ``spec`` behind the sign ≈: a number whose last digits depend on the CPU's kernels.

    >>> approx(0.5573, ".3f")
    '≈0.557'
    """
    return f"{APPROX}{x:{spec}}"


def time_modules(groups):
    """Wall time spent in the forward passes of named groups of modules, measured by hooks.

    ``groups``: {name: [nn.Module, ...]}. Returns ``(spent, remove)``: ``spent[name]`` accumulates
    seconds on every forward of any module of that group; ``remove()`` takes the hooks off again.
    """
    import time
    from collections import defaultdict

    spent: dict[str, float] = defaultdict(float)
    handles = []
    for name, mods in groups.items():
        for mod in mods:
            def pre(m, _args):
                m._m3g_t0 = time.perf_counter()

            def post(m, _args, _out, name=name):
                spent[name] += time.perf_counter() - m._m3g_t0

            handles += [mod.register_forward_pre_hook(pre), mod.register_forward_hook(post)]

    def remove() -> None:
        for h in handles:
            h.remove()

    return spent, remove
