"""Ridge from audio: the learned floor of the generation tables, in closed form.

The training-mean pose (:func:`m3g_lite.floors.mean_pose_motion`) is the floor of a
predictor that has learnt nothing. It is a low bar: it does not hear the speech.
:func:`ridge_from_audio` is the next bar up, the cheapest model that does. It reads
what the predictor reads of the speech (the first ``audio_dim`` columns of
``Clip.audio``: onset and amplitude for the shipped predictor, whose config has
``audio_dim=2``), a few frames either side of each frame, and maps them to the
motion features by one linear layer fitted by ridge regression on the training
clips. It has no tokens, no network and no sampling, so it is deterministic.

Why this one: the corpus drives the mouth from the speech (``m3g_lite.corpus.face``:
coefficient 0 is amplitude x phone openness), so a linear map of the amplitude
already recovers part of the face. A predictor whose face column does not beat
this row has not learnt what a 26-weight linear model learns from the same audio
(issue 30: face MSE 3.795e-3 for this ridge, 4.584e-3 for the mean face, on the
test split of ``data_samples``).

What it is, in the terms of the code (each choice commented where it is made):

- inputs: the audio columns normalised by the training frames' mean and std (as
  :meth:`m3g_lite.bundle.M3G.fit_stats`), each frame with its ``context``
  neighbours either side (edge frames repeated), plus a constant 1: with the
  defaults 2 x 13 + 1 = 27 numbers a frame. The words and the speaker, which the
  predictor also reads, are left out: the baseline is of the audio alone;
- targets: the Rot6D of every joint and the 100 expressions; the contacts are
  dropped (:meth:`Motion.from_features` recomputes them from the skeleton) and the
  translation is held at the clip's first frame, as the other floors hold it;
- fit: W = (X^T X + lam I)^-1 X^T Y in float64, X^T X summed over every training
  frame (27 x 27; about a second on the course corpus,
  most of it converting the training poses to Rot6D), the bias not penalised;
- output: a :class:`~m3g_lite.motion.Motion` of the clip's length; the predicted
  Rot6D goes through Gram-Schmidt (:meth:`Motion.from_features`), so every joint is
  a rotation and the metrics score it as they score a model.

The ridge predicts the part of the motion that is linear in the audio window: in
a channel the audio does not move, it predicts the training mean (the floor).

Shapes: T frames, C audio columns, D = (2 context + 1) C + 1 inputs a frame.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np

from .motion import FEATURE_DIM, FEATURE_SLICES, Motion

__all__ = ["RIDGE_NAME", "RIDGE_CONTEXT", "RIDGE_PENALTY", "RidgeFloor", "ridge_from_audio", "lagged"]

RIDGE_NAME = "ridge from audio"
RIDGE_CONTEXT = 6      # frames either side (+-0.2 s at 30 fps, about one onset each way at the corpus's 5 a
                       # second). Test face MSE on data_samples (x1e-3): context 0 3.990, 3 3.810, 6 3.795,
                       # 12 3.789: it has saturated by 6, and a wider window only adds weights
RIDGE_PENALTY = 1.0    # lam, on the normalised audio weights. X^T X sums over every training frame (about
                       # 11k on data_samples), so 1 is next to ordinary least squares (lam 100 moves the face
                       # MSE above by < 1e-7): it only keeps the solve well posed when lagged columns coincide


def lagged(x: np.ndarray, context: int) -> np.ndarray:
    """(T, C) -> (T, (2 context + 1) C): row t holds frames t - context .. t + context, in that order,
    each frame's C columns together; frames before the start or after the end repeat the edge frame."""
    T = len(x)
    idx = np.clip(np.arange(T)[:, None] + np.arange(-context, context + 1)[None], 0, T - 1)  # (T, 2 context + 1)
    return x[idx].reshape(T, -1)


@dataclasses.dataclass(frozen=True, eq=False)  # eq=False: its fields are arrays
class RidgeFloor:
    """A fitted ridge from audio; ``ridge(clip)`` is a Motion of the clip's length (see the module docstring).

    Like :class:`m3g_lite.floors.Floor`, but it reads a :class:`m3g_lite.data.Clip` (its audio), not a Motion.
    """

    audio_dim: int            # the first audio_dim columns of Clip.audio are read
    context: int              # frames either side
    penalty: float            # lam
    audio_mean: np.ndarray    # (C,) training frames' mean, C = audio_dim
    audio_std: np.ndarray     # (C,)
    weights: np.ndarray       # (D, 437); zero in the channels not regressed
    targets: np.ndarray       # (437,) bool: the channels regressed (the others are the training mean)
    fill: np.ndarray          # (437,) every channel's training mean
    name: str = RIDGE_NAME
    oracle: bool = False      # it reads the clip's audio and first position only, as a predictor does

    def design(self, audio: np.ndarray) -> np.ndarray:
        """(T, >= audio_dim) frame features -> (T, D) the regression's inputs (normalised, lagged, and a 1)."""
        a = (np.asarray(audio, np.float64)[:, :self.audio_dim] - self.audio_mean) / self.audio_std  # (T, C)
        X = lagged(a, self.context)
        return np.concatenate([X, np.ones((len(X), 1))], axis=1)

    def predict_features(self, audio: np.ndarray) -> np.ndarray:
        """(T, >= audio_dim) frame features -> (T, 437) float64 features; channels not regressed: training mean."""
        Y = np.broadcast_to(self.fill, (len(audio), FEATURE_DIM)).copy()
        Y[:, self.targets] = self.design(audio) @ self.weights[:, self.targets]
        return Y

    def __call__(self, clip) -> Motion:
        """A clip (its audio, length and first position) -> the ridge's Motion, standing at its first position."""
        audio = _clip_audio(clip, self.audio_dim, f"{self.name}: clip")
        out = Motion.from_features(self.predict_features(audio), betas=clip.motion.betas, fps=clip.motion.fps)
        # Translation held at the first frame, as the floors hold it: a floor of the pose and the face.
        return dataclasses.replace(out, trans=np.repeat(clip.motion.trans[:1], len(out), axis=0))


