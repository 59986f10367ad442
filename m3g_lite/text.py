"""Transcripts in, content features out: TextGrids, words per frame, word vectors.

M3G's token predictor takes, beside the rhythm of the audio, the *content* of
the speech: word embeddings per frame, ``c`` in paper Eq. 8 (fastText in the
paper). BEAT2 gives the words as Praat TextGrids from a forced aligner, tier
"words" (empty text = silence) and tier "phones" (BEAT2 dataset page). This module

- reads and writes TextGrids (:func:`read_textgrid`, :func:`write_textgrid`),
- samples the word spoken at every motion frame (:func:`words_per_frame`),
- maps words to vectors (:class:`WordVectors`): a small public-domain GloVe
  table ships with the package; BEAT2's own fastText table can be loaded
  from its ``weights/vocab.pkl`` (:meth:`WordVectors.from_beat2_vocab`).

Vocabulary indices: 0 = silence / padding, 1 = unknown word, 2.. = the words of
the table, so ``WordVectors.weights[index]`` is the embedding of any index.

Shapes: T motion frames, D embedding channels.
"""
from __future__ import annotations

import math
import pickle
import re
import warnings
from collections import Counter
from pathlib import Path
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from .errors import DataError
from .fileio import atomic_write, load_numpy, npz_entry
from .paths import ASSETS

__all__ = ["Interval", "Tiers", "TextGrid", "read_textgrid", "write_textgrid", "word_tier", "check_duration",
           "words_per_frame", "word_indices_per_frame", "frame_word_embeddings",
           "WordVectors", "Lookup", "normalise_word", "SILENCE", "UNKNOWN", "WORD_VECTORS_PATH"]

Interval = tuple[float, float, str]   # (start s, end s, text); a point is (t, t, mark)
Tiers = dict[str, list[Interval]]     # {tier name: intervals in time order}


class TextGrid(dict):
    """What :func:`read_textgrid` returns: the tiers ({name: intervals}, compared as a plain dict) and the
    file's own time span, ``xmin`` / ``xmax`` of its header (Praat's: every tier covers it)."""

    def __init__(self, tiers: Tiers, xmin: float = 0.0, xmax: float | None = None):
        super().__init__(tiers)
        self.xmin = float(xmin)
        self.xmax = float(xmax) if xmax is not None else max((iv[1] for ivs in tiers.values() for iv in ivs), default=0.0)

SILENCE = 0   # vocabulary index of silence and padding (empty word)
UNKNOWN = 1   # vocabulary index of a word the table does not hold
_EPS = 1e-6   # seconds: aligners print rounded floats, so tiny overlaps are not errors
WORD_VECTORS_PATH = ASSETS / "word_vectors.npz"


# ----------------------------------------------------------------------------- TextGrid
# Both Praat text formats are the same sequence of values -- strings, numbers
# and <flags> -- the long one merely adds labels ("xmin =", "intervals [3]:").
# So one tokenizer serves both: it keeps values and drops labels.
_TOKEN = re.compile(r'"(?P<str>(?:[^"]|"")*)"'       # "text", "" is an escaped quote
                    r'|(?P<flag><\w+>)'
                    r'|\[\d*\]'                          # item [1]: -- an index, not a value
                    r'|(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)'
                    r'|(?P<word>[^\s"=:?\[\]]+)')         # a bare word: a label, or garbage
# the label words of the long format; any other bare word is kept, so that
# "xmin = abc" reports 'abc' instead of silently shifting every later value
_LABELS = {"File", "type", "Object", "class", "xmin", "xmax", "tiers", "size", "item",
           "intervals", "points", "name", "text", "mark", "number", "time"}


class _Tok(NamedTuple):
    kind: str    # "str" | "num" | "flag" | "word" (an unquoted non-label)
    value: str
    line: int


def _tokens(text: str) -> list[_Tok]:
    out, line, pos = [], 1, 0
    for m in _TOKEN.finditer(text):
        line += text.count("\n", pos, m.start())
        pos = m.start()
        kind = m.lastgroup
        if kind == "word" and m.group(kind) in _LABELS:
            continue
        if kind is not None:
            value = m.group(kind).replace('""', '"') if kind == "str" else m.group(kind)
            out.append(_Tok(kind, value, line))
    return out


