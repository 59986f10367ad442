"""Floors: trivial reconstructions that need no tokenizer, printed under every results table.

A JRMSE of 4.6e-3 on the face means nothing by itself. Next to the JRMSE of
"the same face held still for the whole clip" it means a lot: if the two are
equal, the face tokenizer has learnt nothing, and the face column cannot rank
variants on this corpus. A *floor* is such a trivial "reconstruction" of a
held-out clip. Each returns a :class:`~m3g_lite.motion.Motion` of the clip's
length, so :func:`m3g_lite.metrics.jrmse` and the generation metrics score it
exactly as they score a tokenizer or a predictor.

The floors of the reconstruction tables (:func:`floor_table`):

    training mean        the training set's mean pose and face, held still
    clip mean (oracle)   the clip's OWN mean pose and face, held still (it has seen the clip)
    no translation       the clip itself, but standing at its first frame's position
    k-means of frames    every frame replaced by the nearest of K single training frames
                         (per part): a VQ without a network and without time context

and, for the generation table (:mod:`m3g_lite.evaluate`),
:func:`mean_pose_motion`, the training-mean pose held still: it has no
diversity, no beats and the average face, the floor of FGD, Diversity, BC,
face MSE and LVD; and :func:`ridge_from_audio` (in :mod:`m3g_lite.ridge`, here
for one import), the learned floor: a ridge regression from the audio columns
the predictor reads to the pose and face, the cheapest model that hears the speech.

Choices the course makes (each commented where it is made):

- The mean of a joint's rotations is the mean of its Rot6D values (the
  representation JRMSE is taken in) projected back onto a rotation by
  Gram-Schmidt. The raw mean would score a little lower, but it is not a
  rotation, so no Motion can hold it.
- The pose floors (training mean, clip mean, k-means) hold the translation at
  the clip's first frame, so their "global" column is that of "no translation":
  they are floors of the pose and the face, not of the position.
- k-means runs on the raw (unnormalised) channels JRMSE reads, so its objective
  on the training frames is the metric itself, with the course's own quantizer
  (:meth:`m3g_lite.quantize.VectorQuantizer.init_from_data`, ``init="kmeans"``).

Shapes: T frames, J = 55 joints, C channels of a part, K codebook size, N frames.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
import torch

from .metrics import PAPER_SCALE, TABLE_PARTS, jrmse
from .motion import N_EXPRESSIONS, PART_NAMES, Motion
from .quantize import QuantizerConfig, VectorQuantizer
from .runtime import approx
from .rotations import axis_angle_to_rot6d, rot6d_to_axis_angle
from .skeleton import NUM_JOINTS, PARTS
from .ridge import RIDGE_NAME, RidgeFloor, ridge_from_audio

__all__ = ["Floor", "training_mean", "clip_mean", "no_translation", "kmeans_frames", "mean_pose_motion",
           "floor_table", "format_floor_rows", "flag_columns", "best_model_scores",
           "ridge_from_audio", "RidgeFloor", "RIDGE_NAME", "ORACLE_MARK", "KMEANS_ITERS", "TABLE_PARTS"]

POSE_PARTS = PART_NAMES  # the parts that have a tokenizer
KMEANS_NAME = "k-means of frames"  # the floor that is a real (context-free) quantizer, see kmeans_frames
ORACLE_MARK = "(oracle)"   # a floor whose name ends so has seen the clip it reconstructs
KMEANS_ITERS = 25          # Lloyd steps, a fixed number (not "until converged"): on data_samples the training
                           # error is then within 0.5 % of 40 steps', and all four parts fit in ~1.5 s


@dataclasses.dataclass(frozen=True)
class Floor:
    """A named trivial reconstruction: ``floor(motion)`` is a Motion of the same length as ``motion``."""

    name: str
    reconstruct: Callable[[Motion], Motion]  # the clip -> its floor "reconstruction"
    oracle: bool = False                     # True if it reads more of the clip than its first position

    def __call__(self, motion: Motion) -> Motion:
        _check_clip(motion, f"{self.name}: motion")
        return self.reconstruct(motion)


# ---- input checks ---------------------------------------------------------------------------------

def _check_clip(motion, what: str) -> None:
    if not isinstance(motion, Motion):
        raise ValueError(f"{what}: expected a Motion, got {type(motion).__name__}")
    if len(motion) == 0:
        raise ValueError(f"{what}: expected a clip of at least 1 frame, got 0 frames")


def _check_clips(motions: Iterable[Motion], what: str) -> list[Motion]:
    motions = list(motions)
    if not motions:
        raise ValueError(f"{what}: expected at least one Motion clip, got none")
    for i, m in enumerate(motions):
        _check_clip(m, f"{what}[{i}]")
    return motions


def _check_parts(parts, allowed: Sequence[str], what: str) -> tuple[str, ...]:
    parts = (parts,) if isinstance(parts, str) else tuple(parts)
    bad = [p for p in parts if p not in allowed]
    if not parts or bad:
        raise ValueError(f"{what}: expected one or more of {list(allowed)}, got {list(parts)}")
    return parts


# ---- mean pose floors -----------------------------------------------------------------------------

def _mean_pose(motions: list[Motion]) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3) axis-angle mean rotation of every joint and (100,) mean expressions, over all frames."""
    rot_sum, expr_sum, n = np.zeros((NUM_JOINTS, 6)), np.zeros(N_EXPRESSIONS), 0
    for m in motions:
        rot_sum += axis_angle_to_rot6d(m.poses.astype(np.float64)).sum(0)  # (T, J, 6) summed over frames
        expr_sum += m.expressions.astype(np.float64).sum(0)
        n += len(m)
    # The raw Rot6D mean has rows shorter than 1 and not orthogonal: rot6d_to_axis_angle goes
    # through Gram-Schmidt (rotations.rot6d_to_matrix), which projects it back onto a rotation.
    return rot6d_to_axis_angle(rot_sum / n), expr_sum / n


