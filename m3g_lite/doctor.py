"""Check the course environment and say how to fix what is missing (notebook 00, ``python -m m3g_lite doctor``).

Each check returns a :class:`Check`: its name, whether it passed, what was
found, and the command that fixes it. Nothing here changes the machine.
"""
from __future__ import annotations

import dataclasses
import importlib
import os
import shutil
import sys
from pathlib import Path

# The versions this course is pinned to (requirements.txt); a test keeps them in sync.
EXPECTED = {"torch": "2.13.0", "numpy": "2.", "librosa": "0.11.", "matplotlib": None, "pyvista": None,
            "nbval": None, "ipywidgets": None, "scipy": None}


@dataclasses.dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    found: str
    fix: str = ""


def check_python() -> Check:
    v = sys.version_info
    return Check("python 3.11", (v.major, v.minor) == (3, 11), f"{v.major}.{v.minor}",
                 "install Python 3.11, then `make lab` (it creates .venv with it)")


def check_package(name: str, want: str | None) -> Check:
    try:
        mod = importlib.import_module(name)
    except ImportError as e:
        return Check(name, False, f"missing ({e.__class__.__name__})", "`make lab` installs the pinned packages into .venv")
    version = getattr(mod, "__version__", "?").split("+")[0]
    ok = want is None or version.startswith(want)
    return Check(name, ok, version, f"pinned {want}: run `make lab` (installs requirements.txt into .venv)")


def check_numba_cache() -> Check:
    cache = Path(os.environ.get("NUMBA_CACHE_DIR", ""))
    n = sum(1 for _ in cache.rglob("*.nbi")) if cache.is_dir() else 0
    return Check("librosa JIT cache warm", n > 0, "warm" if n else "empty",
                 "`make lab` warms it once (python -c 'import m3g_lite.audio as a; a.warm_up()'); "
                 "the first librosa call otherwise takes ~30 s")


def check_rendering() -> Check:
    from .render import can_render_offscreen

    ok, why = can_render_offscreen()
    return Check("3D rendering (VTK offscreen)", ok, "works" if ok else why,
                 "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (or libosmesa6); "
                 "until then renders fall back to matplotlib")


def check_ffmpeg() -> Check:
    exe = shutil.which("ffmpeg")
    if exe is None:
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except Exception:  # noqa: BLE001 - any failure means: not available
            exe = None
    return Check("ffmpeg (MP4 with audio)", exe is not None, "found" if exe else "missing",
                 "apt-get install ffmpeg (GIFs work without it)")


def check_course_data() -> Check:
    from ._env import project_root

    root = project_root()
    ds = root / "data_samples" if root else None
    ok = bool(ds and (ds / "train_test_split.csv").exists())
    return Check("course corpus (data_samples/)", ok, "found" if ok else "missing",
                 "run from a clone of the course; `python -m m3g_lite make-samples data_samples --overwrite` regenerates it")


def run_checks(render: bool = True) -> list[Check]:
    checks = [check_python()] + [check_package(n, v) for n, v in EXPECTED.items()]
    checks += [check_numba_cache(), check_ffmpeg(), check_course_data()]
    if render:
        checks.append(check_rendering())
    return checks


def report(checks: list[Check]) -> str:
    width = max(len(c.name) for c in checks)
    lines = []
    for c in checks:
        lines.append(f"{'OK ' if c.ok else 'FIX'}  {c.name:<{width}}  {c.found}")
        if not c.ok:
            lines.append(f"     {'':<{width}}  -> {c.fix}")
    lines.append("all checks passed" if all(c.ok for c in checks) else
                 f"{sum(not c.ok for c in checks)} check(s) need attention (see -> lines)")
    return "\n".join(lines)
