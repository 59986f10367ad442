"""The install files agree with each other, and CI runs the README's command.

Four files describe the environment: pyproject.toml (ranges the library accepts),
requirements.txt (the exact direct pins), constraints.txt (the exact full set)
and environment.yml (the conda wrapper, repeating the pins). They drift apart
silently when one is edited alone; these tests catch that.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _exact_pins(lines: list[str], source: str) -> dict[str, Version]:
    """name -> version for requirement lines of the form `name==version`.

    Comments, blank lines and pip options (-r, -c, -e ...) are skipped; any other
    requirement form (a range, a URL) is an error: these files must pin exactly.
    """
    pins: dict[str, Version] = {}
    for raw in lines:
        line = raw.split("#", 1)[0].strip()
        if not line or line.startswith("-"):
            continue
        req = Requirement(line)
        if req.marker is not None and not req.marker.evaluate():
            continue  # a pin for another Python (e.g. Debian 12's 3.11.2): not this environment's
        specs = list(req.specifier)
        assert len(specs) == 1 and specs[0].operator == "==", (
            f"{source}: {line!r} is not an exact '==' pin"
        )
        name = canonicalize_name(req.name)
        assert name not in pins, f"{source}: {req.name} pinned twice"
        pins[name] = Version(specs[0].version)
    return pins


def _read_lines(name: str) -> list[str]:
    return (ROOT / name).read_text(encoding="utf-8").splitlines()


@pytest.fixture(scope="module")
def requirements() -> dict[str, Version]:
    pins = _exact_pins(_read_lines("requirements.txt"), "requirements.txt")
    assert pins, "requirements.txt pins nothing"
    return pins


@pytest.fixture(scope="module")
def constraints() -> dict[str, Version]:
    return _exact_pins(_read_lines("constraints.txt"), "constraints.txt")


@pytest.fixture(scope="module")
def conda_env() -> dict:
    return yaml.safe_load((ROOT / "environment.yml").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _conda_pip_section(env: dict) -> list[str]:
    sections = [d["pip"] for d in env["dependencies"] if isinstance(d, dict) and "pip" in d]
    assert len(sections) == 1, "environment.yml must have exactly one pip: section"
    return sections[0]


def test_key_pins(requirements):
    """The versions the course depends on (what the project found on Python 3.11, CPU only)."""
    # Exactly 2.13.0: the CPU wheel on the course machines; anything else is a CUDA download.
    assert requirements["torch"] == Version("2.13.0")
    assert requirements["librosa"].release[:2] == (0, 11)  # last line for Python 3.11
    assert requirements["numpy"].major == 2


def test_environment_yml_matches_requirements(conda_env, requirements):
    deps = conda_env["dependencies"]
    assert "python>=3.11,<3.14" in deps, "environment.yml must ask for Python 3.11-3.13, as pyproject.toml does"
    assert "pip" in deps
    pip_lines = _conda_pip_section(conda_env)
    assert _exact_pins(pip_lines, "environment.yml") == requirements
    # The rest of the environment is fixed by the same constraints file.
    assert "-c constraints.txt" in pip_lines


def test_constraints_agree_with_requirements(requirements, constraints):
    for name, version in requirements.items():
        assert name in constraints, f"constraints.txt lacks {name} (pinned in requirements.txt)"
        assert constraints[name] == version, (
            f"{name}: requirements.txt pins {version}, constraints.txt {constraints[name]}"
        )
    # The package itself must not be frozen into the constraints (it is installed editable).
    assert "m3g-lite" not in constraints


def test_pyproject_ranges_admit_pins(pyproject, requirements):
    project = pyproject["project"]
    assert project["requires-python"] == ">=3.11,<3.14"
    # The library's dependencies and the two extras (course: JupyterLab and notebook tools; test: the test tools).
    groups = [project["dependencies"], *project["optional-dependencies"].values()]
    assert set(project["optional-dependencies"]) == {"course", "test"}
    ranges = {canonicalize_name(Requirement(d).name): Requirement(d) for group in groups for d in group}
    assert set(ranges) == set(requirements), (
        "pyproject.toml and requirements.txt name different direct dependencies: "
        f"only in pyproject {sorted(set(ranges) - set(requirements))}, "
        f"only in requirements {sorted(set(requirements) - set(ranges))}"
    )
    for name, version in requirements.items():
        spec = ranges[name].specifier
        assert spec, f"pyproject.toml: {name} has no version range"
        assert spec.contains(version, prereleases=True), (
            f"pyproject.toml range {name}{spec} does not admit the pin {version}"
        )
    assert str(ranges["torch"].specifier) == "==2.13.0"


def _fenced_command_lines(markdown: str) -> list[str]:
    """Every non-empty, non-comment line inside ``` fenced blocks (a leading '$ ' dropped)."""
    lines = []
    for block in re.findall(r"^```[^\n]*\n(.*?)^```", markdown, flags=re.MULTILINE | re.DOTALL):
        for line in block.splitlines():
            line = line.strip()
            if line.startswith("$ "):
                line = line[2:].strip()
            if line and not line.startswith("#"):
                lines.append(line.split(" #", 1)[0].strip())
    return lines


def _ci_commands() -> list[str]:
    """The command lines of .ci/run (comments and blank lines dropped)."""
    text = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    return [line.strip() for line in text.splitlines() if line.strip() and not line.strip().startswith("#")]


def test_ci_runs_the_readme_test_command():
    readme = ROOT / "README.md"
    if not readme.exists():
        pytest.skip("README.md does not exist yet: cannot compare its test command with .ci/run")
    commands = _fenced_command_lines(readme.read_text(encoding="utf-8"))
    assert "make lab" in commands, "README.md has no fenced block with `make lab`"
    assert "make test" in commands, "README.md has no fenced block with `make test`"
    assert "make test" in _ci_commands(), ".ci/run does not run `make test` as a command of its own"


def test_makefile_defines_the_readme_targets():
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    for target in ("lab", "test", "setup", "clean-cache"):
        assert re.search(rf"^{re.escape(target)}:(?!=)", makefile, flags=re.MULTILINE), (
            f"Makefile has no `{target}:` rule"
        )
    assert "scripts/tools/setup_env.sh" in makefile
    assert (ROOT / ".ci" / "run").stat().st_mode & 0o111, ".ci/run is not executable"


def test_package_import_is_light_and_reaches_submodules():
    """``import m3g_lite`` loads neither torch nor librosa; ``m3g_lite.audio`` works after it."""
    import subprocess
    import sys

    code = ("import sys, m3g_lite; heavy = [m for m in ('torch', 'librosa') if m in sys.modules]; "
            "f = m3g_lite.audio.frame_features; "
            "missing = not hasattr(m3g_lite, 'no_such_module'); print(heavy, f.__name__, missing)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[] frame_features True"
