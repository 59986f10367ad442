"""Each exercise check passes a correct answer and fails plausible wrong ones, saying why: a wrong answer the check
recognises (m3g_lite.course.slips) gets the hint for that slip."""
from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from m3g_lite.course import checks, outcomes, slips
from m3g_lite.course.guide import check_hints as _check_hints
from m3g_lite.part_tokenizers import part_config
from m3g_lite.tokenizer import TokenizerConfig, token_size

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
    m = token_size(i)
    extra = (-h.shape[1]) % m
    if extra:
        h = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], 1)
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(2)


def pool_zero_pad(h, i):
    m = token_size(i)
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


# ---- the slips: each wrong answer a class writes gets the hint for that slip -------------------------------
# Written the way a student writes them (loops, other idioms), not copied from m3g_lite.course.slips: the checks must
# recognise a slip by what the answer returns, however it is written.

def rot6d_unnormalised(d6):  # "the first two rows are given, the third is their cross product"
    d6 = np.asarray(d6, float)
    return np.stack([d6[..., :3], d6[..., 3:], np.cross(d6[..., :3], d6[..., 3:])], axis=-2)


def rot6d_no_projection(d6):
    d6 = np.asarray(d6, float)
    x = d6[..., :3] / np.linalg.norm(d6[..., :3], axis=-1, keepdims=True)
    y = d6[..., 3:] / np.linalg.norm(d6[..., 3:], axis=-1, keepdims=True)
    return np.stack([x, y, np.cross(x, y)], axis=-2)


def rot6d_cross_swapped(d6):
    R = rot6d_ok(d6).copy()
    R[..., 2, :] = np.cross(R[..., 1, :], R[..., 0, :])
    return R


def contacts_first_row_repeated(j, th):
    feet = j[:, [7, 8, 10, 11]]
    c = (np.linalg.norm(np.diff(feet, axis=0), axis=-1) < th).astype(np.float32)
    return np.vstack([c[0], c])


def contacts_squared(j, th):
    feet = j[:, [7, 8, 10, 11]]
    c = (np.sum(np.diff(feet, axis=0) ** 2, axis=-1) < th).astype(np.float32)
    return np.concatenate([c, c[-1:]])


def contacts_moving(j, th):
    return 1 - contacts_ok(j, th)


def gran_index(d, sizes):
    best, where = None, 0
    for k, s in enumerate(sizes):
        gap = abs(np.log2(d / s))
        if best is None or gap < best:
            best, where = gap, k
    return where


def gran_power_of_two(d, sizes):
    return 1 << int(np.round(np.log2(d)))  # the nearest power of two


def gran_ratio(d, sizes):
    return min(sizes, key=lambda s: abs(d / s - 1))


def share_end_inclusive(notes, level, T):
    m = np.zeros(T, bool)
    for a in notes:
        if a["level"] == level:
            m[a["start"]:a["end"] + 1] = True
    return m.mean()


def share_count(notes, level, T):
    frames = set()
    for a in notes:
        if a["level"] == level:
            frames.update(range(a["start"], a["end"]))
    return len(frames)


def share_every_level(notes, level, T):
    m = np.zeros(T, bool)
    for a in notes:
        m[a["start"]:a["end"]] = True
    return m.sum() / T


def nearest_dot(z, C):
    return torch.argmax(torch.einsum("nd,kd->nk", z, C), dim=1)


def nearest_per_code(z, C):
    d = ((z[:, None, :] - C[None]) ** 2).sum(-1)
    return d.argmin(dim=0)


def ema_swapped(codebook, embed_sum, count, z, idx, decay, eps):
    K = len(codebook)
    wins = torch.bincount(idx, minlength=K).float()
    count = (1 - decay) * count + decay * wins
    embed_sum = (1 - decay) * embed_sum + decay * torch.zeros_like(embed_sum).index_add_(0, idx, z)
    n = count.sum()
    return embed_sum / ((count + eps) / (n + K * eps) * n)[:, None], embed_sum, count


def ema_sum_kept_as_codebook(codebook, embed_sum, count, z, idx, decay, eps):
    _, embed_sum, count = ema_ok(codebook, embed_sum, count, z, idx, decay, eps)
    return embed_sum.clone(), embed_sum, count


