"""The Colab bootstrap (m3g_lite.course.colab): what it does with Colab's detection faked, and where it is.

No test here runs on Colab. The bootstrap cell is executed in a fresh Python with a fake ``google.colab``
module in ``sys.modules`` (the cell's only test of where it runs), against a git repository made from this
working tree (git's ``url.<local>.insteadOf`` sends the cell's GitHub URL there: no network), cloning into a
temporary folder instead of ``/content`` (``M3G_COLAB_DIR``). pip is never run: the commands are recorded.
"""
from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import nbformat
import pytest
from packaging.requirements import Requirement

from m3g_lite.course import colab

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
AS_ON_COLAB = ("pyvista", "vtk", "trame-pyvista", "pocketsphinx")  # what Colab's image lacks (pretended missing)

# Runs the cell in a fresh interpreter and prints what it did as JSON. subprocess.run is wrapped: git runs
# for real, pip is only recorded. importlib.metadata.version pretends AS_ON_COLAB are not installed.
RUNNER = textwrap.dedent("""
    import importlib.metadata, json, os, subprocess, sys, types
    cell, fake, times = sys.argv[1], sys.argv[2] == "1", int(sys.argv[3])
    if fake:
        sys.modules["google.colab"] = types.ModuleType("google.colab")
    calls, real_run, real_version = [], subprocess.run, importlib.metadata.version
    def run(cmd, *a, **k):
        calls.append([str(c) for c in cmd])
        if cmd[1:3] == ["-m", "pip"]:
            return subprocess.CompletedProcess(cmd, 0)
        return real_run(cmd, *a, **k)
    def version(name):
        if name in %r:
            raise importlib.metadata.PackageNotFoundError(name)
        return real_version(name)
    subprocess.run, importlib.metadata.version = run, version
    cwd, path = os.getcwd(), list(sys.path)
    for _ in range(times):
        exec(compile(cell, "<bootstrap cell>", "exec"), {"__name__": "__main__"})
    constraints = [c[c.index("-c") + 1] for c in calls if "-c" in c]
    print("REPORT" + json.dumps({
        "calls": calls, "cwd_before": cwd, "cwd": os.getcwd(), "path_added": [p for p in sys.path if p not in path],
        "m3g_lite": getattr(sys.modules.get("m3g_lite"), "__file__", None),
        "constraints": open(constraints[0]).read() if constraints else None}))
""" % (AS_ON_COLAB,))


@pytest.fixture(scope="module")
def source_repo(tmp_path_factory):
    """A git repository holding this working tree's package and pyproject (committed or not): what the cell clones."""
    repo = tmp_path_factory.mktemp("github") / "course"
    shutil.copytree(ROOT / "m3g_lite", repo / "m3g_lite", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", repo)
    (repo / "notebooks").mkdir()
    (repo / "notebooks" / "00_setup.py").write_text("# a notebook's folder\n")
    git = ["git", "-C", str(repo), "-c", "user.name=test", "-c", "user.email=test@example.org"]
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "course"]):
        subprocess.run(git + args, check=True, capture_output=True)
    return repo


