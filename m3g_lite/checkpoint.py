"""The one checkpoint format of the course: what a training run writes, what every loader reads.

A checkpoint is a torch file of tensors and plain values only (never a pickled Python object, so loading
one runs no code; a file that holds objects is refused with the project's own message): the model's
weights packed into a few long tensors (:func:`save_checkpoint`), its class name and frozen config, the
training config and loss history, the optimizer and RNG state of an unfinished run, and extras (a
tokenizer's statistics, a face read-out's gains). :func:`load_checkpoint` reads one and, given a model,
loads it only when the stored config is the model's (a mismatch names the leaf that differs);
:func:`rewrite_weights` writes new weights into a shipped file and keeps everything else.
:mod:`m3g_lite.train` writes them during a run and resumes from them.
"""
from __future__ import annotations

import dataclasses
import hashlib
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .errors import DataError
from .fileio import atomic_write, machine_errors, refused_pickle
from .fileio import to_plain as _plain

__all__ = ["FORMAT", "VERSION", "Checkpoint", "CHECKPOINT_FILE", "save_checkpoint", "load_checkpoint", "rewrite_weights",
           "fit_checkpoint", "weights_id"]

FORMAT = "m3g_lite.checkpoint"  # marks our files among other torch pickles
VERSION = 2                     # bump when the payload's keys change meaning (2: model_state packed, see _pack)


@dataclasses.dataclass(frozen=True)
class Checkpoint:
    """What :func:`load_checkpoint` read. Configs are plain dicts (``dataclasses.asdict``)."""

    path: Path
    step: int
    model_class: str
    model_config: dict | None
    train_config: dict | None
    history: list[dict] = dataclasses.field(repr=False)
    model_state: dict = dataclasses.field(repr=False)
    optimizer_state: dict | None = dataclasses.field(repr=False)
    rng_state: torch.Tensor | None = dataclasses.field(repr=False)
    extra: dict = dataclasses.field(repr=False)
    version: int = VERSION


def _flatten(d, prefix: str = "") -> dict:
    """Nested config -> {"parts.upper.granularities": 3, ...}: dicts by key, a list of (name, config) pairs
    (a PartTokenizers' ``parts``) by name, so a mismatch names the leaf that differs, not the whole list."""
    if isinstance(d, (list, tuple)) and d and all(isinstance(x, (list, tuple)) and len(x) == 2
                                                  and isinstance(x[0], str) for x in d):
        d = dict(d)
    if not isinstance(d, dict):
        return {prefix[:-1]: d}
    out = {}
    for k, v in d.items():
        if isinstance(v, (dict, list, tuple)) and v and (isinstance(v, dict) or isinstance(v[0], (list, tuple))):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _pack(state: dict) -> dict:
    """A state dict as one long tensor per dtype, with every entry's name, shape and dtype.

    ``torch.load`` rebuilds each tensor of a file in Python, and the M3G bundle has 1106 of them: a
    fresh ``generate`` process spent 0.37 s reading its checkpoint, 0.03-0.05 s packed (measured on this
    project's 2-core machine). The values are the same bytes; :func:`_unpack` cuts them back out."""
    names, shapes, dtypes, groups = [], [], [], {}
    for name, t in state.items():
        dtype = str(t.dtype).removeprefix("torch.")
        names.append(name)
        shapes.append(list(t.shape))
        dtypes.append(dtype)
        groups.setdefault(dtype, []).append(t.detach().reshape(-1))
    return {"packed": True, "names": names, "shapes": shapes, "dtypes": dtypes,
            "data": {d: torch.cat(ts) for d, ts in groups.items()}}