# ---- input checks ---------------------------------------------------------------------------------

def _clip_audio(clip, audio_dim: int, what: str) -> np.ndarray:
    """(T, >= audio_dim) the clip's audio cropped to its motion's length, or a ValueError naming the problem."""
    motion, audio = getattr(clip, "motion", None), getattr(clip, "audio", None)
    if not isinstance(motion, Motion) or len(motion) == 0:
        raise ValueError(f"{what}: expected a Clip with a Motion of at least 1 frame, got {type(clip).__name__}")
    name = getattr(clip, "id", "?")
    if audio is None:
        raise ValueError(f"{what}: clip {name!r} has no audio (Clip.audio is None); the ridge reads the speech")
    audio = np.asarray(audio)
    if audio.ndim != 2 or audio.shape[1] < audio_dim or len(audio) < len(motion):
        raise ValueError(f"{what}: clip {name!r}: expected audio of shape ({len(motion)}, >= {audio_dim}) "
                         f"(one row a motion frame), got {audio.shape}")
    return audio[: len(motion)]


def _check_settings(audio_dim, context, penalty) -> None:
    if not isinstance(audio_dim, (int, np.integer)) or audio_dim < 1:
        raise ValueError(f"ridge_from_audio: audio_dim must be a whole number of columns >= 1, got {audio_dim!r}")
    if not isinstance(context, (int, np.integer)) or context < 0:
        raise ValueError(f"ridge_from_audio: context must be a whole number of frames >= 0, got {context!r}")
    if not (isinstance(penalty, (int, float)) and math.isfinite(penalty) and penalty >= 0):
        raise ValueError(f"ridge_from_audio: penalty must be a finite number >= 0, got {penalty!r}")


# ---- the fit --------------------------------------------------------------------------------------

def _default_targets() -> np.ndarray:
    """(437,) bool: Rot6D and expressions. Contacts: recomputed from the skeleton; translation: held still."""
    targets = np.zeros(FEATURE_DIM, bool)
    targets[FEATURE_SLICES["rot6d"]] = True
    targets[FEATURE_SLICES["expressions"]] = True
    return targets


def ridge_from_audio(train_clips: Iterable, audio_dim: int = 2, context: int = RIDGE_CONTEXT,
                     penalty: float = RIDGE_PENALTY) -> RidgeFloor:
    """Fit the ridge on clips with ``audio`` (T, >= audio_dim) and ``motion`` (see the module docstring).

    ``audio_dim``: pass the predictor's (``model.config.predictor.audio_dim``), so the ridge reads
    the columns it reads. Every training frame counts once (frame-weighted, as the floors).
    """
    _check_settings(audio_dim, context, penalty)
    clips = list(train_clips)
    if not clips:
        raise ValueError("ridge_from_audio: train_clips: expected at least one Clip with audio, got none")
    audio = [_clip_audio(c, audio_dim, f"ridge_from_audio: train_clips[{i}]") for i, c in enumerate(clips)]
    feats = [c.motion.to_features().astype(np.float64) for c in clips]  # (T, 437) each
    frames = np.concatenate([a[:, :audio_dim] for a in audio]).astype(np.float64)  # (N, C)
    # The predictor's normalisation (M3G.fit_stats): mean and std of the training frames, the std at least 1e-4.
    mean, std = frames.mean(0), np.maximum(frames.std(0), 1e-4)
    fill = np.concatenate(feats).mean(0)  # (437,)
    D = (2 * context + 1) * audio_dim + 1
    ridge = RidgeFloor(int(audio_dim), int(context), float(penalty), mean, std, np.zeros((D, FEATURE_DIM)),
                       _default_targets(), fill)
    xtx, xty = np.zeros((D, D)), np.zeros((D, FEATURE_DIM))
    for a, f in zip(audio, feats):  # summed clip by clip: no (N, D) matrix of the whole corpus
        X = ridge.design(a)
        xtx += X.T @ X
        xty += X.T @ f
    pen = penalty * np.eye(D)
    pen[-1, -1] = 0.0  # the bias is not penalised: with lam > 0 it would pull every channel towards 0
    # lstsq, not solve: with penalty 0 and an audio column constant over the corpus X^T X is singular,
    # and the minimum-norm solution (that column's weight 0) is the one that generalises.
    weights = np.linalg.lstsq(xtx + pen, xty, rcond=None)[0]
    weights[:, ~ridge.targets] = 0.0
    return dataclasses.replace(ridge, weights=weights)