def _held(motion: Motion, pose: np.ndarray, expressions: np.ndarray) -> Motion:
    """``pose`` (J, 3) and ``expressions`` (100,) held still for the clip's length, at its first position."""
    T = len(motion)
    return dataclasses.replace(motion, poses=np.broadcast_to(pose, (T, NUM_JOINTS, 3)).copy(),
                               expressions=np.broadcast_to(expressions, (T, N_EXPRESSIONS)).copy(),
                               trans=np.repeat(motion.trans[:1], T, axis=0))


def training_mean(train_motions: Iterable[Motion]) -> Floor:
    """Every clip becomes the training set's mean pose and mean face, held still at its first position.

    A tokenizer that does not beat this row has not learnt to follow the clip at all.
    """
    pose, expr = _mean_pose(_check_clips(train_motions, "training_mean: train_motions"))
    return Floor("training mean", lambda m: _held(m, pose, expr))


def clip_mean() -> Floor:
    """Every clip becomes its OWN mean pose and face, held still at its first position.

    An oracle: it has seen the whole clip it reconstructs, which no tokenizer's
    code of one frame has. It shows how much of a column is the clip's average
    posture (what the speaker stands like) rather than its movement; it is
    printed for that, and :func:`flag_columns` never compares a model with it.
    """
    return Floor("clip mean " + ORACLE_MARK, lambda m: _held(m, *_mean_pose([m])), oracle=True)


def no_translation() -> Floor:
    """The clip exactly as it is, except that it stands at its first frame's position.

    The floor of the "global" column: a tokenizer's translation must beat
    standing still. Its pose columns are 0: the pose is copied, not reconstructed.
    """
    return Floor("no translation", lambda m: dataclasses.replace(m, trans=np.repeat(m.trans[:1], len(m), axis=0)))


def mean_pose_motion(train_motions: Iterable[Motion], T: int, start_trans=None) -> Motion:
    """The training-mean pose and face held still for ``T`` frames at ``start_trans`` (3,), default the origin.

    The generation table's floor: no movement (Diversity 0, no motion beats for
    BC), the average face (face MSE / LVD of a face that never moves), and the
    FGD of a set of statues.
    """
    if not isinstance(T, (int, np.integer)) or T < 1:
        raise ValueError(f"mean_pose_motion: T must be a whole number of frames >= 1, got {T!r}")
    pose, expr = _mean_pose(_check_clips(train_motions, "mean_pose_motion: train_motions"))
    start = np.zeros(3) if start_trans is None else np.asarray(start_trans, np.float64).reshape(3)
    return Motion(np.broadcast_to(pose, (T, NUM_JOINTS, 3)), np.broadcast_to(expr, (T, N_EXPRESSIONS)),
                  np.broadcast_to(start, (T, 3)))


# ---- k-means of single frames ---------------------------------------------------------------------

def _channels(motion: Motion, part: str) -> torch.Tensor:
    """(T, C) float64: the channels JRMSE reads for ``part`` (its joints' Rot6D; face: jaw Rot6D + expressions)."""
    rot = axis_angle_to_rot6d(motion.poses[:, list(PARTS[part])].astype(np.float64))  # (T, J_part, 6)
    x = rot.reshape(len(motion), -1)
    if part == "face":
        x = np.concatenate([x, motion.expressions.astype(np.float64)], axis=1)  # the same order as part_features
    return torch.from_numpy(x)


