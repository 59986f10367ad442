"""The doctor (m3g_lite.course.doctor): the Python range, a fix for every platform, the course's report the same on
every machine, and no failing check without a reason.

Platforms and versions are faked (``sys.platform``, ``sys.version_info``, ``shutil.which``): nothing here
installs or removes anything, and only the last test runs the rendering probe.
"""
from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from m3g_lite.course import doctor
from m3g_lite.cli import main

ROOT = Path(__file__).resolve().parent.parent
PLATFORMS = ("linux", "darwin", "win32")
CHECK_PYTHON = doctor.check_python  # the real one, before a test fakes the version


def _python(monkeypatch, major: int, minor: int, micro: int = 0):
    """run_checks() sees this Python version (check_python's own argument, so sys.version_info stays true)."""
    monkeypatch.setattr(doctor, "check_python", lambda version=None: CHECK_PYTHON((major, minor, micro)))


def _failing(monkeypatch) -> list[doctor.Check]:
    """Every check that can fail, made to fail: no tools on PATH, no imageio-ffmpeg, an empty JIT cache, no
    nbval, VTK that cannot render, the pinned packages not importable, a Python out of range."""
    import m3g_lite.render as render  # imported before the packages it needs are hidden below

    monkeypatch.setattr(doctor.shutil, "which", lambda name: None)
    for name in ("imageio_ffmpeg", "nbval", *doctor.EXPECTED):
        monkeypatch.setitem(sys.modules, name, None)  # `import name` raises ImportError, find_spec gives None
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(Path(doctor.__file__).parent / "no-such-cache"))
    monkeypatch.setattr(render, "can_render_offscreen", lambda: (False, "VTK crashed (SIGSEGV): no usable OpenGL"))
    _python(monkeypatch, 3, 10, 12)
    return doctor.run_checks()


# ----------------------------------------------------------------------------- the Python range
@pytest.mark.parametrize("minor,ok", [(10, False), (11, True), (12, True), (13, True), (14, False)])
def test_python_check_accepts_3_11_to_3_13(minor, ok):
    check = doctor.check_python((3, minor, 1))
    assert check.ok is ok and check.found == f"3.{minor}.1"
    assert "3.11-3.13" in check.fix


def test_the_range_is_one_constant_and_pyproject_agrees():
    assert doctor.SUPPORTED_PYTHON == ((3, 11), (3, 13)) and doctor.python_range() == "3.11-3.13"
    spec = Requirement(f"python{tomllib.loads((ROOT / 'pyproject.toml').read_text())['project']['requires-python']}")
    low, high = doctor.SUPPORTED_PYTHON
    # every minor in the range is admitted, the ones just outside are not
    assert all(spec.specifier.contains(f"3.{m}.0") for m in range(low[1], high[1] + 1))
    assert not spec.specifier.contains(f"3.{low[1] - 1}.9") and not spec.specifier.contains(f"3.{high[1] + 1}.0")


# ----------------------------------------------------------------------------- the pins
def test_expected_versions_match_requirements_and_the_course_extra():
    """EXPECTED agrees with requirements.txt's pins, and each of its packages is installed by the pip-only
    set-up (the library's dependencies or the [course] extra): the course's checks pass on both set-ups."""
    pins = {}
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line and not line.startswith("-"):
            req = Requirement(line)
            if req.marker is None or req.marker.evaluate():
                pins[canonicalize_name(req.name)] = str(next(iter(req.specifier)).version)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    course = project["dependencies"] + project.get("optional-dependencies", {}).get("course", [])
    course = {canonicalize_name(Requirement(r).name) for r in course}
    for name, want in doctor.EXPECTED.items():
        assert canonicalize_name(name) in pins, f"{name}: not pinned in requirements.txt"
        assert want is None or pins[canonicalize_name(name)].startswith(want), (name, want, pins[name])
        assert canonicalize_name(name) in course, f"{name}: not installed by pip install -e '.[course]'"


