"""What each token series contributes in frequency (m3g_lite.spectrum): the statistics, and the view on the
shipped tokenizer."""
import numpy as np
import pytest

from m3g_lite.spectrum import SEGMENT, centroid, format_series_spectrum, median_frequency, series_spectrum

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def test_median_and_centroid_of_known_spectra():
    f = np.array([0.0, 1.0, 2.0, 3.0])
    assert median_frequency(f, np.array([0.0, 0.0, 1.0, 0.0])) == pytest.approx(1.5)  # all power in one bin
    assert centroid(f, np.array([0.0, 1.0, 0.0, 1.0])) == pytest.approx(2.0)
    assert np.isnan(median_frequency(f, np.zeros(4))) and np.isnan(centroid(f, np.zeros(4)))


def test_a_sine_contribution_sits_at_its_frequency():
    from m3g_lite.spectrum import _psd

    t = np.arange(600) / 30.0
    x = np.sin(2 * np.pi * 2.0 * t)[:, None] + 5.0  # 2 Hz on an offset the detrending removes
    f, p = _psd(x, 30)
    assert centroid(f, p) == pytest.approx(2.0, abs=0.15) and f[1] - f[0] == pytest.approx(30 / SEGMENT)


def test_the_shipped_tokenizers_series_spectra():
    from m3g_lite.data import Beat2Folder
    from m3g_lite.paths import CHECKPOINTS, DATA_SAMPLES
    from m3g_lite.stage1 import tokenizers_from_checkpoint

    tok = tokenizers_from_checkpoint(CHECKPOINTS / "tokenizer_mgvqvae.pt")
    folder = Beat2Folder(DATA_SAMPLES)
    motions = [folder.load(i).motion for i in folder.ids("test")[:2]]
    s = series_spectrum(tok, motions, "upper")
    assert s.power.shape == (4, len(s.freqs)) and s.frames_per_token == (1, 2, 4, 8)
    assert np.all(s.power >= 0) and np.all(s.power.sum(1) > 0)  # every series changes the output
    assert s.frames == sum(len(m) for m in motions)
    assert 0 < s.data_centroid < 15 and all(0 < c < 15 for c in s.centroids)
    text = format_series_spectrum(s)
    assert text.count("frame") >= 4 and "centroid" in text
    with pytest.raises(ValueError, match="no part"):
        series_spectrum(tok, motions, "tail")


def test_the_command_works_on_a_folder_without_annotations_or_split(capsys):
    """series-spectrum on data_samples/slice (one clip, no split file, like a BEAT2 download)."""
    import json

    from m3g_lite.cli import main
    from m3g_lite.paths import DATA_SAMPLES

    assert main(["series-spectrum", "--data", str(DATA_SAMPLES / "slice"), "--parts", "upper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    row = out["parts"]["upper"]
    assert row["frames_per_token"] == [1, 2, 4, 8] and len(row["centroid_hz"]) == 4 and row["frames"] > 0


def test_the_centroid_slope_and_its_test():
    from m3g_lite.spectrum import centroid_slope, centroid_slope_test

    sizes = [1, 2, 4, 8]
    assert centroid_slope([8.0, 4.0, 2.0, 1.0], sizes) == pytest.approx(-np.log(2))  # halves per doubling
    assert centroid_slope([1.0, 1.0, 1.0, 1.0], sizes) == pytest.approx(0.0)
    rows = [{"part": "upper", "frames_per_token": sizes, "centroid_hz": [1.0 * f, 0.8 * f, 0.6 * f, (0.4 + d) * f]}
            for f, d in ((1.0, 0.0), (1.1, 0.05), (0.9, 0.1), (1.2, 0.02), (1.05, 0.07))]  # a fall in every seed
    t = centroid_slope_test(rows, "upper")
    assert t.falls_per_seed == 5 and t.mean < 0 and len(t.slopes) == 5 and t.p < 0.05
    noisy = [{"part": "upper", "frames_per_token": sizes, "centroid_hz": c}
             for c in ([1, 0.9, 0.8, 0.7], [0.7, 0.8, 0.9, 1.0], [1, 1.1, 0.9, 1.0])]
    assert centroid_slope_test(noisy, "upper").p > 0.05  # falls in one seed, rises in another: not shown
    with pytest.raises(ValueError, match="no rows"):
        centroid_slope_test(rows, "hands")