def _decode(raw: bytes) -> str:
    """Praat writes UTF-8, or UTF-16 with a byte-order mark for non-ASCII text."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        return raw.decode("utf-16")
    return raw.decode("utf-8-sig", errors="replace")


class _Reader:
    """Walks the token list; every error names the file, the field and the line."""

    def __init__(self, path: Path, toks: list[_Tok]):
        self.path, self.toks, self.i = path, toks, 0

    def _next(self, field: str, expected: str) -> _Tok:
        if self.i >= len(self.toks):
            raise DataError(self.path, field, expected, got="end of file (truncated?)")
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def num(self, field: str) -> float:
        tok = self._next(field, "a number")
        if tok.kind != "num":
            raise DataError(self.path, field, "a number", got=f"{tok.value!r} (line {tok.line})")
        return float(tok.value)

    def string(self, field: str) -> str:
        tok = self._next(field, "a quoted string")
        if tok.kind != "str":
            raise DataError(self.path, field, "a quoted string", got=f"{tok.value!r} (line {tok.line})")
        return tok.value

    def count(self, field: str) -> int:
        x = self.num(field)
        if x != int(x) or x < 0:
            raise DataError(self.path, field, "a count (integer >= 0)", got=repr(x))
        return int(x)


def read_textgrid(path: str | Path) -> TextGrid:
    """Read a Praat TextGrid (long or short text format) into {tier: [(start, end, text)]} (a :class:`TextGrid`,
    which also keeps the header's xmin / xmax).

    Interval tiers give their intervals; point tiers ("TextTier") give (t, t, mark).
    Texts are returned as written (BEAT2: "" for silence). Raises DataError for a
    missing or empty file, a wrong header, no tiers, a non-numeric time, an
    interval ending before it starts, and overlapping or unordered intervals.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file", "an existing TextGrid file", got="no such file")
    text = _decode(path.read_bytes())
    if not text.strip():
        raise DataError(path, "file", "a Praat TextGrid", got="an empty file")
    r = _Reader(path, _tokens(text))
    header = [t.value for t in r.toks[:2]]
    if header not in (["ooTextFile", "TextGrid"], ["ooTextFile short", "TextGrid"]):  # the second: older Praat
        raise DataError(path, "header", 'File type = "ooTextFile" and Object class = "TextGrid"',
                        got=repr(text.strip().splitlines()[0][:80]))
    r.i = 2
    xmin, xmax = r.num("xmin"), r.num("xmax")
    if not (math.isfinite(xmin) and math.isfinite(xmax) and xmax >= xmin):
        raise DataError(path, "xmax", "finite header times with xmax >= xmin", got=f"xmin={xmin}, xmax={xmax}")
    flag = r._next("tiers?", "<exists> or <absent>")
    if flag.kind != "flag":
        raise DataError(path, "tiers?", "<exists> or <absent>", got=f"{flag.value!r} (line {flag.line})")
    n_tiers = r.count("size") if flag.value == "<exists>" else 0
    if n_tiers == 0:
        raise DataError(path, "tiers", "at least one tier", got="none")

    tiers: Tiers = {}
    for k in range(1, n_tiers + 1):
        cls = r.string(f"item [{k}] class")
        name = r.string(f"item [{k}] name")
        if cls not in ("IntervalTier", "TextTier"):
            raise DataError(path, f"tier '{name}' class", '"IntervalTier" or "TextTier"', got=repr(cls))
        if name in tiers:
            raise DataError(path, f"tier '{name}'", "unique tier names", got="a second tier of that name")
        r.num(f"tier '{name}' xmin")
        r.num(f"tier '{name}' xmax")
        n = r.count(f"tier '{name}' size")
        items: list[Interval] = []
        for j in range(1, n + 1):
            field = f"tier '{name}' {'interval' if cls == 'IntervalTier' else 'point'} [{j}]"
            if cls == "IntervalTier":
                start, end, label = r.num(field + " xmin"), r.num(field + " xmax"), r.string(field + " text")
            else:
                start = end = r.num(field + " number")
                label = r.string(field + " mark")
            if not (math.isfinite(start) and math.isfinite(end)):
                raise DataError(path, field, "finite times", got=f"{start}, {end}")
            if end < start:
                raise DataError(path, field, "xmax >= xmin", got=f"xmin={start}, xmax={end}")
            if items and start < items[-1][1] - _EPS:
                prev = items[-1]
                raise DataError(path, field, f"to start at or after the previous one ends ({prev[1]} s): "
                                "intervals in time order, not overlapping", got=f"xmin={start}")
            items.append((start, end, label))
        tiers[name] = items
    return TextGrid(tiers, xmin, xmax)


def _fmt(x: float) -> str:
    return repr(float(x))  # shortest text that reads back to the same float


def _quote(s: str) -> str:
    return '"' + s.replace('"', '""') + '"'


def write_textgrid(path: str | Path, tiers: Tiers, xmax: float | None = None) -> Path:
    """Write Praat's long text format atomically.

    A tier whose items are all points (start == end) is written as a point tier
    ("TextTier"); any other as an "IntervalTier", with gaps (and the stretch
    up to ``xmax``) filled by empty-text intervals because Praat requires an
    interval tier to cover [xmin, xmax]. So ``read_textgrid(write_textgrid(t))
    == t`` for tiers that already cover [0, xmax]. ``xmax`` defaults to the
    latest end time.
    """
    path = Path(path)
    if not tiers:
        raise DataError(path, "tiers", "at least one tier to write", got="none")
    last = max((iv[1] for ivs in tiers.values() for iv in ivs), default=0.0)
    xmax = last if xmax is None else float(xmax)
    if xmax < last - _EPS:
        raise DataError(path, "xmax", f">= the latest end time {last}", got=repr(xmax))
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "",
             "xmin = 0 ", f"xmax = {_fmt(xmax)} ", "tiers? <exists> ", f"size = {len(tiers)} ", "item []: "]
    for k, (name, items) in enumerate(tiers.items(), start=1):
        items = sorted((float(s), float(e), str(t)) for s, e, t in items)
        is_points = bool(items) and all(s == e for s, e, _ in items)
        lines += [f"    item [{k}]:", f'        class = "{"TextTier" if is_points else "IntervalTier"}" ',
                  f"        name = {_quote(name)} ", "        xmin = 0 ", f"        xmax = {_fmt(xmax)} "]
        if is_points:
            lines.append(f"        points: size = {len(items)} ")
            for j, (t, _, mark) in enumerate(items, start=1):
                lines += [f"        points [{j}]:", f"            number = {_fmt(t)} ",
                          f"            mark = {_quote(mark)} "]
            continue
        filled, t = [], 0.0
        for s, e, label in items:
            if s < t - _EPS or e < s:
                raise DataError(path, f"tier '{name}'", "non-overlapping intervals with end >= start",
                                got=f"({s}, {e}, {label!r}) after an interval ending at {t}")
            if s > t + _EPS:
                filled.append((t, s, ""))
            filled.append((s, e, label))
            t = e
        if xmax > t + _EPS or not filled:
            filled.append((t, xmax, ""))
        lines.append(f"        intervals: size = {len(filled)} ")
        for j, (s, e, label) in enumerate(filled, start=1):
            lines += [f"        intervals [{j}]:", f"            xmin = {_fmt(s)} ",
                      f"            xmax = {_fmt(e)} ", f"            text = {_quote(label)} "]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def word_tier(tiers: Tiers, path: str | Path | None = None) -> list[Interval]:
    """The word intervals of a TextGrid: its "words" tier (BEAT2's name), or its only tier. A TextGrid with
    several tiers and none named "words" is an error naming them: taking the first could read phones as words."""
    if "words" in tiers:
        return tiers["words"]
    if len(tiers) == 1:
        return next(iter(tiers.values()))
    raise DataError(path, "tiers", "a tier named 'words' (or a single tier)", f"tiers {list(tiers)}")