def geo_untransposed(p, t):
    from m3g_lite.rotations import rot6d_to_matrix

    R1, R2 = rot6d_to_matrix(p.reshape(*p.shape[:-1], -1, 6)), rot6d_to_matrix(t.reshape(*t.shape[:-1], -1, 6))
    c = (torch.einsum("...ij,...ji->...", R1, R2) - 1) / 2
    return torch.acos(c.clamp(-1 + 1e-7, 1 - 1e-7)).mean()


def geo_channels_split(p, t):
    from m3g_lite.rotations import rot6d_to_matrix

    J = p.shape[-1] // 6
    R1 = rot6d_to_matrix(p.unflatten(-1, (6, J)).movedim(-2, -1))
    R2 = rot6d_to_matrix(t.unflatten(-1, (6, J)).movedim(-2, -1))
    c = ((R1 * R2).sum((-1, -2)) - 1) / 2
    return torch.acos(c.clamp(-1 + 1e-7, 1 - 1e-7)).mean()


def vel_mse(x, y):
    return ((x.diff(dim=1) - y.diff(dim=1)) ** 2).mean()


def vel_positions(x, y):
    return (x - y).abs().mean()


def vel_sum(x, y):
    return F.l1_loss(x.diff(dim=1), y.diff(dim=1), reduction="sum")


class ConvPlain(nn.Conv1d):  # forgot Eq. 6 altogether
    def forward(self, x):
        return F.conv1d(x, self.weight, self.bias, self.stride, self.padding)


class ConvFanIn(nn.Conv1d):
    def forward(self, x):
        return super().forward(x) / self.weight[0].numel()


def pool_truncated(h, i):
    m = token_size(i)
    T = h.shape[1] // m * m
    return h[:, :T].unflatten(1, (-1, m)).mean(2)


def pool_strided(h, i):
    m = token_size(i)
    extra = (-h.shape[1]) % m
    if extra:
        h = torch.cat([h, h[:, -1:].repeat(1, extra, 1)], 1)
    return torch.stack(h.chunk(m, dim=1)).mean(0)  # m chunks of T / m frames: averages frames T / m apart


def pool_xor(h, i):
    return pool_ok_with_block(h, 2 ^ i)


def pool_ok_with_block(h, m):
    extra = (-h.shape[1]) % m
    if extra:
        h = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], 1)
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(2)


def pool_first(fine, frame_of, T):
    return fine[np.searchsorted(frame_of, np.arange(T))]


def pool_overwrites(fine, frame_of, T):
    out = np.zeros(T)
    for value, t in zip(fine, frame_of):
        out[t] = value
    return out


def fusion_over_time(r, c, logits):
    a = torch.softmax(logits, dim=0)[..., 0]
    return a * r + (1 - a) * c, a


def fusion_on_c(r, c, logits):
    a = logits.softmax(-1)[..., 0]
    return a * c + (1 - a) * r, a


def fusion_sigmoid(r, c, logits):
    a = torch.sigmoid(logits[..., 0])
    return a * r + (1 - a) * c, a


def up_no_crop(p, W, n):
    return torch.repeat_interleave(p @ W, 2, dim=1)


def up_argmax(p, W, n):
    return F.one_hot(p.argmax(-1), W.shape[0]).float().matmul(W).repeat_interleave(2, dim=1)[:, :n]


def up_crop_front(p, W, n):
    x = (p @ W).repeat_interleave(2, dim=1)
    return x[:, x.shape[1] - n:]


def mask_cut(body, known):
    m = torch.ones(*body.shape[:2], 1)
    return torch.cat([body, m], -1)[:, :known]


def mask_inverted(body, known):
    out = mask_ok(body, known)
    out[..., -1] = 1 - out[..., -1]
    return out


def mask_off_by_one(body, known):
    return mask_ok(body, min(known + 1, body.shape[1]))


def mask_first(body, known):
    out = mask_ok(body, known)
    return torch.cat([out[..., -1:], out[..., :-1]], -1)


def div_l2(motion):
    j = motion.joints()
    j = j - j[:, :1]
    return np.linalg.norm(j - j.mean(axis=0), axis=2).sum(axis=1).mean()


