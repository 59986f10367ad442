"""Running the course on Google Colab: the notebooks' first code cell, the "Open in Colab" badges.

On Colab nothing of the course is installed, so every notebook opens with a short self-contained
*bootstrap* cell (:func:`bootstrap_cell`) that runs before ``m3g_lite`` is importable. On Colab it
clones the repository (the code, and with it the corpus ``data_samples/`` and the shipped
``checkpoints/``: fetching the corpus *is* the clone), puts the clone on ``sys.path`` and calls
:func:`prepare`, which moves to the clone's ``notebooks/`` folder (the notebooks read
``../data_samples``), installs what Colab lacks and says what it did. Anywhere else the cell does
nothing and prints nothing, so its stored output stays empty and nbval passes unchanged.

The repository lives in ONE place, :data:`COURSE_REPOSITORY` ("OWNER/NAME" on GitHub): the badges
are built from it, and ``scripts/tools/add_colab_cell.py`` writes it into the bootstrap cell of every
notebook (a test checks that each notebook holds exactly :func:`bootstrap_cell`). A fork sets its
own: change the constant, or set ``M3G_COURSE_REPOSITORY=owner/name`` while building the site and
running ``scripts/tools/add_colab_cell.py``.
"""
from __future__ import annotations

import importlib
import importlib.metadata
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["COURSE_REPOSITORY", "BRANCH", "repository_url", "colab_url", "badge_markdown", "readme_badges",
           "bootstrap_cell", "is_bootstrap", "colab_requirements", "installed_version", "install_plan",
           "constraints_text", "pip_commands", "prepare"]

# A placeholder until the course has a public home: the underscores make it an impossible GitHub user name,
# so a badge or a clone can never reach a stranger's repository by accident. Set the real one here.
DEFAULT_REPOSITORY = "your_github_user/m3g_lite"
COURSE_REPOSITORY = os.environ.get("M3G_COURSE_REPOSITORY", DEFAULT_REPOSITORY)
BRANCH = "main"  # the branch the badges open (the clone takes the repository's default branch)

# The badge image Colab publishes; the README shows it. The course site draws its own (no remote loads).
BADGE_IMAGE = "https://colab.research.google.com/assets/colab-badge.svg"

# The line the bootstrap cell is recognised by (scripts/tools/add_colab_cell.py refreshes the cell holding it).
MARKER = 'if "google.colab" in sys.modules:'

# What a lesson may import: pyproject.toml's dependencies (the library) and its "course" extra (the widgets
# and the live 3D view), less what the notebooks never import on Colab. Colab brings its own notebook front
# end and kernel, and the site, pairing and test tools run on the course machines only (the "test" extra is
# never read; its tools are named too, should one move into another group).
COLAB_EXTRAS = ("course",)
NOT_NEEDED_ON_COLAB = frozenset({
    "jupyterlab", "ipykernel", "nbconvert", "nbclient", "nbformat", "jupyter-server-mathjax", "jupytext",
    "pytest", "nbval", "playwright", "packaging", "pyyaml", "bvh",
})


def repository_url(repository: str | None = None) -> str:
    """The repository's clone URL on GitHub."""
    return f"https://github.com/{repository or COURSE_REPOSITORY}"


def colab_url(stem: str, folder: str = "notebooks", repository: str | None = None) -> str:
    """The page that opens ``folder/stem.ipynb`` of the repository in Colab (``folder``: ``notebooks`` for the
    instructor edition, ``student`` for the student edition)."""
    return (f"https://colab.research.google.com/github/{repository or COURSE_REPOSITORY}"
            f"/blob/{BRANCH}/{folder}/{stem}.ipynb")


def badge_markdown(stem: str, folder: str = "notebooks", repository: str | None = None) -> str:
    """The Markdown of one "Open in Colab" badge."""
    return f"[![Open in Colab]({BADGE_IMAGE})]({colab_url(stem, folder, repository)})"


def readme_badges(stems, folder: str = "notebooks", repository: str | None = None) -> str:
    """The README's block of badges: one line per notebook, its name after the badge."""
    return "\n".join(f"- {badge_markdown(s, folder, repository)} `{s}`" for s in stems) + "\n"


def bootstrap_cell(repository: str | None = None) -> str:
    """The source of every notebook's first code cell (no trailing newline, as Jupyter stores a cell).

    Self-contained: on Colab it runs before ``m3g_lite`` exists. ``M3G_COLAB_DIR`` moves the clone off
    ``/content`` (the tests do; a student never needs to)."""
    repository = repository or COURSE_REPOSITORY
    name = repository.rsplit("/", 1)[-1]
    return "\n".join([
        "# Colab only: fetch the course (code and data) and install what Colab lacks. Anywhere else this does nothing.",
        "import sys",
        MARKER,
        "    import os, subprocess",
        f'    course = os.environ.get("M3G_COLAB_DIR", "/content/{name}")',
        "    if not os.path.isdir(course):",
        f'        subprocess.run(["git", "clone", "--depth=1", "{repository_url(repository)}", course], check=True)',
        "    sys.path.insert(0, course)",
        "    import m3g_lite.course.colab",
        "    m3g_lite.course.colab.prepare(course)",
    ])


def is_bootstrap(source: str) -> bool:
    """Whether a cell's source is a bootstrap cell (this one or an older text of it)."""
    return MARKER in source


