"""Does the motion follow *its own* speech? Paired speech-motion metrics.

FGD and Diversity compare two *distributions* of motion, so by definition they
cannot tell whether a clip's motion belongs to its audio: shuffle the audio
among the clips and they do not change. BC (:func:`m3g_lite.metrics.beat_consistency`)
counts onsets close to *some* motion beat, which jitter provides. The
measures here compare each motion with its own audio and with other audio,
so they can see the pairing. None is from the paper (it reports none); they
are m3g_lite's, defined here and taught in notebook 07.

- :func:`speed_envelope`: per frame, the mean speed (m/s) of the joints that
  gesture (shoulders, elbows, wrists, fingers, head; root motion removed).
- :func:`onset_envelope`: per frame, the audio's onset strength (the first
  column of :func:`m3g_lite.audio.frame_features`, what the predictor reads).
- :func:`lagged_correlation`: Pearson correlation of the two as a function of
  the lag (frames; positive: the motion comes after the sound).
- :func:`shift_test`: the lag-0 correlation against every circular shift of the
  audio by at least 2 s, a permutation p-value per clip (no randomness).
- :func:`synchrony_matrix` / :func:`retrieval` / :func:`matched_gap`: every motion
  against every clip's audio; is its own audio ranked first, and by how much
  does the matched correlation exceed the mean mismatched one?
- :func:`bc_shift_curve`: BC against the clip's own audio shifted in time. For
  motion that follows its speech it is highest at zero shift, but so it can be
  for jittery motion, whose curve is high and nearly flat. Read how far it
  rises above the shifted values (:func:`bc_excess`), not where it peaks.
- :func:`smoothness`: mean acceleration and jerk of the gesturing joints
  (:func:`relative_smoothness`: over a reference's, with speed), and
  :func:`bandwidth_hz`: the frequency below which 95 % of their velocity's
  power lies (real gesture: a few Hz; jitter spreads it towards 15 Hz).

- :func:`bc_excess`: BC against the clip's own audio minus BC against the same
  audio shifted by 2-4 s, the BC that jitter cannot raise. On the corpus's test
  clips Gaussian noise of 0.005 rad on every pose angle raises BC from 0.65-0.72
  to about 0.88, and takes the excess from +0.03..+0.10 to about 0 (notebook 07).
  Three attempts before it failed, measured on the same clips: BC on the motion
  low-passed at the ground truth's own bandwidth (4th-order Butterworth, zero
  phase) still gave 0.84-0.87 with noise; also requiring each beat's speed minimum
  to have the prominence of the ground truth's typical one, 0.85-0.90; a beat
  F-score (the harmonic mean of BC and its reverse, the share of motion beats near
  an onset) rose from 0.73-0.78 to 0.78-0.84, because onsets come about five
  times a second (5.2/s on the test clip notebook 07 prints), and with BC's
  0.3 s width nearly every instant is near one.

Shapes: T frames (30 fps), J joints, N clips, L lags.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .motion import Motion, joint_speed
from .skeleton import JOINT_NAMES, PARTS

__all__ = ["SYNC_JOINTS", "WRIST_JOINTS", "MIN_SHIFT_S", "speed_envelope", "onset_envelope", "lagged_correlation",
           "ShiftTest", "shift_test", "synchrony_matrix", "Retrieval", "retrieval", "matched_gap", "bc_shift_curve",
           "EXCESS_SHIFTS_S", "bc_excess", "Smoothness", "smoothness", "relative_smoothness", "bandwidth_hz",
           "synchrony_figures"]

# The joints that gesture: arms and head of the upper body, and every finger joint.
SYNC_JOINTS: tuple[int, ...] = tuple(JOINT_NAMES.index(n) for n in (
    "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")) \
    + tuple(PARTS["hands"])
WRIST_JOINTS: tuple[int, ...] = (JOINT_NAMES.index("left_wrist"), JOINT_NAMES.index("right_wrist"))
# Circular shifts shorter than this are not "other" audio: neighbouring frames of speech are correlated.
MIN_SHIFT_S = 2.0


def _check_motion(motion, what: str) -> None:
    if not isinstance(motion, Motion):
        raise TypeError(f"{what}: expected a m3g_lite.motion.Motion, got {type(motion).__name__}")
    if len(motion) < 3:
        raise ValueError(f"{what}: the clip has {len(motion)} frames; at least 3 are needed")


def _body_joints(motion: Motion) -> np.ndarray:
    """(T, 55, 3) positions with the root's orientation and translation zeroed (the body's own motion)."""
    from .feature_net import bc_joints

    return bc_joints(motion)


def speed_envelope(motion: Motion, joints: Sequence[int] = SYNC_JOINTS) -> np.ndarray:
    """(T,) mean speed in m/s of ``joints`` per frame (central differences, root motion removed)."""
    _check_motion(motion, "speed_envelope")
    return joint_speed(_body_joints(motion)[:, list(joints)], motion.fps).mean(1)


def onset_envelope(audio, n_frames: int | None = None, sr: int | None = None) -> np.ndarray:
    """(T,) onset strength per motion frame: a wav path or samples (at ``sr``, default 16 kHz), or
    already computed (T, C) frame features (:func:`m3g_lite.audio.frame_features`, C = 2 or 5 with the band
    energies; column 0, the onset, is taken).
    ``n_frames``: cut to (or pad with zeros to) that many frames."""
    from .audio import AUDIO_DIMS, SAMPLE_RATE, frame_features

    if isinstance(audio, str) or hasattr(audio, "__fspath__"):
        env = frame_features(audio)[:, 0].astype(np.float64)
    else:
        a = np.asarray(audio)
        if a.ndim == 2:
            if a.shape[1] not in AUDIO_DIMS:
                raise ValueError("onset_envelope: frame features must be (T, 2) (onset, amplitude) or (T, 5) "
                                 f"(+ band energies), got {a.shape}")
            env = a[:, 0].astype(np.float64)
        else:  # samples
            env = frame_features(a, sr=sr or SAMPLE_RATE)[:, 0].astype(np.float64)
    if n_frames is not None:
        env = env[:n_frames] if len(env) >= n_frames else np.pad(env, (0, n_frames - len(env)))
    return env


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    d = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / d) if d > 0 else 0.0  # a constant signal correlates with nothing


def lagged_correlation(speed: np.ndarray, onset: np.ndarray, lags: Sequence[int]) -> np.ndarray:
    """(L,) Pearson correlation of speed[t] with onset[t - lag] over the frames both cover.

    lag > 0: the motion follows the sound by ``lag`` frames. The signals are cut to the shorter one."""
    T = min(len(speed), len(onset))
    speed, onset = np.asarray(speed[:T], np.float64), np.asarray(onset[:T], np.float64)
    out = []
    for lag in lags:
        if abs(lag) >= T - 2:
            raise ValueError(f"lagged_correlation: lag {lag} leaves fewer than 3 of {T} frames")
        out.append(_corr(speed[lag:], onset[:T - lag]) if lag >= 0 else _corr(speed[:T + lag], onset[-lag:]))
    return np.array(out)


class ShiftTest(NamedTuple):
    r: float            # lag-0 correlation with the clip's own audio
    null: np.ndarray    # (S,) the same with the audio circularly shifted by each allowed shift
    p: float            # (1 + #{null >= r}) / (1 + S): one-sided permutation p-value
    percentile95: float  # the null's 95th percentile


def shift_test(speed: np.ndarray, onset: np.ndarray, min_shift: int = int(MIN_SHIFT_S * 30)) -> ShiftTest:
    """Lag-0 synchrony of one clip against all circular shifts of its audio by min_shift .. T - min_shift
    frames: if the motion follows its speech, the real pairing beats (almost) every shifted one."""
    T = min(len(speed), len(onset))
    speed, onset = np.asarray(speed[:T], np.float64), np.asarray(onset[:T], np.float64)
    shifts = np.arange(min_shift, T - min_shift + 1)
    if shifts.size == 0:
        raise ValueError(f"shift_test: a clip of {T} frames has no circular shift of at least {min_shift} "
                         f"frames each way (needs {2 * min_shift} frames)")
    r = _corr(speed, onset)
    # every circular shift at once: sum_t a[t] b[t - s] is the circular cross-correlation of the centred
    # signals, one FFT each (a shift changes neither mean nor spread); np.roll and _corr per shift gave the
    # same numbers to 1e-16 and took 1.7 s for 10 minutes of motion
    a, b = speed - speed.mean(), onset - onset.mean()
    d = np.sqrt((a * a).sum() * (b * b).sum())
    cross = np.fft.irfft(np.fft.rfft(a) * np.conj(np.fft.rfft(b)), n=T)  # (T,) cross[s] = sum_t a[t] b[t - s]
    null = cross[shifts] / d if d > 0 else np.zeros(shifts.size)
    return ShiftTest(r, null, float((1 + (null >= r).sum()) / (1 + null.size)), float(np.percentile(null, 95)))


def synchrony_matrix(speeds: Sequence[np.ndarray], onsets: Sequence[np.ndarray]) -> np.ndarray:
    """(N, N) S[i, j] = lag-0 correlation of motion i's speed with clip j's onsets (cut to the shorter)."""
    if len(speeds) != len(onsets) or len(speeds) < 2:
        raise ValueError(f"synchrony_matrix: needs as many motions as audio clips, at least 2 "
                         f"(got {len(speeds)} and {len(onsets)})")
    return np.array([[_corr(*_cut(s, o)) for o in onsets] for s in speeds])


def _cut(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = min(len(a), len(b))
    return np.asarray(a[:T], np.float64), np.asarray(b[:T], np.float64)


class Retrieval(NamedTuple):
    ranks: np.ndarray   # (N,) rank of each motion's own audio among all N (1 = ranked first)
    top1: float         # share of motions whose own audio ranks first
    mean_rank: float
    chance_top1: float  # 1 / N: what motion unrelated to its audio gets on average


def retrieval(S: np.ndarray) -> Retrieval:
    """Given each motion (row of :func:`synchrony_matrix`), where does its own audio rank? Ties count against it."""
    S = np.asarray(S)
    ranks = np.array([1 + int((S[i] >= S[i, i]).sum()) - 1 for i in range(len(S))])
    return Retrieval(ranks, float((ranks == 1).mean()), float(ranks.mean()), 1.0 / len(S))


def matched_gap(S: np.ndarray) -> np.ndarray:
    """(N,) per motion: S[i, i] minus the mean of S[i, j], j != i (matched minus mismatched synchrony)."""
    S = np.asarray(S)
    N = len(S)
    return np.array([S[i, i] - (S[i].sum() - S[i, i]) / (N - 1) for i in range(N)])


def bc_shift_curve(motion: Motion, audio, shifts_s: Sequence[float], sr: int | None = None) -> np.ndarray:
    """(L,) BC of ``motion`` against its audio shifted by each of ``shifts_s`` seconds (onsets + shift);
    onsets are those of :func:`m3g_lite.metrics.beat_consistency`, the 2 s margins applied after shifting."""
    from . import metrics as M

    _check_motion(motion, "bc_shift_curve")
    beats, onsets = M.motion_beats(motion), M.audio_onsets(audio, sr)
    return np.array([M.beat_score(beats, onsets + d, len(motion) / motion.fps) for d in shifts_s])


# Shifts of the audio (s) that give BC's chance level for one motion: far enough (>= MIN_SHIFT_S) that the
# shifted onsets are other speech, near enough that most of them stay inside the clip.
EXCESS_SHIFTS_S: tuple[float, ...] = tuple(sorted({sign * (2.0 + 0.25 * k) for k in range(9) for sign in (-1, 1)}))


def bc_excess(motion: Motion, audio, sr: int | None = None, shifts_s: Sequence[float] = EXCESS_SHIFTS_S) -> float:
    """BC against the clip's own audio minus its mean BC against the same audio shifted by 2-4 s.

    BC rises with any motion beat near any onset, so jitter (a beat every few frames) raises it
    towards 0.9 whatever the audio; against shifted audio it rises just as much. What is left after
    subtracting that chance level is the part of BC that needs the motion's beats to be *on its own*
    onsets: jitter cannot raise it (measured in notebook 07: noise drives it to about 0), and for
    motion that follows its speech it is positive. Shifts whose onsets all fall outside BC's 2 s margins
    are skipped; a clip too short for any shift is an error."""
    from . import metrics as M

    _check_motion(motion, "bc_excess")
    beats, onsets, dur = M.motion_beats(motion), M.audio_onsets(audio, sr), len(motion) / motion.fps
    try:
        at_zero = M.beat_score(beats, onsets, dur)
    except ValueError as e:
        raise ValueError(f"bc_excess: {e} (a {dur:.1f} s clip; use clips of 8 s or more)") from e
    chance = []
    for d in shifts_s:
        try:
            chance.append(M.beat_score(beats, onsets + d, dur))
        except ValueError:  # no shifted onset left inside the margins
            continue
    if not chance:
        raise ValueError(f"bc_excess: a {dur:.1f} s clip has no audio onsets inside BC's margins under any of the "
                         f"shifts {min(shifts_s)}..{max(shifts_s)} s; use clips of 8 s or more")
    return float(at_zero - np.mean(chance))


class Smoothness(NamedTuple):
    acceleration: float  # m/s^2, mean over frames and the gesturing joints
    jerk: float          # m/s^3


def smoothness(motion: Motion, joints: Sequence[int] = SYNC_JOINTS) -> Smoothness:
    """Mean magnitude of the second and third time derivatives of ``joints``' positions (root removed)."""
    _check_motion(motion, "smoothness")
    p = _body_joints(motion)[:, list(joints)]  # (T, J, 3)
    acc = np.diff(p, n=2, axis=0) * motion.fps ** 2
    jerk = np.diff(p, n=3, axis=0) * motion.fps ** 3 if len(p) > 3 else np.zeros((1,) + p.shape[1:])
    return Smoothness(float(np.linalg.norm(acc, axis=-1).mean()), float(np.linalg.norm(jerk, axis=-1).mean()))


