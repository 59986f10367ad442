"""Audio in, rhythm out: loading speech and the per-frame rhythmic features r.

M3G's token predictor (M3G paper, Eq. 8) turns speech into
*rhythmic features* ``r`` = onset strength ``o`` and amplitude ``a``, one
vector per motion frame. BEAT2 stores 16 kHz mono wav and 30 fps motion
(BEAT2 dataset page), so one motion frame pairs with 16000 / 30 = 533.3 audio
samples -- not an integer, which is why the features are computed on a fine
10 ms grid and then pooled into motion frames (see :func:`frame_features`).

The beat-consistency metric needs audio onsets exactly as the field computes
them: ``librosa.onset.onset_detect`` at 16 kHz with hop 512 (EMAGE's
evaluation code, PantoMatrix repository); :func:`onset_times` is that call.

librosa compiles numba code on its first call (~30 s). Set ``NUMBA_CACHE_DIR``
to a folder that survives between runs and call :func:`warm_up` once.

Shapes: N audio samples, T motion frames, C channels.
"""
from __future__ import annotations

import functools
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import soundfile as sf

from .errors import DataError
from .fileio import atomic_write, machine_errors

__all__ = ["SAMPLE_RATE", "FPS", "FEATURE_NAMES", "BAND_NAMES", "BAND_EDGES", "AUDIO_DIMS", "Audio", "load_audio", "n_motion_frames",
           "frame_features", "loudest_db", "onset_times", "mel_spectrogram", "write_wav", "warm_up"]

SAMPLE_RATE = 16000  # BEAT2's wave16k/ folder: every clip is resampled to this
FPS = 30             # BEAT2 motion frame rate (mocap_frame_rate in the npz)
FEATURE_NAMES = ("onset", "amplitude")  # the two columns of frame_features: the paper's r (Eq. 8)
# Three more columns with bands=True (m3g_lite's deviation "band-audio", m3g_lite.stage2.DEVIATIONS; the
# paper's r has only onset and amplitude): the log energy of three ranges of the 64 mel bands. The ranges
# are m3g_lite's choice, untuned: below about 0.75 kHz (voicing: pitch and the first formant), 0.75-2.4 kHz
# (the second formant: which vowel), above 2.4 kHz (fricatives and bursts: s, t, k).
BAND_NAMES = ("band_low", "band_mid", "band_high")
BAND_EDGES = (0, 16, 40, 64)  # mel band indices: BAND_NAMES[j] sums bands BAND_EDGES[j] .. BAND_EDGES[j+1]-1
AUDIO_DIMS = (len(FEATURE_NAMES), len(FEATURE_NAMES) + len(BAND_NAMES))  # columns of frame_features: r, r + bands

# Fine analysis grid: 160 samples = 10 ms at 16 kHz. A motion frame (33.3 ms)
# always holds 3 or 4 of these, so pooling never meets an empty frame.
_FINE_HOP = 160
_FINE_NFFT = 1024    # 64 ms window: enough frequency resolution for speech onsets
_RMS_FRAME = 512     # 32 ms RMS window, about one motion frame
_N_MELS = 64         # 128 mel bands would leave empty filters at n_fft=1024, 16 kHz
_ONSET_HOP = 512     # the field's beat-consistency setting (EMAGE's evaluation code, PantoMatrix)


class Audio(NamedTuple):
    samples: np.ndarray  # (N,) float32 in [-1, 1], mono
    sr: int              # always SAMPLE_RATE


def _to_float(x: np.ndarray, path) -> np.ndarray:
    """Integer PCM to float in [-1, 1]; floats pass through as float32."""
    if x.dtype.kind == "f":
        return x.astype(np.float32, copy=False)
    if x.dtype.kind == "i":
        return (x / float(2 ** (8 * x.dtype.itemsize - 1))).astype(np.float32)
    if x.dtype.kind == "u":  # 8-bit wav is unsigned with its zero at 128
        half = float(2 ** (8 * x.dtype.itemsize - 1))
        return ((x - half) / half).astype(np.float32)
    raise DataError(path, "samples", "a numeric audio array", got=f"dtype {x.dtype}")


