"""JupyterLab on the course, with Python and pip only: ``python -m m3g_lite lab [--check]``.

The set-up without make (Windows, macOS, any Python the course supports):
``python -m pip install -e ".[course]" -c constraints.txt``, then ``python -m m3g_lite lab``. This module does
what ``make lab`` does after its pip step:

1. registers the Jupyter kernel ``m3g_lite`` ("Python (m3g_lite)") for the interpreter running it, with the
   course's cache folders in the kernel's environment, when it is missing or points elsewhere
   (scripts/tools/setup_env.sh step 3: ``ipykernel install --sys-prefix``, or ``--user`` when ``sys.prefix`` is not
   writable);
2. opens JupyterLab on the clone with ``notebooks/`` shown and the course kernel the default (the Makefile's
   ``lab`` target's flags).

``--check`` does all of it but start the server: it starts the course kernel once, imports m3g_lite in it and
says so in one line, or raises :class:`~m3g_lite.errors.DataError` saying what failed.
"""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

from .._env import cache_dir, project_root
from ..errors import DataError
from ..paths import PACKAGE_DIR

__all__ = ["KERNEL_NAME", "KERNEL_DISPLAY", "kernel_env", "kernel_dir", "stale_reason", "install_kernel",
           "ensure_kernel", "lab_argv", "lab_env", "course_root", "start_course_kernel", "check_lab", "run_server",
           "open_lab"]

KERNEL_NAME = "m3g_lite"  # the notebooks' metadata names this kernel (kernelspec.name)
KERNEL_DISPLAY = "Python (m3g_lite)"
# What the kernel runs to prove it is the course's: the package it imports, printed on the last line.
PROBE = "import m3g_lite; print(m3g_lite.__file__)"


# ----------------------------------------------------------------------------- the kernel spec
def kernel_env() -> dict[str, str]:
    """The environment the course kernel starts with: the project's cache folders, so notebooks reuse the warmed
    numba cache (the same values as scripts/tools/setup_env.sh step 3; m3g_lite._env picks the same folders)."""
    cache = cache_dir()
    return {"NUMBA_CACHE_DIR": str(cache / "numba"), "MPLCONFIGDIR": str(cache / "matplotlib"),
            "PYVISTA_USERDATA_PATH": str(cache / "pyvista"),
            # debugpy's "frozen modules" notice, silenced as the set-up does
            "PYDEVD_DISABLE_FILE_VALIDATION": "1"}


def kernel_dir(prefix: str | Path) -> Path:
    """Where ``ipykernel install --prefix PREFIX`` puts the course kernel's ``kernel.json``."""
    return Path(prefix) / "share" / "jupyter" / "kernels" / KERNEL_NAME


def _same_file(a: str, b: str) -> bool:
    # Paths as written, not resolved: a venv's python is a link to the base interpreter, and a kernel for that
    # base interpreter is not the venv's kernel.
    return os.path.normcase(os.path.abspath(a)) == os.path.normcase(os.path.abspath(b))


def stale_reason(folder: str | Path) -> str | None:
    """Why the kernel spec in ``folder`` is not the course kernel for this interpreter, or None when it is."""
    path = Path(folder) / "kernel.json"
    try:
        spec = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return f"no {path}"
    except (OSError, ValueError) as e:
        return f"{path} is unreadable ({type(e).__name__})"
    argv = spec.get("argv") or [""]
    if not _same_file(str(argv[0]), sys.executable):
        return f"it starts {argv[0] or 'nothing'}, not {sys.executable}"
    env = spec.get("env") or {}
    wrong = sorted(k for k, v in kernel_env().items() if env.get(k) != v)
    return f"its environment lacks the course's {', '.join(wrong)}" if wrong else None


def _writable(path: Path) -> bool:
    """Can this process create files under ``path`` (the nearest folder of it that exists)?"""
    while not path.exists() and path.parent != path:
        path = path.parent
    return os.access(path, os.W_OK)


def install_kernel(prefix: str | Path | None = None) -> Path:
    """Write the course kernel's spec (``ipykernel install``) and return its folder.

    ``prefix`` None: into ``sys.prefix`` (``--sys-prefix``: the venv's own, found by its own Jupyter), or, when that
    is not writable (a system Python), into the user's Jupyter folder (``--user``). A prefix given (tests, a
    second venv) is used as it is.
    """
    from ipykernel.kernelspec import install

    user = False
    if prefix is None:
        prefix, user = (sys.prefix, False) if _writable(kernel_dir(sys.prefix)) else (None, True)
    dest = install(kernel_name=KERNEL_NAME, display_name=KERNEL_DISPLAY, prefix=None if prefix is None else str(prefix),
                   user=user, env=kernel_env())
    return Path(dest)


