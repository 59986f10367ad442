"""Check the course environment and say how to fix what is missing (notebook 00, ``python -m m3g_lite doctor``).

Each check returns a :class:`Check`: its name, whether it passed, what was
found, and the command that fixes it on this platform (Linux, macOS or
Windows: ``sys.platform``). Nothing here changes the machine, except
:func:`warm_jit_cache`, which fills librosa's JIT cache when asked to.

Two kinds of check (the ``optional`` flag):

- the **course's** checks: Python in :data:`SUPPORTED_PYTHON`, the pinned
  packages, the corpus. Every course environment passes them (the venv the
  set-up builds from requirements.txt and constraints.txt, a clone's
  ``data_samples/``); a failure means the set-up is broken.
- the **machine's** checks: librosa's JIT cache, ffmpeg, the speech tools,
  the test tools, 3D rendering. They depend on what this machine has
  installed besides the course, and the course runs without each (slower,
  GIFs instead of MP4s, the committed corpus, no tests, matplotlib instead
  of VTK). They are reported, but do not make the doctor fail.

:func:`report` prints either kind alone: notebook 00 stores the course's part
(the same on every machine) and leaves the machine's part to the machine.
"""
from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import os
import shutil
import sys
from pathlib import Path

# The Python versions the course runs on, first and last (inclusive): pyproject's requires-python and the set-up
# accept the same range (issue 29: 3.11 is Debian 12's, 3.12 Ubuntu 24.04's and Colab's, 3.13 current installers').
SUPPORTED_PYTHON = ((3, 11), (3, 13))

# The versions this course is pinned to (requirements.txt; tests/test_doctor.py keeps them in sync):
# a version prefix, or None for "any version" (the pin is checked by pip, the doctor only looks for the package).
# Each is installed by both set-ups (make's .venv and pip's ".[course]"), hence one of the course's checks.
EXPECTED = {"torch": "2.13.0", "numpy": "2.", "librosa": "0.11.", "matplotlib": None, "pyvista": None,
            "ipywidgets": None, "scipy": None}
# The test tools: in make's .venv and in pip's ".[course,test]", not in ".[course]": a check of the machine's
# part (a student without them runs every notebook; only `pytest` and nbval need them).
TEST_TOOLS = ("pytest", "nbval")

# The one set-up command without make (README: "Set-up without make"), run from the clone in the course's venv.
PIP_SETUP = 'python -m pip install -e ".[course]" -c constraints.txt'
PIP_SETUP_TESTS = 'python -m pip install -e ".[course,test]" -c constraints.txt'

PARTS = ("all", "course", "machine")  # what report() prints: every check, the course's only, the machine's only


@dataclasses.dataclass(frozen=True)
class Check:
    """One check's outcome.

    ``found`` is what this machine has (a version, a path, why it failed); ``verdict`` is what a passing check
    says where the text must be the same on every machine (the course's part of notebook 00); ``optional``
    marks a check of the machine rather than of the course (module docstring).
    """

    name: str
    ok: bool
    found: str
    fix: str = ""
    optional: bool = False
    verdict: str = "found"

    def __post_init__(self):
        # A failing check always says what it found: an exception without a message must not print as "name:".
        if not self.found.strip():
            object.__setattr__(self, "found", "no details given" if not self.ok else "ok")


# ----------------------------------------------------------------------------- platforms
def platform() -> str:
    """``"linux"``, ``"darwin"`` or ``"win32"``: the platform whose fix texts apply.

    Read from ``sys.platform`` at each call (tests fake it). Cygwin counts as Windows (its students install
    Windows programs); any other POSIX system (FreeBSD, ...) gets the Linux texts, the nearest in spirit.
    """
    if sys.platform.startswith(("win32", "cygwin")):
        return "win32"
    if sys.platform == "darwin":
        return "darwin"
    return "linux"