def colab_requirements(clone) -> list[str]:
    """The requirements (pyproject.toml's ranges) of what a lesson may import, read from the clone."""
    import tomllib

    from packaging.requirements import Requirement

    project = tomllib.loads((Path(clone) / "pyproject.toml").read_text())["project"]
    extras = project.get("optional-dependencies", {})
    declared = list(project["dependencies"]) + [r for extra in COLAB_EXTRAS for r in extras.get(extra, [])]
    return [r for r in declared if _canonical(Requirement(r).name) not in NOT_NEEDED_ON_COLAB]


def _canonical(name: str) -> str:
    from packaging.utils import canonicalize_name

    return canonicalize_name(name)


def installed_version(name: str) -> str | None:
    """The installed version of a distribution, or None."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def install_plan(requirements, version_of=installed_version) -> tuple[dict[str, str], list[str]]:
    """``(kept, missing)``: the course's packages already there with their versions, and the requirements to install.

    Design: what Colab already has is kept whatever its version. Colab's torch is a CUDA build matched to its
    GPU driver, and its numpy, scipy and librosa are loaded by Colab itself; replacing them in a running
    kernel breaks it (binary mismatch, a restart at best). Missing packages are installed within
    pyproject.toml's ranges (what the library accepts), not requirements.txt's exact pins: those are chosen
    for the course machines' Python, and the ranges let pip pick wheels for Colab's. Extras are dropped
    (``trame-pyvista[jupyter]`` is JupyterLab's extension; Colab is not JupyterLab)."""
    from packaging.requirements import Requirement

    kept, missing = {}, []
    for text in requirements:
        name = Requirement(text).name
        version = version_of(name)
        if version is None:
            missing.append(re.sub(r"\[[^\]]*\]", "", text, count=1))  # as written, less the extras
        else:
            kept[name] = version
    return kept, missing


def constraints_text(missing) -> str:
    """A pip constraints file pinning every distribution installed here, the ones about to be installed excepted.

    With it pip can only add packages: a dependency of a new one that asks for another version of anything
    Colab has (numpy, torch, tornado under Colab's kernel, ...) makes pip fail and say so, instead of
    replacing it under the running kernel."""
    import re

    from packaging.requirements import Requirement

    new = {_canonical(Requirement(r).name) for r in missing}
    pins = {}
    for dist in importlib.metadata.distributions():
        name, version = dist.metadata["Name"], dist.version
        if name and version and re.fullmatch(r"[A-Za-z0-9._-]+", name) and _canonical(name) not in new:
            pins.setdefault(_canonical(name), f"{name}=={version}")
    return "".join(line + "\n" for _, line in sorted(pins.items()))


def pip_commands(clone, missing, constraints: Path) -> list[list[str]]:
    """The pip commands :func:`prepare` runs.

    1. The course itself, editable and ``--no-deps``: its pins (torch==2.13.0, ...) must not pull a second
       torch or numpy over Colab's; editable so ``python -m m3g_lite`` in a subprocess finds it too.
    2. What Colab lacks, held by ``constraints`` (:func:`constraints_text`): nothing Colab has is replaced."""
    pip = [sys.executable, "-m", "pip", "install", "-q"]
    commands = [pip + ["--no-deps", "-e", str(clone)]]
    if missing:
        commands.append(pip + ["-c", str(constraints), *missing])
    return commands


def _outside_range(requirements, kept: dict[str, str]) -> list[str]:
    """Kept packages whose version lies outside the course's range (said, not fixed: see install_plan)."""
    from packaging.requirements import Requirement

    out = []
    for req in map(Requirement, requirements):
        version = kept.get(req.name)
        if version is not None and req.specifier and not req.specifier.contains(version, prereleases=True):
            out.append(f"{req.name} {version} (the course is tested with {req.specifier})")
    return out


def prepare(clone, run=subprocess.run) -> list[list[str]]:
    """Colab's side of the bootstrap cell: work in ``clone/notebooks``, install what is missing, say what was done.

    ``run`` runs each pip command (``subprocess.run`` by default). Returns the commands run."""
    clone = Path(clone).resolve()
    os.chdir(clone / "notebooks")  # the notebooks read ../data_samples and ../checkpoints
    requirements = colab_requirements(clone)
    kept, missing = install_plan(requirements)
    # Kept in the temporary folder after the run: what pip was held to, should a student report a failure.
    with tempfile.NamedTemporaryFile("w", suffix="-colab-constraints.txt", delete=False) as f:
        f.write(constraints_text(missing))
    commands = pip_commands(clone, missing, Path(f.name))
    for command in commands:
        run(command, check=True)
    importlib.invalidate_caches()  # packages installed into the running kernel are importable now
    _report(clone, kept, missing, _outside_range(requirements, kept))
    return commands


def _report(clone: Path, kept: dict[str, str], missing: list[str], outside: list[str]) -> None:
    commit = subprocess.run(["git", "-C", str(clone), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip() or "unknown commit"
    print(f"Colab: the course (code, corpus, checkpoints) is in {clone} at {commit}; working in {clone / 'notebooks'}")
    print("Colab: installed m3g_lite (editable, without dependencies)"
          + (f" and what Colab lacked: {', '.join(missing)}" if missing else "; nothing else was missing"))
    print(f"Colab: kept Colab's own {', '.join(f'{n} {v}' for n, v in sorted(kept.items()))}")
    if outside:
        print(f"Colab: outside the tested range, kept anyway: {'; '.join(outside)}")