def _resolved() -> Path | None:
    """The folder Jupyter itself finds for the kernel name (its search order: JUPYTER_PATH, user, sys.prefix,
    system), or None."""
    from jupyter_client.kernelspec import KernelSpecManager

    found = KernelSpecManager().find_kernel_specs().get(KERNEL_NAME)
    return Path(found) if found else None


def ensure_kernel(prefix: str | Path | None = None) -> tuple[Path, bool]:
    """The course kernel's folder, registered first when missing or stale: ``(folder, written now)``.

    With ``prefix`` given, only that prefix is looked at and written. Without, the kernel is the one Jupyter
    finds; if that one is stale and not the one just written (an older spec of the same name earlier in
    Jupyter's search path shadows it), a :class:`DataError` says which file to remove.
    """
    if prefix is not None:
        folder = kernel_dir(prefix)
        if stale_reason(folder) is None:
            return folder, False
        return install_kernel(prefix), True
    found = _resolved()
    if found is not None and stale_reason(found) is None:
        return found, False
    written = install_kernel()
    found = _resolved()
    why = stale_reason(found) if found is not None else f"Jupyter does not find {written}"
    if why is not None:
        raise DataError(found or written, "kernel.json", f"the course kernel {KERNEL_NAME!r} for {sys.executable}",
                        f"{why}, although {written} was just written: remove the older one with "
                        f"`jupyter kernelspec remove {KERNEL_NAME}` and rerun")
    return found, True


# ----------------------------------------------------------------------------- JupyterLab's command line
def course_root() -> Path:
    """The clone whose ``notebooks/`` JupyterLab opens; a :class:`DataError` for an install without one."""
    root = project_root()
    if root is None or not (root / "notebooks").is_dir():
        raise DataError(PACKAGE_DIR, "notebooks", "m3g_lite installed from a clone of the course "
                        "(python -m pip install -e \".[course]\" from the clone): the notebooks live there",
                        "an installed package with no notebooks/ beside it")
    return root


def running_as_root() -> bool:
    """Root on a POSIX system (containers, CI machines), where JupyterLab refuses to start without --allow-root."""
    return os.name == "posix" and os.geteuid() == 0


def lab_argv(root: str | Path, extra: Sequence[str] = (), as_root: bool | None = None,
             python: str | None = None) -> list[str]:
    """The command that opens JupyterLab on the course: the Makefile's ``lab`` target, flag for flag, with
    ``extra`` (the user's own JupyterLab flags) last so they win. ``python -m jupyterlab`` rather than the
    ``jupyter`` script: the same on Windows (``Scripts\\jupyter.exe``) and POSIX (``bin/jupyter``)."""
    argv = [python or sys.executable, "-m", "jupyterlab", f"--ServerApp.root_dir={root}",
            "--LabApp.default_url=/lab/tree/notebooks", f"--MappingKernelManager.default_kernel_name={KERNEL_NAME}"]
    if as_root is None:
        as_root = running_as_root()
    if as_root:  # the Makefile's ROOT_FLAG
        argv.append("--allow-root")
    return argv + list(extra)


def lab_env(prefix: str | Path | None = None) -> dict[str, str]:
    """The server's environment: a person's JupyterLab, so on-screen rendering is allowed (``make lab`` sets the
    same; the tests set it to true), and a kernel written under a chosen ``prefix`` is on Jupyter's path."""
    env = dict(os.environ, PYVISTA_OFF_SCREEN="false")
    if prefix is not None:
        data = str(Path(prefix) / "share" / "jupyter")
        env["JUPYTER_PATH"] = os.pathsep.join(p for p in (data, env.get("JUPYTER_PATH", "")) if p)
    return env