def _mono(x: np.ndarray, path, channel_axis: int | None = None) -> np.ndarray:
    """(N,), (N, C) or (C, N) -> (N,). Unless told, the shorter axis of a 2-D
    array is the channel axis: soundfile gives (N, C), librosa gives (C, N)."""
    if x.ndim == 1:
        return x
    if x.ndim != 2:
        raise DataError(path, "samples", "a 1-D or 2-D (samples x channels) array", got=f"shape {x.shape}")
    if channel_axis is None:
        channel_axis = 0 if x.shape[0] < x.shape[1] else 1
    return x.mean(axis=channel_axis)  # mix-down: the average keeps the level in [-1, 1]


def _check_samples(x: np.ndarray, path) -> None:
    if x.size == 0:
        raise DataError(path, "samples", "at least one audio sample", got="empty audio")
    bad = ~np.isfinite(x)
    if bad.any():
        n_nan = int(np.isnan(x).sum())
        raise DataError(path, "samples", "finite values", got=f"{n_nan} NaN and {int(bad.sum()) - n_nan} inf")


def _check_wav_length(path: Path) -> None:
    """A WAV whose header and sample data disagree: libsndfile reads what the header says without a word, so
    the header is read here. More data promised than the file holds: the file was cut short (a copy stopped
    early). Fewer than it holds, and what follows is no WAV chunk: the header was never updated (a recorder
    stopped without closing the file), and the rest of the speech would be silently dropped."""
    with open(path, "rb") as f:
        head = f.read(12)
        if head[:4] != b"RIFF" or head[8:12] != b"WAVE":
            return
        size = path.stat().st_size
        while True:
            chunk = f.read(8)
            if len(chunk) < 8:
                return
            n = int.from_bytes(chunk[4:8], "little")
            if chunk[:4] == b"data":
                have = size - f.tell()
                if n == 0xFFFFFFFF:  # a streamed file that does not know its length
                    return
                if n > have:
                    raise DataError(path, "data", f"{n} bytes of samples, as its header says",
                                    f"{have} bytes: the file is cut short ({have / max(n, 1):.0%} of it)")
                f.seek(n + (n & 1), 1)  # chunks are padded to an even length
                extra = _bytes_after_chunks(f, size)
                if extra:
                    raise DataError(path, "data", f"{n} bytes of samples, as its header says",
                                    f"{n + extra} bytes after it: the header was not updated (a recording not "
                                    "closed?), and the rest would be dropped; re-save the whole file, e.g. "
                                    "ffmpeg -ignore_length 1 -i IN.wav OUT.wav")
                return
            f.seek(n + (n & 1), 1)


def _bytes_after_chunks(f, size: int) -> int:
    """How many bytes from the current position on are not well-formed RIFF chunks (an id of four ASCII
    characters and a length within the file: a LIST or id3 chunk after the samples is fine); 0 if all are."""
    start = f.tell()
    while size - f.tell() >= 8:
        chunk = f.read(8)
        n = int.from_bytes(chunk[4:8], "little")
        if not (chunk[:4].isascii() and chunk[:4].decode("ascii").isprintable()) or f.tell() + n > size:
            return size - start
        f.seek(n + (n & 1), 1)
    return 0  # fewer than 8 bytes left: padding, no samples


def _read_file(path: Path) -> tuple[np.ndarray, int]:
    """(N,) mono samples and rate. soundfile first; librosa (audioread) after."""
    if not path.is_file():
        raise DataError(path, "file", "an audio file", got="a folder" if path.is_dir() else "no such file")
    with machine_errors(path):  # a file this user may not read: one line naming it
        _check_wav_length(path)
    try:
        x, sr = sf.read(str(path), dtype="float32", always_2d=True)  # (N, C)
        return _mono(x, path, channel_axis=1), int(sr)
    except Exception as sf_err:  # soundfile raises LibsndfileError / RuntimeError
        try:
            import librosa
            with warnings.catch_warnings():  # its "PySoundFile failed" notice; we report below
                warnings.simplefilter("ignore")
                x, sr = librosa.load(str(path), sr=None, mono=False)  # (C, N) or (N,)
            return _mono(np.asarray(x, dtype=np.float32), path, channel_axis=0), int(sr)
        except Exception as lr_err:
            raise DataError(path, "file", "an audio file soundfile or librosa can read (wav, flac, ogg)",
                            got=f"{_said(sf_err)}; librosa: {_said(lr_err)}") from lr_err