def run_cell(tmp_path: Path, source_repo: Path, fake_colab: bool, times: int = 1, cell: str | None = None):
    """``(report, stdout, stderr, clone folder)`` of the bootstrap cell run ``times`` in one fresh interpreter."""
    clone = tmp_path / "content" / "m3g_lite"
    env = dict(os.environ, M3G_COLAB_DIR=str(clone), GIT_TERMINAL_PROMPT="0", GIT_CONFIG_COUNT="1",
               GIT_CONFIG_KEY_0=f"url.{source_repo.as_uri()}.insteadOf",
               GIT_CONFIG_VALUE_0=colab.repository_url())  # the cell's GitHub URL -> the local repository
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([sys.executable, "-c", RUNNER, cell or colab.bootstrap_cell(), "1" if fake_colab else "0",
                           str(times)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out, _, report = proc.stdout.rpartition("REPORT")
    return json.loads(report), out, proc.stderr, clone


def test_off_colab_the_cell_does_nothing_and_prints_nothing(tmp_path, source_repo):
    report, out, err, clone = run_cell(tmp_path, source_repo, fake_colab=False)
    assert (out, err) == ("", "")  # its stored output stays empty: nbval passes unchanged
    assert report["calls"] == [] and report["path_added"] == [] and report["cwd"] == report["cwd_before"]
    assert report["m3g_lite"] is None and not clone.exists()


def test_on_colab_the_cell_clones_installs_and_moves_into_the_notebooks(tmp_path, source_repo):
    report, out, err, clone = run_cell(tmp_path, source_repo, fake_colab=True)
    git, *pips = report["calls"][:-1]
    assert git[:4] == ["git", "clone", "--depth=1", colab.repository_url()] and git[4] == str(clone)
    assert (clone / "m3g_lite" / "course" / "colab.py").is_file() and (clone / ".git").is_dir()
    assert report["path_added"] == [str(clone)] and report["cwd"] == str(clone / "notebooks")
    assert report["m3g_lite"] == str(clone / "m3g_lite" / "__init__.py")  # the clone's package, not this one
    # pip: the course editable without dependencies, then only what "Colab" lacks, constrained to what it has
    assert [c[:3] for c in pips] == [[sys.executable, "-m", "pip"]] * 2
    assert pips[0][3:] == ["install", "-q", "--no-deps", "-e", str(clone)]
    wanted = pips[1][pips[1].index("-c") + 2:]
    assert sorted(Requirement(r).name for r in wanted) == sorted(AS_ON_COLAB)
    pinned = dict(line.split("==") for line in report["constraints"].splitlines())
    assert pinned["torch"] == colab.installed_version("torch") and pinned["numpy"] == colab.installed_version("numpy")
    assert pinned["tornado"] == colab.installed_version("tornado")  # not the course's, kept all the same
    assert not {n.replace("_", "-") for n in pinned} & set(AS_ON_COLAB)  # what is installed is not held back
    assert report["calls"][-1][:3] == ["git", "-C", str(clone)]  # the commit it names
    assert f"the course (code, corpus, checkpoints) is in {clone}" in out and "pyvista>=0.49" in out
    assert "kept Colab's own" in out and "torch" in out


def test_running_the_cell_again_does_not_clone_again(tmp_path, source_repo):
    report, _, _, clone = run_cell(tmp_path, source_repo, fake_colab=True, times=2)
    assert [c[:2] for c in report["calls"]].count(["git", "clone"]) == 1
    assert report["cwd"] == str(clone / "notebooks")


def test_the_cell_is_short_and_needs_nothing_but_the_standard_library_before_the_clone():
    cell = colab.bootstrap_cell()
    lines = cell.splitlines()
    assert len(lines) <= 10 and lines[0].startswith("# ") and colab.MARKER in lines
    imports = [n for n in ast.walk(ast.parse(cell)) if isinstance(n, (ast.Import, ast.ImportFrom))]
    names = [a.name for n in imports for a in n.names]
    assert names == ["sys", "os", "subprocess", "m3g_lite.course.colab"]
    assert colab.repository_url() in cell and cell.count(colab.COURSE_REPOSITORY) == 1


def test_the_repository_is_named_once_and_a_fork_overrides_it():
    owner, _, name = colab.COURSE_REPOSITORY.partition("/")
    assert owner and name and "/" not in name
    probe = ("from m3g_lite.course import colab; print(colab.colab_url('00_setup'));"
             "print(colab.repository_url() in colab.bootstrap_cell())")
    env = dict(os.environ, M3G_COURSE_REPOSITORY="a-fork/their_course")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["https://colab.research.google.com/github/a-fork/their_course/blob/main/notebooks/"
                           "00_setup.ipynb", "True"]


def test_the_install_plan_keeps_what_is_there_and_installs_only_what_is_missing(tmp_path):
    import tomllib

    names = {Requirement(r).name for r in colab.colab_requirements(ROOT)}
    assert {"torch", "numpy", "pyvista", "pocketsphinx", "soxr", "librosa", "ipywidgets", "trame-pyvista"} <= names
    assert not names & colab.NOT_NEEDED_ON_COLAB  # the tooling stays off Colab
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {Requirement(r).name for group in [project["dependencies"], *project["optional-dependencies"].values()]
                for r in group}
    assert colab.NOT_NEEDED_ON_COLAB <= declared  # the list names real dependencies (none renamed or dropped)
    colab_has = {"torch": "2.5.1+cu121", "numpy": "1.26.4", "scipy": "1.13.1"}
    kept, missing = colab.install_plan(["torch==2.13.0", "numpy>=2,<3", "scipy>=1.17,<2", "pyvista>=0.49,<0.50",
                                        "trame-pyvista[jupyter]>=0.3.6,<0.4"], version_of=colab_has.get)
    assert kept == colab_has  # Colab's torch and numpy are not replaced
    assert missing == ["pyvista>=0.49,<0.50", "trame-pyvista>=0.3.6,<0.4"]  # the ranges, without extras
    commands = colab.pip_commands(tmp_path, missing, tmp_path / "c.txt")
    assert commands[1][-4:] == ["-c", str(tmp_path / "c.txt"), *missing]
    assert colab.pip_commands(tmp_path, [], tmp_path / "c.txt") == commands[:1]
    assert colab._outside_range(["numpy>=2,<3", "torch==2.13.0"], kept) == [
        "numpy 1.26.4 (the course is tested with <3,>=2)", "torch 2.5.1+cu121 (the course is tested with ==2.13.0)"]


def test_the_corpus_and_checkpoints_come_with_the_clone():
    """Fetching the corpus on Colab is the clone: the data are tracked files, not ignored, not LFS pointers."""
    tracked = subprocess.run(["git", "-C", str(ROOT), "ls-files", "data_samples", "checkpoints"],
                             capture_output=True, text=True, check=True).stdout.split()
    assert any(p.startswith("data_samples/smplxflame_30/") for p in tracked)
    assert any(p.startswith("data_samples/wave16k/") for p in tracked)
    assert any(p.startswith("checkpoints/") for p in tracked)
    sample = next(ROOT / p for p in tracked if p.endswith(".npz"))
    assert not sample.read_bytes().startswith(b"version https://git-lfs")


# ---- where the cell and the badges are ---------------------------------------------------------------------

def _first_code(cells):
    return next(c for c in cells if c.cell_type == "code")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_every_notebook_opens_with_the_bootstrap(path):
    """The first code cell of the notebook and of its jupytext source is exactly the bootstrap, with no output
    (``python scripts/tools/add_colab_cell.py`` puts it there; ``make refresh-notebooks`` may number it, which nbval
    does not compare)."""
    import jupytext

    cell = _first_code(nbformat.read(path, as_version=4).cells)
    assert cell.source == colab.bootstrap_cell(), f"{path.name}: run python scripts/tools/add_colab_cell.py"
    assert cell.outputs == []
    src = jupytext.read(path.parent / "src" / f"{path.stem}.py", fmt="py:percent")
    assert _first_code(src.cells).source == colab.bootstrap_cell()


def test_the_readme_has_a_colab_badge_per_notebook():
    readme = (ROOT / "README.md").read_text()
    assert colab.readme_badges([p.stem for p in NOTEBOOKS]) in readme, \
        "paste colab.readme_badges(...) under the README's course table"


def _tiny_notebook(title: str) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(f"# {title}\n\n**Learning goals**\n- one"),
                                         nbformat.v4.new_code_cell(colab.bootstrap_cell())])
    return nb


