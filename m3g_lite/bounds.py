"""The ranges of the values a user sets, written once: the command line and the library check them alike.

A :class:`Whole` or :class:`Number` knows what it accepts and says so in one line. The command line parses
a flag's text with :meth:`Whole.parse` / :meth:`Number.parse` (``m3g_lite.cli.values``: argparse adds the
flag's name); the library checks a value passed in Python with ``check(field, value)``, which raises
:class:`BadValue` with the same words, ``"TrainConfig.steps: expected a whole number >= 0, got -3"``.
So ``--temperature nan`` and ``generate_motion(..., temperature=float("nan"))`` are refused the same way.
"""
from __future__ import annotations

import dataclasses
import math
import operator

__all__ = ["BadValue", "Whole", "Number", "MAX_SEED", "SEED", "THREADS", "GRANULARITIES", "TEMPERATURE",
           "DECODE_SIGMA", "MINUTES"]

MAX_SEED = 2 ** 63 - 1  # torch.manual_seed and numpy's generators both take any seed up to this


class BadValue(ValueError):
    """A value outside its range: ``"<field>: expected <what>, got <value>"``."""


class _Range:
    """What both kinds of range share: the words, and parsing a flag's text or checking a Python value."""
    wanted: str

    def _ok(self, x) -> bool:
        raise NotImplementedError

    def _from_text(self, text: str):
        raise NotImplementedError

    def _from_value(self, value):  # raises TypeError or ValueError for a value of the wrong kind
        raise NotImplementedError

    def parse(self, text: str):
        """A flag's text -> the value; BadValue with the expected range (the command line's check)."""
        try:
            x = self._from_text(text)
        except ValueError:
            raise BadValue(f"expected {self.wanted}, got {text!r}") from None
        if not self._ok(x):
            raise BadValue(f"expected {self.wanted}, got {text}")
        return x

    def check(self, field: str, value):
        """A value given in Python -> the value; BadValue naming ``field`` (the library's check)."""
        try:
            x = self._from_value(value)
        except (TypeError, ValueError):
            raise BadValue(f"{field}: expected {self.wanted}, got {value!r}") from None
        if not self._ok(x):
            raise BadValue(f"{field}: expected {self.wanted}, got {self._shown(value, x)}")
        return x

    def _shown(self, value, x) -> str:
        return repr(value)


@dataclasses.dataclass(frozen=True)
class Whole(_Range):
    """A whole number in [lo, hi] (hi None: no upper bound)."""
    lo: int = 1
    hi: int | None = None

    @property
    def wanted(self) -> str:
        return f"a whole number >= {self.lo}" + ("" if self.hi is None else f" and <= {self.hi}")

    def _ok(self, x: int) -> bool:
        return x >= self.lo and (self.hi is None or x <= self.hi)

    def _from_text(self, text: str) -> int:
        return int(text)

    def _from_value(self, value) -> int:
        if isinstance(value, bool):
            raise TypeError
        return operator.index(value)  # ints and numpy integers; 3.0 and "3" are not whole numbers here

    def _shown(self, value, x) -> str:
        return str(x)  # a numpy integer as its number


@dataclasses.dataclass(frozen=True)
class Number(_Range):
    """A finite number in [lo, hi] (``lo_open``: lo itself excluded)."""
    lo: float
    hi: float
    lo_open: bool = False

    @property
    def wanted(self) -> str:
        return f"a finite number {'>' if self.lo_open else '>='} {self.lo:g} and <= {self.hi:g}"

    def _ok(self, x: float) -> bool:
        return math.isfinite(x) and x >= self.lo and not (self.lo_open and x == self.lo) and x <= self.hi

    def _from_text(self, text: str) -> float:
        return float(text)

    def _from_value(self, value) -> float:
        if isinstance(value, (bool, str)):
            raise TypeError
        return float(value)


SEED = Whole(0, MAX_SEED)
THREADS = Whole(1, 256)
GRANULARITIES = Whole(1, 7)     # 2^(G-1) frames per coarsest token must fit the 64-frame training window
TEMPERATURE = Number(0, 10)     # 0: argmax; above 10 the softmax is uniform noise to float precision
DECODE_SIGMA = Number(0, 16)    # frames of the decoding low-pass (m3g_lite.smoothing); 16 is half a second
MINUTES = Number(0, 600, lo_open=True)  # make-samples: ten hours of corpus is more than any lesson needs
LOOKAHEAD = Whole(0, 16)        # streaming: frames of future audio a step waits for (m3g_lite.stream.StreamConfig)
CHUNK_MS = Number(1, 2000)      # streaming: milliseconds of audio per pushed chunk
