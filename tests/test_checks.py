"""Each exercise check passes a correct answer and fails a plausible wrong one, saying why."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from m3g_lite import checks, outcomes
from m3g_lite.tokenizer import TokenizerConfig, part_config

torch.set_num_threads(1)


# ---- correct answers (what the instructor edition's solutions do) ---------------------------------

def rot6d_ok(d6):
    d6 = np.asarray(d6, float)
    a, b = d6[..., :3], d6[..., 3:]
    r1 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - (r1 * b).sum(-1, keepdims=True) * r1
    r2 = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.stack([r1, r2, np.cross(r1, r2)], axis=-2)


def rot6d_columns(d6):  # the classic slip: Zhou et al.'s columns instead of rows
    return np.swapaxes(rot6d_ok(d6), -1, -2)


def contacts_ok(j, th):
    feet = j[:, [7, 8, 10, 11]]
    c = (np.linalg.norm(np.diff(feet, axis=0), axis=-1) < th).astype(np.float32)
    return np.concatenate([c, c[-1:]])


def contacts_no_last(j, th):
    feet = j[:, [7, 8, 10, 11]]
    return (np.linalg.norm(np.diff(feet, axis=0), axis=-1) < th).astype(np.float32)


def gran_ok(d, sizes):
    return sizes[int(np.argmin(np.abs(np.log2(d) - np.log2(sizes))))]


def gran_linear(d, sizes):
    return sizes[int(np.argmin(np.abs(d - np.asarray(sizes))))]


def share_ok(notes, level, T):
    m = np.zeros(T, bool)
    for a in notes:
        if a["level"] == level:
            m[a["start"]:a["end"]] = True
    return m.mean()


def share_double_counts(notes, level, T):
    return sum(a["end"] - a["start"] for a in notes if a["level"] == level) / T


def nearest_ok(z, C):
    return ((z * z).sum(1, keepdim=True) - 2 * z @ C.T + (C * C).sum(1)).argmin(1)


def nearest_wrong_sign(z, C):
    return ((z * z).sum(1, keepdim=True) + 2 * z @ C.T + (C * C).sum(1)).argmin(1)


def ema_ok(codebook, embed_sum, count, z, idx, decay, eps):
    K = len(codebook)
    count = decay * count + (1 - decay) * torch.bincount(idx, minlength=K).float()
    embed_sum = decay * embed_sum + (1 - decay) * torch.zeros_like(embed_sum).index_add_(0, idx, z)
    n = count.sum()
    return embed_sum / ((count + eps) / (n + K * eps) * n)[:, None], embed_sum, count


def ema_counts_not_decayed(codebook, embed_sum, count, z, idx, decay, eps):  # count += wins
    K = len(codebook)
    count = count + torch.bincount(idx, minlength=K).float()
    embed_sum = decay * embed_sum + (1 - decay) * torch.zeros_like(embed_sum).index_add_(0, idx, z)
    n = count.sum()
    return embed_sum / ((count + eps) / (n + K * eps) * n)[:, None], embed_sum, count


def geo_ok(p, t):
    from m3g_lite.rotations import rot6d_to_matrix

    R1, R2 = rot6d_to_matrix(p.reshape(*p.shape[:-1], -1, 6)), rot6d_to_matrix(t.reshape(*t.shape[:-1], -1, 6))
    c = ((R1 * R2).sum((-1, -2)) - 1) / 2
    return torch.acos(c.clamp(-1 + 1e-7, 1 - 1e-7)).mean()


def geo_no_clamp(p, t):
    from m3g_lite.rotations import rot6d_to_matrix

    R1, R2 = rot6d_to_matrix(p.reshape(*p.shape[:-1], -1, 6)), rot6d_to_matrix(t.reshape(*t.shape[:-1], -1, 6))
    return torch.acos(((R1 * R2).sum((-1, -2)) - 1) / 2).mean()


def vel_ok(x, y):
    return F.l1_loss(x.diff(dim=1), y.diff(dim=1))


def vel_wrong_axis(x, y):
    return F.l1_loss(x.diff(dim=2), y.diff(dim=2))


class ConvOk(nn.Conv1d):
    def forward(self, x):
        return super().forward(x) / self.kernel_size[0]


class ConvWeightsOnly(nn.Conv1d):  # divides the weights, not the bias
    def forward(self, x):
        return F.conv1d(x, self.weight / self.kernel_size[0], self.bias, self.stride, self.padding)


def pool_ok(h, i):
    m = 2 ** i
    extra = (-h.shape[1]) % m
    if extra:
        h = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], 1)
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(2)


def pool_zero_pad(h, i):
    m = 2 ** i
    extra = (-h.shape[1]) % m
    h = F.pad(h, (0, 0, 0, extra))
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(2)


def pool_max_ok(fine, frame_of, T):
    return np.maximum.reduceat(fine, np.searchsorted(frame_of, np.arange(T)))


def pool_mean(fine, frame_of, T):
    return np.array([fine[frame_of == t].mean() for t in range(T)])


def fusion_ok(r, c, logits):
    a = logits.softmax(-1)[..., 0]
    return a * r + (1 - a) * c, a


def fusion_wrong_axis(r, c, logits):
    a = logits.softmax(1)[..., 0]
    return a * r + (1 - a) * c, a


def up_ok(p, W, n):
    return (p @ W).repeat_interleave(2, dim=1)[:, :n]


def up_tiled(p, W, n):
    return (p @ W).repeat(1, 2, 1)[:, :n]


def mask_ok(body, known):
    m = torch.zeros(*body.shape[:2], 1)
    m[:, :known] = 1
    return torch.cat([body * m, m], -1)


def mask_no_channel(body, known):
    out = body.clone()
    out[:, known:] = 0
    return out


def div_ok(motion):
    j = motion.joints()
    j = j - j[:, :1]
    return np.abs(j - j.mean(0)).sum((1, 2)).mean()


def div_not_root_relative(motion):
    j = motion.joints()
    return np.abs(j - j.mean(0)).sum((1, 2)).mean()


def beat_ok(on, bt, s):
    return np.exp(-np.abs(on[:, None] - bt[None]).min(1) ** 2 / (2 * s * s)).mean()


def beat_reversed(on, bt, s):  # nearest onset for each beat: the other way round
    return np.exp(-np.abs(bt[:, None] - on[None]).min(1) ** 2 / (2 * s * s)).mean()


PAIRS = [
    ("rot6d_to_matrix", rot6d_ok, rot6d_columns, "expected"),
    ("foot_contacts", contacts_ok, contacts_no_last, "expected shape (60, 4), got (59, 4)"),
    ("granularity_of", gran_ok, gran_linear, "differ"),
    ("gesture_share", share_ok, share_double_counts, "largest difference"),
    ("nearest_code", nearest_ok, nearest_wrong_sign, "entries differ"),
    ("ema_step", ema_ok, ema_counts_not_decayed, "step 1: codebook"),
    ("geodesic_loss", geo_ok, geo_no_clamp, "identical inputs"),
    ("velocity_loss", vel_ok, vel_wrong_axis, "largest difference"),
    ("scaled_conv", ConvOk, ConvWeightsOnly, "kernel 3"),
    ("mean_pool", pool_ok, pool_zero_pad, "T=37"),
    ("pool_max", pool_max_ok, pool_mean, "largest difference"),
    ("fusion_step", fusion_ok, fusion_wrong_axis, "alpha"),
    ("coarse_upsample", up_ok, up_tiled, "n_fine=10"),
    ("hint_mask", mask_ok, mask_no_channel, "expected shape (2, 16, 6), got (2, 16, 5)"),
    ("diversity", div_ok, div_not_root_relative, "moving root"),
    ("beat_score", beat_ok, beat_reversed, "sigma 0.3"),
]


@pytest.mark.parametrize("name,good,bad,why", PAIRS, ids=[p[0] for p in PAIRS])
def test_check_passes_the_answer_and_fails_the_slip(name, good, bad, why, capsys):
    check = getattr(checks, name)
    assert check(good, seed=1)
    out = capsys.readouterr().out
    assert out.startswith(f"PASSED checks.{name}")
    result = check(bad, seed=1)
    assert not result
    text = capsys.readouterr().out
    assert text.startswith(f"FAILED checks.{name}") and why in text and "hint:" in text


def test_every_notebook_check_exists():
    for names in checks.CHECKS.values():
        assert len(names) >= 2 and all(callable(getattr(checks, n)) for n in names)


def test_a_stub_is_not_swallowed():
    def stub(*_):
        raise NotImplementedError("write me")

    with pytest.raises(NotImplementedError):
        checks.nearest_code(stub)


def test_errors_and_missing_returns_are_reported(capsys):
    def crashes(z, C):
        return z @ C  # wrong shapes: (N, D) @ (K, D)

    assert not checks.nearest_code(crashes, seed=0)
    assert "raised RuntimeError" in capsys.readouterr().out
    assert not checks.nearest_code(lambda z, C: None, seed=0)
    assert "returned None" in capsys.readouterr().out


def test_ema_reference_is_the_library_update():
    from m3g_lite.checks import _ema_reference
    from m3g_lite.quantize import QuantizerConfig, VectorQuantizer

    g = torch.Generator().manual_seed(0)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=8, dim=3, ema=True)).train()
    with torch.no_grad():
        vq.codebook.copy_(torch.randn(8, 3, generator=g))
        vq.embed_sum.copy_(vq.codebook)
    state = (vq.codebook.detach().clone(), vq.embed_sum.clone(), vq.code_count.clone())
    z = torch.randn(50, 3, generator=g)
    idx = vq.nearest(z)
    with torch.no_grad():
        vq._track_counts(torch.bincount(idx, minlength=8).float())
        vq.ema_update(z, idx)
    want = _ema_reference(*state, z, idx, vq.config.decay, vq.config.eps)
    assert torch.allclose(want[0], vq.codebook, atol=1e-6) and torch.allclose(want[2], vq.code_count)


# ---- notebook 04's investigate/repair exercise: each case below that trains takes 10-50 s at 1 thread --------

def literal_recipe(part, **changes):  # Eq. 6 on PyTorch's weights, random codebook, no reset, plain sum (Eq. 5)
    return part_config(part, **{"scaled": True, "scaled_init": "pytorch", "reset_dead_codes": False,
                                "codebook_init": "random", "drop_fine": 0.0, **changes})


@pytest.mark.slow  # trains a tokenizer: 7-13 s
def test_coarse_series_alive_fails_the_literal_recipe_and_blames_the_latents(capsys):
    # 150 steps, a tenth of the default: the 8-frame latents are already as dead as at 1500 (~1e-4)
    state, threads = torch.get_rng_state(), torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        result = outcomes.coarse_series_alive(literal_recipe, steps=150)
        assert torch.get_num_threads() == 2, "the check must give the caller's thread count back"
    finally:
        torch.set_num_threads(threads)
    assert torch.equal(state, torch.get_rng_state()), "the check must leave the caller's torch RNG alone"
    text = capsys.readouterr().out
    assert not result and text.startswith("FAILED outcomes.coarse_series_alive: dead series:")
    assert "8-frame" in text.splitlines()[0]
    assert "changed from the literal recipe: nothing" in text
    assert "x  8 frames/token" in text and "hint: the 8-frame latents barely depend on the input" in text
    assert "the codebook is" not in text


@pytest.mark.slow  # trains a tokenizer: 7-13 s
def test_coarse_series_alive_blames_the_codebook_when_the_latents_are_alive(capsys):
    def compensated_only(part):  # the latents are revived, the codebook still collapses
        return literal_recipe(part, scaled_init="compensated")

    assert not outcomes.coarse_series_alive(compensated_only, steps=150)
    text = capsys.readouterr().out
    assert "changed from the literal recipe: scaled_init='compensated'" in text
    assert "latents do depend on the input" in text and "the codebook is" in text
    assert "Notebook 02, section 3" in text


@pytest.mark.slow  # trains a tokenizer: 13-20 s
def test_coarse_series_alive_fails_series_that_use_codes_but_carry_nothing(capsys):
    """The half-way answer a perplexity-only check passed: Eq. 6 dropped and the codebook cured, at 300 steps
    the 4- and 8-frame series use 5-17 codes' worth yet freezing them changes nothing (x1.00-1.04)."""
    def cured(part):
        return literal_recipe(part, scaled=False, reset_dead_codes=True, codebook_init="kmeans")

    assert not outcomes.coarse_series_alive(cured, steps=300)
    text = capsys.readouterr().out
    head = text.splitlines()[0]
    assert head.startswith("FAILED outcomes.coarse_series_alive: dead series:") and "8-frame" in head
    assert "carries no information of its own" in text and "the codebook is" not in text