@pytest.mark.parametrize("edition, folder", [("instructor", "notebooks"), ("student", "student")])
def test_the_site_front_page_has_a_colab_badge_per_lesson(tmp_path, edition, folder):
    from m3g_lite.course.site import build_site

    nbs = tmp_path / "nbs"
    nbs.mkdir()
    for stem in ("00_a", "01_b"):
        nbformat.write(_tiny_notebook(stem), nbs / f"{stem}.ipynb")
    build_site(tmp_path / "site", edition, notebooks_dir=nbs)
    index = (tmp_path / "site" / "index.html").read_text()
    for stem in ("00_a", "01_b"):
        assert f'class="colab" href="{colab.colab_url(stem, folder)}"' in index
    assert "colab-badge.svg" not in index  # a link in the page's own style: nothing loaded from the network


# ---- scripts/tools/add_colab_cell.py -----------------------------------------------------------------------------

def _only_added(old: str, new: str) -> bool:
    import difflib

    ops = difflib.SequenceMatcher(None, old.splitlines(), new.splitlines(), autojunk=False).get_opcodes()
    return all(tag in ("equal", "insert") for tag, *_ in ops)


def _load_script():
    import importlib.util

    spec = importlib.util.spec_from_file_location("add_colab_cell", ROOT / "scripts" / "tools" / "add_colab_cell.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def _without_bootstrap(path: Path, script) -> None:
    """Take a bootstrap out of a copy (the notebooks may hold one already): what the insertion starts from."""
    text = path.read_text()
    if path.suffix == ".ipynb":
        nb = nbformat.reads(text, as_version=4)
        nb.cells = [c for c in nb.cells if not (c.cell_type == "code" and colab.is_bootstrap(c.source))]
        path.write_text(nbformat.writes(nb) + "\n")
    else:
        lines = text.splitlines(keepends=True)
        for start, end in script._cells(lines):
            if colab.is_bootstrap("".join(lines[start:end])):
                path.write_text("".join(lines[:start] + lines[end:]))


def test_the_script_adds_the_cell_once_and_keeps_every_other_byte(tmp_path):
    """On copies of two notebooks without the cell: lines are only added, the pair still agrees (jupytext would
    write the same source), a second run changes nothing, and an older text of the cell is refreshed in place."""
    import jupytext

    script = _load_script()
    (tmp_path / "src").mkdir()
    stems = ("00_setup", "08_real_beat2")
    files = []
    for stem in stems:
        files += [tmp_path / f"{stem}.ipynb", tmp_path / "src" / f"{stem}.py"]
        shutil.copy(ROOT / "notebooks" / f"{stem}.ipynb", files[-2])
        shutil.copy(ROOT / "notebooks" / "src" / f"{stem}.py", files[-1])
        for p in files[-2:]:
            _without_bootstrap(p, script)
    before = {p: p.read_text() for p in files}
    assert script.main(["--notebooks", str(tmp_path), "--check"]) == 1
    assert sorted(script.refresh(tmp_path)) == sorted(files)
    after = {p: p.read_text() for p in files}
    assert all(_only_added(before[p], after[p]) for p in files)
    assert script.refresh(tmp_path) == [] and script.main(["--notebooks", str(tmp_path), "--check"]) == 0
    for stem in stems:
        nb = nbformat.read(tmp_path / f"{stem}.ipynb", as_version=4)
        src = jupytext.read(tmp_path / "src" / f"{stem}.py", fmt="py:percent")
        assert [(c.cell_type, c.source) for c in nb.cells] == [(c.cell_type, c.source) for c in src.cells]
        assert nb.cells[0].cell_type == "markdown" and nb.cells[1].source == colab.bootstrap_cell()
        assert nb.cells[1].outputs == [] and nb.cells[1].execution_count is None
        assert jupytext.writes(nb, fmt="py:percent") == after[tmp_path / "src" / f"{stem}.py"]
    older = colab.bootstrap_cell().replace("Colab only", "An older text") + "\nprint('one line more')"
    script.refresh(tmp_path, source=older)
    assert all(p.read_text().count("An older text") == 1 for p in files)  # replaced in place, not added
    script.refresh(tmp_path)
    assert {p: p.read_text() for p in files} == after
