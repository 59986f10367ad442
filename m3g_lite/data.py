"""BEAT2-layout folders as clips and as training windows.

A BEAT2 language folder (BEAT2 dataset page) holds::

    smplxflame_30/<id>.npz   motion (m3g_lite.motion.Motion)
    wave16k/<id>.wav         16 kHz speech
    textgrid/<id>.TextGrid   word (and phone) timings
    train_test_split.csv     columns id,type with type in train / val / test / additional

``load_clip`` pairs the three files of one recording frame by frame (30 fps);
:class:`Beat2Folder` lists a folder's recordings and their splits; :class:`Windows`
cuts clips into the fixed-length training windows every model of the course
trains on (64 frames, stride 20 as in EMAGE), and :class:`FeatureStats` holds
the per-feature normalisation statistics of the training split.

Shapes: T frames, L window length, D feature width (437 for the full vector).
"""
from __future__ import annotations

import csv
import dataclasses
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np

from .errors import DataError
from .fileio import atomic_write, load_numpy, npz_entry
from .motion import FPS, Motion

__all__ = ["Clip", "ClipPaths", "Beat2Folder", "load_clip", "FeatureStats", "Windows", "speaker_of",
           "summarize", "SPLITS", "MAX_MISMATCH_S", "HOLDOUT", "Split", "split_folder"]

SPLITS = ("train", "val", "test", "additional")
# Motion and audio of one BEAT2 recording differ by a few frames; beyond this they are not a pair.
MAX_MISMATCH_S = 2.0
HOLDOUT = 0.2  # fraction of each clip held out when a folder has no train and test/val split


def speaker_of(clip_id: str) -> int:
    """BEAT2 ids start with the speaker number: ``2_scott_0_1_1`` -> 2."""
    head = clip_id.split("_", 1)[0]
    if not head.isdigit():
        raise DataError(None, "id", "a BEAT2 clip id '{speaker}_{name}_...', e.g. 2_scott_0_1_1", repr(clip_id))
    return int(head)


@dataclasses.dataclass
class Clip:
    """One recording, every stream at 30 fps and of the same length T.

    audio: (T, 5) float32 per frame (``audio.frame_features(..., bands=True)``): onset strength and
    amplitude (the paper's r), then three band energies (``audio.BAND_NAMES``) that only a predictor
    with ``audio_dim=5`` reads (m3g_lite's deviation "band-audio"; every other reads columns 0-1);
    words: (T,) list of the word spoken at each frame ('' for silence);
    word_intervals: [(start_s, end_s, word), ...] from the TextGrid's word tier.
    """

    id: str
    motion: Motion
    audio: np.ndarray | None
    words: list[str] | None
    word_intervals: list[tuple[float, float, str]] | None
    speaker: int | None
    wav_path: Path | None = None
    split: str | None = None

    def __len__(self) -> int:
        return len(self.motion)


def load_clip(npz_path, wav_path=None, textgrid_path=None, clip_id: str | None = None) -> Clip:
    """Load one clip and align its streams frame by frame.

    Motion and audio lengths agree within one frame in a clean recording; up to
    ``MAX_MISMATCH_S`` apart the longer one is cropped with a warning (BEAT2 has
    such clips); further apart the files are not a pair and a DataError says so.
    A TextGrid must match the audio's duration within one frame.
    """
    from . import audio as audio_mod
    from . import text as text_mod
    from . import textgrid as textgrid_mod

    npz_path = Path(npz_path)
    motion = Motion.load(npz_path)
    clip_id = clip_id or npz_path.stem
    try:
        speaker = speaker_of(clip_id)
    except DataError:
        speaker = None
    feats, words, intervals = None, None, None
    tiers = textgrid_mod.read_textgrid(textgrid_path) if textgrid_path is not None else None
    T = len(motion)
    if wav_path is not None:
        samples, sr = audio_mod.load_audio(wav_path)
        if tiers is not None:
            textgrid_mod.check_duration(tiers, len(samples) / sr, textgrid_path)
        feats = audio_mod.frame_features(samples, sr=sr, fps=FPS, bands=True)
        Ta = len(feats)
        if abs(Ta - T) > 1:
            gap = abs(Ta - T) / FPS
            if gap > MAX_MISMATCH_S:
                raise DataError(wav_path, "duration", f"the length of its motion {npz_path.name} ({T / FPS:.2f} s) "
                                f"within {MAX_MISMATCH_S} s", f"{Ta / FPS:.2f} s")
            warnings.warn(f"{clip_id}: audio {Ta} frames vs motion {T} frames; cropping both to {min(T, Ta)}", stacklevel=2)
        T = min(T, Ta)
        motion = motion.slice(0, T) if T < len(motion) else motion
        feats = feats[:T]
    if tiers is not None:
        intervals = textgrid_mod.word_tier(tiers, textgrid_path)
        words = text_mod.words_per_frame(intervals, T, fps=FPS)
    return Clip(clip_id, motion, feats, words, intervals, speaker, Path(wav_path) if wav_path else None)