# ----------------------------------------------------------------------------- the kernel, started once
def start_course_kernel(folder: str | Path, timeout: float = 120) -> str:
    """Start the kernel whose spec is in ``folder`` (through jupyter_client, as JupyterLab does), run
    :data:`PROBE` in it, shut it down; the m3g_lite file it imported. A :class:`DataError` when it does not start,
    does not answer within ``timeout`` seconds, or the import fails."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    folder = Path(folder)
    # A spec manager that looks in this one folder's parent: the kernel started is the spec just checked.
    km = KernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(folder.parent)]))
    out: list[str] = []
    errors: list[str] = []

    def hook(msg):
        kind, content = msg["msg_type"], msg["content"]
        if kind == "stream" and content.get("name") == "stdout":
            out.append(content["text"])
        elif kind == "error":
            errors.append(f"{content.get('ename')}: {content.get('evalue')}")

    # The kernel's own output goes to a file, not the terminal: its start-up notices are noise for a one-line
    # verdict, and the last line of it is the best clue when it dies.
    log = tempfile.TemporaryFile()

    def fail(got: str) -> DataError:
        log.seek(0)
        said = log.read().decode(errors="replace").strip().splitlines()
        tail = f"; the kernel's last words: {said[-1][:300]}" if said else ""
        return DataError(folder / "kernel.json", "kernel", "the course kernel to start and import m3g_lite", got + tail)

    try:
        km.start_kernel(stdout=log, stderr=log)
    except Exception as e:  # noqa: BLE001 - a missing interpreter, a bad argv: all one message
        err = fail(f"it did not start ({type(e).__name__}: {e})")
        log.close()
        raise err from e
    kc = km.client()
    try:
        kc.start_channels()
        try:
            kc.wait_for_ready(timeout=timeout)
            reply = kc.execute_interactive(PROBE, timeout=timeout, output_hook=hook, store_history=False)
        except (RuntimeError, TimeoutError) as e:
            raise fail(f"it did not answer ({type(e).__name__}: {e})") from e
        if errors or reply["content"].get("status") != "ok":
            raise fail(f"`{PROBE}` failed in it: {'; '.join(errors) or reply['content'].get('status')}")
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
        log.close()
    lines = "".join(out).strip().splitlines()
    if not lines:
        raise fail(f"`{PROBE}` printed nothing")
    return lines[-1]


def check_lab(extra: Sequence[str] = (), prefix: str | Path | None = None, timeout: float = 120) -> str:
    """``lab --check``: register the kernel if needed, build the JupyterLab command, start the kernel once; the
    one-line verdict. A :class:`DataError` for whatever would stop ``lab`` (no clone, no JupyterLab, a kernel
    that does not start or imports another m3g_lite)."""
    root = course_root()
    folder, written = ensure_kernel(prefix)
    lab_argv(root, extra)  # built, not run: what `lab` would start
    if importlib.util.find_spec("jupyterlab") is None:
        raise DataError(sys.executable, "jupyterlab", "JupyterLab installed in this interpreter",
                        'missing: python -m pip install -e ".[course]" -c constraints.txt')
    t0 = time.perf_counter()
    imported = start_course_kernel(folder, timeout)
    mine = PACKAGE_DIR / "__init__.py"
    if not _same_file(imported, str(mine)):
        raise DataError(folder / "kernel.json", "kernel", f"the course kernel to import this clone's m3g_lite ({mine})",
                        f"it imported {imported}: reinstall with pip install -e from this clone")
    return (f"lab --check: OK: kernel {KERNEL_NAME!r} ({'registered now' if written else 'registered'}, {folder}) "
            f"started {sys.executable} and imported m3g_lite from {PACKAGE_DIR} in {time.perf_counter() - t0:.1f} s; "
            f"`python -m m3g_lite lab` opens {root / 'notebooks'}")


def run_server(argv: list[str], env: dict[str, str], posix: bool | None = None) -> int:
    """Run JupyterLab until it stops; its exit code.

    On POSIX JupyterLab takes this process's place (``exec``): Ctrl-C, a closed terminal or a ``kill`` reach it
    directly, and nothing is left behind. Windows has no real ``exec`` (Python's starts a new process and
    exits, which loses the console), so there it runs as a child and this process waits for it. ``posix``:
    which of the two (default: this system's).
    """
    if os.name == "posix" if posix is None else posix:
        sys.stdout.flush()
        sys.stderr.flush()
        os.execve(argv[0], argv, env)  # does not return
    proc = subprocess.Popen(argv, env=env)
    while True:
        try:
            return proc.wait()
        except KeyboardInterrupt:  # Ctrl-C reaches JupyterLab too; it asks whether to shut down: wait for it
            continue


def open_lab(extra: Sequence[str] = (), prefix: str | Path | None = None) -> int:
    """``lab``: register the kernel if needed, then run JupyterLab (:func:`run_server`); its exit code."""
    root = course_root()
    folder, written = ensure_kernel(prefix)
    if written:
        print(f"registered the Jupyter kernel {KERNEL_NAME!r} ({KERNEL_DISPLAY}) in {folder}")
    return run_server(lab_argv(root, extra), lab_env(prefix))
