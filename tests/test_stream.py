"""Streaming generation: features as the audio arrives, the lookahead a frame waits for, the command."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from m3g_lite.audio import SAMPLE_RATE, frame_features, load_audio, loudest_db, n_motion_frames
from m3g_lite.bounds import BadValue
from m3g_lite.errors import DataError
from m3g_lite.motion import FPS
from m3g_lite.stream import StreamConfig, StreamFeatures, Streamer, stream_motion

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parent.parent
WAV = ROOT / "data_samples" / "wave16k" / "1_kal_0_1_1.wav"


@pytest.fixture(scope="module")
def speech() -> np.ndarray:
    return load_audio(WAV).samples[: 8 * SAMPLE_RATE]  # 8 s of corpus speech


@pytest.fixture(scope="module")
def model(tiny_m3g):
    return tiny_m3g()


def streamed_features(x: np.ndarray, chunk: int, loudest=None) -> np.ndarray:
    sf = StreamFeatures(loudest)
    parts = [sf.push(x[a:a + chunk]) for a in range(0, len(x), chunk)]
    return np.concatenate(parts + [sf.finish()])


# Streamed and offline features are two code paths over the same samples (blocks of other lengths through
# OpenBLAS's matrix products), so they agree to float32 rounding, and how they round depends on the CPU's
# kernels. Measured by scripts/experiments/kernel_tolerances.py under the native AVX-512, forced AVX2 and SSE4.2 kernels:
# at most 3.8e-8 of the largest feature (3.8e-6 absolute). Allowed: 1e-5 of it.
RTOL = 1e-5


def close(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise: does a agree with b to float32 rounding (RTOL, relative to b's largest value)?"""
    return np.abs(a - b) <= RTOL * (np.abs(b) + float(np.max(np.abs(b))))


@pytest.mark.parametrize("chunk", [1600, 587, 16000])
def test_streamed_features_are_offline_ones_when_the_floor_is_known(speech, chunk):
    offline = frame_features(speech, sr=SAMPLE_RATE, bands=True)
    streamed = streamed_features(speech, chunk, loudest_db(speech))
    assert streamed.shape == offline.shape and close(streamed, offline).all()


def test_live_features_differ_only_in_the_onset_floor_and_only_until_the_loudest_sound(speech):
    offline = frame_features(speech, sr=SAMPLE_RATE, bands=True)
    live = streamed_features(speech, 1600)
    assert live.shape == offline.shape
    assert close(live[:, 1:], offline[:, 1:]).all()  # amplitude and band energies: no floor, no difference
    differs = np.nonzero(~close(live[:, 0], offline[:, 0]))[0]
    assert differs.size > 0  # this speech is quiet at first: a floor from the sound so far is lower than offline's
    # once the loudest bin of the recording has been heard, the floor is offline's and so is every frame after
    sf, reached = StreamFeatures(), None
    for a in range(0, len(speech), 1600):
        sf.push(speech[a:a + 1600])
        if sf.loudest >= loudest_db(speech):
            reached = a + 1600
            break
    assert reached is not None
    assert differs.max() < reached / SAMPLE_RATE * FPS


def test_a_frame_hears_exactly_its_lookahead(model, speech):
    """Frames that came out before the audio changed are the same: each waits for latency_s of audio, no more."""
    cut = 5 * SAMPLE_RATE
    other = speech.copy()
    other[cut:] = np.random.default_rng(0).normal(0, 0.1, len(speech) - cut).astype(np.float32)
    for lookahead in (0, 4):
        cfg = StreamConfig(lookahead=lookahead)
        a, sa = stream_motion(model, speech, config=cfg, loudest_db=0.0)
        b, _ = stream_motion(model, other, config=cfg, loudest_db=0.0)
        assert len(a) == len(b) == n_motion_frames(len(speech))
        lat = sa.measured_latency_s()
        assert lat[16:].max() <= sa.latency_s + 0.1 + 1e-9  # the algorithmic latency plus one 100 ms chunk
        assert lat[16:].max() > sa.latency_s - 1e-9        # and no less: the stated figure is the real one
        before = np.asarray(sa.heard_at) <= cut  # frames emitted before any changed sample had arrived
        assert before.sum() > 100
        assert np.array_equal(a.poses[before], b.poses[before])
        assert not np.array_equal(a.poses[~before], b.poses[~before])


