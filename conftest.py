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
