"""Atomic file writes: write to a temporary file beside the target, then rename.

A crash (or Ctrl-C) half-way through a save never leaves a truncated file, and
never destroys the previous version: ``os.replace`` is atomic on POSIX and
Windows when source and target are on the same file system.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import IO, Any, Iterator

from .errors import DataError


def _default_mode() -> int:
    """Permissions an ordinary ``open(..., "w")`` would give (mkstemp makes files private: 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _temporary(path: Path, prefix: str, suffix: str) -> tuple[int, str]:
    """A temporary file beside ``path``; a folder in the way or a place the user cannot write to is an
    error naming ``path`` (not the temporary name), before anything is written."""
    if path.is_dir():
        raise DataError(path, "file", "a file name to write", "a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=suffix)
    except OSError as e:
        raise DataError(path, "file", "a place this user can write to", f"{type(e).__name__}: {e.strerror}") from None
    os.chmod(tmp, _default_mode())
    return fd, tmp


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "wb", suffix: str | None = None) -> Iterator[IO]:
    """Open a temporary file for writing; rename it onto ``path`` on success.

    ``suffix`` keeps the temporary name's extension (``np.savez`` and image
    writers look at it); by default it is the target's own suffix.
    """
    path = Path(path)
    fd, tmp = _temporary(path, f".{path.name}.", suffix if suffix is not None else path.suffix + ".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary *path* (for writers that want a file name, e.g. ffmpeg).

    The temporary file keeps the target's extension, so format detection works.
    It is renamed onto ``path`` only if the block finishes without an error.
    """
    path = Path(path)
    fd, tmp = _temporary(path, f".{path.stem}.tmp.", path.suffix)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def to_plain(config: Any) -> dict | None:
    """A config as plain JSON values (what ``torch.load(weights_only=True)`` accepts):
    dataclass -> dict, tuples -> lists, anything odd (paths, enums) -> str."""
    if config is None:
        return None
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        config = dataclasses.asdict(config)
    return json.loads(json.dumps(config, default=str))


# ---- results files: JSON lines that a long run appends to and a rerun resumes from ----------------

def read_jsonl(path) -> list[dict]:
    """The rows of a results file (JSON lines); a line cut short by a kill is skipped, a missing file is empty."""
    path = Path(path)
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return rows


def append_jsonl(path, rows) -> None:
    """Append ``rows`` to a results file in one write, so a kill loses at most these rows, never earlier ones."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(json.dumps(r) + "\n" for r in rows)
    with open(path, "a") as f:
        with _locked(f):  # two runs appending to one file (the ablation's two workers) never interleave lines
            f.write(text)
            f.flush()


@contextlib.contextmanager
def _locked(f) -> Iterator[None]:
    """An exclusive lock on an open file where the platform has one (fcntl: Linux, macOS); elsewhere none."""
    try:
        import fcntl
    except ImportError:  # Windows: one writer at a time is then the caller's affair
        yield
        return
    fcntl.flock(f.fileno(), fcntl.LOCK_EX)
    try:
        yield
    finally:
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
