"""Tests of m3g_lite.audio: loading, per-frame rhythmic features, onsets."""
from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from m3g_lite import audio
from m3g_lite.errors import DataError

SR = audio.SAMPLE_RATE


@pytest.fixture(scope="session", autouse=True)
def _warm():
    audio.warm_up()  # numba compile once (cached with NUMBA_CACHE_DIR)


def tone(freq, seconds, sr, amp=0.5):
    t = np.arange(int(round(seconds * sr))) / sr
    return (amp * np.sin(2 * np.pi * freq * t)).astype(np.float32)


def click_train(clicks, seconds=5.0, seed=0):
    rng = np.random.default_rng(seed)
    y = 1e-3 * rng.standard_normal(int(seconds * SR)).astype(np.float32)  # quiet floor
    for c in clicks:
        i = int(c * SR)
        y[i:i + 80] += 0.8 * np.hanning(80) * np.sign(rng.standard_normal(80))  # 5 ms burst
    return y


@pytest.mark.parametrize("seconds", [0.5, 1.0, 2.37, 10.0])
@pytest.mark.parametrize("sr", [8000, 16000, 22050, 44100, 48000])
def test_one_feature_row_per_motion_frame(seconds, sr):
    f = audio.frame_features(tone(220, seconds, sr), sr=sr)
    assert f.shape == (round(seconds * audio.FPS), 2)
    assert f.dtype == np.float32 and np.isfinite(f).all()
    assert (f[:, 0] >= 0).all() and (f[:, 1] >= 0).all() and (f[:, 1] <= 1).all()


def test_band_energies_follow_the_tone_and_leave_r_unchanged():
    """bands=True adds three log band energies; columns 0-1 are the same numbers bit for bit."""
    for hz, loudest in ((200, 0), (1500, 1), (5000, 2)):
        y = tone(hz, 1.0, SR, amp=0.5)
        f5, f2 = audio.frame_features(y, sr=SR, bands=True), audio.frame_features(y, sr=SR)
        assert f5.shape == (30, 2 + len(audio.BAND_NAMES)) and f5.dtype == np.float32
        np.testing.assert_array_equal(f5[:, :2], f2)
        assert (f5[2:-2, 2:].argmax(1) == loudest).all(), (hz, f5[15, 2:])
    quiet = audio.frame_features(np.zeros(16000, np.float32), sr=SR, bands=True)
    np.testing.assert_allclose(quiet[:, 2:], -100.0)  # the floor, not -inf
    assert audio.frame_features(np.zeros(100, np.float32), sr=SR, bands=True).shape == (0, 5)


def test_frame_count_rule():
    # round(N * 30 / 16000), halves up; BEAT2 pairs 16000/30 samples with a frame
    assert audio.n_motion_frames(1_016_000) == 1905      # 63.5 s
    assert audio.n_motion_frames(800) == 2               # 1.5 frames -> 2 (half up)
    assert audio.n_motion_frames(799) == 1
    assert audio.n_motion_frames(266) == 0
    for n in [1, 533, 534, 16000, 12345, 160001]:
        assert audio.frame_features(np.full(n, 0.1, np.float32), sr=SR).shape[0] == audio.n_motion_frames(n)


def test_amplitude_is_rms():
    f = audio.frame_features(tone(200, 2.0, SR, amp=0.5), sr=SR)
    # a sine of amplitude A has RMS A / sqrt(2); the edges see librosa's zero padding
    np.testing.assert_allclose(f[2:-2, 1], 0.5 / np.sqrt(2), rtol=0.02)