@dataclasses.dataclass(frozen=True)
class ClipPaths:
    id: str
    npz: Path
    wav: Path | None
    textgrid: Path | None
    split: str


class Beat2Folder:
    """A BEAT2-layout folder: ``Beat2Folder(root).ids("train")``, ``.load(id)``, ``.clips("test")``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DataError(self.root, "folder", "a BEAT2-layout folder (smplxflame_30/, wave16k/, textgrid/, "
                            "train_test_split.csv)", "no such folder")
        motion_dir = self.root / "smplxflame_30"
        if not motion_dir.is_dir():
            raise DataError(self.root, "smplxflame_30/", "a folder of motion .npz files", "missing")
        self.split_of = self._read_split(motion_dir)

    def _read_split(self, motion_dir: Path) -> dict[str, str]:
        csv_path = self.root / "train_test_split.csv"
        on_disk = sorted(p.stem for p in motion_dir.glob("*.npz"))
        if not csv_path.exists():
            # A folder with no split file (e.g. one clip of the user's own): everything is "train";
            # training verbs then hold out windows themselves.
            return {i: "train" for i in on_disk}
        with open(csv_path, newline="", encoding="utf-8-sig") as f:  # -sig: a spreadsheet's byte-order mark
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not {"id", "type"} <= set(reader.fieldnames):
                raise DataError(csv_path, "header", "columns id,type", str(reader.fieldnames))
            split = {}
            for n, row in enumerate(reader, start=2):
                kind = (row["type"] or "").strip()
                if kind not in SPLITS:
                    raise DataError(csv_path, f"type (line {n})", f"one of {SPLITS}", repr(kind))
                split[row["id"].strip()] = kind
        return split

    def paths(self, clip_id: str) -> ClipPaths:
        wav = self.root / "wave16k" / f"{clip_id}.wav"
        tg = self.root / "textgrid" / f"{clip_id}.TextGrid"
        return ClipPaths(clip_id, self.root / "smplxflame_30" / f"{clip_id}.npz", wav if wav.exists() else None,
                         tg if tg.exists() else None, self.split_of.get(clip_id, "train"))

    def ids(self, split: str | None = None) -> list[str]:
        """Ids listed for ``split`` (all when None) whose motion file exists."""
        return [i for i, s in sorted(self.split_of.items())
                if (split is None or s == split) and (self.root / "smplxflame_30" / f"{i}.npz").exists()]

    def speakers(self) -> list[int]:
        return sorted({s for s in (self._speaker(i) for i in self.ids()) if s is not None})

    @staticmethod
    def _speaker(i: str) -> int | None:
        try:
            return speaker_of(i)
        except DataError:
            return None

    def load(self, clip_id: str) -> Clip:
        p = self.paths(clip_id)
        clip = load_clip(p.npz, p.wav, p.textgrid, clip_id=clip_id)
        clip.split = p.split
        return clip

    def clips(self, split: str | None = None, speakers: list[int] | None = None) -> list[Clip]:
        ids = [i for i in self.ids(split) if speakers is None or self._speaker(i) in speakers]
        return [self.load(i) for i in ids]


@dataclasses.dataclass(frozen=True)
class Split:
    """Which clips of a folder train and which are held out: the one rule every stage uses.

    ``held_split`` "test" (else "val") names the held-out split. ``None``: the folder has no train and
    test/val split to speak of (e.g. one clip of a user's own), so every clip trains on its first
    ``1 - HOLDOUT`` and is evaluated on the rest (:meth:`cut`); ``train`` and ``held_out`` then list the same ids.
    """

    train: tuple[str, ...]
    held_out: tuple[str, ...]
    held_split: str | None

    @property
    def tails(self) -> bool:
        return self.held_split is None

    @staticmethod
    def cut(n_frames: int) -> int:
        """The first held-out frame of an ``n_frames`` clip when :attr:`tails`."""
        return int(n_frames * (1 - HOLDOUT))


def split_folder(folder: "Beat2Folder", speakers: list[int] | None = None) -> Split:
    """The train and held-out clips of ``folder`` (of ``speakers`` only, when given: BEAT2's split file
    lists every speaker, the paper trains on speaker 2 alone)."""
    def pick(split):
        return tuple(i for i in folder.ids(split) if speakers is None or folder._speaker(i) in speakers)

    train, test, val = pick("train"), pick("test"), pick("val")
    held, name = (test, "test") if test else (val, "val")
    if train and held:
        return Split(train, held, name)
    every = pick(None)
    return Split(every, every, None)


@dataclasses.dataclass(frozen=True)
class FeatureStats:
    """Per-feature mean and std over training frames; ``normalize(x) = (x - mean) / std``.

    Features that never vary (the eyes' rotation, unused expression coefficients)
    get std 1 instead of 0, so they normalise to 0 rather than to NaN.
    """

    mean: np.ndarray  # (D,)
    std: np.ndarray  # (D,)

    @classmethod
    def from_arrays(cls, arrays: list[np.ndarray], min_std: float = 1e-4) -> "FeatureStats":
        x = np.concatenate([np.asarray(a, np.float64) for a in arrays], axis=0)  # (sum T, D)
        std = x.std(0)
        return cls(x.mean(0).astype(np.float32), np.where(std < min_std, 1.0, std).astype(np.float32))

    def normalize(self, x):
        return (x - self.mean) / self.std

    def denormalize(self, x):
        return x * self.std + self.mean

    def save(self, path) -> None:
        with atomic_write(path, "wb", suffix=".npz") as f:
            np.savez(f, mean=self.mean, std=self.std)

    @classmethod
    def load(cls, path) -> "FeatureStats":
        z = load_numpy(path, "feature statistics (an .npz of mean and std)")
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise DataError(path, "file", "feature statistics (an .npz of mean and std)", "one array (a .npy)")
        with z:
            return cls(npz_entry(z, "mean", path), npz_entry(z, "std", path))


class Windows:
    """Fixed-length training windows over clips (a map-style torch dataset).

    Each item is a dict: ``features`` (L, 437) float32 (normalised when ``stats``
    is given), ``audio`` (L, 5) (see :class:`Clip`), ``words`` (L,) int64 vocabulary indices (when a
    ``vocab`` with ``.index(word)`` is given), ``speaker`` int, ``clip`` id, ``start`` frame.
    A clip shorter than ``length`` gives no window; the tail after the last full
    window is dropped here (training only: evaluation uses whole clips).
    """

    def __init__(self, clips: list[Clip], length: int = 64, stride: int = 20,
                 stats: FeatureStats | None = None, vocab=None):
        if length < 1 or stride < 1:
            raise ValueError(f"Windows: length and stride must be >= 1, got {length}, {stride}")
        self.length, self.stride, self.stats, self.vocab = length, stride, stats, vocab
        self.clips = clips
        self._features = [c.motion.to_features() for c in clips]  # (T, 437) each, computed once
        self.index = [(ci, s) for ci, c in enumerate(clips) for s in range(0, len(c) - length + 1, stride)]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        return self.item_at(*self.index[i])

    def item_at(self, ci: int, s: int) -> dict:
        """The window of clip ``ci`` that starts at frame ``s`` (0 <= s <= len - length), whether or not the
        stride puts one there."""
        clip, sl = self.clips[ci], slice(s, s + self.length)
        if not 0 <= s <= len(clip) - self.length:
            raise IndexError(f"Windows.item_at: clip {clip.id} has no {self.length}-frame window at frame {s}")
        f = self._features[ci][sl]
        item = {"features": (self.stats.normalize(f) if self.stats else f).astype(np.float32),
                "speaker": clip.speaker if clip.speaker is not None else 0, "clip": clip.id, "start": s}
        if clip.audio is not None:
            item["audio"] = clip.audio[sl].astype(np.float32)
        if clip.words is not None and self.vocab is not None:
            item["words"] = np.array([self.vocab.index(w) for w in clip.words[sl]], dtype=np.int64)
        return item

    def __iter__(self) -> Iterator[dict]:
        return (self[i] for i in range(len(self)))


def summarize(path: str | Path) -> dict:
    """What ``python -m m3g_lite info PATH`` prints: a clip's or a folder's facts and problems.

    Problems are collected, not raised, so one bad file does not hide the others.
    """
    path = Path(path)
    if path.is_file() or path.suffix == ".npz":
        return _summarize_file(path)
    if path.exists() and not path.is_dir():  # a named pipe or a device: neither a clip nor a folder
        return {"path": str(path), "kind": "other", "problems": [
            f"{path}: field 'path': expected a clip (.npz) or a BEAT2-layout folder, got not a regular file "
            "(a pipe or a device)"]}
    problems: list[str] = []
    try:
        folder = Beat2Folder(path)
    except DataError as e:
        return {"path": str(path), "kind": "folder", "problems": [str(e)]}
    if not (path / "train_test_split.csv").exists():
        problems.append(f"{path}: no train_test_split.csv; every clip counts as train")
    listed = set(folder.split_of)
    on_disk = {p.stem for p in (path / "smplxflame_30").glob("*.npz")}
    problems += [f"{i}: listed in train_test_split.csv but smplxflame_30/{i}.npz is missing" for i in sorted(listed - on_disk)]
    problems += [f"{i}: smplxflame_30/{i}.npz is not listed in train_test_split.csv" for i in sorted(on_disk - listed)]
    splits: dict[str, dict] = {}
    total_frames, speakers = 0, set()
    for clip_id in folder.ids():
        p = folder.paths(clip_id)
        if p.wav is None:
            problems.append(f"{clip_id}: no wave16k/{clip_id}.wav")
        if p.textgrid is None:
            problems.append(f"{clip_id}: no textgrid/{clip_id}.TextGrid")
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                clip = load_clip(p.npz, p.wav, p.textgrid, clip_id)
            problems += [f"{clip_id}: {w.message}" for w in caught]
        except DataError as e:
            problems.append(str(e))
            continue
        n = len(clip)
        s = splits.setdefault(p.split, {"clips": 0, "frames": 0})
        s["clips"] += 1
        s["frames"] += n
        total_frames += n
        if clip.speaker is not None:
            speakers.add(clip.speaker)
    for s in splits.values():
        s["seconds"] = round(s["frames"] / FPS, 2)
    return {"path": str(path), "kind": "folder", "clips": sum(s["clips"] for s in splits.values()),
            "frames": total_frames, "seconds": round(total_frames / FPS, 2), "speakers": sorted(speakers),
            "splits": dict(sorted(splits.items())), "problems": problems}


def _summarize_file(path: Path) -> dict:
    out: dict = {"path": str(path), "kind": "clip", "problems": []}
    try:
        m = Motion.load(path)
    except DataError as e:
        out["problems"].append(str(e))
        return out
    if not len(m):  # a valid file with no frames: nothing to learn from, and no mean to print (JSON has no NaN)
        out.update(frames=0, seconds=0.0, fps=m.fps, speaker=Beat2Folder._speaker(path.stem))
        out["problems"].append(f"{path}: field 'poses': expected at least one frame, got 0 frames")
        return out
    contacts = m.foot_contacts()
    out.update(frames=len(m), seconds=round(m.duration, 2), fps=m.fps,
               speaker=Beat2Folder._speaker(path.stem), foot_contact=round(float(contacts.mean()), 3),
               trans_range_m=[round(float(r), 3) for r in np.ptp(m.trans, axis=0)])
    # Sibling audio / TextGrid in the BEAT2 layout, when the clip sits in one.
    root = path.parent.parent
    wav, tg = root / "wave16k" / f"{path.stem}.wav", root / "textgrid" / f"{path.stem}.TextGrid"
    if wav.exists():
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                clip = load_clip(path, wav, tg if tg.exists() else None)
            out["problems"] += [str(w.message) for w in caught]
            out["audio"] = str(wav)
            if clip.word_intervals is not None:
                out["words"] = sum(1 for *_, w in clip.word_intervals if w.strip())
        except DataError as e:
            out["problems"].append(str(e))
    return out
