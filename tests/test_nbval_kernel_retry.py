"""The root conftest's wrapper around nbval's kernel start: a kernel that does not answer is started once more,
the failed kernel's stderr is quoted, and a second failure still fails (no notebook passes unchecked)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _root_conftest():
    spec = importlib.util.spec_from_file_location("m3g_root_conftest", ROOT / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _FakeStart:
    """Stands for nbval's start_new_kernel: fails ``fails`` times (writing to the kernel's stderr), then succeeds."""

    def __init__(self, fails: int):
        self.fails, self.calls = fails, []

    def __call__(self, startup_timeout=60, kernel_name="python", **kwargs):
        self.calls.append((startup_timeout, kernel_name, kwargs["cwd"]))
        if len(self.calls) <= self.fails:
            kwargs["stderr"].write(f"kernel {len(self.calls)}: port already in use\n")
            kwargs["stderr"].flush()
            raise RuntimeError("Kernel didn't respond in 60 seconds")
        return "km", "kc"


def test_a_kernel_that_does_not_start_is_started_again_and_its_stderr_quoted():
    fake = _FakeStart(fails=1)
    start = _root_conftest()._start_kernel_with_retry(fake, tries=2)
    with pytest.warns(RuntimeWarning, match=r"(?s)try 1 of 2.*kernel 1: port already in use"):
        assert start(startup_timeout=180, kernel_name="k", cwd="nb", stderr=None) == ("km", "kc")
    assert fake.calls == [(180, "k", "nb"), (180, "k", "nb")]  # the same settings, twice


def test_a_kernel_that_fails_every_try_still_fails_the_notebook():
    fake = _FakeStart(fails=5)
    start = _root_conftest()._start_kernel_with_retry(fake, tries=2)
    with pytest.warns(RuntimeWarning), pytest.raises(RuntimeError, match=r"(?s)try 2 of 2.*kernel 2: port"):
        start(startup_timeout=1, kernel_name="k", cwd="nb", stderr=None)
    assert len(fake.calls) == 2


def test_a_kernel_that_starts_first_time_is_not_started_twice():
    fake = _FakeStart(fails=0)
    start = _root_conftest()._start_kernel_with_retry(fake)
    assert start(kernel_name="k", cwd="nb") == ("km", "kc") and len(fake.calls) == 1


def test_nbval_in_this_environment_uses_the_wrapper(pytestconfig):
    """The patch is in place in this very run (the root conftest's pytest_configure ran), and nbval still
    starts kernels through the module-level name the wrapper replaced."""
    nbval_kernel = pytest.importorskip("nbval.kernel")
    assert getattr(nbval_kernel.start_new_kernel, "_m3g_retry", False)
    import inspect
    assert "start_new_kernel(" in inspect.getsource(nbval_kernel.RunningKernel.__init__)
