"""Set-up for every pytest run in this checkout: the unit tests (tests/) and nbval over notebooks/.

Under pytest-xdist (``make test`` runs 2 processes, ``TEST_WORKERS``) each worker gets its own copy of
numba's on-disk cache, librosa's compiled functions. numba's cache is not safe for two processes that compile
the same function at once: each writes its own index and its own numbered entries, and a later process can
load one process's index with the other's code. Seen on this project's CI: the Python 3.13 unit tests in two
workers, starting from a cache without 3.13 entries, left one that crashed every later ``onset_detect`` with a
segmentation fault (nbval then hung on notebook 01). A worker's copy is made once from the shared cache that
``make setup`` warms (``.cache/numba``), then kept; notebook kernels and subprocesses inherit it.
"""
import os
import shutil
from pathlib import Path

_WORKER = os.environ.get("PYTEST_XDIST_WORKER")  # set by xdist before this file is imported; "gw0", "gw1", ...
if _WORKER:
    shared = Path(os.environ.get("NUMBA_CACHE_DIR") or Path(__file__).resolve().parent / ".cache" / "numba")
    mine = shared.with_name(f"{shared.name}-{_WORKER}")
    if not mine.exists():
        partial = mine.with_name(mine.name + f".partial{os.getpid()}")
        if shared.is_dir():
            shutil.copytree(shared, partial)
        else:
            partial.mkdir(parents=True)
        try:
            partial.rename(mine)  # atomic: a copy half made is never taken for a cache
        except OSError:  # another run of the same worker id made it first
            shutil.rmtree(partial, ignore_errors=True)
    os.environ["NUMBA_CACHE_DIR"] = str(mine)


# nbval starts one kernel per notebook and gives it --nbval-kernel-startup-timeout seconds to answer (60 by
# default); a kernel that does not answer fails every cell of its notebook. Seen once on this project's CI
# (stop 39): notebook 07's kernel did not answer in 60 s while the other 162 cells passed in 168 s, and nbval
# had sent the kernel's stderr to /dev/null, so nothing said why. Intermittent start-up hangs of ipykernel 7
# are reported elsewhere too (jupyter_client's wait_for_ready waits for a kernel_info reply and then for an
# IOPub message; a kernel that never sends the second is alive and silent). Two things here: the kernel's stderr goes
# to a file, and a kernel that does not start is stopped (nbval does that) and started once more on fresh
# ports, with a warning that quotes the failed kernel's stderr. A notebook whose kernel fails twice fails.
NBVAL_KERNEL_TRIES = 2


def _start_kernel_with_retry(original, tries=NBVAL_KERNEL_TRIES):
    """Wrap nbval's ``start_new_kernel(startup_timeout, kernel_name, **kwargs)``: see the comment above."""
    import tempfile
    import warnings

    def start(startup_timeout=60, kernel_name="python", **kwargs):
        for attempt in range(1, tries + 1):
            with tempfile.TemporaryFile(mode="w+", prefix="nbval-kernel-") as err:
                kwargs["stderr"] = err  # nbval passes /dev/null here; the kernel process keeps its own copy
                try:
                    return original(startup_timeout=startup_timeout, kernel_name=kernel_name, **kwargs)
                except RuntimeError as exc:
                    err.seek(0)
                    tail = err.read()[-2000:].strip() or "(the kernel wrote nothing to stderr)"
                    if attempt == tries:
                        raise RuntimeError(f"{exc} (try {attempt} of {tries}); the kernel's stderr:\n{tail}") from exc
                    warnings.warn(f"nbval: the notebook kernel did not start ({exc}), try {attempt} of {tries}; "
                                  f"starting another. Its stderr:\n{tail}", RuntimeWarning, stacklevel=2)

    return start


def pytest_configure(config):
    if config.pluginmanager.hasplugin("nbval"):
        import nbval.kernel
        if not getattr(nbval.kernel.start_new_kernel, "_m3g_retry", False):
            nbval.kernel.start_new_kernel = _start_kernel_with_retry(nbval.kernel.start_new_kernel)
            nbval.kernel.start_new_kernel._m3g_retry = True