def test_stereo_mixed_down(tmp_path):
    left, right = tone(440, 1.0, 44100, 0.4), tone(440, 1.0, 44100, 0.2)
    stereo = np.stack([left, right], axis=1)   # (N, 2), as soundfile gives it
    mono, sr = audio.load_audio(stereo, sr=44100)
    mono_ref, _ = audio.load_audio((left + right) / 2, sr=44100)
    assert sr == SR and mono.ndim == 1
    np.testing.assert_allclose(mono, mono_ref, atol=1e-6)
    # (2, N), as librosa gives it, and a stereo file
    np.testing.assert_allclose(audio.load_audio(stereo.T, sr=44100).samples, mono_ref, atol=1e-6)
    path = tmp_path / "stereo.wav"
    sf.write(path, stereo, 44100, subtype="FLOAT")
    np.testing.assert_allclose(audio.load_audio(path).samples, mono_ref, atol=1e-6)
    assert audio.frame_features(path).shape == (30, 2)


def test_resampling_keeps_frequency():
    for sr in (8000, 44100, 48000):
        y, out_sr = audio.load_audio(tone(440, 1.0, sr), sr=sr)
        assert out_sr == SR and abs(y.size - SR) <= 1
        spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
        peak_hz = np.argmax(spectrum) * SR / y.size
        assert abs(peak_hz - 440) <= 1.0


def test_int16_and_file_round_trip(tmp_path):
    y = tone(300, 0.5, SR, 0.5)
    pcm = (y * 32767).astype(np.int16)
    np.testing.assert_allclose(audio.load_audio(pcm, sr=SR).samples, y, atol=1e-4)
    path = audio.write_wav(tmp_path / "sub" / "t.wav", y)
    info = sf.info(path)
    assert (info.samplerate, info.channels, info.subtype) == (SR, 1, "PCM_16")
    np.testing.assert_allclose(audio.load_audio(path).samples, y, atol=1e-4)
    assert [p.name for p in path.parent.iterdir()] == ["t.wav"]  # no temp file left


def test_onsets_land_on_clicks():
    clicks = np.arange(0.5, 4.6, 0.5)
    onsets = audio.onset_times(click_train(clicks))
    hop_s = 512 / SR
    assert np.abs(onsets[:, None] - clicks[None]).min(axis=0).max() <= 2 * hop_s  # every click found
    assert np.abs(onsets[:, None] - clicks[None]).min(axis=1).max() <= 2 * hop_s  # no stray onsets


def test_onset_feature_peaks_at_click_frame():
    clicks = np.arange(0.5, 4.6, 0.5)
    f = audio.frame_features(click_train(clicks), sr=SR)
    for c in clicks:
        t = int(c * audio.FPS)
        window = f[t - 5:t + 6, 0]
        assert abs(int(np.argmax(window)) - 5) <= 1          # peak within one motion frame
        assert window.max() > 10 * np.median(f[:, 0])         # and it stands out


def test_mel_spectrogram_shape():
    m = audio.mel_spectrogram(tone(440, 1.0, SR))
    assert m.shape == (64, 1 + SR // 160)
    assert m.max() == pytest.approx(0.0) and m.min() >= -80.0


@pytest.mark.parametrize("bad,field", [
    (np.zeros(0, np.float32), "samples"),
    (np.array([0.0, np.nan, 0.1], np.float32), "samples"),
    (np.array([0.0, np.inf], np.float32), "samples"),
])
def test_bad_arrays(bad, field):
    with pytest.raises(DataError, match=f"field '{field}'"):
        audio.load_audio(bad, sr=SR)


def test_array_needs_rate():
    with pytest.raises(DataError, match="field 'sr'"):
        audio.load_audio(np.zeros(100, np.float32))


def test_missing_and_unreadable_files(tmp_path):
    missing = tmp_path / "nope.wav"
    with pytest.raises(DataError, match="field 'file'") as e:
        audio.load_audio(missing)
    assert str(missing) in str(e.value)
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"not audio at all")
    with pytest.raises(DataError, match="field 'file'") as e:
        audio.load_audio(junk)
    assert str(junk) in str(e.value)
    empty = tmp_path / "empty.wav"
    sf.write(empty, np.zeros(0, np.float32), SR)
    with pytest.raises(DataError, match="field 'samples'") as e:
        audio.load_audio(empty)
    assert str(empty) in str(e.value)


