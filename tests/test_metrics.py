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