def relative_smoothness(motions: Sequence[Motion], references: Sequence[Motion],
                        joints: Sequence[int] = SYNC_JOINTS) -> dict[str, float]:
    """{"accel", "jerk", "speed"}: each motion's mean acceleration, jerk and speed (forward differences)
    of ``joints`` over its reference's, averaged over the N pairs; 1 = as smooth / as fast as the reference."""
    out: dict[str, list[float]] = {"accel": [], "jerk": [], "speed": []}
    for m, ref in zip(motions, references, strict=True):
        a, b = smoothness(m, joints), smoothness(ref, joints)
        speed = [float(np.linalg.norm(np.diff(_body_joints(x)[:, list(joints)], axis=0) * x.fps, axis=-1).mean())
                 for x in (m, ref)]
        out["accel"].append(a.acceleration / max(b.acceleration, 1e-12))
        out["jerk"].append(a.jerk / max(b.jerk, 1e-12))
        out["speed"].append(speed[0] / max(speed[1], 1e-12))
    return {k: float(np.mean(v)) for k, v in out.items()}


def bandwidth_hz(motion: Motion, share: float = 0.95, joints: Sequence[int] = SYNC_JOINTS) -> float:
    """The frequency below which ``share`` of the power of the joints' velocity lies (Hz): how fast the
    motion itself changes. Real gesture is slow (a few Hz); jitter spreads power up to 15 Hz."""
    _check_motion(motion, "bandwidth_hz")
    v = np.diff(_body_joints(motion)[:, list(joints)], axis=0) * motion.fps  # (T-1, J, 3)
    power = (np.abs(np.fft.rfft(v - v.mean(0), axis=0)) ** 2).sum(axis=(1, 2))  # (F,)
    freqs = np.fft.rfftfreq(len(v), 1 / motion.fps)
    cum = np.cumsum(power) / max(power.sum(), 1e-30)
    return float(freqs[min(int(np.searchsorted(cum, share)), len(freqs) - 1)])


def synchrony_figures(motion, audio) -> dict:
    """Does ``motion`` follow this speech? The shift test (:func:`shift_test`) of its joint speed against the
    speech's onsets as ``generate`` reports it: ``synchrony`` (r), ``synchrony_shifted_p95`` (the 95th percentile
    of the circularly shifted speech) and ``synchrony_p``, rounded to 4 places; None each for a clip too short to
    shift by MIN_SHIFT_S each way. ``audio``: 16 kHz samples or their frame features (as :func:`onset_envelope`)."""
    speed, onset = speed_envelope(motion), onset_envelope(audio, n_frames=len(motion))
    try:
        t = shift_test(speed, onset)
    except ValueError:
        return {"synchrony": None, "synchrony_shifted_p95": None, "synchrony_p": None}
    return {"synchrony": round(t.r, 4), "synchrony_shifted_p95": round(t.percentile95, 4), "synchrony_p": round(t.p, 4)}