def test_the_motion_does_not_depend_on_the_chunk_size(model, speech):
    # the floor of the onsets' dB known (the recording's loudest bin): the features are then the same however the
    # audio is cut (0.0 dB is below this speech's loudest bin, so the floor would rise as louder audio arrives
    # and move the scores, which the face's expected codes show though the tokens do not)
    from m3g_lite.skeleton import JOINT_NAMES

    top = loudest_db(speech)
    a, _ = stream_motion(model, speech, chunk_s=0.1, loudest_db=top)
    b, _ = stream_motion(model, speech, chunk_s=0.37, loudest_db=top)
    jaw = JOINT_NAMES.index("jaw")
    body = [j for j in range(a.poses.shape[1]) if j != jaw]
    # The body is decoded from chosen tokens: the same tokens, the same numbers.
    assert np.array_equal(a.poses[:, body], b.poses[:, body]) and np.array_equal(a.trans, b.trans)
    # The face (its expressions and the jaw) is decoded from expected codes, a smooth function of the scores, and
    # the features of two chunkings agree to float32 rounding (RTOL above): measured 1.2e-7 under AVX2 kernels,
    # 0 under AVX-512. Allowed: 1e-5.
    np.testing.assert_allclose(a.poses[:, jaw], b.poses[:, jaw], atol=1e-5)
    np.testing.assert_allclose(a.expressions, b.expressions, atol=1e-5)


def test_push_returns_the_frames_as_they_come_and_finish_the_rest(model, speech):
    st = Streamer(model, seed=1)
    got = [st.push(speech[a:a + 1600]) for a in range(0, len(speech), 1600)]
    tail = st.finish()
    frames = sum(len(m) for m in got if m is not None) + (len(tail) if tail is not None else 0)
    assert frames == len(st.motion()) == n_motion_frames(len(speech))
    assert got[0] is None  # 100 ms is not yet a window's worth
    assert len(st.compute_ms) == len(got) and all(ms > 0 for ms in st.compute_ms)
    whole = np.concatenate([m.poses for m in got if m is not None] + ([tail.poses] if tail is not None else []))
    assert np.array_equal(whole, st.motion().poses)


def test_translation_continues_across_steps(model, speech):
    m, _ = stream_motion(model, speech, start_trans=np.array([1.0, 0.9, -2.0]))
    assert np.allclose(m.trans[0], [1.0, m.trans[0, 1], -2.0])
    steps = np.linalg.norm(np.diff(m.trans[:, [0, 2]], axis=0), axis=1)
    # no step boundary (every 8 frames) jumps more than the largest step inside the steps
    inside = np.delete(steps, np.arange(15, len(steps), 8))
    assert steps[15::8].max() <= inside.max() + 1e-6


@pytest.mark.parametrize("samples", [0, 2000])
def test_too_little_audio_is_a_clear_error(model, samples):
    st = Streamer(model)
    st.push(np.zeros(samples, np.float32))
    with pytest.raises(DataError, match="at least 8 frames"):
        st.finish()


def test_bad_settings_name_the_setting(model):
    with pytest.raises(BadValue, match="lookahead"):
        StreamConfig(lookahead=17)
    with pytest.raises(BadValue, match="temperature"):
        Streamer(model, temperature=-1)
    with pytest.raises(DataError, match="speaker"):
        Streamer(model, speaker=99)


def test_generate_stream_command(tmp_path, capsys):
    from m3g_lite.cli import main

    out = tmp_path / "streamed.npz"
    assert main(["generate", str(WAV), "-o", str(out), "--stream", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert fig["frames"] == n_motion_frames(len(load_audio(WAV).samples))
    assert fig["latency_s"] == pytest.approx((8 + 4) / 30 + 0.032, abs=1e-3)
    assert fig["latency_s"] <= fig["measured_latency_s"] <= fig["latency_s"] + 0.1
    assert fig["chunks"] == -(-len(load_audio(WAV).samples) // 1600)
    assert np.load(out)["poses"].shape == (fig["frames"], 165)
    assert main(["generate", str(WAV), "-o", str(tmp_path / "x.npz"), "--stream", "--transcript", "hello"]) == 2
    assert "audio only" in capsys.readouterr().err
