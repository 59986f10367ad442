"""Where caches live and how headless rendering is set up, decided once at import.

Set *before* librosa (numba) or pyvista are imported, so ``import m3g_lite``
comes first in every notebook. Values already in the environment win (the
Makefile and the Jupyter kernel set the same ones).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from .paths import PACKAGE_DIR


def project_root() -> Path | None:
    """The course checkout (the folder holding pyproject.toml next to the package), or None when installed."""
    root = PACKAGE_DIR.parent
    return root if (root / "pyproject.toml").exists() else None


def cache_dir() -> Path:
    """``<checkout>/.cache`` (gitignored), else ``~/.cache/m3g_lite`` for a plain install."""
    root = project_root()
    return root / ".cache" if root is not None else Path.home() / ".cache" / "m3g_lite"


def configure_environment() -> None:
    cache = cache_dir()
    defaults = {
        "NUMBA_CACHE_DIR": cache / "numba",          # librosa's JIT cache: ~30 s saved per fresh kernel
        "MPLCONFIGDIR": cache / "matplotlib",        # font cache
        "PYVISTA_USERDATA_PATH": cache / "pyvista",
    }
    # OpenMP threads that wait for work sleep instead of spinning. torch's default (spinning) turns a CPU
    # that is busy with something else into a stall: on the course's 2-core machine, 60 s of speech through
    # `generate` at 2 threads with both cores taken by other work took 30.5 s spinning, 0.83 s sleeping
    # (`python -m m3g_lite bench busy`; the README's table). Results are the same bit for bit: only the
    # waiting changes. Read when torch loads its OpenMP, hence here, before torch is imported.
    defaults["OMP_WAIT_POLICY"] = "PASSIVE"
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        # No screen: go straight to EGL offscreen instead of trying X first (measured: EGL works headless).
        # (The window class exists only in Linux builds of VTK.)
        defaults["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
    for key, value in defaults.items():
        os.environ.setdefault(key, str(value))
    for key in ("NUMBA_CACHE_DIR", "MPLCONFIGDIR", "PYVISTA_USERDATA_PATH"):
        Path(os.environ[key]).mkdir(parents=True, exist_ok=True)


def release_memory() -> None:
    """Hand the memory Python and torch have freed back to the operating system, where glibc allows it
    (``malloc_trim``; a no-op elsewhere). glibc keeps freed blocks of up to 32 MB for reuse, and how much
    it keeps depends on which thread freed them last: 10 minutes through ``generate`` peaked at 505 MB in
    some runs and 610-700 MB in others, the same command. Called between generation's phases, it keeps the
    peak at the lower figure (``bench generate``); it costs a few milliseconds."""
    global _LIBC
    if _LIBC is None:
        import ctypes
        import ctypes.util

        try:
            _LIBC = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6") if sys.platform.startswith("linux") else False
            _LIBC.malloc_trim  # glibc only (musl has none)
        except (OSError, AttributeError):
            _LIBC = False
    if _LIBC:
        _LIBC.malloc_trim(0)


_LIBC = None  # the C library once loaded, False where malloc_trim is not available
