"""The face's path (m3g_lite.experiments.face_path): the probe measures what it should, and the shipped M3G's face hears the speech."""
import numpy as np
import pytest

from m3g_lite.experiments.face_path import face_path, probe_r2
from m3g_lite.paths import CHECKPOINTS, DATA_SAMPLES

CKPT = CHECKPOINTS / "predictor_m3g.pt"


def test_the_probe_finds_a_linear_signal_and_not_noise():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2000, 8))
    w = rng.normal(size=8)
    y = x @ w + 0.1 * rng.normal(size=2000)
    assert probe_r2(x[:1000], y[:1000], x[1000:], y[1000:]) > 0.98
    noise = rng.normal(size=2000)
    assert probe_r2(x[:1000], noise[:1000], x[1000:], noise[1000:]) < 0.02


@pytest.mark.skipif(not CKPT.exists(), reason="the shipped predictor checkpoint is not there")
def test_the_shipped_face_hears_the_speech_and_learns_it_from_its_classification_loss(one_thread):
    from m3g_lite.stage2 import m3g_from_checkpoint, predictor_data

    model, data = m3g_from_checkpoint(CKPT), predictor_data(DATA_SAMPLES)
    fp = face_path(model, data.train, data.val)
    assert 0.0 < fp.alpha_body < fp.alpha_face < 1.0  # the face stream weighs the audio more than the body's
    assert fp.probe_r2 > fp.probe_r2_audio > 0.5  # the fused features carry the mouth, more than the raw audio
    assert fp.grad_ce > 5 * fp.grad_mse > 0  # the CE term, not the latent MSE, drives the face's fusion
    assert not any(p.grad is not None for p in model.parameters())  # gradients cleared