@pytest.mark.slow  # trains a tokenizer for the check's 1500 steps: about a minute
def test_coarse_series_alive_passes_a_repaired_recipe(capsys):
    def repaired(part):  # Eq. 6 dropped, k-means codebook, dead-code reset: alive in 5 of 5 seeds at 1500 steps
        return literal_recipe(part, scaled=False, reset_dead_codes=True, codebook_init="kmeans")

    result = outcomes.coarse_series_alive(repaired)
    text = capsys.readouterr().out
    assert result and text.startswith("PASSED outcomes.coarse_series_alive: every series is alive")
    assert text.count("  ok ") == 4 and "hint:" not in text
    assert result.lines[1].endswith("scaled=False, reset_dead_codes=True, codebook_init='kmeans'")


@pytest.mark.parametrize("make,why", [
    (lambda part: part_config("hands"), "in_dim=180 is the hands part's width"),
    (lambda part: part_config(part, granularities=2),
     "granularities=2: the exercise is about the four series of G=4"),
    (lambda part: None, "returned None"),
    (lambda part: {"granularities": 4}, "returned a dict, expected a TokenizerConfig"),
    (lambda part: TokenizerConfig(granularities=4, codebook_size=1 / 0), "raised ZeroDivisionError"),
    (lambda part: part_config(part, codebook_init="centroids"), "raised ValueError"),  # the quantizer rejects it
], ids=["wrong part", "wrong G", "None", "a dict", "an error", "a bad value"])
def test_coarse_series_alive_says_what_is_wrong_with_the_config(make, why, capsys):
    assert not outcomes.coarse_series_alive(make)  # no training: rejected before the first step
    text = capsys.readouterr().out
    assert text.startswith("FAILED outcomes.coarse_series_alive") and why in text


def test_coarse_series_alive_does_not_swallow_a_stub():
    def make_config(part):
        raise NotImplementedError("write me")

    with pytest.raises(NotImplementedError):
        outcomes.coarse_series_alive(make_config)
    with pytest.raises(ValueError, match="steps must be 1..1500"):
        outcomes.coarse_series_alive(literal_recipe, steps=2000)