def div_mean(motion):
    j = motion.joints()
    j = j - j[:, :1]
    return np.mean(np.abs(j - j.mean(axis=0)))


def div_mean_over_joints(motion):
    j = motion.joints()
    j = j - j[:, :1]
    return np.abs(j - j.mean(axis=1, keepdims=True)).sum((1, 2)).mean()


def beat_no_two(on, bt, s):
    return np.exp(-np.abs(on[:, None] - bt[None]).min(1) ** 2 / s ** 2).mean()


def beat_two_sigma(on, bt, s):
    return np.exp(-np.abs(on[:, None] - bt[None]).min(1) ** 2 / (2 * s)).mean()


def beat_all_pairs(on, bt, s):
    return np.mean([np.exp(-(o - b) ** 2 / (2 * s * s)) for o in on for b in bt])


# check -> (a wrong answer, the slip of m3g_lite.course.slips it must be recognised as); the PAIRS' wrong answers first
SLIPPED = {
    "rot6d_to_matrix": [(rot6d_columns, "columns"), (rot6d_unnormalised, "as_given"),
                        (rot6d_no_projection, "not_perpendicular"), (rot6d_cross_swapped, "left_handed")],
    "foot_contacts": [(contacts_no_last, "no_last_row"), (contacts_first_row_repeated, "padded_at_start"),
                      (contacts_squared, "squared_distance"), (contacts_moving, "moving")],
    "granularity_of": [(gran_linear, "difference"), (gran_index, "index"), (gran_power_of_two, "any_power"),
                       (gran_ratio, "ratio_from_one")],
    "gesture_share": [(share_double_counts, "double_counts"), (share_end_inclusive, "end_included"),
                      (share_count, "frames"), (share_every_level, "any_level")],
    "nearest_code": [(nearest_wrong_sign, "plus_cross_term"), (nearest_dot, "dot_product"),
                     (nearest_per_code, "per_code")],
    "ema_step": [(ema_counts_not_decayed, "counts_add_up"), (ema_swapped, "weights_swapped"),
                 (ema_sum_kept_as_codebook, "sum_as_code")],
    "geodesic_loss": [(geo_no_clamp, "no_clamp"), (geo_untransposed, "no_transpose"),
                      (geo_channels_split, "joint_major")],
    "velocity_loss": [(vel_wrong_axis, "channels"), (vel_mse, "squared"), (vel_positions, "positions"),
                      (vel_sum, "summed")],
    "scaled_conv": [(ConvWeightsOnly, "bias_undivided"), (ConvPlain, "undivided"), (ConvFanIn, "fan_in")],
    "mean_pool": [(pool_zero_pad, "zero_padding"), (pool_truncated, "drops_tail"), (pool_strided, "strided"),
                  (pool_xor, "xor")],
    "pool_max": [(pool_mean, "mean"), (pool_first, "first"), (pool_overwrites, "last")],
    "fusion_step": [(fusion_wrong_axis, "over_channels"), (fusion_over_time, "over_time"),
                    (fusion_on_c, "alpha_on_c"), (fusion_sigmoid, "first_logit")],
    "coarse_upsample": [(up_tiled, "tiled"), (up_no_crop, "no_crop"), (up_argmax, "chosen"),
                        (up_crop_front, "front_cropped")],
    "hint_mask": [(mask_no_channel, "no_channel"), (mask_cut, "removed"), (mask_inverted, "inverted"),
                  (mask_off_by_one, "one_more"), (mask_first, "channel_first")],
    "diversity": [(div_not_root_relative, "with_root"), (div_l2, "euclidean"), (div_mean, "averaged"),
                  (div_mean_over_joints, "mean_over_joints")],
    "beat_score": [(beat_reversed, "over_beats"), (beat_no_two, "no_two"), (beat_two_sigma, "sigma_not_squared"),
                   (beat_all_pairs, "every_beat")],
}
SLIP_CASES = [(name, wrong, s) for name, answers in SLIPPED.items() for wrong, s in answers]


@functools.cache
def general_hint(name: str) -> str:
    """The hint check ``name`` prints for a wrong answer it does not recognise (read from its source, once)."""
    return _check_hints()[name][1]