def for_platform(linux: str, darwin: str, win32: str) -> str:
    """The text for this platform: each fix is written once per platform, side by side."""
    return {"linux": linux, "darwin": darwin, "win32": win32}[platform()]


def python_range() -> str:
    """``"3.11-3.13"``: :data:`SUPPORTED_PYTHON` as people write it."""
    (a, b), (c, d) = SUPPORTED_PYTHON
    return f"{a}.{b}-{c}.{d}"


def _reason(exc: BaseException) -> str:
    """An exception as one short line: ``Type: message``, or the type alone when it has no message."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0][:200]}" if text else type(exc).__name__


def _package_fix() -> str:
    """How to install the pinned packages here: make on Linux, the pip-only command elsewhere."""
    return for_platform(
        linux=f"`make lab` installs the pinned packages into .venv (without make: {PIP_SETUP})",
        darwin=f"{PIP_SETUP} (in the course's venv, from the clone; README: Set-up without make)",
        win32=f"{PIP_SETUP} (in the course's venv, from the clone; README: Set-up without make)")


# ----------------------------------------------------------------------------- the course's checks
def check_python(version: tuple[int, int, int] | None = None) -> Check:
    """Is this Python (or ``version``, as ``(major, minor, micro)``: tests) in :data:`SUPPORTED_PYTHON`?"""
    major, minor, micro = version or sys.version_info[:3]
    low, high = SUPPORTED_PYTHON
    want = python_range()
    fix = for_platform(
        linux="install one (Debian 12's python3 is 3.11, Ubuntu 24.04's 3.12: apt-get install python3 python3-venv), "
              "then `make lab` (it creates .venv with it; PYTHON=python3.12 picks one)",
        darwin="install one (python.org's installer, or `brew install python@3.12`), then from the clone: "
               f"`python3.12 -m venv .venv` and `.venv/bin/{PIP_SETUP}`",
        win32="install one (python.org's installer, or `winget install Python.Python.3.12`), then from the clone: "
              f"`py -3.12 -m venv .venv` and `.venv\\Scripts\\{PIP_SETUP}`")
    return Check("python", low <= (major, minor) <= high, f"{major}.{minor}.{micro}",
                 f"the course runs on Python {want}: {fix}", verdict="a supported version")


def check_package(name: str, want: str | None) -> Check:
    """Does ``name`` import, at a version starting with ``want`` (None: any)?"""
    verdict = "the pinned version" if want else "installed"
    try:
        mod = importlib.import_module(name)
    except ImportError as e:
        return Check(name, False, f"missing ({_reason(e)})", _package_fix(), verdict=verdict)
    except Exception as e:  # noqa: BLE001 - installed but broken (a missing shared library, a bad cache folder)
        return Check(name, False, f"installed but fails to import ({_reason(e)})", _package_fix(), verdict=verdict)
    version = str(getattr(mod, "__version__", "") or "").split("+")[0] or "version unknown"
    ok = want is None or version.startswith(want)
    pin = f"{want}x" if want and want.endswith(".") else want  # "2." -> "2.x"; "2.13.0" stays
    return Check(name, ok, version, f"the course pins {pin}: {_package_fix()}", verdict=verdict)


def check_course_data() -> Check:
    """Is the committed corpus (``data_samples/``) beside the package, as in a clone?"""
    from .._env import project_root

    root = project_root()
    ds = root / "data_samples" if root else None
    ok = bool(ds and (ds / "train_test_split.csv").exists())
    found = "found" if ok else ("missing (m3g_lite is installed, not run from a clone)" if root is None else
                                f"missing ({ds / 'train_test_split.csv'} not there)")
    return Check("course corpus (data_samples/)", ok, found,
                 "run from a clone of the course; `python -m m3g_lite make-samples data_samples --overwrite` "
                 "regenerates it (needs flite)")


# ----------------------------------------------------------------------------- the machine's checks
def check_numba_cache() -> Check:
    """Has librosa's numba code been compiled into ``NUMBA_CACHE_DIR`` (any ``.nbi`` index there)?"""
    folder = os.environ.get("NUMBA_CACHE_DIR", "")
    if not folder:  # `import m3g_lite` sets it (m3g_lite._env); unset only when someone removed it since
        return Check("librosa JIT cache", False, "NUMBA_CACHE_DIR is not set: numba compiles in every new process",
                     "import m3g_lite first (it sets NUMBA_CACHE_DIR to the course's .cache/numba)", optional=True)
    cache = Path(folder)
    n = sum(1 for _ in cache.rglob("*.nbi")) if cache.is_dir() else 0
    return Check("librosa JIT cache", n > 0, "warm" if n else f"empty ({cache})",
                 "`python -m m3g_lite doctor --warm` fills it once (~30 s; `make lab` does it too); "
                 "otherwise the first librosa call takes ~30 s, nothing worse", optional=True)