# ----------------------------------------------------------------------------- fixes per platform
@pytest.mark.parametrize("platform", PLATFORMS)
def test_every_failing_check_has_a_reason_and_a_fix_for_its_platform(monkeypatch, platform):
    monkeypatch.setattr(sys, "platform", platform)
    checks = _failing(monkeypatch)
    assert {c.name for c in checks} >= {"python", "torch", "librosa JIT cache", "ffmpeg (MP4 with audio)",
                                        "3D rendering (VTK offscreen)", "speech tools (flite, espeak-ng)",
                                        "test tools (pytest, nbval)"}
    for c in checks:
        if c.name == "course corpus (data_samples/)":
            continue  # the clone's corpus is there: not faked away
        assert not c.ok, c
        assert c.found.strip() and c.fix.strip(), c  # never an empty "librosa:" reason
    text = doctor.report(checks)
    assert not re.search(r":\s*$|\(\s*\)", text, re.M), text


def _fix(checks, name):
    return next(c.fix for c in checks if c.name == name)


def test_fix_texts_name_each_platforms_own_commands(monkeypatch):
    fixes = {}
    for platform in PLATFORMS:
        monkeypatch.setattr(sys, "platform", platform)
        fixes[platform] = _failing(monkeypatch)
    ffmpeg = {p: _fix(c, "ffmpeg (MP4 with audio)") for p, c in fixes.items()}
    assert "apt-get install ffmpeg" in ffmpeg["linux"] and "brew install ffmpeg" in ffmpeg["darwin"]
    assert "imageio-ffmpeg's bundled binary is enough" in ffmpeg["win32"] and "winget install ffmpeg" in ffmpeg["win32"]
    assert "apt-get" not in ffmpeg["darwin"] + ffmpeg["win32"] and "brew" not in ffmpeg["linux"] + ffmpeg["win32"]

    render = {p: _fix(c, "3D rendering (VTK offscreen)") for p, c in fixes.items()}
    assert "libegl1" in render["linux"] and "libosmesa6" in render["linux"]
    for p in ("darwin", "win32"):
        assert "system's OpenGL" in render[p] and "libegl" not in render[p]
    assert all("fall back to matplotlib" in r for r in render.values())

    packages = {p: _fix(c, "torch") for p, c in fixes.items()}
    assert "`make lab`" in packages["linux"]
    for p in ("darwin", "win32"):
        assert doctor.PIP_SETUP in packages[p] and "make" not in packages[p].replace("without make", "")

    cache = {p: _fix(c, "librosa JIT cache") for p, c in fixes.items()}
    assert all("python -m m3g_lite doctor --warm" in f for f in cache.values())

    speech = {p: _fix(c, "speech tools (flite, espeak-ng)") for p, c in fixes.items()}
    assert all("only needed to regenerate the corpus" in f and "one test" in f for f in speech.values())
    assert "apt-get install flite espeak-ng" in speech["linux"] and "brew install flite espeak-ng" in speech["darwin"]
    assert "WSL" in speech["win32"] and "apt-get install flite" in speech["win32"]

    python = {p: _fix(c, "python") for p, c in fixes.items()}
    assert "make lab" in python["linux"] and "winget install Python.Python.3.12" in python["win32"]
    assert "brew install python@3.12" in python["darwin"]


def test_unknown_posix_platforms_get_the_linux_texts(monkeypatch):
    for name, want in (("freebsd14", "linux"), ("linux", "linux"), ("darwin", "darwin"), ("cygwin", "win32")):
        monkeypatch.setattr(sys, "platform", name)
        assert doctor.platform() == want


def test_an_exception_without_a_message_still_gives_a_reason(monkeypatch):
    monkeypatch.setattr(doctor.importlib, "import_module", lambda name: (_ for _ in ()).throw(OSError()))
    c = doctor.check_package("librosa", "0.11.")
    assert not c.ok and c.found == "installed but fails to import (OSError)"
    assert doctor.Check("x", False, "  ").found == "no details given"


# ----------------------------------------------------------------------------- the course's report
def _course_report(monkeypatch, minor: int, cache: bool, tmp_path) -> str:
    _python(monkeypatch, 3, minor, 4)
    folder = tmp_path / f"numba-{minor}-{cache}"
    folder.mkdir()
    if cache:
        (folder / "f.nbi").write_text("")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(folder))
    return doctor.report(doctor.run_checks(render=False), part="course")


