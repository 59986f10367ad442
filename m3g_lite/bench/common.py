"""What the benchmarks share: a timer, the corpus speech they feed generation, the shipped checkpoint, and a
process that holds one core the way another job does."""
from __future__ import annotations

import statistics
import time
from typing import Callable

from .._env import PACKAGE_DIR

__all__ = ["DATA_SAMPLES", "CHECKPOINT", "HOG", "timeit_ms", "speech_wav"]

DATA_SAMPLES = PACKAGE_DIR.parent / "data_samples"                     # the course checkout's corpus
CHECKPOINT = PACKAGE_DIR.parent / "checkpoints" / "predictor_m3g.pt"   # the shipped M3G model


def timeit_ms(*fns: Callable[[], object], repeats: int = 7, warmup: int = 2) -> list[float]:
    """Median wall time of each ``fn()`` in milliseconds, after ``warmup`` untimed calls
    (first calls pay for allocation and lazy initialisation). The functions are
    timed in turn within each repeat, so a burst of load on a shared machine hits
    all of them alike."""
    for _ in range(warmup):
        for fn in fns:
            fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [statistics.median(ts) * 1e3 for ts in times]


def speech_wav(seconds: float, path) -> None:
    """``seconds`` of corpus speech (the held-out clips, repeated) written to ``path``."""
    import numpy as np

    from ..audio import load_audio, write_wav
    from ..data import Beat2Folder

    folder = Beat2Folder(DATA_SAMPLES)
    clips = [load_audio(folder.paths(i).wav).samples for i in folder.ids("test")]
    n = int(seconds * 16000)
    reps = -(-n // sum(len(c) for c in clips))
    write_wav(path, np.concatenate(clips * reps)[:n])


# A process holding one core the way another job does: one thread of matrix products. (Real jobs can be
# harsher: with this project's two 1-thread training runs on the 2 cores, 18 s of speech took 25 s at 2
# spinning threads; two of these hogs cost about 4.6x.)
HOG = "import torch; torch.set_num_threads(1); a = torch.randn(256, 256)\nwhile True: a @ a"
