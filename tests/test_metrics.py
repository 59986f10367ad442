"""JRMSE and its units (the rest of the metrics arrive with the evaluation issue)."""
import numpy as np
import pytest

from m3g_lite.metrics import PAPER_SCALE, format_jrmse, jrmse, jrmse_all, mean_angle_deg
from m3g_lite.motion import Motion


def _clip(seed, T=30):
    rng = np.random.default_rng(seed)
    return Motion(rng.normal(0, 0.3, (T, 55, 3)), rng.normal(0, 0.2, (T, 100)), rng.normal(0, 0.1, (T, 3)))


def test_zero_for_identical_and_positive_otherwise():
    a, b = _clip(0), _clip(1)
    assert all(v == 0 for v in jrmse_all(a, a).values())
    assert all(v > 0 for v in jrmse_all(a, b).values())
    assert mean_angle_deg(a, a, "upper") == pytest.approx(0, abs=1e-6)


def test_parts_see_only_their_own_channels():
    a = _clip(0)
    b = Motion(a.poses.copy(), a.expressions.copy(), a.trans.copy())
    b.poses[:, 19] += 0.2  # right elbow: an upper-body joint
    e = jrmse_all(a, b)
    assert e["upper"] > 0 and e["hands"] == 0 and e["lower"] == 0 and e["face"] == 0 and e["global"] == 0
    c = Motion(a.poses.copy(), a.expressions + 0.1, a.trans + 0.5)
    e = jrmse_all(a, c)
    assert e["face"] == pytest.approx(0.1 ** 2 * 100 / 106, rel=1e-5)  # expressions are 100 of face's 106 channels
    assert e["global"] == pytest.approx(0.25) and e["lower"] == pytest.approx(0, abs=1e-12)


def test_format_names_unit_and_scale():
    assert format_jrmse("upper", 0.02972, 0.0002) == "upper 2.972 ± 0.020 (x1e-2, Rot6D MSE)"
    assert format_jrmse("face", 0.001368).startswith("face 1.368 (x1e-3")
    assert set(PAPER_SCALE) == {"face", "upper", "hands", "lower", "global"}


def test_length_mismatch_and_unknown_part():
    with pytest.raises(ValueError, match="length"):
        jrmse(_clip(0, 30), _clip(1, 31), "upper")
    with pytest.raises(ValueError, match="part"):
        jrmse(_clip(0), _clip(1), "tail")


# ---- generation metrics ---------------------------------------------------------------------------

from pathlib import Path as _Path

import pytest as _pytest

from m3g_lite import metrics as _M

_DATA = _Path(__file__).resolve().parent.parent / "data_samples"


def test_frechet_distance_matches_the_closed_form_for_gaussians():
    rng = np.random.default_rng(0)
    a = rng.normal(1.0, 2.0, (20000, 1))
    b = rng.normal(-1.0, 0.5, (20000, 1))
    # 1-D: (m1 - m2)^2 + (s1 - s2)^2
    assert _M.frechet_distance(a, b) == _pytest.approx(4.0 + 1.5 ** 2, rel=0.02)
    x = rng.normal(size=(500, 8))
    assert _M.frechet_distance(x, x) == _pytest.approx(0.0, abs=1e-9)
    with _pytest.raises(ValueError, match="feature sets"):
        _M.frechet_distance(x, x[:, :4])


@_pytest.fixture(scope="module")
def held_out():
    from m3g_lite.data import Beat2Folder

    f = Beat2Folder(_DATA)
    return f, f.clips("test") + f.clips("val")


def test_fgd_of_a_set_with_itself_is_zero_and_grows_with_noise(held_out):
    _, clips = held_out
    real = [c.motion for c in clips[:4]]
    assert _M.fgd(real, real) == _pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(0)
    noisy = [dataclass_replace(m, poses=m.poses + rng.normal(0, 0.05, m.poses.shape)) for m in real]
    noisier = [dataclass_replace(m, poses=m.poses + rng.normal(0, 0.2, m.poses.shape)) for m in real]
    assert 0 < _M.fgd(real, noisy) < _M.fgd(real, noisier)


def dataclass_replace(m, **kw):
    import dataclasses

    return dataclasses.replace(m, **kw)


def test_bc_of_ground_truth_beats_bc_against_shuffled_audio(held_out):
    """Own audio vs the same audio cut into 1 s pieces and permuted (same onsets, wrong times)."""
    from m3g_lite.audio import load_audio

    f, clips = held_out
    rng = np.random.default_rng(0)
    own, shuffled = [], []
    for c in clips:
        x = load_audio(f.paths(c.id).wav).samples
        pieces = np.array_split(x, max(2, len(x) // 16000))
        perm = rng.permutation(len(pieces))
        own.append(_M.beat_consistency(c.motion, x))
        shuffled.append(_M.beat_consistency(c.motion, np.concatenate([pieces[i] for i in perm])))
    assert np.mean(own) > np.mean(shuffled)
    assert all(0 <= v <= 1 for v in own + shuffled)


def test_bc_needs_onsets_and_diversity_of_a_static_pose_is_zero():
    from m3g_lite.motion import Motion

    still = Motion.rest(150)
    assert _M.diversity(still) == _pytest.approx(0.0, abs=1e-9)
    with _pytest.raises(ValueError, match="no audio onsets"):
        _M.beat_consistency(still, np.zeros(5 * 16000, np.float32))


def test_face_metrics_zero_for_identical_faces_and_lvd_ignores_offsets(held_out):
    import dataclasses

    _, clips = held_out
    m = clips[0].motion
    assert _M.face_mse(m, m) == 0.0 and _M.face_lvd(m, m) == 0.0
    shifted = dataclasses.replace(m, expressions=m.expressions + 0.5)
    assert _M.face_mse(m, shifted) == _pytest.approx(0.25 * 100 / 103, rel=1e-5)  # 100 of 103 channels moved
    assert _M.face_lvd(m, shifted) == _pytest.approx(0.0, abs=1e-6)  # a constant offset has no velocity


def test_format_metric_names_unit_and_both_scalings():
    from m3g_lite.evaluate import format_metric

    s = format_metric("MSE", 0.0041, 0.0001)
    assert s.startswith("MSE 4.100 ± 0.100 (x1e-3") and "NOT FLAME vertices" in s and "x1e-8" in s