def check_duration(tiers: Tiers, duration_s: float, path: str | Path | None = None,
                   tol_s: float = 1 / 30) -> float:
    """Raise DataError if the TextGrid ends more than ``tol_s`` (one 30-fps frame)
    before or after the audio; return the signed difference in seconds. Its end is the header's ``xmax``
    where the tiers come from a file (:class:`TextGrid`: trailing silence may have no interval), else the
    latest interval end."""
    end = tiers.xmax if isinstance(tiers, TextGrid) else max((iv[1] for ivs in tiers.values() for iv in ivs), default=0.0)
    diff = end - float(duration_s)
    if abs(diff) > tol_s:
        raise DataError(path, "xmax", f"within {tol_s:.4f} s of the audio duration {duration_s:.3f} s",
                        got=f"{end:.3f} s ({'longer' if diff > 0 else 'shorter'} by {abs(diff):.3f} s)")
    return diff


# ----------------------------------------------------------------------------- words per frame
def _intervals(tiers_or_intervals, tier: str) -> list[Interval]:
    if isinstance(tiers_or_intervals, dict):
        if tier not in tiers_or_intervals:
            raise DataError(None, "tier", f"a tier named '{tier}'", got=f"tiers {sorted(tiers_or_intervals)}")
        return tiers_or_intervals[tier]
    return list(tiers_or_intervals)


