"""m3g_lite.seedstats.log2_slope: the per-seed statistic of notebook 04's tests over seeds."""
import numpy as np
import pytest

from m3g_lite.seedstats import log2_slope


def test_log2_slope_is_the_log_ratio_per_doubling():
    sizes = [1, 2, 4, 8]
    assert log2_slope([1.0, 2.0, 4.0, 8.0], sizes) == pytest.approx(np.log(2))  # doubles per doubling
    assert log2_slope([3.0, 3.0, 3.0, 3.0], sizes) == pytest.approx(0.0)
    values = [1.0, 1.5, 1.2, 1.1]
    assert log2_slope(values, sizes) == pytest.approx(np.polyfit(np.log2(sizes), np.log(values), 1)[0])


def test_log2_slope_is_nan_where_it_cannot_be_taken():
    assert np.isnan(log2_slope([1.0], [1]))  # one series
    assert np.isnan(log2_slope([1.0, 0.0, 2.0], [1, 2, 4]))  # log(0)
    assert np.isnan(log2_slope([1.0, -1.0], [1, 2]))  # a negative value