def _said(e: BaseException) -> str:
    """An exception as its name and first line (an exception without a message is not an empty reason)."""
    first = str(e).splitlines()[0] if str(e).strip() else ""
    return f"{type(e).__name__}: {first}" if first else type(e).__name__


def load_audio(path_or_array, sr: int | None = None) -> Audio:
    """Load a file (wav/flac/...) or a raw array as 16 kHz mono float32.

    Stereo is mixed down by averaging channels; other rates are resampled with
    librosa's soxr resampler. A raw array needs its rate ``sr``; for a file the
    header gives the rate, so ``sr`` must be left out. Returns ``Audio(samples,
    16000)``, which unpacks like ``samples, sr = load_audio(...)``.
    """
    if isinstance(path_or_array, (str, Path)):
        path = Path(path_or_array)
        if sr is not None:
            raise ValueError(f"load_audio({path}): a file carries its own sample rate; leave sr out "
                             f"(the result is always {SAMPLE_RATE} Hz)")
        x, sr = _read_file(path)
    else:
        path = None
        if sr is None:
            raise DataError(None, "sr", "the sample rate of a raw audio array (e.g. sr=16000)", got="None")
        if not (np.isscalar(sr) and float(sr) > 0 and float(sr) == int(sr)):
            raise DataError(None, "sr", "a positive integer sample rate in Hz", got=repr(sr))
        sr = int(sr)
        x = _mono(_to_float(np.asarray(path_or_array), None), None)
    _check_samples(x, path)  # before resampling, which would smear a NaN everywhere
    if sr != SAMPLE_RATE:
        x = _resample(x, sr)
    return Audio(np.ascontiguousarray(x, dtype=np.float32), SAMPLE_RATE)


def _resample(x: np.ndarray, sr: int) -> np.ndarray:
    """(N,) at ``sr`` -> 16 kHz: soxr's high-quality resampler, the length ceil(N * 16000 / sr) (cut or
    zero-padded). This is what ``librosa.resample(res_type="soxr_hq")`` does, called without librosa, whose
    import costs a fresh process about a second; tests/test_audio.py holds the two equal bit for bit."""
    import soxr

    n = int(np.ceil(x.shape[-1] * (float(SAMPLE_RATE) / sr)))
    y = soxr.resample(x, sr, SAMPLE_RATE, quality="soxr_hq")
    y = y[:n] if len(y) >= n else np.pad(y, (0, n - len(y)))
    return np.asarray(y, dtype=x.dtype)


def n_motion_frames(n_samples: int, fps: int = FPS, sr: int = SAMPLE_RATE) -> int:
    """Motion frames that ``n_samples`` of audio pair with: round(N * fps / sr),
    halves rounded up (integer arithmetic, so no float or banker's rounding).

    BEAT2 pairs 16000/30 samples with one frame; a 63.5 s clip gives 1905.
    BEAT2's own npz may hold one frame more or less than this: a data loader
    crops both streams to the shorter.
    """
    return (2 * n_samples * fps + sr) // (2 * sr)