def words_per_frame(tiers_or_intervals, n_frames: int, fps: int = 30, tier: str = "words") -> list[str]:
    """The word spoken at each motion frame; "" for silence.

    Frame t is sampled at its centre, (t + 0.5) / fps, and takes the word of
    the interval [start, end) containing that instant; frames outside every
    interval (or past the end of the grid) are silence.
    """
    ivs = sorted((iv for iv in _intervals(tiers_or_intervals, tier) if iv[1] > iv[0]), key=lambda iv: iv[0])
    if not ivs:
        return [""] * n_frames
    starts = np.array([iv[0] for iv in ivs])                  # (I,)
    ends = np.array([iv[1] for iv in ivs])                    # (I,)
    centres = (np.arange(n_frames) + 0.5) / fps               # (T,)
    k = np.searchsorted(starts, centres, side="right") - 1    # (T,) last interval starting before
    inside = (k >= 0) & (centres < ends[np.clip(k, 0, None)])
    return [ivs[i][2].strip() if ok else "" for i, ok in zip(k, inside)]


def word_indices_per_frame(tiers_or_intervals, n_frames: int, vocab: "WordVectors", fps: int = 30,
                           tier: str = "words") -> np.ndarray:
    """(T,) int64 vocabulary index per frame: 0 silence, 1 unknown, 2.. words."""
    words = words_per_frame(tiers_or_intervals, n_frames, fps=fps, tier=tier)
    return np.array([vocab.index(w) for w in words], dtype=np.int64)


def frame_word_embeddings(tiers, n_frames: int, vectors: "WordVectors", fps: int = 30,
                          tier: str = "words") -> np.ndarray:
    """Content features c of Eq. 8 before any learned layer: (T, D) float32,
    zero rows for silence and unknown words."""
    return vectors.embed(words_per_frame(tiers, n_frames, fps=fps, tier=tier))


# ----------------------------------------------------------------------------- word vectors
class Lookup(NamedTuple):
    vectors: np.ndarray   # (N, D) float32
    indices: np.ndarray   # (N,) int64: 0 silence, 1 unknown, 2.. words
    unknown: Counter      # unknown word -> how often it occurred


def normalise_word(word: str) -> str:
    """Lower case, outer punctuation stripped ("Hello," -> "hello"); inner
    apostrophes and hyphens are kept ("don't", "e-mail")."""
    return word.strip().lower().strip(".,!?;:\"()[]{}")