def test_every_build_check_knows_two_slips_and_each_is_tested():
    build = [n for names in checks.CHECKS.values() for n in names]
    assert sorted(slips.SLIPS) == sorted(build) == sorted(SLIPPED)
    for name in build:
        known = slips.SLIPS[name]
        assert len(known) >= 2 and len({s.hint for s in known}) == len(known), name
        assert len({s.name for s in known}) == len(known), name
        assert {s for _, s in SLIPPED[name]} == {s.name for s in known}, f"{name}: a slip without a wrong answer"
        assert all(h not in general_hint(name) for h in (s.hint for s in known))  # not the general hint


@pytest.mark.parametrize("name,wrong,slip", SLIP_CASES, ids=[f"{n}-{s}" for n, _, s in SLIP_CASES])
def test_each_wrong_answer_gets_the_hint_for_its_slip(name, wrong, slip, capsys):
    result = getattr(checks, name)(wrong, seed=1)
    text = capsys.readouterr().out
    assert not result and text.startswith(f"FAILED checks.{name}")
    assert result.slip == slip
    assert text.count("  hint: ") == 1 and f"  hint: {slips.slip(name, slip).hint}\n" in text
    others = [s.hint for s in slips.SLIPS[name] if s.name != slip] + [general_hint(name)]
    assert not any(h in text for h in others)


def _stored_outputs() -> str:
    """Every stream output the course notebooks keep, one after another."""
    out = []
    for path in sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("0*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            out += ["".join(o["text"]) for o in cell.get("outputs", []) if o.get("output_type") == "stream"]
    return "\n".join(out)


@pytest.mark.parametrize("name,good", [(p[0], p[1]) for p in PAIRS], ids=[p[0] for p in PAIRS])
def test_a_right_answer_passes_as_before_and_is_no_slip(name, good, capsys):
    result = getattr(checks, name)(good, seed=1)
    text = capsys.readouterr().out
    assert result and result.slip == "" and "  hint:" not in text
    assert text in _stored_outputs()  # the notebooks' stored outputs (nbval compares them) hold the same report
    assert slips.recognise(name, good) is None


@pytest.mark.parametrize("name", sorted(slips.SLIPS))
def test_every_slip_fails_its_check_and_is_only_itself(name):
    """Each slip, as m3g_lite.course.slips writes it, fails the check whatever the inputs (four seeds), and on the
    probe no other slip of the check behaves as it does, so the order of the list never chooses the hint."""
    probe = slips.PROBES[name]
    for s in slips.SLIPS[name]:
        for seed in range(4):
            result = getattr(checks, name)(s.wrong, seed=seed, quiet=True)
            assert not result and result.slip == s.name, (s.name, seed)
        mine = slips._outputs(s.wrong, probe)
        alike = [o.name for o in slips.SLIPS[name]
                 if all(slips._same(a, b, probe.atol) for a, b in zip(mine, slips._outputs(o.wrong, probe)))]
        assert alike == [s.name]


def test_an_unknown_slip_gets_the_general_hint(capsys):
    def columns_unnormalised(d6):  # two slips at once: no slip of the list behaves so
        return np.swapaxes(rot6d_unnormalised(d6), -1, -2)

    result = checks.rot6d_to_matrix(columns_unnormalised, seed=1)
    text = capsys.readouterr().out
    assert not result and result.slip == ""
    assert f"  hint: {general_hint('rot6d_to_matrix')}" in text


def test_recognising_a_slip_leaves_the_caller_alone(capsys):
    class Chatty(ConvPlain):  # prints, and draws from torch's global RNG when built
        def forward(self, x):
            print("debug: forward")
            return super().forward(x)

    torch.manual_seed(0)
    result = checks.scaled_conv(Chatty, seed=1)
    text = capsys.readouterr().out
    after = torch.rand(1)
    torch.manual_seed(0)
    checks.scaled_conv(Chatty, seed=1, quiet=True)  # the same run: same draws if recognition drew none
    assert torch.equal(after, torch.rand(1))
    assert result.slip == "undivided"
    assert text.count("debug: forward") == 3  # once per case: the probe's runs print nothing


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
    from m3g_lite.course.checks import _ema_reference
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
