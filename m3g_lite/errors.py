"""Errors that name the file, the field and what was expected.

Every loader in m3g_lite raises :class:`DataError` for bad input, so a student
sees *which* file is wrong, *which* field of it, and *what* the course expected,
instead of a shape mismatch deep inside torch.
"""
from __future__ import annotations

from pathlib import Path


class DataError(ValueError):
    """Bad input data: ``DataError(path, field, expected, got)``."""

    def __init__(self, path: str | Path | None, field: str, expected: str, got: str | None = None):
        self.path = str(path) if path is not None else "<in memory>"
        self.field = field
        self.expected = expected
        self.got = got
        msg = f"{self.path}: field '{field}': expected {expected}"
        if got is not None:
            msg += f", got {got}"
        super().__init__(msg)