class WordVectors:
    """A word -> vector table with the index convention 0 silence, 1 unknown.

    Words are matched after :func:`normalise_word` (lower case, outer
    punctuation stripped). Unknown words get the zero vector -- the same as
    silence, so they add no content rather than a made-up one -- and are
    counted in :meth:`lookup`'s ``unknown`` so a notebook can report coverage.
    """

    def __init__(self, words: Sequence[str], vectors: np.ndarray, source: str = ""):
        vectors = np.asarray(vectors, dtype=np.float32)
        if vectors.ndim != 2 or vectors.shape[0] != len(words):
            raise DataError(source or None, "vectors", f"a ({len(words)}, D) array, one row per word",
                            got=f"shape {vectors.shape}")
        self.words: tuple[str, ...] = tuple(str(w) for w in words)
        self.source = source
        self._index = {}
        for i, w in enumerate(self.words):
            self._index.setdefault(normalise_word(w), i + 2)  # first one wins; 0 and 1 are reserved
        # (N + 2, D): rows 0 (silence) and 1 (unknown) are zero; ready for nn.Embedding
        self.weights = np.concatenate([np.zeros((2, vectors.shape[1]), np.float32), vectors])

    @property
    def dim(self) -> int:
        return self.weights.shape[1]

    def __len__(self) -> int:
        return len(self.words)

    def __contains__(self, word: str) -> bool:
        return normalise_word(word) in self._index

    def __repr__(self) -> str:
        return f"WordVectors({len(self)} words x {self.dim} dims from {self.source or 'memory'})"

    @classmethod
    def load(cls, path: str | Path = WORD_VECTORS_PATH) -> "WordVectors":
        """The shipped table (GloVe 6B 50-d subset, public domain; assets/README.md)."""
        path = Path(path)
        if not path.is_file():
            raise DataError(path, "file", "the word-vector table (build it with scripts/build_word_vectors.py)",
                            got="no such file")
        z = load_numpy(path, "the word-vector table (an .npz of words and vectors)")
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise DataError(path, "file", "the word-vector table (an .npz of words and vectors)", "one array (a .npy)")
        with z:
            for key in ("words", "vectors"):
                if key not in z:
                    raise DataError(path, key, "an array in the npz", got=f"keys {sorted(z.files)}")
            return cls(npz_entry(z, "words", path).tolist(), npz_entry(z, "vectors", path), source=str(path))

    def index(self, word: str) -> int:
        """Vocabulary index of one word: 0 for "" (silence), 1 if unknown."""
        w = normalise_word(word)
        return SILENCE if not w else self._index.get(w, UNKNOWN)

    def lookup(self, words: Iterable[str]) -> Lookup:
        """Vectors, indices and the unknown-word count for a list of words."""
        words = list(words)
        idx = np.zeros(len(words), np.int64)                   # (N,)
        unknown: Counter = Counter()
        for n, word in enumerate(words):
            i = self.index(word)
            idx[n] = i
            if i == UNKNOWN:
                unknown[normalise_word(word)] += 1
        vecs = self.weights[idx]  # (N, D); rows 0 and 1 are zero
        return Lookup(vecs, idx, unknown)

    def embed(self, words: Iterable[str]) -> np.ndarray:
        """(N, D) float32; zeros for silence ("") and for unknown words."""
        return self.lookup(words).vectors

    def similarity(self, a: str, b: str) -> float:
        """Cosine similarity of two words' vectors (0 if either is unknown)."""
        va, vb = self.embed([a, b])
        na, nb = np.linalg.norm(va), np.linalg.norm(vb)
        return float(va @ vb / (na * nb)) if na > 0 and nb > 0 else 0.0

    @classmethod
    def from_beat2_vocab(cls, path: str | Path) -> "WordVectors":
        """BEAT2's fastText table from ``weights/vocab.pkl`` (300-d).

        The file is a pickle of a ``Vocab`` object (``word2index``,
        ``index2word``, ``word_embedding_weights``). Pickles can run code, so
        it is read with a restricted unpickler that builds only numpy arrays,
        plain containers and a stand-in for ``Vocab``, and refuses anything
        else. BEAT2's own special tokens (padding, unknown, ...) stay ordinary
        rows here; m3g_lite's indices are BEAT2's row order shifted by 2.
        """
        path = Path(path)
        warnings.warn(f"{path}: loading a pickle. Pickles can run code when loaded; m3g_lite uses a "
                      "restricted unpickler, but only load vocab.pkl files from a source you trust.",
                      stacklevel=2)
        if not path.is_file():
            raise DataError(path, "file", "BEAT2's weights/vocab.pkl", got="no such file")
        with open(path, "rb") as f:
            try:
                obj = _VocabUnpickler(f, path).load()
            except DataError:
                raise
            except Exception as err:
                raise DataError(path, "pickle", "a readable pickle of a Vocab object",
                                got=f"{type(err).__name__}: {err}") from err
        if not isinstance(obj, _VocabStandIn):
            raise DataError(path, "pickle", "a Vocab object", got=type(obj).__name__)
        state = vars(obj)
        weights = state.get("word_embedding_weights")
        if weights is None:
            raise DataError(path, "word_embedding_weights", "an (N, D) array", got="None or missing")
        weights = np.asarray(weights)
        if weights.ndim != 2:
            raise DataError(path, "word_embedding_weights", "an (N, D) array", got=f"shape {weights.shape}")
        i2w = state.get("index2word")
        if i2w is None:  # rebuild it from word2index
            i2w = {i: w for w, i in dict(state.get("word2index") or {}).items()}
        if isinstance(i2w, dict):
            words = [str(i2w.get(i, f"<row{i}>")) for i in range(weights.shape[0])]
        else:
            words = [str(w) for w in list(i2w)[:weights.shape[0]]]
        if len(words) != weights.shape[0]:
            raise DataError(path, "index2word", f"{weights.shape[0]} words (one per embedding row)",
                            got=str(len(words)))
        return cls(words, weights, source=str(path))


