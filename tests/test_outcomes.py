"""The investigate / repair checks (m3g_lite.course.outcomes): each passes the instructor edition's solution, fails
the plausible half-way answers with the hint that fits what they got wrong, and never states the answer."""
import dataclasses

import numpy as np
import pytest
import torch

from m3g_lite.course import outcomes
from m3g_lite import pairing as P


def _text(result) -> str:
    return "\n".join(result.lines)


# ---- notebook 01: the broken export -------------------------------------------------------------------------

def _fixed(b):
    return dataclasses.replace(b, poses=b.poses[::2], expressions=b.expressions[::2], trans=b.trans[::2] / 100.0)


def test_clip_repaired_passes_the_repair_and_names_each_defect():
    b = outcomes.broken_clip()
    assert not outcomes.clip_repaired(b, quiet=True)
    assert "wrong number of frames" in _text(outcomes.clip_repaired(b, quiet=True))
    half = dataclasses.replace(b, poses=b.poses[::2], expressions=b.expressions[::2], trans=b.trans[::2])
    r = outcomes.clip_repaired(half, quiet=True)
    assert not r and "wrong place" in _text(r) and "unit" in _text(r)
    bent = _fixed(b)
    bent = dataclasses.replace(bent, poses=bent.poses + np.float32(0.05))
    r = outcomes.clip_repaired(bent, quiet=True)
    assert not r and "pose is not the original" in _text(r)
    assert outcomes.clip_repaired(_fixed(b), quiet=True)
    assert not outcomes.clip_repaired("not a clip", quiet=True)


def test_the_hints_do_not_give_the_repair_away():
    b = outcomes.broken_clip()
    half = dataclasses.replace(b, poses=b.poses[::2], expressions=b.expressions[::2], trans=b.trans[::2])
    text = _text(outcomes.clip_repaired(b, quiet=True)) + _text(outcomes.clip_repaired(half, quiet=True))
    for answer in ("[::2]", "/ 100", "centimetre", "twice", "duplicate"):
        assert answer not in text


# ---- notebook 01b: a speaker of your own ----------------------------------------------------------------------

def test_own_speaker_needs_both_a_lively_and_a_leading_left_arm():
    from m3g_lite.corpus import speaker_by_id

    s2 = speaker_by_id(2)
    r = outcomes.own_speaker(s2, quiet=True)
    assert not r and "not lively enough" in _text(r) and "x1.00" in _text(r)
    left = outcomes.own_speaker(dataclasses.replace(s2, handedness="left"), quiet=True)
    assert not left and "not lively enough" in _text(left)
    assert outcomes.own_speaker(dataclasses.replace(s2, handedness="left", amplitude=2 * s2.amplitude), quiet=True)
    assert not outcomes.own_speaker("speaker 2", quiet=True)
    bad = outcomes.own_speaker(dataclasses.replace(s2, voice="no-such-voice"), quiet=True)
    assert not bad and "could not perform" in _text(bad)


# ---- notebook 02: a motion codebook that stays alive --------------------------------------------------------

class _Codes(torch.nn.Module):
    """A bare nearest-code quantizer over a fixed codebook."""

    def __init__(self, codebook):
        super().__init__()
        self.codebook = torch.nn.Parameter(codebook)

    def forward(self, z):
        idx = torch.cdist(z, self.codebook).argmin(1)
        return type("Out", (), {"indices": idx, "quantized": self.codebook[idx]})


def test_motion_codebook_tells_a_collapse_from_a_poor_fit():
    frames = outcomes._upper_frames("train")
    gen = torch.Generator().manual_seed(0)
    pick = frames[torch.randperm(len(frames), generator=gen)[:32]]
    from m3g_lite.quantize import QuantizerConfig, VectorQuantizer

    torch.manual_seed(0)  # the solution's cure with the library's quantizer: dead-code reset, 500 steps
    vq = VectorQuantizer(QuantizerConfig(codebook_size=32, dim=78, reset_dead_codes=True))
    opt = torch.optim.Adam(vq.parameters(), lr=3e-3)
    for _ in range(500):
        out = vq.train()(frames[torch.randint(len(frames), (256,), generator=gen)])
        opt.zero_grad()
        (out.codebook_loss + out.commitment_loss).backward()
        opt.step()
    assert outcomes.motion_codebook(vq, quiet=True)
    assert vq.training  # the check measured in eval mode and gave the module back as it was
    collapsed = _Codes(torch.zeros(32, 78).uniform_(-1 / 32, 1 / 32, generator=gen))
    r = outcomes.motion_codebook(collapsed, quiet=True)
    assert not r and "collapsed" in _text(r) and "dead" in _text(r)
    far = _Codes(vq.codebook.detach() + 0.04 * torch.randn(32, 78, generator=gen))  # alive, each code off its frames
    r = outcomes.motion_codebook(far, quiet=True)
    assert not r and "badly reconstructed" in _text(r), _text(r)
    assert not outcomes.motion_codebook(_Codes(pick[:16].clone()), quiet=True)  # 16 codes: the wrong shape
    assert not outcomes.motion_codebook(object(), quiet=True)