# ---- the NumPy feature path against librosa's own calls ------------------------------------------------------

def _librosa_reference(y: np.ndarray):
    """What frame_features computed before it stopped importing librosa: (mel, onset, rms) on the fine grid."""
    import librosa

    mel = librosa.feature.melspectrogram(y=y, sr=16000, n_fft=1024, hop_length=160, n_mels=64)
    onset = librosa.onset.onset_strength(S=librosa.power_to_db(mel), sr=16000, hop_length=160, n_fft=1024)
    rms = librosa.feature.rms(y=y, frame_length=512, hop_length=160)[0]
    return mel, onset, rms


def _signals():
    from m3g_lite.data import Beat2Folder
    from m3g_lite.paths import DATA_SAMPLES

    f = Beat2Folder(DATA_SAMPLES)
    out = [(i, audio.load_audio(f.paths(i).wav).samples) for i in f.ids()]
    r = np.random.default_rng(0)
    out.append(("white noise", (0.1 * r.standard_normal(16000 * 3)).astype(np.float32)))
    out.append(("1100 samples", (0.3 * r.standard_normal(1100)).astype(np.float32)))
    out.append(("silence", np.zeros(8000, np.float32)))
    return out


# Two implementations of the same sums round differently in the last bits, and how depends on the kernels the
# CPU gets (OpenBLAS, NumPy's dispatched loops), not on the code. scripts/experiments/kernel_tolerances.py measured the
# largest difference, on every corpus clip under the native AVX-512, forced AVX2 and forced SSE4.2 kernels of
# one machine: 1.5e-7 of the array's largest value (mel power 6e-8, onset 1.5e-7, RMS 0). The tests allow
# 1e-5 of it: a bug moves these numbers by whole percents, a CPU by float32's last digit.
RTOL = 1e-5


def assert_close(ours: np.ndarray, ref: np.ndarray, what: str) -> None:
    assert ours.shape == ref.shape and ours.dtype == ref.dtype, what
    np.testing.assert_allclose(ours, ref, rtol=RTOL, atol=RTOL * float(np.max(np.abs(ref)) or 1.0), err_msg=what)


def test_the_numpy_spectra_are_librosas_within_float32_rounding():
    import librosa

    assert_close(audio._mel_basis(), librosa.filters.mel(sr=16000, n_fft=1024, n_mels=64), "mel basis")
    for name, y in _signals():
        mel, onset, rms = _librosa_reference(y)
        assert_close(audio._mel_power(y), mel, f"mel power of {name}")
        assert_close(audio._onset_strength(audio._mel_power(y)), onset, f"onset strength of {name}")
        assert_close(audio._rms(y), rms, f"RMS of {name}")


@pytest.mark.parametrize("sr", [44100, 22050, 8000, 48000])
def test_resampling_is_librosas(sr):
    """Ours calls soxr as librosa does (measured difference 0 under every kernel setting); a tolerance all the same,
    since soxr picks its own SIMD code per CPU."""
    import librosa

    r = np.random.default_rng(sr)
    x = (0.2 * np.sin(2 * np.pi * 300 * np.arange(sr * 2) / sr) + 0.01 * r.standard_normal(sr * 2)).astype(np.float32)
    ours = audio.load_audio(x, sr=sr).samples
    theirs = librosa.resample(x, orig_sr=sr, target_sr=16000, res_type="soxr_hq")
    assert_close(ours, theirs, f"resampled from {sr} Hz")


def test_generation_features_need_no_librosa():
    import subprocess
    import sys

    code = ("import sys, numpy as np; from m3g_lite.audio import frame_features, load_audio; "
            "frame_features(load_audio(np.zeros(44100, np.float32), sr=44100).samples, sr=16000); "
            "print('librosa' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"