def _fit_codebook(z: torch.Tensor, K: int, seed: int) -> VectorQuantizer:
    """The course's quantizer, its codebook placed by k-means on the frames z (N, C)."""
    distinct = torch.unique(z, dim=0)
    # Seeded here, without moving the caller's random state (building a quantizer draws its start codebook).
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        if len(distinct) <= K:
            # No more distinct frames than codes: every frame is its own centroid (k-means' exact optimum,
            # error 0). The quantizer's own init would draw K frames with repetition and miss some.
            vq = VectorQuantizer(QuantizerConfig(codebook_size=len(distinct), dim=z.shape[1])).double()
            vq.codebook.data.copy_(distinct)
        else:
            cfg = QuantizerConfig(codebook_size=K, dim=z.shape[1], init="kmeans", kmeans_iters=KMEANS_ITERS)
            # float64: the nearest-code search of a frame that IS a code must return that code, not a tie.
            vq = VectorQuantizer(cfg).double()
            vq.init_from_data(z, "kmeans")  # K distinct training frames, then KMEANS_ITERS Lloyd steps
    return vq.eval()


def kmeans_frames(train_motions: Iterable[Motion], K: int = 256, parts: str | Sequence[str] = POSE_PARTS,
                  seed: int = 0) -> Floor:
    """Every frame of each of ``parts`` replaced by the nearest of K training frames of that part.

    One codebook of K single frames per part, fitted by k-means on all training
    frames' part channels (Rot6D of the part's joints; face: its 106 channels),
    searched by :meth:`VectorQuantizer.nearest`. It is "a VQ without a network and
    with no time context": a tokenizer that does not beat it gains nothing from
    its convolutions. The chosen Rot6D codes are mean vectors, re-orthonormalised
    (Gram-Schmidt) into rotations; joints outside ``parts`` are copied from the
    clip, and the translation is held at the first frame, as in :func:`no_translation`.
    """
    if not isinstance(K, (int, np.integer)) or K < 1:
        raise ValueError(f"kmeans_frames: K must be a whole number of codes >= 1, got {K!r}")
    parts = _check_parts(parts, POSE_PARTS, "kmeans_frames: parts")
    train = _check_clips(train_motions, "kmeans_frames: train_motions")
    books = {p: _fit_codebook(torch.cat([_channels(m, p) for m in train]), int(K), seed) for p in parts}

    def reconstruct(motion: Motion) -> Motion:
        poses, expr = motion.poses.copy(), motion.expressions.copy()
        for p, vq in books.items():
            codes = vq.decode(vq.nearest(_channels(motion, p))).detach().numpy()  # (T, C) the chosen centroids
            n = len(PARTS[p])
            poses[:, list(PARTS[p])] = rot6d_to_axis_angle(codes[:, :6 * n].reshape(-1, n, 6))  # Gram-Schmidt inside
            if p == "face":
                expr = codes[:, 6:]
        return dataclasses.replace(motion, poses=poses, expressions=expr,
                                   trans=np.repeat(motion.trans[:1], len(motion), axis=0))

    return Floor(f"{KMEANS_NAME} (K={K})", reconstruct)


# ---- the table --------------------------------------------------------------------------------------

def floor_table(data, parts: Sequence[str] = TABLE_PARTS, kmeans_K: int = 256,
                seed: int = 0) -> dict[str, dict[str, float]]:
    """{floor name: {part: JRMSE}} over all frames of ``data.eval_motions`` (frame-weighted, as
    :func:`m3g_lite.experiments.ablate_tokenizer.evaluate_tokenizers`), the floors fitted on ``data.train.clips``.

    ``data`` is a :class:`m3g_lite.stage1.TokenizerData`. Every floor reports
    every part, also those it copies from the clip (JRMSE 0, e.g. "no translation" on upper).
    """
    parts = _check_parts(parts, TABLE_PARTS, "floor_table: parts")
    train = _check_clips([c.motion for c in data.train.clips], "floor_table: data.train.clips")
    evals = _check_clips(data.eval_motions, "floor_table: data.eval_motions")
    pose_parts = tuple(p for p in parts if p != "global")
    floors = [training_mean(train), clip_mean(), no_translation()]
    if pose_parts:
        floors.append(kmeans_frames(train, kmeans_K, pose_parts, seed))
    else:  # only "global" asked: the k-means floor holds the position, as "no translation" does
        floors.append(dataclasses.replace(no_translation(), name=f"{KMEANS_NAME} (K={kmeans_K})"))
    weights = [len(m) for m in evals]
    table = {}
    for floor in floors:
        recs = [floor(m) for m in evals]
        table[floor.name] = {p: float(np.average([jrmse(m, r, p) for m, r in zip(evals, recs)], weights=weights))
                             for p in parts}
    return table


# The part of a variant's cell after its mean: " ± 0.123" and the p-value mark ("*" or " ").
# Floor cells are padded by as much, so their numbers stand under the variants' means.
_STD_SLOT = 9
_NAME_W, _CELL_W = 18, 22  # the column widths of m3g_lite.experiments.ablate_tokenizer.format_summary