def _ffmpeg() -> tuple[str | None, str]:
    """(the ffmpeg the course would use or None, where it came from or why there is none)."""
    exe = shutil.which("ffmpeg")
    if exe:
        return exe, "on PATH"
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe(), "imageio-ffmpeg's bundled binary"
    except Exception as e:  # noqa: BLE001 - any failure means: not available
        return None, f"missing (not on PATH; imageio-ffmpeg: {_reason(e)})"


def check_ffmpeg() -> Check:
    """Is there an ffmpeg to mux MP4s with sound (on PATH, or imageio-ffmpeg's)?"""
    exe, found = _ffmpeg()
    reinstall = "python -m pip install --force-reinstall imageio-ffmpeg -c constraints.txt"
    fix = for_platform(
        linux=f"apt-get install ffmpeg (Debian, Ubuntu), or {reinstall} (its wheel bundles one)",
        darwin=f"brew install ffmpeg, or {reinstall} (its wheel bundles one)",
        win32=f"imageio-ffmpeg's bundled binary is enough: {reinstall}; or `winget install ffmpeg`, then a new "
              f"terminal")
    return Check("ffmpeg (MP4 with audio)", exe is not None, found, f"{fix}; GIFs work without it", optional=True)


def check_rendering() -> Check:
    """Does VTK render offscreen here (probed in a child process: m3g_lite.render.can_render_offscreen)?"""
    from ..render import can_render_offscreen

    ok, why = can_render_offscreen()
    fix = for_platform(
        linux="apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (or libosmesa6)",
        darwin="VTK's macOS wheels draw with the system's OpenGL and need no package; a failure means no "
               "OpenGL context here (an ssh session, a CI runner): run from a desktop session",
        win32="VTK's Windows wheels draw with the system's OpenGL (the graphics driver): update the driver; "
              "a VM or a remote desktop may have no OpenGL 3.2")
    return Check("3D rendering (VTK offscreen)", ok, "works" if ok else why,
                 f"{fix}; until then renders fall back to matplotlib", optional=True)


def check_test_tools() -> Check:
    """Are the test tools importable (looked up, not imported)?"""
    missing = [t for t in TEST_TOOLS if importlib.util.find_spec(t) is None]
    install = for_platform(linux=f"`make test` installs them into .venv (without make: {PIP_SETUP_TESTS})",
                           darwin=PIP_SETUP_TESTS, win32=PIP_SETUP_TESTS)
    return Check(f"test tools ({', '.join(TEST_TOOLS)})", not missing,
                 "found" if not missing else f"{' and '.join(missing)} missing",
                 f"only to run the tests (the notebooks run without them): {install}", optional=True)


SPEECH_TOOLS = ("flite", "espeak-ng")  # the corpus's voice, and the unseen voice of one test