def test_the_course_report_is_the_same_on_every_course_environment(monkeypatch, tmp_path):
    """Notebook 00 stores it: no Python or package version, no path, no cache state, whatever the machine."""
    texts = {_course_report(monkeypatch, minor, cache, tmp_path) for minor in (11, 12, 13) for cache in (True, False)}
    assert len(texts) == 1
    text = texts.pop()
    assert not re.search(r"\d", text), text  # no version number of any kind
    assert not re.search(r"\bwarm\b|\bempty\b|ffmpeg|rendering|\s/", text), text
    assert text.splitlines()[-1] == "the course's environment is complete"
    assert [line.split()[1] for line in text.splitlines()[:-1]] == (
        ["python", *doctor.EXPECTED, "course"])


def test_the_machine_report_holds_the_optional_checks_only(monkeypatch):
    checks = doctor.run_checks(render=False)

    def names(part):  # the check named on each line of the table (its summary line left out)
        lines = doctor.report(checks, part=part).splitlines()[:-1]
        return [max((c.name for c in checks if line[5:].startswith(c.name + " ")), key=len)  # "librosa JIT cache"
                for line in lines if "->" not in line]                                            # not "librosa"

    machine, course = names("machine"), names("course")
    assert "librosa JIT cache" in machine and "ffmpeg (MP4 with audio)" in machine and "torch" in course
    assert all(c.optional for c in checks if c.name in machine) and not any(c.optional for c in checks if c.name in course)
    assert sorted(machine + course) == sorted(c.name for c in checks)
    with pytest.raises(ValueError):
        doctor.report(checks, part="everything")


def test_a_failing_course_check_shows_what_was_found_even_in_the_course_report():
    text = doctor.report([doctor.check_python((3, 10, 12))], part="course")
    assert "FIX  python  3.10.12" in text and "3.11-3.13" in text and "need attention" in text


def test_optional_checks_do_not_fail_the_doctor(monkeypatch, capsys):
    monkeypatch.setattr(doctor.shutil, "which", lambda name: None)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    assert main(["doctor", "--no-render"]) == 0  # ffmpeg and the speech tools missing: optional
    out = capsys.readouterr().out
    assert "FIX  ffmpeg" in out and "optional tool(s) missing" in out
    _python(monkeypatch, 3, 10, 0)
    assert main(["doctor", "--no-render"]) == 1  # a course check failed
    capsys.readouterr()


def test_the_doctor_with_rendering_and_json(capsys):
    import json

    assert main(["doctor", "--json"]) in (0, 1)
    checks = json.loads(capsys.readouterr().out)["checks"]
    assert {"name", "ok", "found", "fix", "optional", "verdict"} <= set(checks[0])
    assert any(c["name"].startswith("3D rendering") for c in checks)
    assert all(c["found"] for c in checks)


def test_doctor_warm_fills_the_cache_before_the_checks(monkeypatch, capsys):
    """`doctor --warm` (the JIT cache's fix) calls m3g_lite.audio.warm_up, then checks (faked: the real warm-up
    is the set-up's, ~30 s on a cold cache)."""
    import m3g_lite.audio as audio

    calls = []
    monkeypatch.setattr(audio, "warm_up", lambda: calls.append("warm"))
    assert main(["doctor", "--warm", "--no-render"]) == 0
    out = capsys.readouterr().out
    assert calls == ["warm"] and out.startswith("warmed librosa's JIT cache in ")


@pytest.mark.parametrize("want, pin", [("2.13.0", "the course pins 2.13.0:"), ("0.11.", "the course pins 0.11.x:")])
def test_a_wrong_version_names_the_pin(monkeypatch, want, pin):
    monkeypatch.setitem(sys.modules, "fakepkg", type(sys)("fakepkg"))
    sys.modules["fakepkg"].__version__ = "9.9.9"
    c = doctor.check_package("fakepkg", want)
    assert not c.ok and c.found == "9.9.9" and c.fix.startswith(pin)
