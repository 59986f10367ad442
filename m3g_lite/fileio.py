"""Atomic file writes: write to a temporary file beside the target, then rename.

A crash (or Ctrl-C) half-way through a save never leaves a truncated file, and
never destroys the previous version: ``os.replace`` is atomic on POSIX and
Windows when source and target are on the same file system.

The machine's own failures (a full disk, no permission, a folder where a file
should be, a second writer) end here as the project's :class:`DataError` naming
the user's file, never the temporary one (:func:`machine_error`,
:func:`writer_lock`); a file that holds Python objects is refused in the
project's words, never with numpy's or torch's advice to load it unsafely
(:func:`refused_pickle`, :func:`load_numpy`).
"""
from __future__ import annotations

import contextlib
import dataclasses
import errno
import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import IO, Any, Iterator

from .errors import DataError


def _default_mode() -> int:
    """Permissions an ordinary ``open(..., "w")`` would give (mkstemp makes files private: 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


# ---- the machine's failures, in the project's words ---------------------------------------------------

# errno -> (what was expected, what happened): the families a user can cause or fix (full disk, permissions,
# a folder or a file in the way); anything else stays the exception it is.
MACHINE = {
    errno.ENOSPC: ("room on the device to write it", "no space left on the device (ENOSPC: the disk is full)"),
    errno.EDQUOT: ("room on the device to write it", "the disk quota is used up (EDQUOT)"),
    errno.EFBIG: ("room on the device to write it", "a file too large for the device (EFBIG)"),
    errno.EACCES: ("a place this user can read and write", "permission denied (EACCES)"),
    errno.EPERM: ("a place this user can read and write", "operation not permitted (EPERM)"),
    errno.EROFS: ("a place this user can write to", "a read-only file system (EROFS)"),
    errno.EISDIR: ("a file", "a folder (EISDIR)"),
    errno.EEXIST: ("a name no other file or folder holds", "it exists already (EEXIST)"),
    errno.ENOTDIR: ("folders on the way to it", "a file where a folder should be (ENOTDIR)"),
}


def machine_error(e: BaseException) -> OSError | None:
    """The OSError of one of the :data:`MACHINE` families behind ``e`` (``e`` itself, or what it was raised
    from or during: torch wraps a full disk in a RuntimeError about zip positions), or None."""
    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, OSError) and e.errno in MACHINE:
            return e
        e = e.__cause__ or e.__context__
    return None


# the temporary names of atomic_path (".STEM.tmp.RANDOM.SUFFIX") and atomic_write (".NAME.RANDOM.SUFFIX"):
# mkstemp's 8 random characters between the user's name and the suffix
_TEMPORARY = (re.compile(r"\.(?P<stem>.+)\.tmp\.[a-z0-9_]{8}(?P<suffix>\.[^.]+)?"),
              re.compile(r"\.(?P<stem>.+)\.[a-z0-9_]{8}\..*"))


def user_path(name) -> str:
    """The file a user named, for a temporary name of :func:`atomic_path` or :func:`atomic_write`
    (``.t.pt.ab12cd34.pt.tmp`` -> ``t.pt``); any other name as it is."""
    p = Path(str(name))
    for pattern in _TEMPORARY:
        m = pattern.fullmatch(p.name)
        if m is not None:
            return str(p.with_name(m.group("stem") + (m.groupdict().get("suffix") or "")))
    return str(p)


def as_data_error(path, e: OSError) -> DataError:
    """One of the :data:`MACHINE` failures as the project's error, naming ``path`` (the user's file)."""
    expected, got = MACHINE[e.errno]
    return DataError(path, "file", expected, got)


@contextlib.contextmanager
def machine_errors(path) -> Iterator[None]:
    """Inside: a full disk, a permission, a folder or file in the way is a DataError naming ``path``."""
    try:
        yield
    except DataError:
        raise
    except Exception as e:
        found = machine_error(e)
        if found is None:
            raise
        raise as_data_error(path, found) from None


def _temporary(path: Path, prefix: str, suffix: str) -> tuple[int, str]:
    """A temporary file beside ``path``; a folder in the way or a place the user cannot write to is an
    error naming ``path`` (not the temporary name), before anything is written."""
    if path.is_dir():
        raise DataError(path, "file", "a file name to write", "a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=suffix)
    except OSError as e:
        why = MACHINE[e.errno][1] if e.errno in MACHINE else f"{type(e).__name__}: {e.strerror}"
        raise DataError(path, "file", "a place this user can write to", why) from None
    os.chmod(tmp, _default_mode())
    return fd, tmp


def _failed(path: Path, tmp, e: BaseException):
    """After a failed write: the temporary file removed, and the error to raise (the machine's failure as
    a DataError naming ``path``; anything else, a Ctrl-C included, as it was)."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)
    found = machine_error(e) if isinstance(e, Exception) and not isinstance(e, DataError) else None
    return as_data_error(path, found) if found is not None else None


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
    except BaseException as e:
        mine = _failed(path, tmp, e)
        if mine is not None:
            raise mine from None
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
    except BaseException as e:
        mine = _failed(path, tmp_path, e)
        if mine is not None:
            raise mine from None
        raise