def check_speech_tools() -> Check:
    """Are flite and espeak-ng on PATH?"""
    missing = [t for t in SPEECH_TOOLS if shutil.which(t) is None]
    found = "found" if not missing else f"{' and '.join(missing)} missing"
    install = for_platform(
        linux=f"apt-get install {' '.join(missing or SPEECH_TOOLS)}",
        darwin=f"brew install {' '.join(missing or SPEECH_TOOLS)}",
        win32="under WSL, the simplest way on Windows (Ubuntu: apt-get install flite espeak-ng); espeak-ng alone "
              "also has a Windows installer (an .msi on its GitHub releases page)")
    return Check("speech tools (flite, espeak-ng)", not missing, found,
                 f"only needed to regenerate the corpus (make-samples: flite) and by the tests that do "
                 f"(tests/test_corpus.py: flite; one test of tests/test_generate.py: espeak-ng), which skip "
                 f"without them; the notebooks use the committed corpus. To install: {install}", optional=True)


def warm_jit_cache() -> str:
    """Compile librosa's numba code once into ``NUMBA_CACHE_DIR`` (:func:`m3g_lite.audio.warm_up`); a line
    saying how long it took. The set-up's step 4 does the same for ``make lab``."""
    import time

    from ..audio import warm_up

    t0 = time.perf_counter()
    warm_up()
    return f"warmed librosa's JIT cache in {time.perf_counter() - t0:.0f} s ({os.environ.get('NUMBA_CACHE_DIR')})"


# ----------------------------------------------------------------------------- all of them
def run_checks(render: bool = True) -> list[Check]:
    """Every check: the course's first, then the machine's (``render=False`` skips the rendering probe, a
    child process that takes a few seconds)."""
    checks = [check_python()] + [check_package(n, v) for n, v in EXPECTED.items()] + [check_course_data()]
    checks += [check_numba_cache(), check_ffmpeg(), check_speech_tools(), check_test_tools()]
    if render:
        checks.append(check_rendering())
    return checks


def _summary(checks: list[Check], part: str) -> str:
    need = sum(not c.ok and not c.optional for c in checks)
    extra = sum(not c.ok and c.optional for c in checks)
    if part == "course":
        return "the course's environment is complete" if not need else \
            f"{need} check(s) of the course's environment need attention (see -> lines)"
    if part == "machine":
        return "this machine has every optional tool" if not extra else \
            f"{extra} optional tool(s) missing: the course runs without them (see -> lines)"
    if not need and not extra:
        return "all checks passed"
    head = f"{need} check(s) need attention" if need else "all required checks passed"
    return head + (f"; {extra} optional tool(s) missing, the course runs without them" if extra else "") + \
        " (see -> lines)"


def report(checks: list[Check], part: str = "all") -> str:
    """The checks as a table, one line each and a fix under each failing one, then a one-line summary.

    ``part`` (one of :data:`PARTS`): ``"all"``; ``"course"``, the course's checks only, each passing one
    printed as its ``verdict`` (no version, path or cache state: the same text on every machine with a
    course environment, which is what notebook 00 stores); ``"machine"``, the optional checks only, with
    what this machine has. A failing check always prints what was found and the fix, in every part.
    """
    if part not in PARTS:
        raise ValueError(f"part must be one of {', '.join(PARTS)}, got {part!r}")
    shown = [c for c in checks if part == "all" or c.optional == (part == "machine")]
    if not shown:
        return f"no {part} checks were run"
    width = max(len(c.name) for c in shown)
    lines = []
    for c in shown:
        said = c.verdict if (c.ok and part == "course") else c.found
        lines.append(f"{'OK ' if c.ok else 'FIX'}  {c.name:<{width}}  {said}")
        if not c.ok:
            lines.append(f"     {'':<{width}}  -> {c.fix}")
    lines.append(_summary(shown, part))
    return "\n".join(lines)


def failed(checks: list[Check]) -> bool:
    """Did a check of the course's environment fail? (the doctor's exit code: the optional ones never fail it)"""
    return any(not c.ok and not c.optional for c in checks)