# ---- notebook 03: a tokenizer that beats doing nothing ------------------------------------------------------

@pytest.fixture(scope="module")
def tok_data():
    from m3g_lite.paths import DATA_SAMPLES
    from m3g_lite.stage1 import tokenizer_data

    return tokenizer_data(DATA_SAMPLES)


def _trained(data, steps, batch):
    from m3g_lite.stage1 import train_tokenizers
    from m3g_lite.train import TrainConfig

    torch.manual_seed(0)
    tok, _ = train_tokenizers(data, "vqvae", 1, ("upper",), TrainConfig(steps=steps, batch_size=batch, log_every=steps,
                                                                        threads=1))
    return tok


def test_beats_the_floor_grades_a_short_run_a_longer_run_and_refuses_the_shipped_one(tok_data):
    from m3g_lite.stage1 import load_or_train_tokenizers
    from m3g_lite.paths import CHECKPOINTS

    r = outcomes.beats_the_floor(_trained(tok_data, 60, 16), quiet=True)  # section 4's live run
    assert not r and "worse than doing nothing" in _text(r)
    assert outcomes.beats_the_floor(_trained(tok_data, 300, 32), quiet=True)  # the solution
    shipped = load_or_train_tokenizers(CHECKPOINTS / "tokenizer_vqvae.pt", tok_data, variant="vqvae")
    r = outcomes.beats_the_floor(shipped, quiet=True)
    assert not r and "shipped" in _text(r)
    assert not outcomes.beats_the_floor("a tokenizer", quiet=True)


# ---- notebook 05: audio that starts late --------------------------------------------------------------------

def _realign(case, extra_frames=0):
    lags = np.arange(-45, 46)
    r = P.lagged_correlation(P.speed_envelope(case.motion), P.onset_envelope(case.samples, len(case.motion), sr=case.sr),
                             lags)
    n = int(round((-lags[np.argmax(r)] + extra_frames) / 30 * case.sr))
    return np.concatenate([case.samples[n:], np.zeros(n, np.float32)])


def test_audio_realigned_measures_the_repair_and_says_which_way_it_is_off():
    case = outcomes.late_audio(0)
    assert outcomes.late_audio(0).samples.tobytes() == case.samples.tobytes()  # a seed gives one case
    assert outcomes.late_audio(1).samples.tobytes() != case.samples.tobytes()
    r = outcomes.audio_realigned(case, case.samples, quiet=True)
    assert not r and "still late" in _text(r)
    assert outcomes.audio_realigned(case, _realign(case), quiet=True)
    r = outcomes.audio_realigned(case, _realign(case, extra_frames=12), quiet=True)  # moved 0.4 s too far
    assert not r and "now early" in _text(r)
    assert not outcomes.audio_realigned(case, case.samples[: len(case.samples) // 2], quiet=True)
    assert not outcomes.audio_realigned("case", case.samples, quiet=True)


# ---- notebooks 06 and 07: the shipped model's temperature and low-pass ------------------------------------

def test_lively_temperature_finds_the_default_calm_and_passes_a_livelier_one():
    r = outcomes.lively_temperature(0.8, quiet=True)
    assert not r and "calmer" in _text(r) and "acceleration" in _text(r)
    assert outcomes.lively_temperature(1.3, quiet=True)
    assert not outcomes.lively_temperature("hot", quiet=True)
    assert not outcomes.lively_temperature(9, quiet=True)


def test_smooth_as_data_says_which_side_of_the_data_a_width_is():
    r = outcomes.smooth_as_data(0.0, quiet=True)
    assert not r and "jerkier" in _text(r)
    assert outcomes.smooth_as_data(1.0, quiet=True)
    r = outcomes.smooth_as_data(3.0, quiet=True)
    assert not r and "smoother" in _text(r) and "synchrony" in _text(r)
    assert not outcomes.smooth_as_data(-1, quiet=True)
