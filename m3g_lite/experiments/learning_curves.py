"""Learning curves of the token predictor (stage 2): is it under-trained? (issue 30)

The shipped predictors (``scripts/recipes/train_predictor.sh``) train 1000 steps of batch 32 at seed 0 on one
thread. :func:`run` trains the same recipe further (4000 steps by default, 4x) and, at each
step of :attr:`CurveConfig.eval_steps`, scores the model on the folder's **validation** split (the
``val`` clips of ``train_test_split.csv``, which neither training nor ``evaluate`` uses; the test
split is left alone) and appends one JSON line to :attr:`CurveConfig.results`:

- ``train_seconds``: cumulative wall-clock of the optimizer steps alone (``TrainResult.seconds``:
  no model building, no token cache, no evaluation). Measured on whatever else the machine runs:
  a busy machine stretches it;
- ``val_loss`` and its terms (``val_terms``: each part's CE and latent MSE,
  :func:`m3g_lite.train.validation_loss` on the validation windows);
- ``token_accuracy`` per part and series (:func:`m3g_lite.stage2.token_accuracy`) next to
  ``majority_accuracy``, the most frequent training token of that series
  (:func:`m3g_lite.stage2.majority_accuracy`), the floor a predictor that hears nothing reaches;
- from motion generated for the whole validation clips (:func:`m3g_lite.evaluate.generate_for`,
  ``evaluate``'s "M3G" row: default temperature and low-pass, at generation seeds
  :attr:`CurveConfig.gen_seeds`), every column of :func:`m3g_lite.evaluate.score`; face MSE, FGD
  (``checkpoints/feature_net.pt``) and Sync gap are lifted to the top level, each next to its
  references: the training-mean floor (:func:`m3g_lite.floors.training_mean`), the ground truth
  (its own Sync gap) and the tokenizer's own reconstruction (the ceiling of a perfect predictor).

Training is :func:`m3g_lite.train.train`, resumed from one checkpoint (weights, optimizer and RNG
state) under :attr:`CurveConfig.cache_dir` that is rewritten, atomically, at every evaluation step.
The data order is a function of (seed, step) and the checkpoint carries the RNG state, so the pieces
of training between evaluations make the same run as one uninterrupted call. A killed run restarts
where its checkpoint stopped; evaluations already in the results file are skipped.

The learning rate: :class:`m3g_lite.train.TrainConfig` has no schedule (Adam at a constant 3e-4), so
there is nothing to stretch or to continue, and step s of a 4000-step run is step s of any longer or
shorter run of the same seed: the 1000-step point is the shipped recipe's end point, and
``shipped_max_abs_diff`` says how close its weights are to the shipped checkpoint's (0 only on the
torch build and thread count that made it).
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import torch

from ..data import Beat2Folder, Windows
from ..errors import DataError
from ..evaluate import generate_for, score
from ..fileio import append_jsonl, read_jsonl
from ..floors import training_mean
from ..generate import FACE_READOUT
from ..smoothing import DECODE_SIGMA
from ..stage1 import tokenizers_from_checkpoint
from ..stage2 import (_build, checked_clip, ablation_config, majority_accuracy, predictor_data, token_accuracy,
                     TokenCache)
from ..tokenizer import token_sizes
from ..checkpoint import load_checkpoint, save_checkpoint
from ..train import TrainConfig, train, validation_loss

__all__ = ["CurveConfig", "ValidationSplit", "validation_split", "references", "evaluate_point", "run",
           "load", "best_step", "plot_curves"]

# The columns lifted out of evaluate.score to the top level of each line (the rest stay under "per_seed").
HEADLINE = {"MSE": "face_mse", "FGD": "fgd", "Sync gap": "sync_gap"}


@dataclasses.dataclass(frozen=True)
class CurveConfig:
    tokenizer: str = "checkpoints/tokenizer_mgvqvae.pt"  # stage 1 checkpoint, relative to the repository
    data: str = "data_samples"
    steps: int = 4000                                      # 4x the shipped predictors' 1000
    eval_steps: tuple[int, ...] = (0, 250, 500, 1000, 1500, 2000, 3000, 4000)
    batch_size: int = 32                                   # the shipped recipe (scripts/recipes/train_predictor.sh)
    seed: int = 0
    threads: int = 1
    gen_seeds: tuple[int, ...] = (0, 1)                    # generation seeds per evaluation
    results: str = "results/predictor_learning_curves.jsonl"
    cache_dir: str = ".cache/learning_curves"              # the resumable training checkpoints (gitignored)
    shipped: str | None = None                             # the shipped predictor of this recipe, compared at 1000

    def __post_init__(self):
        bad = [s for s in self.eval_steps if not 0 <= s <= self.steps]
        if bad or list(self.eval_steps) != sorted(set(self.eval_steps)):
            raise ValueError(f"CurveConfig.eval_steps must rise within 0..{self.steps}, got {self.eval_steps}")

    def train_config(self, steps: int) -> TrainConfig:
        # What `train-predictor --steps N --batch-size 32 --threads 1 --seed 0` builds, with N the next
        # evaluation step: steps only says where this call stops (TrainConfig has no lr schedule to stretch).
        return TrainConfig(steps=steps, batch_size=self.batch_size, seed=self.seed, threads=self.threads)


@dataclasses.dataclass
class ValidationSplit:
    ids: tuple[str, ...]
    clips: list          # whole clips, for generation
    windows: Windows     # non-overlapping windows, for the loss and the token accuracy
    wavs: list           # the clips' wav files (what evaluate.score reads the onsets from)


def validation_split(root, vocab) -> ValidationSplit:
    """The ``val`` clips of a BEAT2-layout folder, windowed as :func:`m3g_lite.stage2.predictor_data`
    windows its held-out clips (64 frames, or the shortest clip's whole coarsest tokens; no overlap)."""
    folder = Beat2Folder(root)
    ids = tuple(folder.ids("val"))
    if not ids:
        raise DataError(root, "train_test_split.csv", "clips of type val (the learning curves never score the test split)",
                        "none")
    clips = [checked_clip(folder.load(i)) for i in ids]
    m = token_sizes(4)[-1]  # 8 frames: whole tokens of every G up to 4, so G=4 and G=1 see the same windows
    length = max(m, min([64] + [len(c) for c in clips]) // m * m)
    return ValidationSplit(ids, clips, Windows(clips, length, length, vocab=vocab), [c.wav_path for c in clips])


def _finite(x):
    """NaN (a still body's correlation) -> None, so the line is plain JSON; recurses into dicts and lists."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def references(model, train_windows: Windows, val: ValidationSplit) -> dict:
    """What each evaluation is read against, computed once per tokenizer: every score column of the ground
    truth, the training-mean floor and the tokenizer's reconstruction, and the majority-class accuracy."""
    gt = [c.motion for c in val.clips]
    floor = training_mean([c.motion for c in train_windows.clips])
    rows = {"ground_truth": gt, "training_mean": [floor(m) for m in gt],
            "reconstruction": [model.tokenizers.reconstruct(m, sigma=DECODE_SIGMA) for m in gt]}
    out = {name: {k: v for k, v in score(gt, gen, val.wavs).items() if not k.endswith("_per_clip")}
           for name, gen in rows.items()}
    out["majority_accuracy"] = majority_accuracy(model, train_windows, val.windows)
    return out


def evaluate_point(model, val: ValidationSplit, refs: dict, gen_seeds, batch_size: int = 32) -> dict:
    """One evaluation of ``model`` on the validation split (see the module docstring for the fields)."""
    losses = validation_loss(model, val.windows, batch_size)
    gt = [c.motion for c in val.clips]
    per_seed = []
    for g in gen_seeds:
        gen = [generate_for(model, c, val.windows.vocab, g) for c in val.clips]
        per_seed.append({k: v for k, v in score(gt, gen, val.wavs).items() if not k.endswith("_per_clip")})
    columns = {k: [r[k] for r in per_seed] for k in per_seed[0]}
    out = {"val_loss": losses["loss"],
           "val_terms": {k: v for k, v in losses.items() if k.endswith("/ce") or k.endswith("/mse")},
           "token_accuracy": token_accuracy(model, val.windows),
           "majority_accuracy": refs["majority_accuracy"]}
    for col, key in HEADLINE.items():
        out[key] = float(np.mean(columns[col]))
        out[f"{key}_floor"] = refs["training_mean"][col]           # the training-mean pose and face, held still
        out[f"{key}_ground_truth"] = refs["ground_truth"][col]     # 0 for MSE and FGD; the target for Sync gap
        out[f"{key}_reconstruction"] = refs["reconstruction"][col]  # the tokenizer's own ceiling
    out["per_seed"] = columns
    return out


def _rel(path: Path, root: Path) -> str:
    """``path`` relative to the repository when it is inside it (results must not carry machine paths)."""
    return str(path.relative_to(root)) if path.is_relative_to(root) else str(path)


def _num(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


class _StoredOptimizer:
    """The one thing :func:`save_checkpoint` asks of an optimizer, for a state read back from a checkpoint."""

    def __init__(self, state: dict):
        self._state = state

    def state_dict(self) -> dict:
        return self._state


def _shipped_diff(model, path: Path) -> float | None:
    """Max |weight difference| of ``model``'s predictor against a shipped checkpoint (None when absent)."""
    if not path.exists():
        return None
    from ..stage2 import m3g_from_checkpoint

    shipped = m3g_from_checkpoint(path).state_dict()
    return max(float((v.float() - shipped[k].float()).abs().max()) for k, v in model.state_dict().items()
               if k.startswith("predictor.") and v.numel())


def run(cfg: CurveConfig, root: Path, log=print) -> list[dict]:
    """Train and evaluate one (tokenizer, seed) at every step of ``cfg.eval_steps`` not yet in ``cfg.results``
    (paths relative to ``root``, the repository); returns the lines it appended."""
    torch.set_num_threads(cfg.threads)
    results, tok_path = root / cfg.results, root / cfg.tokenizer
    ck_path = root / cfg.cache_dir / f"{Path(cfg.tokenizer).stem}_seed{cfg.seed}.pt"
    key = (cfg.tokenizer, cfg.seed)
    done = {r["step"] for r in read_jsonl(results) if (r.get("tokenizer"), r.get("seed")) == key}
    todo = [s for s in cfg.eval_steps if s not in done]
    if not todo:
        log(f"{cfg.tokenizer} seed {cfg.seed}: every evaluation is in {cfg.results}")
        return []
    at = load_checkpoint(ck_path).step if ck_path.exists() else 0
    if todo[0] < at:
        raise DataError(ck_path, "step", f"at most step {todo[0]} (an evaluation still to do)",
                        f"{at}: delete the checkpoint to retrain from 0")
    data = predictor_data(root / cfg.data)
    val = validation_split(root / cfg.data, data.train.vocab)
    tokenizers = tokenizers_from_checkpoint(tok_path)  # before the seed: building them draws random numbers
    torch.manual_seed(cfg.seed)  # as stage2.train_predictor: the fresh model is the shipped run's step 0
    model = _build(tokenizers, ablation_config("full"), data).fit_stats(data.train)
    cache = TokenCache(data.train, model)
    if at:  # resumed: the weights of the last evaluation step (train() below resumes from the same file)
        load_checkpoint(ck_path, model)
    refs = references(model, data.train, val)
    G = model.config.predictor.granularities
    log(f"{cfg.tokenizer} (G={G}) seed {cfg.seed}: {data.how}; validation {len(val.clips)} clips "
        f"({sum(len(c) for c in val.clips) / 30:.0f} s), {len(val.windows)} windows; to evaluate at {todo}")
    seconds = load_checkpoint(ck_path).extra.get("train_seconds") if ck_path.exists() else 0.0
    if seconds is None:  # killed between train()'s save and the rewrite below: that piece's time is lost
        log(f"  {ck_path.name} holds no training time: train_seconds will be null from here on")
    lines = []
    for step in todo:
        if step > at:
            res = train(model, cache, None, cfg.train_config(step), checkpoint=ck_path, progress=False)
            at = res.steps_done
            seconds = None if seconds is None else seconds + res.seconds
            # Rewritten with the cumulative training time (train() saved it without): atomically, as every save.
            ck = load_checkpoint(ck_path)
            torch.set_rng_state(ck.rng_state)  # the state train() saved, not whatever came after
            save_checkpoint(ck_path, model, _StoredOptimizer(ck.optimizer_state), ck.step, ck.history,
                            extra={"train_seconds": seconds}, train_config=cfg.train_config(step))
        snapshot = None
        if step:  # the weights alone, kept per evaluation step for later diagnosis (the resume file moves on)
            snapshot = ck_path.with_name(f"{ck_path.stem}_step{step}.pt")
            save_checkpoint(snapshot, model, None, step, [], extra={"train_seconds": seconds},
                            train_config=cfg.train_config(step))
        t0 = time.perf_counter()
        line = {"tokenizer": cfg.tokenizer, "G": G, "seed": cfg.seed, "step": step, "train_seconds": seconds,
                "threads": cfg.threads, "batch_size": cfg.batch_size, "lr": cfg.train_config(step).lr,
                "lr_schedule": "constant", "split": "val", "val_clips": list(val.ids), "gen_seeds": list(cfg.gen_seeds),
                "decode_sigma": DECODE_SIGMA, "checkpoint": _rel(snapshot, root) if snapshot else None,
                # how the face was decoded (m3g_lite.generate.FACE_READOUT; lines without it: "tokens", the read-out
                # before it became "expected"): face MSE is comparable only between lines of one read-out
                "face_readout": FACE_READOUT,
                **evaluate_point(model, val, refs, cfg.gen_seeds, cfg.batch_size)}
        if cfg.shipped and step == 1000:
            line["shipped"] = cfg.shipped
            line["shipped_max_abs_diff"] = _shipped_diff(model, root / cfg.shipped)
        line["eval_seconds"] = round(time.perf_counter() - t0, 1)
        line = _finite(line)
        append_jsonl(results, [line])
        lines.append(line)
        log(f"  step {step}: {_num(seconds)} s training, val loss {_num(line['val_loss'])}, face MSE "
            f"{_num(line['face_mse'])} (floor {_num(line['face_mse_floor'])}), FGD {_num(line['fgd'])}, Sync gap "
            f"{_num(line['sync_gap'])} (ground truth {_num(line['sync_gap_ground_truth'])}); evaluated in "
            f"{line['eval_seconds']} s")
    return lines


# ---- reading the curves back (notebook 06) -------------------------------------------------------------

def load(path) -> dict[int, list[dict]]:
    """{G: its lines of a learning-curves file, sorted by step} (one training seed per G, as run writes)."""
    curves: dict[int, list[dict]] = {}
    for r in read_jsonl(path):
        curves.setdefault(int(r["G"]), []).append(r)
    return {g: sorted(rs, key=lambda r: r["step"]) for g, rs in sorted(curves.items(), reverse=True)}


def best_step(rows: list[dict], key: str = "val_loss") -> int:
    """The step of the lowest ``key`` among ``rows`` (steps > 0: the untrained model is no candidate)."""
    trained = [r for r in rows if r["step"] > 0 and r.get(key) is not None]
    return min(trained, key=lambda r: r[key])["step"]


def plot_curves(curves: dict[int, list[dict]], x: str = "step", axes=None):
    """Validation loss, face MSE, FGD and Sync gap of each G against ``x`` ("step" or "train_seconds"), with each
    line's references dashed (the floor's face MSE, the ground truth's Sync gap). Face MSE is drawn only for the
    lines read out as expected codes (``face_readout``; earlier lines decoded the face's tokens). Returns the figure."""
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(1, 4, figsize=(13, 2.8))
    fig = axes[0].figure
    panels = [("val_loss", "validation loss", None), ("face_mse", "face MSE", "face_mse_floor"),
              ("fgd", "FGD", None), ("sync_gap", "Sync gap", "sync_gap_ground_truth")]
    for g, rows in curves.items():
        for ax, (key, title, ref) in zip(axes, panels):
            use = [r for r in rows if key != "face_mse" or r.get("face_readout") == "expected"]
            line, = ax.plot([r[x] for r in use], [r[key] for r in use], "o-", ms=3, label=f"G={g}")
            if ref is not None and use:
                ax.axhline(use[-1][ref], color=line.get_color(), ls="--", lw=0.8)
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("optimizer step" if x == "step" else "training seconds (1 thread)", fontsize=8)
    axes[2].set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig
