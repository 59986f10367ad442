"""Paired speech-motion metrics (m3g_lite.pairing): synchrony, shift test, retrieval, BC shift curve, smoothness."""
import dataclasses

import numpy as np
import pytest

from m3g_lite import metrics as M
from m3g_lite import pairing as P
from m3g_lite.motion import Motion
from m3g_lite.skeleton import JOINT_NAMES


def spiky(T: int, seed: int) -> np.ndarray:
    """An onset-like envelope: sparse positive bumps."""
    rng = np.random.default_rng(seed)
    x = np.zeros(T)
    x[rng.choice(T, T // 12, replace=False)] = rng.uniform(1, 3, T // 12)
    return np.convolve(x, [0.25, 0.5, 1.0, 0.5, 0.25], mode="same")


def waving(T: int, hz: float = 1.0, amp: float = 0.5) -> Motion:
    """The right elbow bending back and forth at ``hz``: only the arm moves."""
    m = Motion.rest(T)
    poses = m.poses.copy()
    poses[:, JOINT_NAMES.index("right_elbow"), 1] = amp * np.sin(2 * np.pi * hz * np.arange(T) / 30)
    return dataclasses.replace(m, poses=poses)


def test_lagged_correlation_peaks_at_the_lag_the_motion_follows_by():
    onset = spiky(600, 0)
    speed = np.roll(onset, 4)  # the motion comes 4 frames after the sound
    lags = list(range(-8, 9))
    r = P.lagged_correlation(speed, onset, lags)
    assert lags[int(np.argmax(r))] == 4 and r.max() == pytest.approx(1.0, abs=1e-9)
    assert P.lagged_correlation(np.ones(50), onset[:50], [0])[0] == 0.0  # a constant correlates with nothing
    with pytest.raises(ValueError, match="lag 60 leaves fewer than 3"):
        P.lagged_correlation(speed[:62], onset[:62], [60])


def test_shift_test_separates_a_following_motion_from_an_unrelated_one():
    onset = spiky(900, 1)
    follows = P.shift_test(onset + 0.3 * spiky(900, 2), onset)
    assert follows.r > follows.percentile95 and follows.p == 1 / (1 + len(follows.null))
    assert len(follows.null) == 900 - 2 * 60 + 1  # every circular shift of at least 2 s each way
    unrelated = [P.shift_test(spiky(900, 10 + s), onset).p for s in range(20)]
    assert np.median(unrelated) > 0.2  # p-values of unrelated motion spread over (0, 1]
    with pytest.raises(ValueError, match="no circular shift of at least 60 frames"):
        P.shift_test(onset[:100], onset[:100])


def test_retrieval_and_matched_gap_on_motions_that_follow_their_own_audio():
    onsets = [spiky(500 + 40 * i, 20 + i) for i in range(4)]
    speeds = [o + 0.5 * spiky(len(o), 40 + i) for i, o in enumerate(onsets)]
    S = P.synchrony_matrix(speeds, onsets)
    assert S.shape == (4, 4)
    R = P.retrieval(S)
    assert R.ranks.tolist() == [1, 1, 1, 1] and R.top1 == 1.0 and R.chance_top1 == 0.25
    gap = P.matched_gap(S)
    assert np.allclose(gap, np.diag(S) - (S.sum(1) - np.diag(S)) / 3) and (gap > 0.3).all()
    shuffled = P.retrieval(P.synchrony_matrix(speeds, onsets[1:] + onsets[:1]))
    assert shuffled.top1 < 1.0
    tie = P.retrieval(np.ones((3, 3)))
    assert tie.ranks.tolist() == [3, 3, 3]  # a tie counts against the own audio
    with pytest.raises(ValueError, match="at least 2"):
        P.synchrony_matrix(speeds[:1], onsets[:1])


def test_speed_envelope_sees_only_the_gesturing_joints_moving():
    still = P.speed_envelope(Motion.rest(90))
    assert still.shape == (90,) and np.allclose(still, 0)
    wave = P.speed_envelope(waving(90))
    assert wave.max() > 0.05
    walking = dataclasses.replace(Motion.rest(90), trans=np.linspace(0, 3, 90)[:, None] * [1, 0, 0])
    assert np.allclose(P.speed_envelope(walking), 0)  # root motion removed
    with pytest.raises(TypeError, match="Motion"):
        P.speed_envelope(np.zeros((90, 55, 3)))


def test_onset_envelope_from_features_and_from_samples():
    feats = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    assert P.onset_envelope(feats).tolist() == list(range(10))
    assert P.onset_envelope(feats, n_frames=12)[-2:].tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match=r"\(T, 2\)"):
        P.onset_envelope(np.zeros((10, 3)))
    clicks = np.zeros(16000 * 2, np.float32)
    clicks[[8000, 24000]] = 1.0  # clicks at 0.5 s and 1.5 s
    env = P.onset_envelope(clicks)
    assert len(env) == 60 and {int(np.argmax(env[:30])), 30 + int(np.argmax(env[30:]))} <= set(range(13, 18)) | set(range(43, 48))


@pytest.fixture(scope="module")
def clip():
    from m3g_lite.data import Beat2Folder

    folder = Beat2Folder("data_samples")
    cid = folder.ids("test")[0]
    return Motion.load(folder.paths(cid).npz), str(folder.paths(cid).wav)


def test_bc_shift_curve_at_zero_is_bc_and_ground_truth_peaks_near_zero(clip):
    motion, wav = clip
    shifts = [-1.0, -0.5, 0.0, 0.5, 1.0]
    curve = P.bc_shift_curve(motion, wav, shifts)
    assert curve[2] == pytest.approx(M.beat_consistency(motion, wav), abs=1e-12)
    assert curve[2] > max(curve[0], curve[-1])


def test_smoothness_and_bandwidth_see_jitter(clip):
    motion, _ = clip
    assert P.smoothness(Motion.rest(30)) == (0.0, 0.0)
    noisy = dataclasses.replace(motion, poses=motion.poses + np.random.default_rng(0).normal(0, 0.01, motion.poses.shape))
    s, n = P.smoothness(motion), P.smoothness(noisy)
    assert n.acceleration > 2 * s.acceleration and n.jerk > 2 * s.jerk
    assert P.bandwidth_hz(noisy) > 2 * P.bandwidth_hz(motion)
    assert P.bandwidth_hz(waving(300, hz=2.0, amp=0.1)) == pytest.approx(2.0, abs=0.2)


def test_bc_excess_is_positive_for_the_data_and_not_raised_by_jitter(clip):
    motion, wav = clip
    noisy = dataclasses.replace(motion, poses=motion.poses
                                + np.random.default_rng(0).normal(0, 0.005, motion.poses.shape).astype(np.float32))
    assert M.beat_consistency(noisy, wav) > M.beat_consistency(motion, wav) + 0.1  # jitter raises BC ...
    real, jittered = P.bc_excess(motion, wav), P.bc_excess(noisy, wav)
    assert real > 0.02 and jittered < real / 2  # ... and not the excess over shifted audio
    shifts = P.bc_shift_curve(motion, wav, P.EXCESS_SHIFTS_S)
    assert real == pytest.approx(M.beat_consistency(motion, wav) - shifts.mean(), abs=1e-12)


def test_bc_excess_needs_a_clip_long_enough_for_a_shift(clip):
    motion, wav = clip
    from m3g_lite.audio import load_audio

    samples = load_audio(wav).samples[: 16000 * 3]
    with pytest.raises(ValueError, match="bc_excess.*3.0 s clip"):
        P.bc_excess(motion.slice(0, 90), samples)


def test_synchrony_figures_are_the_shift_test_rounded_or_none_when_too_short():
    from m3g_lite.motion import Motion
    from m3g_lite.pairing import onset_envelope, shift_test, speed_envelope, synchrony_figures

    rng = np.random.default_rng(0)
    short = Motion.rest(30)
    assert synchrony_figures(short, rng.normal(size=16000).astype(np.float32)) == {
        "synchrony": None, "synchrony_shifted_p95": None, "synchrony_p": None}  # 1 s: no 2-s shift either way
    m = Motion.rest(300)
    m.poses[:, 16:22] = rng.normal(scale=0.3, size=(300, 6, 3))  # arms that move
    audio = rng.normal(size=160000).astype(np.float32)
    t = shift_test(speed_envelope(m), onset_envelope(audio, n_frames=300))
    assert synchrony_figures(m, audio) == {"synchrony": round(t.r, 4), "synchrony_shifted_p95": round(t.percentile95, 4),
                                           "synchrony_p": round(t.p, 4)}
