"""Transcripts in, content features out: words per frame, word vectors.

M3G's token predictor takes, beside the rhythm of the audio, the *content* of
the speech: word embeddings per frame, ``c`` in paper Eq. 8 (fastText in the
paper). BEAT2 gives the words as Praat TextGrids from a forced aligner, tier
"words" (empty text = silence) and tier "phones" (BEAT2 dataset page). This module

- takes the TextGrids that :mod:`m3g_lite.textgrid` reads and writes,
- samples the word spoken at every motion frame (:func:`words_per_frame`),
- maps words to vectors (:class:`WordVectors`): a small public-domain GloVe
  table ships with the package; BEAT2's own fastText table can be loaded
  from its ``weights/vocab.pkl`` (:meth:`WordVectors.from_beat2_vocab`).

Vocabulary indices: 0 = silence / padding, 1 = unknown word, 2.. = the words of
the table, so ``WordVectors.weights[index]`` is the embedding of any index.

Shapes: T motion frames, D embedding channels.
"""
from __future__ import annotations

import pickle
import warnings
from collections import Counter
from pathlib import Path
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from .errors import DataError
from .fileio import load_numpy, npz_entry
from .paths import ASSETS
from .textgrid import Interval

__all__ = ["words_per_frame", "word_indices_per_frame", "frame_word_embeddings",
           "WordVectors", "Lookup", "normalise_word", "SILENCE", "UNKNOWN", "WORD_VECTORS_PATH"]

SILENCE = 0   # vocabulary index of silence and padding (empty word)
UNKNOWN = 1   # vocabulary index of a word the table does not hold
WORD_VECTORS_PATH = ASSETS / "word_vectors.npz"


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
            raise DataError(path, "file", "the word-vector table (build it with scripts/recipes/build_word_vectors.py)",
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