def to_plain(config: Any) -> dict | None:
    """A config as plain JSON values (what ``torch.load(weights_only=True)`` accepts):
    dataclass -> dict, tuples -> lists, anything odd (paths, enums) -> str."""
    if config is None:
        return None
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        config = dataclasses.asdict(config)
    return json.loads(json.dumps(config, default=str))


def strict_json(obj, **kw) -> str:
    """``json.dumps`` that never writes NaN or Infinity (not JSON: strict parsers refuse the whole line):
    an undefined number is ``null``."""
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if hasattr(x, "dtype") and hasattr(x, "tolist"):  # numpy scalars and arrays
            return clean(x.tolist())
        return x
    return json.dumps(clean(obj), allow_nan=False, **kw)


# ---- results files: JSON lines that a long run appends to and a rerun resumes from ----------------

RESULTS = "a results file of JSON lines, one object per line (.jsonl)"


def read_jsonl(path) -> list[dict]:
    """The rows of a results file (JSON lines); a missing file is empty. A row cut short by a kill (a line
    that starts as an object but does not parse) is skipped; anything else that is not one JSON object per
    line (a binary file, a folder, a text file, a line holding a list) is a DataError naming the line: a
    resumed run must not take a stranger's file for its own results, nor append to it."""
    path = Path(path)
    if not path.exists():
        return []
    if path.is_dir():
        raise DataError(path, "file", RESULTS, "a folder")
    with machine_errors(path):
        data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise DataError(path, "file", RESULTS, f"bytes that are not text (UTF-8) at byte {e.start}") from None
    rows = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if line.lstrip().startswith("{"):
                continue  # a row a kill cut short: the run that wrote it is done again
            raise DataError(path, f"line {n}", RESULTS, repr(line[:40])) from None
        if not isinstance(row, dict):
            kind = {list: "list", str: "string", bool: "boolean", type(None): "null"}.get(type(row), "number")
            raise DataError(path, f"line {n}", RESULTS, f"a JSON {kind}: {line[:40]!r}")
        rows.append(row)
    return rows