def _row(name: str, cells: list[str]) -> str:
    """A name and right-aligned cells; a name longer than its column borrows from the first cell,
    so the columns' right edges still line up with the variants above."""
    over = max(0, len(name) - _NAME_W)
    return f"{name:{_NAME_W}s}" + "".join(f"{c:>{_CELL_W - (over if i == 0 else 0)}s}" for i, c in enumerate(cells))


def format_floor_rows(floors: Mapping[str, Mapping[str, float]], parts: Sequence[str] | None = None,
                      flags: Mapping[str, str] | None = None, header: bool = False) -> str:
    """Floor rows in the layout of :func:`m3g_lite.experiments.ablate_tokenizer.format_summary` (paper scaling per column),
    to print under a variants table; ``flags`` (from :func:`flag_columns`) adds a "floor check" row.

    A cell of exactly 0 prints "0.000 (copied)": that floor copies the part from the clip.
    ``header=True`` adds the column titles and a legend, for a table of floors alone.
    """
    parts = list(parts or [p for p in TABLE_PARTS if any(p in f for f in floors.values())])
    lines = []
    if header:
        head = _row("floor", [f"{p} x1e{int(round(math.log10(PAPER_SCALE[p])))}" for p in parts])
        lines += [head, "-" * len(head)]
    for name, cols in floors.items():
        cells = []
        # The k-means floor is fitted by Lloyd's iterations, whose ties fall differently on another CPU's
        # kernels (hands 0.148 here, 0.149 with AVX2): its numbers print behind "≈" (m3g_lite.runtime.approx).
        # The other floors are closed-form means and print as they are.
        fitted = name.startswith(KMEANS_NAME)
        for p in parts:
            v = cols.get(p)
            if v is None:
                cells.append("-")
            elif v == 0:  # " (copied)" fills the std slot exactly
                cells.append(f"{0:.3f} (copied)")
            elif fitted and p != "global":  # (global: held still, closed-form) "≈" takes one pad space
                cells.append(approx(v / PAPER_SCALE[p], ".3f") + " " * (_STD_SLOT - 1))
            else:
                cells.append(f"{v / PAPER_SCALE[p]:.3f}" + " " * _STD_SLOT)
        lines.append(_row(name, cells))
    if flags is not None:
        lines.append(_row("floor check", [flags.get(p, "") for p in parts]))
    if header:
        lines.append("(JRMSE of floors, deterministic: no seeds; '(copied)': the floor copies that part; "
                     f"'{ORACLE_MARK}': the floor has seen the clip)")
    return "\n".join(lines)


def flag_columns(model_scores: Mapping[str, float], floors: Mapping[str, Mapping[str, float]],
                 margin: float = 0.2) -> dict[str, str]:
    """{part: flag} per part of ``model_scores``: can that column rank tokenizers on this data?

    ``model_scores``: the best (lowest) model JRMSE of each column, e.g. the
    minimum over the variants' means (:func:`best_model_scores`). It is compared
    with the lowest *trivial* floor of the column: not an oracle (name ending in
    "(oracle)"), not the k-means codebook (a real, if context-free, quantizer),
    and not 0 (a floor that copies the part is no floor of it). Flags:

    - "at floor: cannot rank": the best model is less than ``margin`` (default
      20 %) below that floor, or above it. The margin is the course's choice: a
      column whose best model is within 20 % of a constant cannot rank variants,
      because the differences between variants are smaller still;
    - "above k-means": the column clears the trivial floors but the best model
      does not beat a k-means codebook of single frames (information only);
    - "": it clears both (also when the column has no usable floor).
    """
    if not 0 <= margin < 1:
        raise ValueError(f"flag_columns: margin must be a fraction in [0, 1), got {margin!r}")
    flags = {}
    for part, score in model_scores.items():
        if not math.isfinite(score):
            raise ValueError(f"flag_columns: model_scores[{part!r}] must be finite, got {score!r}")
        usable = [f[part] for name, f in floors.items() if not name.endswith(ORACLE_MARK)
                  and not name.startswith(KMEANS_NAME) and part in f and f[part] > 0]
        kmeans = [f[part] for name, f in floors.items() if name.startswith(KMEANS_NAME) and part in f and f[part] > 0]
        if usable and score > (1 - margin) * min(usable):
            flags[part] = "at floor: cannot rank"
        elif kmeans and score > min(kmeans):
            flags[part] = "above k-means"
        else:
            flags[part] = ""
    return flags


def best_model_scores(summary: Iterable[Mapping]) -> dict[str, float]:
    """{part: lowest mean JRMSE over the rows} of :func:`m3g_lite.experiments.ablate_tokenizer.summarize`'s summary."""
    best: dict[str, float] = {}
    for s in summary:
        best[s["part"]] = min(best.get(s["part"], math.inf), float(s["mean"]))
    return best