def _unpack(path: Path, stored) -> dict:
    """:func:`_pack`'s dict -> {name: tensor} (views into the long tensors); a version-1 file's plain state
    dict as it is. A packed dict that does not add up is an error naming the file."""
    if not (isinstance(stored, dict) and stored.get("packed") is True):
        return stored
    missing = [k for k in ("names", "shapes", "dtypes", "data") if k not in stored]
    if missing:
        raise DataError(path, "model_state", "packed tensors with their names, shapes and dtypes", f"no {missing}")
    state, offset = {}, dict.fromkeys(stored["data"], 0)
    for name, shape, dtype in zip(stored["names"], stored["shapes"], stored["dtypes"]):
        flat = stored["data"].get(dtype)
        n = int(np.prod(shape, dtype=np.int64))
        if flat is None or offset[dtype] + n > flat.numel():
            raise DataError(path, "model_state", f"packed tensors holding {name} ({dtype}, shape {shape})",
                            "fewer values" if flat is not None else f"no {dtype} data")
        state[name] = flat[offset[dtype]:offset[dtype] + n].view(shape)
        offset[dtype] += n
    if any(offset[d] != t.numel() for d, t in stored["data"].items()):
        raise DataError(path, "model_state", "packed tensors that add up to their entries", "values left over")
    return state


def weights_id(state: dict, prefix: str = "") -> str:
    """Which weights these are, by content: 12 hex digits of a SHA-256 over the names and bytes of the entries
    of ``state`` under ``prefix`` (prefix removed), in name order. Stored weights are not recomputed, so the
    id is the same on every CPU; a predictor's ``weights_id(state, "tokenizers.")`` is its tokenizer's id."""
    h = hashlib.sha256()
    for name in sorted(k for k in state if k.startswith(prefix)):
        h.update(name[len(prefix):].encode())
        h.update(state[name].detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:12]


def save_checkpoint(path: str | Path, model: nn.Module, optimizer: torch.optim.Optimizer | None, step: int,
                    history: list[dict], extra: dict | None = None, *,
                    train_config=None) -> Path:
    """Write one checkpoint atomically (a crash never leaves half a file). Returns the path.
    ``train_config``: the run's :class:`m3g_lite.train.TrainConfig`, kept so a resume can tell what changed.

    Everything in it is a tensor or a plain value, so it loads with
    ``weights_only=True`` (no arbitrary code runs when a student opens a file).
    ``extra``: more plain values to keep (e.g. normalisation statistics as lists).
    """
    path = Path(path)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "model_class": type(model).__name__,
        "model_config": _plain(getattr(model, "config", None)),
        "model_state": _pack(model.state_dict()),
        "optimizer_state": optimizer.state_dict() if optimizer is not None else None,
        "step": int(step),
        "train_config": _plain(train_config),
        "history": _plain(list(history)),
        "rng_state": torch.get_rng_state(),
        "extra": _plain(extra or {}),
    }
    with atomic_write(path, "wb") as f:
        torch.save(payload, f)
    return path


CHECKPOINT_FILE = "a torch checkpoint of tensors and plain values (m3g_lite.checkpoint.save_checkpoint)"


def _read(path: Path) -> dict:
    """``torch.load(weights_only=True)``, its failures in the project's words: a file that holds Python objects
    is refused whole (never torch's advice to load it with ``weights_only=False``, which would run its code)."""
    import pickle

    with machine_errors(path):
        with open(path, "rb") as f:
            magic = f.read(4)
        if magic != b"PK\x03\x04" and magic[:1] != b"\x80":  # neither torch's zip nor an older torch pickle
            raise DataError(path, "file", CHECKPOINT_FILE, f"a file starting {magic!r}, not a torch file")
        try:
            with warnings.catch_warnings():  # its notes on pickle protocols: the error below says what matters
                warnings.simplefilter("ignore", UserWarning)
                return torch.load(path, map_location="cpu", weights_only=True)
        except pickle.UnpicklingError:  # what weights_only raises for anything but tensors and plain values
            raise refused_pickle(path, "file", CHECKPOINT_FILE) from None
        except OSError:
            raise
        except Exception as e:  # a truncated zip, not a torch file at all, ...
            first = str(e).splitlines()[0] if str(e) else ""
            if "weights_only" in first or "unsafe" in first.lower():  # never print that advice
                raise refused_pickle(path, "file", CHECKPOINT_FILE) from None
            raise DataError(path, "file", CHECKPOINT_FILE, f"{type(e).__name__}: {first.split('. ')[0][:200]}") from None


