"""``python -m m3g_lite lab``: the set-up without make (m3g_lite.course.lab).

The kernel spec is written into a temporary prefix (never the venv's), the JupyterLab command is built and
compared with the Makefile's ``lab`` target without starting a server, and ``lab --check`` starts the course
kernel for real, from a spec in a temporary prefix, with this interpreter (the course's venv).
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

from m3g_lite.course import lab
from m3g_lite._env import cache_dir
from m3g_lite.cli import main

ROOT = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------- the kernel spec
def test_the_kernel_spec_written_into_a_prefix(tmp_path):
    folder, written = lab.ensure_kernel(tmp_path)
    assert written and folder == tmp_path / "share" / "jupyter" / "kernels" / "m3g_lite"
    spec = json.loads((folder / "kernel.json").read_text())
    assert spec["argv"][0] == sys.executable and "ipykernel_launcher" in spec["argv"]
    assert "{connection_file}" in spec["argv"]
    assert spec["display_name"] == "Python (m3g_lite)" and spec["language"] == "python"
    cache = cache_dir()
    assert spec["env"] == {"NUMBA_CACHE_DIR": str(cache / "numba"), "MPLCONFIGDIR": str(cache / "matplotlib"),
                           "PYVISTA_USERDATA_PATH": str(cache / "pyvista"), "PYDEVD_DISABLE_FILE_VALIDATION": "1"}
    assert lab.stale_reason(folder) is None
    assert lab.ensure_kernel(tmp_path) == (folder, False)  # registered once: the second call writes nothing


def test_the_set_up_script_registers_the_same_kernel():
    """scripts/tools/setup_env.sh step 3 and lab write the same name, display name and environment variables."""
    script = (ROOT / "scripts" / "tools" / "setup_env.sh").read_text()
    assert f'KERNEL_NAME="{lab.KERNEL_NAME}"' in script and f'KERNEL_DISPLAY="{lab.KERNEL_DISPLAY}"' in script
    assert set(re.findall(r"--env (\w+)", script)) == set(lab.kernel_env())


@pytest.mark.parametrize("edit, why", [
    (lambda s: s.update(argv=["/another/venv/bin/python", *s["argv"][1:]]), "it starts /another/venv/bin/python"),
    (lambda s: s["env"].pop("NUMBA_CACHE_DIR"), "lacks the course's NUMBA_CACHE_DIR"),
    (lambda s: s["env"].update(MPLCONFIGDIR="/elsewhere"), "lacks the course's MPLCONFIGDIR"),
])
def test_a_stale_spec_is_rewritten(tmp_path, edit, why):
    folder, _ = lab.ensure_kernel(tmp_path)
    spec = json.loads((folder / "kernel.json").read_text())
    edit(spec)
    (folder / "kernel.json").write_text(json.dumps(spec))
    assert why in lab.stale_reason(folder)
    assert lab.ensure_kernel(tmp_path) == (folder, True)
    assert lab.stale_reason(folder) is None


def test_a_missing_or_broken_spec_is_stale(tmp_path):
    assert lab.stale_reason(tmp_path).startswith("no ")
    (tmp_path / "kernel.json").write_text("{not json")
    assert "unreadable" in lab.stale_reason(tmp_path)


def test_an_unwritable_sys_prefix_means_the_users_folder(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(lab, "_writable", lambda path: False)
    import ipykernel.kernelspec

    monkeypatch.setattr(ipykernel.kernelspec, "install", lambda **kw: calls.append(kw) or str(tmp_path))
    lab.install_kernel()
    assert calls[0]["user"] is True and calls[0]["prefix"] is None
    monkeypatch.setattr(lab, "_writable", lambda path: True)
    lab.install_kernel()
    assert calls[1]["user"] is False and calls[1]["prefix"] == sys.prefix


# ----------------------------------------------------------------------------- JupyterLab's command line
def test_the_jupyterlab_argv_is_the_makefiles():
    argv = lab.lab_argv("/the/clone", ["--no-browser", "--port", "8899"], as_root=False, python="/venv/python")
    assert argv == ["/venv/python", "-m", "jupyterlab", "--ServerApp.root_dir=/the/clone",
                    "--LabApp.default_url=/lab/tree/notebooks", "--MappingKernelManager.default_kernel_name=m3g_lite",
                    "--no-browser", "--port", "8899"]
    assert lab.lab_argv("/c", as_root=True)[-1] == "--allow-root"
    make = (ROOT / "Makefile").read_text()
    for flag in ("--LabApp.default_url=/lab/tree/notebooks", "--MappingKernelManager.default_kernel_name=m3g_lite",
                 "--ServerApp.root_dir=", "--allow-root"):
        assert flag in make, flag  # the Makefile's lab target passes the same flags


def test_the_server_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", "/theirs")
    env = lab.lab_env(tmp_path)
    assert env["PYVISTA_OFF_SCREEN"] == "false"  # a person's JupyterLab, as `make lab`
    assert env["JUPYTER_PATH"].split(lab.os.pathsep) == [str(tmp_path / "share" / "jupyter"), "/theirs"]
    assert lab.lab_env()["JUPYTER_PATH"] == "/theirs"


def test_lab_runs_jupyterlab_with_the_users_flags(monkeypatch, tmp_path):
    """The verb, end to end but for the server: its flags, the kernel written, the exit code passed on."""
    started = []
    monkeypatch.setattr(lab, "run_server", lambda argv, env: started.append((argv, env)) or 3)
    assert main(["lab", "--prefix", str(tmp_path), "--no-browser", "--port", "8899", "--", "--check"]) == 3
    (argv, env), = started
    assert argv[:3] == [sys.executable, "-m", "jupyterlab"] and f"--ServerApp.root_dir={ROOT}" in argv
    assert argv[-4:] == ["--no-browser", "--port", "8899", "--check"]  # in order; after "--", even one of lab's own
    assert (tmp_path / "share" / "jupyter" / "kernels" / "m3g_lite" / "kernel.json").exists()
    assert env["PYVISTA_OFF_SCREEN"] == "false" and env["JUPYTER_PATH"].startswith(str(tmp_path))


def test_run_server_waits_for_jupyterlab_on_windows(monkeypatch):
    """Where there is no exec (Windows), JupyterLab runs as a child; Ctrl-C does not end the wait, and its exit
    code is the verb's."""
    calls = iter([KeyboardInterrupt(), 0])

    class FakeServer:
        def __init__(self, argv, env):
            self.argv = argv

        def wait(self):
            got = next(calls)
            if isinstance(got, BaseException):
                raise got
            return got

    monkeypatch.setattr(lab.subprocess, "Popen", FakeServer)
    assert lab.run_server(["python", "-m", "jupyterlab"], {}, posix=False) == 0


