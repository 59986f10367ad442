"""One training loop for every model of the course, with checkpoints and resume.

The M3G paper trains two models (the MGVQ-VAE with Eq. 7, the token predictor
with Eq. 17) and gives no recipe beyond the losses; the recipe here follows
EMAGE's released training code (PantoMatrix repository): Adam, lr 3e-4,
batches of 64 windows.

A model of the course is any ``nn.Module`` with

* ``loss(batch) -> LossOutput``: ``total`` (a scalar tensor to minimise) and
  ``terms`` (named numbers to log: the parts of the loss, codebook usage, ...);
* ``config``: its frozen dataclass config, stored in every checkpoint so a
  checkpoint is never loaded into a model of another shape or recipe.

:func:`train` runs the loop; :func:`save_checkpoint` / :func:`load_checkpoint`
write and read the one checkpoint format; :func:`load_or_train` is what a
notebook calls: load the shipped checkpoint when it fits, else train on the CPU.

Data: a map-style dataset (``len`` and ``[i]``) of dict items holding numpy
arrays, tensors, numbers or strings, e.g. :class:`m3g_lite.data.Windows`;
:func:`collate` stacks B items into one batch dict.

Reproducibility: at a fixed seed and thread count (:mod:`m3g_lite.runtime`) two runs give
bit-identical loss histories, and an interrupted run resumed from its
checkpoint ends where the uninterrupted one does: the data order is a pure
function of (seed, step) and the checkpoint stores torch's RNG state.

Several processes (all of BEAT2, several GPUs): started by ``torchrun``, which
sets ``WORLD_SIZE`` / ``RANK`` / ``LOCAL_RANK``, :func:`train` runs under
PyTorch's DistributedDataParallel with no change to the calling code (the
``train-*`` verbs work as they are). Backend gloo on CPU, nccl on GPU (each
process on ``cuda:LOCAL_RANK``). Every process draws the same global batch of
``batch_size`` windows and computes on its own shard, items ``rank::world``
(so ``batch_size`` must be a multiple of the number of processes); DDP averages
the gradients, which makes a step the same as one process's step on the whole
batch, up to the order of floating-point sums (tested). Only rank 0 validates,
logs (the training terms of its own shard) and writes the checkpoint.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Callable, Iterator, NamedTuple

import numpy as np
import torch
from torch import nn

from .bounds import SEED, THREADS, Number, Whole
from .errors import DataError
from .fileio import atomic_write, machine_errors, refused_pickle, writer_lock
from .fileio import to_plain as _plain
from .checkpoint import Checkpoint, fit_checkpoint, load_checkpoint, save_checkpoint
from .losses import LossOutput

__all__ = ["TrainConfig", "LossOutput", "TrainResult", "train", "validation_loss", "collate", "distributed", "epoch_batches",
           "load_or_train"]


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    steps: int = 1000                # optimizer steps in total (a resumed run continues up to this)
    batch_size: int = 64             # windows per step, EMAGE's 64 (its training code)
    lr: float = 3e-4                 # EMAGE's Adam learning rate (the paper gives none)
    weight_decay: float = 0.0        # 0 makes AdamW plain Adam, as EMAGE
    grad_clip: float | None = 1.0    # max global grad norm, None = off; our safety net, the paper is silent
    val_every: int = 100             # steps between validation passes (when val_data is given)
    log_every: int = 50              # steps between history entries (mean of the terms since the last one)
    save_every: int = 0              # steps between saves, 0 = only at the end; a multiple of log_every resumes exactly
    seed: int = 0                    # seeds torch (model randomness) and the data order
    threads: int = 2                 # torch CPU threads: results are bit-reproducible only at a fixed count
    device: str = "auto"             # "auto": cuda when available, else cpu; the model comes back on the cpu

    def __post_init__(self):  # the command line's ranges (m3g_lite.bounds), with the same words
        for name, bound in (("steps", Whole(0)), ("batch_size", Whole(1)), ("val_every", Whole(1)),
                            ("log_every", Whole(1)), ("save_every", Whole(0)), ("seed", SEED), ("threads", THREADS)):
            bound.check(f"TrainConfig.{name}", getattr(self, name))
        Number(0, 1, lo_open=True).check("TrainConfig.lr", self.lr)


class TrainResult(NamedTuple):
    history: list[dict]        # [{"step", "loss", <terms>..., "val_loss", "val_<terms>"...}, ...]
    steps_done: int            # the step the model is at (== cfg.steps unless interrupted)
    seconds: float             # wall time of this call (0 when nothing was left to train)
    checkpoint: Path | None    # where the final state was saved, if anywhere
    steps_run: int = 0         # the steps this call ran (steps_done minus where a resumed run started)


# ---- data -------------------------------------------------------------------------------

def collate(items: list[dict]) -> dict:
    """Stack B dict items into one batch: arrays -> (B, ...) tensors, ints -> (B,) int64,
    floats -> (B,) float32, anything else (clip ids) -> a list."""
    batch = {}
    for key, first in items[0].items():
        values = [item[key] for item in items]
        if isinstance(first, torch.Tensor):
            batch[key] = torch.stack(values)
        elif isinstance(first, np.ndarray):
            batch[key] = torch.from_numpy(np.stack(values))
        elif isinstance(first, (bool, int, np.integer)):
            batch[key] = torch.tensor([int(v) for v in values], dtype=torch.int64)
        elif isinstance(first, (float, np.floating)):
            batch[key] = torch.tensor([float(v) for v in values], dtype=torch.float32)
        else:
            batch[key] = values
    return batch


def epoch_batches(n: int, batch_size: int, seed: int, start_step: int = 0) -> Iterator[torch.Tensor]:
    """Endless index batches over ``n`` items: a fresh permutation per epoch, from ``seed`` alone.

    The ragged tail of an epoch is dropped (every step sees a full batch; with
    fewer than ``batch_size`` items one batch holds them all). The sequence
    depends only on (n, batch_size, seed), so a resumed run skips to
    ``start_step`` and sees exactly the batches the uninterrupted run would.
    """
    g = torch.Generator().manual_seed(seed)  # its own generator: the model's RNG use cannot shift the data order
    per_epoch = max(1, n // batch_size)
    epoch, skip = divmod(start_step, per_epoch)
    for _ in range(epoch):
        torch.randperm(n, generator=g)  # replay the finished epochs' draws
    while True:
        perm = torch.randperm(n, generator=g)
        for b in range(skip, per_epoch):
            yield perm[b * batch_size:(b + 1) * batch_size]
        skip = 0


def _to(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


def _number(v) -> float:
    return float(v.detach()) if isinstance(v, torch.Tensor) else float(v)


def _device(model: nn.Module) -> torch.device:
    p = next(model.parameters(), None)
    return p.device if p is not None else torch.device("cpu")


# ---- progress -----------------------------------------------------------------------------

def _in_notebook() -> bool:
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    return type(shell).__name__ == "ZMQInteractiveShell"


def show_progress(progress: bool | None = None) -> bool:
    """Whether to draw a progress bar. None = auto: on in a notebook or a terminal, off where tqdm's own
    switch says so (``TQDM_DISABLE=1``: the Makefile's test and refresh targets set it, so no bar lands
    in logs or in nbval's stored outputs) and where stdout is neither (a pipe, pytest's capture)."""
    if progress is not None:
        return progress
    if os.environ.get("TQDM_DISABLE", "").strip().lower() not in ("", "0", "false"):
        return False
    return _in_notebook() or sys.stdout.isatty()


def _shown(path: Path) -> str:
    """``path`` relative to the current directory: notebook outputs must not carry machine paths."""
    try:
        return os.path.relpath(path)
    except ValueError:  # another drive on Windows
        return str(path)


# ---- the loop -------------------------------------------------------------------------------

class _Distributed(NamedTuple):
    rank: int
    world: int
    local_rank: int


def distributed(cuda: bool = True) -> _Distributed | None:
    """The torchrun environment, with the process group initialised (nccl when ``cuda`` and a GPU is
    there, else gloo); None for a single process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return None
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if cuda and torch.cuda.is_available() else "gloo")
    return _Distributed(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", "0")))


class _LossModule(nn.Module):
    """DDP synchronises gradients of what runs in its ``forward``: the model's ``loss`` is that here."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, batch: dict):
        out = self.model.loss(batch)
        return out.total, out.terms


def _check_model(model: nn.Module) -> None:
    if not callable(getattr(model, "loss", None)):
        raise TypeError(f"{type(model).__name__} has no loss(batch) -> LossOutput method: train() cannot train it")


@torch.no_grad()
def validation_loss(model: nn.Module, data, batch_size: int = 64) -> dict[str, float]:
    """Mean of ``loss`` and every term over ``data`` (in order, eval mode), weighted by batch size.

    torch's RNG state is put back afterwards, so validating does not change the
    training run that follows.
    """
    was_training, rng = model.training, torch.get_rng_state()
    model.eval()
    sums: dict[str, float] = {}
    device = _device(model)
    for s in range(0, len(data), batch_size):
        items = [data[i] for i in range(s, min(s + batch_size, len(data)))]
        out = model.loss(_to(collate(items), device))
        for k, v in {"loss": out.total, **out.terms}.items():
            sums[k] = sums.get(k, 0.0) + _number(v) * len(items)
    model.train(was_training)
    torch.set_rng_state(rng)
    return {k: v / len(data) for k, v in sums.items()}


def train(model: nn.Module, train_data, val_data=None, cfg: TrainConfig = TrainConfig(),
          checkpoint: str | Path | None = None, resume: bool = True,
          progress: bool | None = None) -> TrainResult:
    """Train ``model`` with AdamW for ``cfg.steps`` steps; return the history.

    checkpoint: where to save (at the end, every ``cfg.save_every`` steps, and
    on Ctrl-C). When it exists and ``resume`` is true, training continues from
    its step, weights, optimizer state and RNG state (its config must match the
    model's). The model is left in eval mode.
    """
    _check_model(model)
    if len(train_data) == 0:
        raise ValueError("train(): train_data is empty")
    torch.set_num_threads(cfg.threads)
    dd = distributed(cuda=cfg.device != "cpu")
    if dd is not None:
        if cfg.batch_size % dd.world:
            raise ValueError(f"train(): batch_size {cfg.batch_size} must be a multiple of the {dd.world} processes")
        if torch.cuda.is_available() and cfg.device != "cpu":
            torch.cuda.set_device(dd.local_rank)
            model.to(f"cuda:{dd.local_rank}")
    else:
        model.to(_resolve_device(cfg.device))
    params = [p for p in model.parameters() if p.requires_grad]
    # A parameter may carry lr_scale (m3g_lite.tcn's "compensated-step" convs): its own group, lr x lr_scale.
    scales = sorted({getattr(p, "lr_scale", 1.0) for p in params})
    groups = [{"params": [p for p in params if getattr(p, "lr_scale", 1.0) == s], "lr": cfg.lr * s} for s in scales]
    # fused: one kernel for all parameters instead of a few per tensor (the MGVQ-VAE has ~500 small ones):
    # measured 20 -> 2.6 ms per step on the CPU, same update to ~1e-8.
    opt = torch.optim.AdamW(groups, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    checkpoint = Path(checkpoint) if checkpoint is not None else None
    rank0 = dd is None or dd.rank == 0
    # One writer per checkpoint: a second training into the same file is refused (naming the one that holds
    # it), not run alongside, where each would overwrite the other's saves. Temporary files of a killed save
    # are removed while the lock is held.
    with writer_lock(checkpoint) if checkpoint is not None and rank0 else contextlib.nullcontext():
        return _train(model, train_data, val_data, cfg, checkpoint, resume, progress, dd, opt, params, rank0)


def _train(model, train_data, val_data, cfg, checkpoint, resume, progress, dd, opt, params, rank0) -> TrainResult:
    """:func:`train` after the optimizer is built and the checkpoint is held."""
    step, history = 0, []
    if checkpoint is not None and resume and checkpoint.exists():
        ck = load_checkpoint(checkpoint, model)  # checks the config, loads the weights
        if ck.optimizer_state is not None:
            opt.load_state_dict(ck.optimizer_state)
        if ck.rng_state is not None:
            torch.set_rng_state(ck.rng_state)
        step, history = ck.step, list(ck.history)
        _warn_recipe_change(ck, cfg)
        if step >= cfg.steps:
            model.eval()
            return TrainResult(history, step, 0.0, checkpoint)
    else:
        torch.manual_seed(cfg.seed)

    def save() -> None:
        if checkpoint is not None and rank0:
            try:
                save_checkpoint(checkpoint, model, opt, step, history, train_config=cfg)
            except DataError as e:  # a full disk: say what is lost, and that the file holds its last save
                raise DataError(e.path, e.field, e.expected, f"{e.got}; step {step} was not saved (the file, if "
                                "any, holds the last save: free room and run again to resume from it)") from None

    from tqdm.auto import tqdm  # imported here: tqdm.auto loads ipywidgets in a notebook

    bar = tqdm(total=cfg.steps, initial=step, desc=f"training {type(model).__name__}",
               disable=not (show_progress(progress) and rank0), leave=True)
    batches = epoch_batches(len(train_data), cfg.batch_size, cfg.seed, start_step=step)
    device, sums, n_sums = _device(model), {}, 0
    if dd is not None:  # DDP broadcasts rank 0's weights now and averages gradients in backward
        from torch.nn.parallel import DistributedDataParallel

        ddp = DistributedDataParallel(_LossModule(model))
        step_loss = ddp
    else:
        step_loss = _LossModule(model)
    start, first_step = time.perf_counter(), step
    model.train()
    try:
        while step < cfg.steps:
            idx = next(batches)
            if dd is not None:
                idx = idx[dd.rank::dd.world]  # this process's shard of the global batch
            batch = _to(collate([train_data[int(i)] for i in idx]), device)
            total, terms = step_loss(batch)
            out = LossOutput(total, terms)
            opt.zero_grad(set_to_none=True)
            out.total.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
            opt.step()
            step += 1
            for k, v in {"loss": out.total, **out.terms}.items():
                sums[k] = sums.get(k, 0.0) + _number(v)
            n_sums += 1
            bar.update(1)
            validate = rank0 and val_data is not None and (step % cfg.val_every == 0 or step == cfg.steps)
            if step % cfg.log_every == 0 or validate or step == cfg.steps:
                entry = {"step": step, **{k: v / n_sums for k, v in sums.items()}}
                if validate:
                    entry.update({f"val_{k}": v for k, v in validation_loss(model, val_data, cfg.batch_size).items()})
                history.append(entry)
                sums, n_sums = {}, 0
                bar.set_postfix({k: f"{entry[k]:.4g}" for k in ("loss", "val_loss") if k in entry})
            if cfg.save_every and step % cfg.save_every == 0 and step < cfg.steps:
                save()
    except KeyboardInterrupt:
        save()  # a notebook user's Ctrl-C keeps the progress: train() again resumes here
        if checkpoint is not None:
            print(f"interrupted at step {step}: saved {_shown(checkpoint)}")
        raise
    finally:
        bar.close()
    seconds = time.perf_counter() - start
    save()
    if dd is not None:
        import torch.distributed as dist

        dist.barrier()  # the checkpoint is complete before any process goes on
    model.cpu().eval()  # evaluation, generation and notebooks run on the cpu
    return TrainResult(history, step, seconds, checkpoint, step - first_step)


def _resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError(f"TrainConfig.device={name!r}, but torch sees no CUDA device")
    return torch.device(name)


def _warn_recipe_change(ck: Checkpoint, cfg: TrainConfig) -> None:
    """Resuming with another seed or batch size is allowed but no longer reproduces one run."""
    stored = ck.train_config or {}
    now = _plain(cfg)
    changed = [k for k in now if k not in ("steps", "val_every", "log_every", "save_every", "device") and k in stored
               and stored[k] != now[k]]
    if changed:
        warnings.warn(f"resuming {_shown(ck.path)} with a changed TrainConfig: "
                      + ", ".join(f"{k} {stored[k]} -> {now[k]}" for k in changed), stacklevel=4)  # train's caller


def load_or_train(make_model: Callable[[], nn.Module], checkpoint_path: str | Path, train_data=None,
                  val_data=None, cfg: TrainConfig = TrainConfig(), *,
                  train_fn: Callable[[nn.Module], TrainResult] | None = None,
                  progress: bool | None = None) -> tuple[nn.Module, TrainResult | Checkpoint]:
    """A notebook's one call: load the checkpoint when it fits the model, else train and save it.

    ``make_model`` is called after seeding torch with ``cfg.seed``, so a fresh
    model is the same on every machine. Training is ``train(model, train_data,
    val_data, cfg)``, or ``train_fn(model)`` for a custom loop. A checkpoint that
    fits but stopped before ``cfg.steps`` (an interrupted run) is resumed. One
    printed line says which happened. Returns (model in eval mode, what was
    loaded or the training result).
    """
    path = Path(checkpoint_path)
    shown = _shown(path)

    def fresh() -> nn.Module:
        torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        return make_model()

    model = fresh()
    what = f"training {cfg.steps} steps" if train_fn is None else "training"
    can_train = train_fn is not None or train_data is not None
    resume = False
    if path.exists():
        try:
            ck = load_checkpoint(path, model)
        except DataError as e:
            if not can_train:
                raise
            print(f"checkpoint {shown} does not fit the model ({e.field}): {what}")
            model = fresh()  # a failed load_state_dict may have copied some tensors already
        else:
            if train_fn is not None or not can_train or ck.step >= cfg.steps:
                print(f"loaded checkpoint {shown} ({ck.step} steps)")
                model.eval()
                return model, ck
            print(f"resuming checkpoint {shown} at step {ck.step}: training to {cfg.steps} steps")
            resume = True
    elif not can_train:
        raise DataError(path, "file", "a checkpoint (or training data to make one)", "no such file")
    else:
        print(f"no checkpoint at {shown}: {what}")
    if train_fn is not None:
        result = train_fn(model)
        if result.checkpoint is None or Path(result.checkpoint).resolve() != path.resolve():
            save_checkpoint(path, model, None, result.steps_done, result.history)  # no optimizer: cannot resume
            result = result._replace(checkpoint=path)
    else:
        result = train(model, train_data, val_data, cfg, checkpoint=path, resume=resume, progress=progress)
    model.eval()
    return model, result
