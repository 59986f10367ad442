"""The decoder-output low-pass (m3g_lite.smoothing): the filter itself, its fitted width, and what it
does to generation (no token changes) and to the shipped tokenizer's reconstructions."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from m3g_lite import pairing as P
from m3g_lite.generate import generate_motion
from m3g_lite.smoothing import DECODE_SIGMA, smooth_time
from m3g_lite.smoothing_fit import FIT_CLIPS, SIGMA_GRID, fit_generation_sigma, fit_reconstruction_sigma

ROOT = Path(__file__).resolve().parent.parent
TOKENIZER = ROOT / "checkpoints" / "tokenizer_mgvqvae.pt"


def test_sigma_zero_is_the_identity_and_shapes_are_kept():
    y = torch.randn(2, 50, 7)
    assert smooth_time(y, 0.0) is y
    assert smooth_time(y, 1.3).shape == (2, 50, 7)
    assert smooth_time(y[0], 1.3).shape == (50, 7)
    assert torch.allclose(smooth_time(y, 1.3)[1], smooth_time(y[1], 1.3))  # batch rows are independent


def test_a_constant_stays_constant_and_a_line_stays_a_line_inside():
    c = torch.full((40, 3), 2.5)
    assert torch.allclose(smooth_time(c, 2.0), c)  # edges too: the end frames are repeated
    line = torch.arange(40.0)[:, None].repeat(1, 2)
    r = int(np.ceil(3 * 1.0))
    assert torch.allclose(smooth_time(line, 1.0)[r:-r], line[r:-r], atol=1e-4)  # symmetric kernel: no lag


def gain(hz: float, sigma: float, fps: int = 30) -> float:
    """Amplitude out over amplitude in of a cosine of ``hz`` through the filter, away from the edges."""
    t = torch.arange(600.0)
    x = torch.cos(2 * np.pi * hz * t / fps)
    return float(smooth_time(x[:, None], sigma)[100:-100, 0].abs().max() / x[100:-100].abs().max())


def test_it_passes_the_pace_of_gesture_and_damps_frame_to_frame_flicker():
    # A gesture stroke lasts 4-64 frames (notebook 01b): 0.5-7 Hz. Flicker is one frame up, the next
    # down: 15 Hz at 30 fps. The truncated, sampled Gaussian of 0.625 frames keeps 0.29 of it.
    assert gain(0.5, DECODE_SIGMA) > 0.99
    assert gain(2.0, DECODE_SIGMA) > 0.95
    assert gain(15.0, DECODE_SIGMA) < 0.35
    assert gain(15.0, 1.5) < gain(15.0, DECODE_SIGMA)  # wider: more damping


@pytest.mark.parametrize("sigma", [-0.5, float("nan"), float("inf")])
def test_a_bad_sigma_is_refused(sigma):
    with pytest.raises(ValueError, match="sigma"):
        smooth_time(torch.zeros(10, 2), sigma)


def test_generation_keeps_its_tokens_and_only_the_decoding_changes(tiny_m3g, one_thread):
    model = tiny_m3g()
    rng = np.random.default_rng(0)
    audio, words = rng.random((150, 2), dtype=np.float32), rng.integers(0, 100, 150)
    a = generate_motion(model, audio, words, seed=2, decode_sigma=0.0)
    b = generate_motion(model, audio, words, seed=2, decode_sigma=1.5)
    for p in a.tokens:
        for x, y in zip(a.tokens[p], b.tokens[p]):
            np.testing.assert_array_equal(x, y)
    assert not np.allclose(a.motion.poses, b.motion.poses)
    assert P.smoothness(b.motion).acceleration < P.smoothness(a.motion).acceleration
    default = generate_motion(model, audio, words, seed=2)
    c = generate_motion(model, audio, words, seed=2, decode_sigma=DECODE_SIGMA)
    np.testing.assert_array_equal(default.motion.poses, c.motion.poses)  # the default is DECODE_SIGMA


@pytest.fixture(scope="module")
def shipped():
    from m3g_lite.stage1 import tokenizer_data, tokenizers_from_checkpoint

    torch.set_num_threads(1)
    return tokenizers_from_checkpoint(TOKENIZER), tokenizer_data(ROOT / "data_samples")


@pytest.mark.slow  # generates the corpus's held-out motion at every width: ~20 s
def test_the_shipped_width_is_the_bandwidth_fit_of_the_shipped_generation(shipped):
    from m3g_lite.data import Beat2Folder
    from m3g_lite.stage2 import m3g_from_checkpoint
    from m3g_lite.text import WordVectors

    tok, data = shipped
    model = m3g_from_checkpoint(ROOT / "checkpoints" / "predictor_m3g.pt")
    fit = fit_generation_sigma(model, Beat2Folder(ROOT / "data_samples").clips("train")[FIT_CLIPS], WordVectors.load())
    assert fit.grid == SIGMA_GRID
    assert fit.sigma == DECODE_SIGMA, f"refit {fit}: update DECODE_SIGMA and the numbers that rest on it"
    i = fit.grid.index(fit.sigma)
    assert fit.filtered_hz[0] > 1.5 * fit.data_hz  # unfiltered: the flicker spreads the power upwards
    assert abs(fit.filtered_hz[i] - fit.data_hz) < 0.15 * fit.data_hz
    # the tokenizer alone flickers less than tokenizer + predictor: its own fit is no wider
    rec = fit_reconstruction_sigma(tok, [c.motion for c in data.train.clips])
    assert rec.filtered_hz[0] > 1.5 * rec.data_hz
    assert rec.sigma <= fit.sigma


def test_on_held_out_clips_the_filter_smooths_without_raising_the_error(shipped):
    from m3g_lite.metrics import jrmse

    tok, data = shipped
    gts = data.eval_motions
    raw = [tok.reconstruct(m) for m in gts]
    low = [tok.reconstruct(m, sigma=DECODE_SIGMA) for m in gts]
    a, b = P.relative_smoothness(raw, gts), P.relative_smoothness(low, gts)
    assert a["accel"] > 1.8 and b["accel"] < 1.5  # measured: 2.06x -> 1.13x the data's acceleration
    assert 0.9 < b["speed"] < 1.1
    for part in ("upper", "hands"):
        e0 = np.mean([jrmse(g, r, part) for g, r in zip(gts, raw)])
        e1 = np.mean([jrmse(g, r, part) for g, r in zip(gts, low)])
        assert e1 < 1.01 * e0, (part, e0, e1)