def frame_features(wav_path_or_array, sr: int | None = None, fps: int = FPS, bands: bool = False,
                   loudest_db: float | None = None) -> np.ndarray:
    """Rhythmic features r = (onset o, amplitude a) per motion frame (Eq. 8).

    Returns (T, 2) float32 (``bands``: (T, 5), see below) with T = :func:`n_motion_frames` (N), N the number of
    samples at 16 kHz. Motion frame t covers the time span [t/fps, (t+1)/fps).
    Both features are computed on a fine 10 ms grid (hop 160) and pooled over
    the fine frames whose centres fall inside that span:

    - column 0, onset: ``librosa.onset.onset_strength``'s number (spectral flux of the
      log-mel spectrogram, in dB, >= 0; computed here with NumPy, bit for bit
      librosa's, see :func:`_mel_power`), left as librosa gives it -- no
      per-clip rescaling, so a 64-frame training window and the full clip see
      the same numbers. Pooled by the **max**: an onset is a peak, and an
      average would blur it. Its dB are floored 80 dB below the loudest bin of
      the signal (librosa's ``top_db``), or below ``loudest_db`` where that is
      louder: streaming (:mod:`m3g_lite.stream`) passes the loudest heard so far.
    - column 1, amplitude: RMS of the waveform (samples in [-1, 1], so RMS is
      in [0, 1]), pooled as the root of the mean power over the span. Its 32 ms
      windows are centred, so a sound reaches the frame before it by <= 16 ms.
    - columns 2-4 with ``bands`` (:data:`BAND_NAMES`): 10 log10 of the mel power summed over
      each range of :data:`BAND_EDGES`, averaged over the span (power, then dB; 1e-10 floor, so
      silence reads -100 dB). They come from the same mel spectrogram the onset is computed
      from, so columns 0-1 are the same numbers with or without them.
    """
    samples, _ = load_audio(wav_path_or_array, sr=sr)
    if not (0 < fps <= SAMPLE_RATE // _FINE_HOP):
        raise ValueError(f"fps must be in (0, {SAMPLE_RATE // _FINE_HOP}] so that every motion frame "
                         f"holds a 10 ms analysis frame, got {fps}")
    T = n_motion_frames(samples.size, fps)
    C = 2 + len(BAND_NAMES) * bands
    if T == 0:  # under half a frame of audio
        return np.zeros((0, C), np.float32)

    if samples.size < _FINE_NFFT:  # trailing zeros spare librosa's short-signal warning;
        samples = np.pad(samples, (0, _FINE_NFFT - samples.size))  # frames past T are dropped
    # (K,) fine frames, K = 1 + N // 160, fine frame k centred at sample k * 160
    mel = _mel_power(samples)            # (M, K)
    onset = _onset_strength(mel, loudest_db)  # (K,)
    rms = _rms(samples)                  # (K,)
    K = min(onset.size, rms.size)
    onset, rms = onset[:K], rms[:K]
    band = np.stack([mel[a:b, :K].sum(0) for a, b in zip(BAND_EDGES[:-1], BAND_EDGES[1:])], axis=1)  # (K, 3)

    # motion frame of each fine frame: floor(k * hop * fps / sr), integer math
    frame_of = (np.arange(K) * _FINE_HOP * fps) // SAMPLE_RATE  # (K,) non-decreasing
    keep = frame_of < T                   # fine frames past the last motion frame
    frame_of, onset, rms, band = frame_of[keep], onset[keep], rms[keep], band[keep]
    starts = np.searchsorted(frame_of, np.arange(T))  # (T,) first fine frame of each motion frame
    assert np.array_equal(frame_of[starts], np.arange(T)), "a motion frame without a fine frame"
    o = np.maximum.reduceat(onset, starts)                                   # (T,)
    counts = np.diff(np.append(starts, frame_of.size))                       # (T,) fine frames each
    a = np.sqrt(np.add.reduceat(rms.astype(np.float64) ** 2, starts) / counts)  # (T,)
    cols = [o, a]
    if bands:
        power = np.add.reduceat(band.astype(np.float64), starts, axis=0) / counts[:, None]  # (T, 3)
        cols += list((10.0 * np.log10(np.maximum(power, 1e-10))).T)
    return np.stack(cols, axis=1).astype(np.float32)  # (T, C)


# ---- the fine-grid spectra, without librosa ------------------------------------------------------------
# frame_features needs three of librosa's functions (melspectrogram, onset_strength, rms) at fixed settings.
# Importing librosa (and its numba JIT) costs a fresh `generate` process more than the whole model, so they
# are written out here for exactly those settings: the same definitions, the same NumPy calls in the same
# precision, so the results are bit for bit librosa 0.11's (tests/test_audio.py compares them on every corpus
# clip, noise, a short clip and resampled speech). The metrics (onset_times) and the plots keep librosa.

def _hann(n: int) -> np.ndarray:
    """(n,) float64 periodic Hann window, computed as scipy.signal.get_window('hann', n) computes it."""
    return 0.5 + 0.5 * np.cos(np.linspace(-np.pi, np.pi, n + 1)[:-1])


def _hz_to_mel(f: np.ndarray) -> np.ndarray:
    """Slaney's mel scale: linear below 1 kHz (200/3 Hz per mel), logarithmic above (27 mels per factor 6.4)."""
    f = np.asarray(f, dtype=np.float64)
    log = f >= 1000.0
    return np.where(log, 15.0 + np.log(np.where(log, f, 1000.0) / 1000.0) / (np.log(6.4) / 27.0), f / (200.0 / 3))


def _mel_to_hz(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    return np.where(m >= 15.0, 1000.0 * np.exp((np.log(6.4) / 27.0) * (m - 15.0)), (200.0 / 3) * m)


@functools.lru_cache(maxsize=1)
def _mel_basis() -> np.ndarray:
    """(M, F) float32 triangular mel filters over the F = 513 FFT bins, 0 Hz to 8 kHz, each divided by its
    width in Hz (Slaney's area normalisation): librosa.filters.mel's defaults at 16 kHz, n_fft 1024, 64 bands."""
    fft_hz = np.linspace(0, SAMPLE_RATE / 2, 1 + _FINE_NFFT // 2)
    edges = _mel_to_hz(np.linspace(_hz_to_mel(0.0), _hz_to_mel(SAMPLE_RATE / 2.0), _N_MELS + 2))  # (M + 2,) Hz
    width = np.diff(edges)
    ramps = np.subtract.outer(edges, fft_hz)  # (M + 2, F)
    w = np.zeros((_N_MELS, 1 + _FINE_NFFT // 2), np.float32)
    for i in range(_N_MELS):  # rising from edge i to i + 1, falling to edge i + 2
        w[i] = np.maximum(0, np.minimum(-ramps[i] / width[i], ramps[i + 2] / width[i + 1]))
    w *= (2.0 / (edges[2:] - edges[:-2]))[:, None]
    return w


def _frames(y: np.ndarray, length: int) -> np.ndarray:
    """(K, length) windows of y centred at every 160th sample (zero-padded at both ends), K = 1 + N // 160."""
    from numpy.lib.stride_tricks import sliding_window_view

    return sliding_window_view(np.pad(y, length // 2), length)[::_FINE_HOP]


_BLOCK = 2048  # fine frames per block (20 s of audio): memory stays flat however long the recording


def _mel_power(y: np.ndarray) -> np.ndarray:
    """(M, K) float32 mel power of (N,) float32 samples: |STFT|^2 (Hann, 1024, hop 160) through the filters.

    Computed in blocks of :data:`_BLOCK` frames: a frame's spectrum depends on its own samples only, so
    the blocks give the same numbers as one pass, with a peak of about 50 MB instead of 1 GB for 10 minutes."""
    frames, window, basis = _frames(y, _FINE_NFFT), _hann(_FINE_NFFT), _mel_basis()
    out = np.empty((_N_MELS, len(frames)), np.float32)
    for a in range(0, len(frames), _BLOCK):
        spec = np.fft.rfft(window * frames[a:a + _BLOCK], axis=-1).astype(np.complex64)  # (B, F)
        out[:, a:a + _BLOCK] = np.einsum("...ft,mf->...mt", (np.abs(spec) ** 2).T, basis, optimize=True)
    return out


def _onset_strength(mel: np.ndarray, loudest_db: float | None = None) -> np.ndarray:
    """(K,) spectral flux: per fine frame, the mean over bands of the rise in dB since the frame before
    (falls count 0), the dB floored at 1e-10 power and at 80 dB below the loudest bin; shifted by 4 fine
    frames (one of the difference, three of the window's centring), the first ones 0."""
    db = 10.0 * np.log10(np.maximum(1e-10, mel))
    top = db.max() if loudest_db is None else max(db.max(), loudest_db)
    db = np.maximum(db, top - 80.0)
    flux = np.maximum(0.0, db[:, 1:] - db[:, :-1]).mean(axis=0)  # (K - 1,)
    return np.pad(flux, (1 + _FINE_NFFT // (2 * _FINE_HOP), 0))[: db.shape[1]]


def loudest_db(samples: np.ndarray) -> float:
    """The loudest mel bin of 16 kHz ``samples`` in dB (what :func:`frame_features` floors the onset's dB from)."""
    y = np.asarray(samples, np.float32)
    if y.size < _FINE_NFFT:
        y = np.pad(y, (0, _FINE_NFFT - y.size))
    return float((10.0 * np.log10(np.maximum(1e-10, _mel_power(y)))).max())  # as _onset_strength computes it


def _rms(y: np.ndarray) -> np.ndarray:
    """(K,) root mean square of the 512-sample windows centred at every 160th sample (in blocks, as above)."""
    frames = _frames(y, _RMS_FRAME)
    return np.concatenate([np.sqrt(np.mean(np.abs(frames[a:a + _BLOCK]) ** 2, axis=-1))
                           for a in range(0, len(frames), _BLOCK)])


def onset_times(samples, sr: int = SAMPLE_RATE) -> np.ndarray:
    """Audio onsets in seconds, as the beat-consistency metric uses them:
    ``librosa.onset.onset_detect`` at 16 kHz, hop 512, other settings librosa's
    defaults (as EMAGE's evaluation code, PantoMatrix repository). ``samples`` may also be a file path."""
    import librosa
    if isinstance(samples, (str, Path)):
        y, _ = load_audio(samples)
    else:
        y, _ = load_audio(samples, sr=sr)
    return librosa.onset.onset_detect(y=y, sr=SAMPLE_RATE, hop_length=_ONSET_HOP, units="time")


def mel_spectrogram(samples, sr: int = SAMPLE_RATE, n_mels: int = _N_MELS) -> np.ndarray:
    """Log-mel spectrogram for plots: (n_mels, frames) in dB, 0 dB = the loudest
    bin, floor at -80 dB. Frame k is centred at k * 10 ms (hop 160 at 16 kHz)."""
    import librosa
    y, _ = load_audio(samples, sr=sr)
    S = librosa.feature.melspectrogram(y=y, sr=SAMPLE_RATE, n_fft=_FINE_NFFT, hop_length=_FINE_HOP,
                                       n_mels=n_mels)  # (n_mels, frames) power
    return librosa.power_to_db(S, ref=np.max, top_db=80.0).astype(np.float32)


def write_wav(path: str | Path, samples, sr: int = SAMPLE_RATE) -> Path:
    """Write 16-bit PCM wav atomically (temp file beside ``path``, then rename).

    ``samples`` is (N,) mono or (N, C); values outside [-1, 1] are clipped,
    since 16-bit PCM cannot hold them.
    """
    path = Path(path)
    x = _to_float(np.asarray(samples), path)
    if x.ndim not in (1, 2):
        raise DataError(path, "samples", "a 1-D or (samples x channels) array", got=f"shape {x.shape}")
    _check_samples(x, path)
    with atomic_write(path, "wb") as f:
        sf.write(f, np.clip(x, -1.0, 1.0), int(sr), format="WAV", subtype="PCM_16")
    return path


def warm_up() -> None:
    """Run every librosa call of this module once on 1 s of synthetic audio, so
    numba compiles (and caches, with ``NUMBA_CACHE_DIR`` set) before real work."""
    t = np.arange(22050) / 22050.0
    y = (0.1 * np.sin(2 * np.pi * 220.0 * t) * (t % 0.25 < 0.05)).astype(np.float32)
    samples, _ = load_audio(y, sr=22050)  # resample path
    frame_features(samples, sr=SAMPLE_RATE)
    onset_times(samples)
    mel_spectrogram(samples)