class _VocabStandIn:
    """Plain attribute holder that takes the place of BEAT2's ``Vocab`` class."""

    def __setstate__(self, state):
        if isinstance(state, tuple):  # (dict state, slots state)
            state = {**(state[0] or {}), **(state[1] or {})}
        if not isinstance(state, dict):
            raise pickle.UnpicklingError(f"Vocab state is a {type(state).__name__}, expected a dict")
        self.__dict__.update(state)


def _allowed_globals() -> dict[tuple[str, str], object]:
    import codecs
    import collections
    import copyreg

    import numpy._core.multiarray as ma
    import numpy._core.numeric as nm
    allowed = {("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype,
               ("copyreg", "_reconstructor"): copyreg._reconstructor,  # protocol 0/1 objects
               ("copy_reg", "_reconstructor"): copyreg._reconstructor,  # ... its Python 2 name
               ("_codecs", "encode"): codecs.encode,  # how protocols 0-2 store bytes (array data)
               ("collections", "OrderedDict"): collections.OrderedDict,
               ("collections", "defaultdict"): collections.defaultdict}
    for mod in ("numpy.core.multiarray", "numpy._core.multiarray"):  # numpy 1.x and 2.x names
        allowed[(mod, "_reconstruct")] = ma._reconstruct
        allowed[(mod, "scalar")] = ma.scalar
    for mod in ("numpy.core.numeric", "numpy._core.numeric"):
        allowed[(mod, "_frombuffer")] = nm._frombuffer  # protocol-5 arrays
    for name in ("object", "dict", "list", "tuple", "set", "frozenset", "str", "bytes", "bytearray",
                 "int", "float", "complex", "bool"):
        allowed[("builtins", name)] = getattr(__import__("builtins"), name)
        allowed[("__builtin__", name)] = allowed[("builtins", name)]  # Python 2 pickles
    for name in ("float16", "float32", "float64", "int32", "int64"):  # np.dtype(...) in old pickles
        allowed[("numpy", name)] = getattr(np, name)
    return allowed


class _VocabUnpickler(pickle.Unpickler):
    """Resolves a class named ``Vocab`` (from any module) to a stand-in and
    only the numpy/builtin names that arrays need; refuses all others."""

    def __init__(self, f, path: Path):
        super().__init__(f)
        self.path = path
        self.allowed = _allowed_globals()

    def find_class(self, module: str, name: str):
        if name == "Vocab":  # BEAT2's class lives in a module we do not have (and need not run)
            return _VocabStandIn
        if (module, name) in self.allowed:
            return self.allowed[(module, name)]
        raise DataError(self.path, "pickle", "only a Vocab object with numpy arrays and plain containers",
                        got=f"a reference to {module}.{name}, refused (it could run code)")