def test_other_verbs_still_refuse_unknown_flags(capsys):
    with pytest.raises(SystemExit) as e:
        main(["doctor", "--no-browser"])
    assert e.value.code == 2 and "unrecognized arguments: --no-browser" in capsys.readouterr().err


def test_without_a_clone_lab_says_so(monkeypatch, capsys):
    monkeypatch.setattr(lab, "project_root", lambda: None)
    assert main(["lab", "--check"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "clone of the course" in err and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- the kernel, started for real
def test_lab_check_starts_the_course_kernel(tmp_path, capsys):
    """The pip-only path's promise: the course kernel starts with this interpreter and imports this m3g_lite.
    About 3 s on the 2-core machine (the kernel's start and `import m3g_lite`)."""
    assert main(["lab", "--check", "--prefix", str(tmp_path)]) == 0
    out = capsys.readouterr().out.strip()
    assert len(out.splitlines()) == 1 and out.startswith("lab --check: OK:")
    assert "registered now" in out and sys.executable in out and str(ROOT / "m3g_lite") in out


def test_lab_check_fails_clearly_when_the_kernel_cannot_start(tmp_path, capsys):
    folder, _ = lab.ensure_kernel(tmp_path)
    spec = json.loads((folder / "kernel.json").read_text())
    spec["argv"] = [sys.executable, "-c", "import sys; sys.exit('no ipykernel here')", "{connection_file}"]
    (folder / "kernel.json").write_text(json.dumps(spec))
    with pytest.raises(lab.DataError) as e:
        lab.start_course_kernel(folder, timeout=30)
    assert "did not answer" in str(e.value) and "no ipykernel here" in str(e.value)
    # an interpreter that is not there (ensure_kernel would rewrite such a spec; started as it is here)
    spec["argv"][0] = "/nonexistent/python"
    (folder / "kernel.json").write_text(json.dumps(spec))
    with pytest.raises(lab.DataError) as e:
        lab.start_course_kernel(folder, timeout=30)
    assert "did not start" in str(e.value) and "/nonexistent/python" in str(e.value)
