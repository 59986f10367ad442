"""A held-out test set with power: the corpus generator at another seed, made on demand and cached.

The shipped corpus (``data_samples/``, seed 0) holds out 4 test clips, 69 s: too few to tell most
rows of an evaluation apart. :func:`heldout_set` makes a second corpus with the same generator
(:func:`m3g_lite.corpus.make_samples`) at another seed, whose every clip (train, val and test rows
of its own split file alike) is new text, new speech timing and new motion that no checkpoint has
seen; :mod:`m3g_lite.experiments.heldout_evaluation` evaluates on all of it. It takes about 10 s to make and 40 MB on disk, so it is cached
(under ``.cache/heldout/``, gitignored) and never committed; ``results/`` files say which seed and how
many minutes they used (:func:`describe`).

Choices m3g_lite makes (the paper evaluates on BEAT2's own test split, which it cannot do here):

- the same four speakers and styles as the training corpus (the predictor has one embedding per
  training speaker, so an unseen speaker would measure something else);
- 16 minutes (``HELDOUT_MINUTES``; the issue asks for at least 15 of test speech), seed 1
  (``HELDOUT_SEED``: the first seed that is not the training corpus's).

Shapes: T frames.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import NamedTuple

from .data import Beat2Folder
from .errors import DataError

__all__ = ["HELDOUT_SEED", "HELDOUT_MINUTES", "HeldOut", "heldout_set", "heldout_folder", "describe"]

HELDOUT_SEED = 1        # the training corpus is seed 0 (data_samples/)
HELDOUT_MINUTES = 16.0  # at least 15 minutes of test speech (issue 30); 63 clips of 16-24 s


class HeldOut(NamedTuple):
    folder: Path
    seed: int
    minutes: float
    clips: list[Clip]     # every clip of the folder, sorted by id
    wavs: list[Path]      # their wav files (what evaluate.score reads the onsets from)

    @property
    def seconds(self) -> float:
        return sum(len(c) for c in self.clips) / 30.0


def heldout_folder(seed: int = HELDOUT_SEED, minutes: float = HELDOUT_MINUTES, root: Path | None = None) -> Path:
    """Where the held-out corpus of (seed, minutes) is cached: ``.cache/heldout/seed<seed>_<minutes>min``."""
    from ._env import cache_dir

    return Path(root or cache_dir() / "heldout") / f"seed{int(seed)}_{minutes:g}min"


def _make(folder: Path, seed: int, minutes: float) -> None:
    """Write the corpus into a temporary sibling folder, then rename it: a run stopped half-way leaves no
    half corpus where the next run would take it for a whole one. Each run writes its own temporary folder,
    so runs that start at once (experiment workers side by side) do not write into one; the first to finish
    renames its corpus into place, the others find it there (the same seed makes the same corpus) and drop
    theirs."""
    from .corpus import make_samples

    if seed == 0:
        raise DataError(folder, "seed", "a seed other than 0 (seed 0 is the training corpus, data_samples/)", seed)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=folder.name + ".partial.", dir=folder.parent))
    try:
        make_samples(tmp, seed=seed, minutes=minutes, overwrite=False, with_slice=False)
        try:
            tmp.rename(folder)
        except OSError:  # another run renamed its corpus into place first
            if not (folder / "train_test_split.csv").exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def heldout_set(seed: int = HELDOUT_SEED, minutes: float = HELDOUT_MINUTES, folder: Path | None = None) -> HeldOut:
    """The held-out corpus of (seed, minutes), made first if it is not cached; every clip loaded."""
    from .stage2 import checked_clip

    folder = Path(folder) if folder is not None else heldout_folder(seed, minutes)
    if not (folder / "train_test_split.csv").exists():
        _make(folder, seed, minutes)
    f = Beat2Folder(folder)
    ids = f.ids()
    if not ids:
        raise DataError(folder / "train_test_split.csv", "id", "at least one clip", "none")
    clips = [checked_clip(f.load(i)) for i in ids]
    return HeldOut(folder, int(seed), float(minutes), clips, [c.wav_path for c in clips])


def describe(h: HeldOut) -> dict:
    """What a results file stores about the set: enough to make it again."""
    from .paths import portable

    return {"folder": portable(h.folder), "generator_seed": h.seed, "minutes_asked": h.minutes,
            "clips": len(h.clips), "seconds": round(h.seconds, 1),
            "made_by": f"python -m m3g_lite make-samples DIR --seed {h.seed} --minutes {h.minutes:g} (every clip evaluated)"}