def append_jsonl(path, rows) -> None:
    """Append ``rows`` to a results file in one write, so a kill loses at most these rows, never earlier ones."""
    path = Path(path)
    text = "".join(json.dumps(r) + "\n" for r in rows)
    with machine_errors(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a+b") as f:
            with _locked(f):  # two runs appending to one file (the ablation's two workers) never interleave lines
                if f.seek(0, os.SEEK_END) and _last_byte(f) != b"\n":
                    text = "\n" + text  # a row cut short by a kill ends there, not glued to the first new one
                f.write(text.encode())
                f.flush()


def _last_byte(f) -> bytes:
    f.seek(-1, os.SEEK_END)
    last = f.read(1)
    f.seek(0, os.SEEK_END)
    return last


# ---- one writer per file, and what an interrupted one left behind ----------------------------------

def leftovers(path) -> list[Path]:
    """The temporary files that saves of ``path`` by :func:`atomic_write` / :func:`atomic_path` left behind
    when they were killed (SIGKILL, a power cut: no ``except`` ran to remove them)."""
    path = Path(path)
    if not path.parent.is_dir():
        return []
    rand, suffix = "[a-z0-9_]{8}", re.escape(path.suffix)
    # exactly the names _temporary gives (mkstemp's 8 random characters): nothing else of the folder matches
    names = re.compile(rf"\.{re.escape(path.name)}\.{rand}{suffix}(\.tmp)?|\.{re.escape(path.stem)}\.tmp\.{rand}{suffix}")
    return sorted(q for q in path.parent.iterdir() if names.fullmatch(q.name) and q.is_file())


def remove_leftovers(path) -> list[Path]:
    """Remove :func:`leftovers` of ``path``; only safe while no other process saves it (:func:`writer_lock`)."""
    gone = leftovers(path)
    for q in gone:
        with contextlib.suppress(FileNotFoundError):
            q.unlink()
    return gone


_HELD: dict[str, int] = {}  # lock file -> how many nested writer_lock blocks of this process hold it


def _lock_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.lock")


@contextlib.contextmanager
def writer_lock(path) -> Iterator[None]:
    """Hold ``path`` for writing: a second process that asks for it (two trainings into one checkpoint) gets a
    DataError naming the file and the process that holds it, instead of both writing and one run being lost.

    The lock is ``.NAME.lock`` beside the file (fcntl where the platform has it), removed when the block ends;
    nested blocks of one process share it. While it is held, temporary files of earlier saves that were
    killed are stale, and are removed."""
    path = Path(path)
    lock = _lock_path(path)
    key = str(lock.resolve())
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    fd = _acquire(path, lock)
    _HELD[key] = 1
    try:
        remove_leftovers(path)
        yield
    finally:
        del _HELD[key]
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)  # before closing: a process that opened it meanwhile finds it gone and retries
        os.close(fd)


def _acquire(path: Path, lock: Path) -> int:
    """An open, exclusively locked lock file; a DataError naming ``path`` when another process holds it."""
    try:
        import fcntl
    except ImportError:  # Windows: one writer at a time is then the user's affair
        fcntl = None
    while True:
        with machine_errors(path):
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, _default_mode())
        if fcntl is None:
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise DataError(path, "file", "no other process writing it (one writer at a time)",
                            f"{holder} writes it now (lock {lock.name}); wait for it, or write to another file") \
                from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a lock file its last holder removed while this process waited to open it
            with contextlib.suppress(OSError):  # who holds it, for the next one's message (a full disk: unsaid)
                os.ftruncate(fd, 0)
                os.write(fd, f"process {os.getpid()}".encode())
            return fd
        os.close(fd)


# ---- numpy files, never unpickled ---------------------------------------------------------------------

def refused_pickle(path, field: str = "file", expected: str = "arrays of numbers") -> DataError:
    """The one message for a file (or an entry of one) that holds pickled Python objects: refused, because
    loading them could run code from the file; never numpy's or torch's advice to load it unsafely."""
    return DataError(path, field, expected, "a file that holds Python objects; refused (loading them "
                                            "could run code from the file; m3g_lite never does)")


def load_numpy(path, expected: str):
    """``np.load(path, allow_pickle=False)``, the kind of file told first from its first bytes: a .npy gives
    an array, an .npz an ``NpzFile``; a pickle, a text file or anything else is a DataError naming the file
    and ``expected``, in the project's words."""
    import numpy as np

    path = Path(path)
    with machine_errors(path):
        with open(path, "rb") as f:
            magic = f.read(6)
    if magic[:1] == b"\x80":  # pickle protocol 2+
        raise refused_pickle(path, "file", expected)
    if magic != b"\x93NUMPY" and magic[:4] != b"PK\x03\x04":
        got = "an empty file" if not magic else f"a file starting {magic!r}, neither a .npy nor an .npz"
        raise DataError(path, "file", expected, got + (" (text?)" if magic and magic.isascii() else ""))
    try:
        return np.load(path, allow_pickle=False)
    except ValueError as e:
        if "pickle" in str(e) or "Object arrays" in str(e):
            raise refused_pickle(path, "file", expected) from None
        raise DataError(path, "file", expected, f"{type(e).__name__}: {str(e).splitlines()[0][:120]}") from None
    except Exception as e:  # a truncated zip, a broken header
        raise DataError(path, "file", expected, f"{type(e).__name__}: {str(e).splitlines()[0][:120]}") from None


def npz_entry(z, key: str, path, expected: str = "an array of numbers or text"):
    """``z[key]`` of an open ``NpzFile``: an object array (it needs pickle) is refused in the project's words."""
    try:
        return z[key]
    except ValueError:
        raise refused_pickle(path, key, expected) from None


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