def load_checkpoint(path: str | Path, model: nn.Module | None = None) -> Checkpoint:
    """Read a checkpoint; with ``model``, check it fits and load its weights into it.

    Raises DataError when the file is missing or unreadable, when the model's
    class differs, or when its ``config`` differs (naming every differing field).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file", "a checkpoint written by m3g_lite.checkpoint.save_checkpoint", "no such file")
    raw = _read(path)
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise DataError(path, "format", repr(FORMAT), repr(raw.get("format") if isinstance(raw, dict) else type(raw)))
    if int(raw.get("version", 0)) > VERSION:
        raise DataError(path, "version", f"<= {VERSION} (update m3g_lite to read it)", str(raw["version"]))
    ck = Checkpoint(path=path, step=int(raw["step"]), model_class=raw["model_class"],
                    model_config=raw["model_config"], train_config=raw["train_config"],
                    history=raw["history"], model_state=_unpack(path, raw["model_state"]),
                    optimizer_state=raw["optimizer_state"], rng_state=raw["rng_state"],
                    extra=raw["extra"], version=int(raw["version"]))
    if model is not None:
        fit_checkpoint(ck, model)
    return ck


def rewrite_weights(path: str | Path, model: nn.Module) -> Path:
    """Replace a checkpoint's weights and buffers with ``model``'s, keeping everything else it holds (step,
    history, optimizer, configs) as it was; atomically, like :func:`save_checkpoint`. For a value fitted
    after training (the face read-out's gains, m3g_lite.face_readout)."""
    path = Path(path)
    _check_fits(load_checkpoint(path), model)  # an m3g_lite checkpoint of this model, or a DataError naming it
    raw = _read(path)
    raw["model_state"] = _pack(model.state_dict())
    with atomic_write(path, "wb") as f:
        torch.save(raw, f)
    return path


def fit_checkpoint(ck: Checkpoint, model: nn.Module) -> nn.Module:
    """Check that a checkpoint already read fits ``model`` and load its weights into it (what
    ``load_checkpoint(path, model)`` does after reading; a caller that needs the stored config first to
    build the model reads the file once, not twice)."""
    _check_fits(ck, model)
    try:
        model.load_state_dict(ck.model_state)
    except RuntimeError as e:
        raise DataError(ck.path, "model_state", f"the parameters of {type(model).__name__}",
                        str(e).splitlines()[-1].strip()[:300]) from e
    return model


def _check_fits(ck: Checkpoint, model: nn.Module) -> None:
    if ck.model_class != type(model).__name__:
        raise DataError(ck.path, "model_class", type(model).__name__, ck.model_class)
    now = _plain(getattr(model, "config", None))
    if now is None or ck.model_config is None:
        return  # a model without a config: only the weights' shapes are checked (by load_state_dict)
    # A model whose config gained fields fills them in an older checkpoint's config (``upgrade_config``).
    stored = getattr(model, "upgrade_config", lambda c: c)(ck.model_config)
    want, have = _flatten(now), _flatten(stored)
    missing = object()
    diff = sorted(k for k in want.keys() | have.keys() if want.get(k, missing) != have.get(k, missing))
    if diff:
        def subtree(k, d):  # the shortest prefix of k that d has nothing under ("parts.hands" for a part)
            bits = k.split(".")
            return next(p for p in (".".join(bits[:i]) for i in range(1, len(bits) + 1))
                        if not any(q == p or q.startswith(p + ".") for q in d))

        def show(d, other):
            shown = []
            for k in diff:
                if k in d and k in other:
                    item = f"{k}={d[k]!r}"
                elif k in d:  # the other side lacks it: name the whole branch it lacks, once
                    item = f"{subtree(k, other)} present" if subtree(k, other) != k else f"{k}={d[k]!r}"
                else:
                    item = f"{subtree(k, d)} absent"
                shown += [item] if item not in shown else []
            return ", ".join(shown)
        raise DataError(ck.path, "config", f"{show(want, have)} (the model's config)", f"{show(have, want)} (the checkpoint's)")
