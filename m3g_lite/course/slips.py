"""The wrong answers a class writes for each build exercise, recognised by what they return.

A failing build check (:mod:`m3g_lite.course.checks`) says which case failed and by how much; this module says
*why*, when the answer is one of the plausible slips listed here, so the hint printed answers the slip
the student made instead of listing every way to go wrong. Each :class:`Slip` is the exercise's function
written with that one mistake (``wrong``) and the hint that answers it.

When a check fails, :func:`recognise` runs the student's answer and every slip of that check on the
check's fixed probe inputs (:data:`PROBES`) and compares what they return: the first slip the answer
agrees with (same shapes, same values within the probe's tolerance, an error where the slip raises one)
gives the hint. Recognition is by behaviour only, never by reading the answer's source, so any way of
writing a slip is recognised; an answer with two slips at once, or one not listed, gets the check's
general hint.

The instructor's guide lists every slip and its hint per exercise (:mod:`m3g_lite.course.guide`);
``tests/test_checks.py`` feeds each check independently written wrong answers and checks that each one
is answered by its own hint, and that every slip here fails its check.

Shapes: B batch, T frames, N vectors, K codes, D width, J joints.
"""
from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..tokenizer import token_size

__all__ = ["Slip", "Probe", "SLIPS", "PROBES", "recognise", "slip"]


class Slip(NamedTuple):
    name: str          # a short id (tests and CheckResult.slip use it)
    what: str          # what the answer does wrong, in a class's words (the guide lists it)
    wrong: Callable    # the exercise's function (or class) written with that slip: same signature as the answer
    hint: str          # printed when the answer behaves as ``wrong`` does


class Probe(NamedTuple):
    inputs: Callable[[], list[tuple]]   # fresh argument tuples, fixed seeds (an answer may change them in place)
    atol: float
    call: Callable | None = None        # how to run an answer on one tuple; None: answer(*args)


def _outputs(answer, probe: Probe) -> list:
    """What ``answer`` returns on each probe input; an exception where it raises one."""
    out = []
    for args in probe.inputs():
        try:
            out.append(probe.call(answer, *args) if probe.call else answer(*args))
        except Exception as e:  # noqa: BLE001 -- raising is a behaviour a slip can share
            out.append(e)
    return out


def _as_array(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def _same(a, b, atol: float) -> bool:
    if isinstance(a, Exception) or isinstance(b, Exception):
        return isinstance(a, Exception) and isinstance(b, Exception)
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y, atol) for x, y in zip(a, b))
    try:
        x, y = _as_array(a), _as_array(b)
        # nan where the slip gives nan is agreement: a missing clamp shows as nan
        return x.shape == y.shape and bool(np.allclose(x.astype(np.float64), y.astype(np.float64),
                                                       rtol=1e-4, atol=atol, equal_nan=True))
    except (TypeError, ValueError):  # a dict, a string, ragged lists: not what any slip returns
        return False


def recognise(name: str, answer) -> Slip | None:
    """The slip of check ``name`` that ``answer`` behaves as on the probe inputs, or None."""
    slips, probe = SLIPS.get(name, ()), PROBES.get(name)
    if not slips or probe is None:
        return None
    # The answer runs again here: its prints were seen once already, and a layer it builds must not move
    # the caller's torch RNG.
    with torch.random.fork_rng(devices=[]), contextlib.redirect_stdout(io.StringIO()):
        got = _outputs(answer, probe)
        for s in slips:
            if all(_same(g, w, probe.atol) for g, w in zip(got, _outputs(s.wrong, probe))):
                return s
    return None


def slip(check: str, name: str) -> Slip:
    """The slip ``name`` of check ``check``."""
    return next(s for s in SLIPS[check] if s.name == name)


def _gram_schmidt(d6, orthogonalise: bool = True):
    a, b = d6[..., :3], d6[..., 3:]
    r1 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    if orthogonalise:
        b = b - (r1 * b).sum(-1, keepdims=True) * r1
    r2 = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return r1, r2


# ---- notebook 01: rot6d_to_matrix, foot_contacts -----------------------------------------------------

def _rot6d_columns(d6):
    r1, r2 = _gram_schmidt(np.asarray(d6, float))
    return np.stack([r1, r2, np.cross(r1, r2)], axis=-1)


def _rot6d_as_given(d6):
    d6 = np.asarray(d6, float)
    a, b = d6[..., :3], d6[..., 3:]
    return np.stack([a, b, np.cross(a, b)], axis=-2)


def _rot6d_not_perpendicular(d6):
    r1, r2 = _gram_schmidt(np.asarray(d6, float), orthogonalise=False)
    return np.stack([r1, r2, np.cross(r1, r2)], axis=-2)


def _rot6d_left_handed(d6):
    r1, r2 = _gram_schmidt(np.asarray(d6, float))
    return np.stack([r1, r2, np.cross(r2, r1)], axis=-2)


def _rot6d_inputs():
    return [(np.random.default_rng(0).normal(size=(2, 5, 6)),)]


def _feet_steps(j):
    feet = j[:, [7, 8, 10, 11]]
    return np.linalg.norm(feet[1:] - feet[:-1], axis=-1)


def _contacts_no_last_row(j, th):
    return (_feet_steps(j) < th).astype(np.float32)


def _contacts_padded_first(j, th):
    c = (_feet_steps(j) < th).astype(np.float32)
    return np.concatenate([c[:1], c])


def _contacts_squared(j, th):
    feet = j[:, [7, 8, 10, 11]]
    c = (((feet[1:] - feet[:-1]) ** 2).sum(-1) < th).astype(np.float32)
    return np.concatenate([c, c[-1:]])


def _contacts_moving(j, th):
    c = (_feet_steps(j) >= th).astype(np.float32)
    return np.concatenate([c, c[-1:]])


def _contacts_inputs():
    walk = np.cumsum(np.random.default_rng(0).normal(0, 0.008, size=(30, 55, 3)), axis=0)
    return [(walk.copy(), 0.01), (walk.copy(), 0.02)]


# ---- notebook 01b: granularity_of, gesture_share -----------------------------------------------------

def _granularity_linear(d, sizes):
    return sizes[int(np.argmin(np.abs(d - np.asarray(sizes, float))))]


def _granularity_index(d, sizes):
    return int(np.argmin(np.abs(np.log2(d) - np.log2(np.asarray(sizes, float)))))


def _granularity_any_power(d, sizes):
    return int(2 ** round(np.log2(d)))


def _granularity_ratio(d, sizes):
    return sizes[int(np.argmin(np.abs(d / np.asarray(sizes, float) - 1)))]


def _granularity_inputs():
    return [(d, [1, 2, 4, 8, 16]) for d in (3, 6, 11, 12, 45, 110)]


def _share_call(f, notes, level, T):
    return np.float64(f(notes, level, T))


def _covered(notes, level, T, stop=0, any_level=False):
    covered = np.zeros(T, bool)
    for a in notes:
        if any_level or a["level"] == level:
            covered[a["start"]:a["end"] + stop] = True
    return covered


def _share_double_counts(notes, level, T):
    return sum(a["end"] - a["start"] for a in notes if a["level"] == level) / T


def _share_end_included(notes, level, T):
    return _covered(notes, level, T, stop=1).mean()


def _share_frames(notes, level, T):
    return int(_covered(notes, level, T).sum())


def _share_any_level(notes, level, T):
    return _covered(notes, level, T, any_level=True).mean()


def _share_inputs():
    r = np.random.default_rng(0)
    notes = [{"level": lv, "start": int(s), "end": int(s + r.integers(4, 40))}
             for lv, s in zip(r.choice(["beat", "word", "phrase"], 20), r.integers(0, 260, 20))]
    return [(notes, lv, 300) for lv in ("beat", "word", "phrase")]


# ---- notebook 02: nearest_code, ema_step ------------------------------------------------------------

def _nearest_plus(z, C):
    return ((z * z).sum(1, keepdim=True) + 2 * z @ C.T + (C * C).sum(1)).argmin(1)


def _nearest_dot(z, C):
    return (z @ C.T).argmax(1)


def _nearest_per_code(z, C):
    return torch.cdist(z, C).argmin(0)


def _nearest_inputs():
    g = torch.Generator().manual_seed(0)
    # codes of very different lengths: a slip that drops |c|^2 must pick other codes
    C = torch.randn(32, 8, generator=g) * torch.rand(32, 1, generator=g).mul(3).add(0.3)
    return [(torch.randn(300, 8, generator=g), C)]


def _ema(codebook, embed_sum, count, z, idx, decay, eps, keep=None, divide=True):
    K = len(codebook)
    keep = decay if keep is None else keep
    wins = torch.bincount(idx, minlength=K).to(count.dtype)
    sums = torch.zeros_like(embed_sum).index_add_(0, idx, z)
    count = keep * count + (1 - keep) * wins
    embed_sum = keep * embed_sum + (1 - keep) * sums
    n = count.sum()
    return (embed_sum / ((count + eps) / (n + K * eps) * n)[:, None] if divide else embed_sum), embed_sum, count


def _ema_counts_add_up(codebook, embed_sum, count, z, idx, decay, eps):
    K = len(codebook)
    count = count + torch.bincount(idx, minlength=K).to(count.dtype)
    embed_sum = decay * embed_sum + (1 - decay) * torch.zeros_like(embed_sum).index_add_(0, idx, z)
    n = count.sum()
    return embed_sum / ((count + eps) / (n + K * eps) * n)[:, None], embed_sum, count


def _ema_weights_swapped(codebook, embed_sum, count, z, idx, decay, eps):
    return _ema(codebook, embed_sum, count, z, idx, decay, eps, keep=1 - decay)


def _ema_sum_as_code(codebook, embed_sum, count, z, idx, decay, eps):
    return _ema(codebook, embed_sum, count, z, idx, decay, eps, divide=False)


def _ema_inputs():
    g = torch.Generator().manual_seed(0)
    C = torch.randn(8, 3, generator=g)
    count = torch.rand(8, generator=g) * 3 + 1  # counts far from 1: a sum left undivided shows
    z = torch.randn(100, 3, generator=g) * 2
    return [(C, C * count[:, None], count, z, torch.cdist(z, C).argmin(1), 0.99, 1e-5)]


# ---- notebook 03: geodesic_loss, velocity_loss --------------------------------------------------------

def _angles(p, t, transpose=True, joint_major=False, clamp=True):
    from ..rotations import rot6d_to_matrix

    def mats(x):
        x = x.reshape(*x.shape[:-1], 6, -1).transpose(-1, -2) if joint_major else x.reshape(*x.shape[:-1], -1, 6)
        return rot6d_to_matrix(x)

    R1, R2 = mats(p), mats(t)
    trace = (R1 * R2).sum((-1, -2)) if transpose else (R1 @ R2).diagonal(dim1=-2, dim2=-1).sum(-1)
    c = (trace - 1) / 2
    return torch.acos(c.clamp(-1 + 1e-7, 1 - 1e-7) if clamp else c)


def _geodesic_no_clamp(p, t):
    return _angles(p, t, clamp=False).mean()


def _geodesic_no_transpose(p, t):
    return _angles(p, t, transpose=False).mean()


def _geodesic_joint_major(p, t):
    return _angles(p, t, joint_major=True).mean()


def _geodesic_call(f, p, t):
    if t is not None:
        return f(p, t)
    # identical rotations: are the loss and its gradient finite? Without a clamp rounding puts the cosine
    # at or a hair above 1, where acos is nan or its slope infinite; the value alone need not show it.
    x = p.clone().requires_grad_(True)
    loss = f(x, p.clone())
    finite = bool(torch.isfinite(torch.as_tensor(loss)).all())
    if isinstance(loss, torch.Tensor) and loss.requires_grad:
        loss.backward()
        finite &= x.grad is None or bool(torch.isfinite(x.grad).all())
    return np.bool_(finite)


def _geodesic_inputs():
    from ..rotations import axis_angle_to_rot6d

    r = np.random.default_rng(0)
    a = torch.from_numpy(axis_angle_to_rot6d(r.normal(size=(6, 13, 3))).reshape(6, 78)).float()
    b = torch.from_numpy(axis_angle_to_rot6d(r.normal(size=(6, 13, 3))).reshape(6, 78)).float()
    return [(a, b), (a.clone(), None)]


def _velocity_channels(x, y):
    return F.l1_loss(x.diff(dim=2), y.diff(dim=2))


def _velocity_squared(x, y):
    return F.mse_loss(x.diff(dim=1), y.diff(dim=1))


def _velocity_positions(x, y):
    return F.l1_loss(x, y)


def _velocity_summed(x, y):
    return (x.diff(dim=1) - y.diff(dim=1)).abs().sum()


def _velocity_inputs():
    g = torch.Generator().manual_seed(0)
    return [(torch.randn(3, 20, 4, generator=g), torch.randn(3, 20, 4, generator=g))]


# ---- notebook 04: scaled_conv, mean_pool --------------------------------------------------------------

class _ConvBiasUndivided(nn.Conv1d):
    def forward(self, x):
        return F.conv1d(x, self.weight / self.kernel_size[0], self.bias, self.stride, self.padding)


class _ConvUndivided(nn.Conv1d):
    pass


class _ConvByFanIn(nn.Conv1d):
    def forward(self, x):
        return super().forward(x) / (self.in_channels * self.kernel_size[0])


def _conv_call(cls, k, s, p):
    g = torch.Generator().manual_seed(k)
    layer = cls(5, 7, k, stride=s, padding=p)
    layer.load_state_dict({"weight": torch.randn(7, 5, k, generator=g), "bias": torch.randn(7, generator=g)})
    with torch.no_grad():
        return layer(torch.randn(2, 5, 16, generator=g))


def _conv_inputs():
    return [(3, 1, 1), (4, 2, 1)]


def _blocks(h, m, pad="last"):
    extra = (-h.shape[1]) % m
    if extra and pad == "last":
        h = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], 1)
    elif extra and pad == "zeros":
        h = F.pad(h, (0, 0, 0, extra))
    elif extra:  # "drop": the frames that do not fill a block are left out
        h = h[:, :h.shape[1] - (h.shape[1] % m)]
    return h


def _pool_zeros(h, i):
    h = _blocks(h, token_size(i), "zeros")
    return h.reshape(h.shape[0], -1, token_size(i), h.shape[2]).mean(2)


def _pool_drop_tail(h, i):
    h = _blocks(h, token_size(i), "drop")
    return h.reshape(h.shape[0], -1, token_size(i), h.shape[2]).mean(2)


def _pool_strided(h, i):
    h = _blocks(h, token_size(i))
    return h.reshape(h.shape[0], token_size(i), -1, h.shape[2]).mean(1)


def _pool_xor(h, i):
    m = 2 ^ i
    h = _blocks(h, m)
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(2)


def _pool_inputs():
    g = torch.Generator().manual_seed(0)
    return [(torch.randn(2, 37, 3, generator=g), 2), (torch.randn(2, 16, 3, generator=g), 3)]


# ---- notebook 05: pool_max, fusion_step ---------------------------------------------------------------

def _per_frame(fine, frame_of, T, pick):
    return np.array([pick(fine[frame_of == t]) for t in range(T)])


def _pool_max_mean(fine, frame_of, T):
    return _per_frame(fine, frame_of, T, np.mean)


def _pool_max_first(fine, frame_of, T):
    return _per_frame(fine, frame_of, T, lambda v: v[0])


def _pool_max_last(fine, frame_of, T):
    return _per_frame(fine, frame_of, T, lambda v: v[-1])


def _pool_max_inputs():
    r = np.random.default_rng(0)
    frame_of = np.sort(np.concatenate([np.arange(20), r.integers(0, 20, 40)]))  # every frame, most twice or more
    return [(r.random(60), frame_of, 20)]


def _fusion_call(f, r, c, logits):
    out = f(r, c, logits)
    return tuple(out) if isinstance(out, (tuple, list)) else out


def _fuse(r, c, a, on_r=True):
    return (a * r + (1 - a) * c if on_r else a * c + (1 - a) * r), a


def _fusion_over_channels(r, c, logits):
    return _fuse(r, c, logits.softmax(1)[..., 0])


def _fusion_over_time(r, c, logits):
    return _fuse(r, c, logits.softmax(0)[..., 0])


def _fusion_alpha_on_c(r, c, logits):
    return _fuse(r, c, logits.softmax(-1)[..., 0], on_r=False)


def _fusion_first_logit(r, c, logits):
    return _fuse(r, c, logits[..., 0].sigmoid())


def _fusion_inputs():
    g = torch.Generator().manual_seed(0)
    return [(torch.randn(10, 4, generator=g), torch.randn(10, 4, generator=g), torch.randn(10, 4, 2, generator=g) * 3)]


# ---- notebook 06: coarse_upsample, hint_mask ----------------------------------------------------------

def _up_tiled(p, W, n):
    return (p @ W).repeat(1, 2, 1)[:, :n]


def _up_uncropped(p, W, n):
    return (p @ W).repeat_interleave(2, dim=1)


def _up_chosen(p, W, n):
    return W[p.argmax(-1)].repeat_interleave(2, dim=1)[:, :n]


def _up_front_cropped(p, W, n):
    return (p @ W).repeat_interleave(2, dim=1)[:, -n:]


def _up_inputs():
    g = torch.Generator().manual_seed(0)
    return [(torch.randn(2, 4, 6, generator=g).softmax(-1), torch.randn(6, 3, generator=g), 7)]


def _known(body, known, shown=None):
    m = torch.zeros(*body.shape[:2], 1, dtype=body.dtype)
    m[:, :known if shown is None else shown] = 1
    return m


def _mask_no_channel(body, known):
    return body * _known(body, known)


def _mask_removed(body, known):
    return torch.cat([body, _known(body, known)], -1)[:, :known]


def _mask_inverted(body, known):
    m = _known(body, known)
    return torch.cat([body * m, 1 - m], -1)


def _mask_one_more(body, known):
    m = _known(body, known, shown=known + 1)
    return torch.cat([body * m, m], -1)


def _mask_channel_first(body, known):
    m = _known(body, known)
    return torch.cat([m, body * m], -1)


def _mask_inputs():
    body = torch.randn(2, 10, 3, generator=torch.Generator().manual_seed(0))
    return [(body.clone(), 4), (body.clone(), 7)]


# ---- notebook 07: diversity, beat_score ---------------------------------------------------------------

def _spread(motion, root=True, mean_axis=0):
    j = motion.joints()
    j = j - j[:, :1] if root else j
    return j - j.mean(mean_axis, keepdims=True)


def _diversity_with_root(motion):
    return np.abs(_spread(motion, root=False)).sum((1, 2)).mean()


def _diversity_euclidean(motion):
    return np.linalg.norm(_spread(motion), axis=-1).sum(1).mean()


def _diversity_averaged(motion):
    return np.abs(_spread(motion)).mean()


def _diversity_mean_over_joints(motion):
    return np.abs(_spread(motion, mean_axis=1)).sum((1, 2)).mean()


def _diversity_call(f, motion):
    return np.float64(f(motion))


def _diversity_inputs():
    from ..motion import Motion

    r = np.random.default_rng(0)
    return [(Motion(r.normal(0, 0.3, (16, 55, 3)), np.zeros((16, 100)), r.normal(0, 1, (16, 3))),)]


def _gauss(d, s, two=2.0, power=2):
    return np.exp(-d ** 2 / (two * s ** power))


def _beat_over_beats(on, bt, s):
    return _gauss(np.abs(bt[:, None] - on[None]).min(1), s).mean()


def _beat_no_two(on, bt, s):
    return _gauss(np.abs(on[:, None] - bt[None]).min(1), s, two=1.0).mean()


def _beat_sigma_not_squared(on, bt, s):
    return _gauss(np.abs(on[:, None] - bt[None]).min(1), s, power=1).mean()


def _beat_every_pair(on, bt, s):
    return _gauss(np.abs(on[:, None] - bt[None]), s).mean()


def _beat_call(f, on, bt, s):
    return np.float64(f(on.copy(), bt.copy(), s))


def _beat_inputs():
    r = np.random.default_rng(0)
    return [(np.sort(r.uniform(0, 5, 12)), np.sort(r.uniform(0, 5, 5)), 0.2)]


# ---- the catalogue ---------------------------------------------------------------------------------------

PROBES: dict[str, Probe] = {
    "rot6d_to_matrix": Probe(_rot6d_inputs, 1e-5),
    "foot_contacts": Probe(_contacts_inputs, 0),
    "granularity_of": Probe(_granularity_inputs, 0, lambda f, d, sizes: np.int64(f(d, sizes))),
    "gesture_share": Probe(_share_inputs, 1e-9, _share_call),
    "nearest_code": Probe(_nearest_inputs, 0),
    "ema_step": Probe(_ema_inputs, 1e-5, lambda f, *a: tuple(f(*[x.clone() if isinstance(x, torch.Tensor) else x
                                                                for x in a]))),
    "geodesic_loss": Probe(_geodesic_inputs, 1e-4, _geodesic_call),
    "velocity_loss": Probe(_velocity_inputs, 1e-6),
    "scaled_conv": Probe(_conv_inputs, 1e-6, _conv_call),
    "mean_pool": Probe(_pool_inputs, 1e-6),
    "pool_max": Probe(_pool_max_inputs, 1e-12, lambda f, fine, fo, T: f(fine.copy(), fo.copy(), T)),
    "fusion_step": Probe(_fusion_inputs, 1e-6, _fusion_call),
    "coarse_upsample": Probe(_up_inputs, 1e-6),
    "hint_mask": Probe(_mask_inputs, 0),
    "diversity": Probe(_diversity_inputs, 1e-6, _diversity_call),
    "beat_score": Probe(_beat_inputs, 1e-9, _beat_call),
}

SLIPS: dict[str, tuple[Slip, ...]] = {
    "rot6d_to_matrix": (
        Slip("columns", "puts the six numbers in as the first two columns", _rot6d_columns,
             "your matrices are the right ones transposed: in m3g_lite the six numbers are the first two ROWS "
             "of the matrix (Zhou et al. write columns), and the third row is their cross product"),
        Slip("as_given", "stacks the six numbers as they are, no Gram-Schmidt", _rot6d_as_given,
             "your rows are the input's numbers as given: right for a real rotation, but a network's six "
             "numbers are neither unit length nor perpendicular. Make the rows orthonormal (Gram-Schmidt) "
             "before the cross product"),
        Slip("not_perpendicular", "normalises both rows but does not make the second perpendicular",
             _rot6d_not_perpendicular,
             "your rows have unit length, but the second is not perpendicular to the first when the input's "
             "are not: remove from the second row its component along the first before normalising it"),
        Slip("left_handed", "takes the cross product the other way round", _rot6d_left_handed,
             "your third row points the wrong way: the matrix is a mirror (determinant -1), not a rotation. "
             "Swapping a cross product's factors flips its sign"),
    ),
    "foot_contacts": (
        Slip("no_last_row", "one row short: no row for the last frame", _contacts_no_last_row,
             "your output has one row fewer than there are frames: n frames make n - 1 steps, but every "
             "frame needs a row, the last one included (what is its contact?)"),
        Slip("padded_at_start", "adds the missing row at the start", _contacts_padded_first,
             "your rows are one frame late: row t says whether the foot moves from frame t to frame t + 1, "
             "so the extra row, the one without a next frame, is the last"),
        Slip("squared_distance", "compares the squared step with the threshold", _contacts_squared,
             "your feet are planted far too often: the threshold is a distance in metres, and a squared "
             "distance (in square metres) is a much smaller number"),
        Slip("moving", "marks the moving feet instead of the planted ones", _contacts_moving,
             "your 1s and 0s are swapped: a contact (1) is a foot that moves LESS than the threshold from "
             "one frame to the next"),
    ),
    "granularity_of": (
        Slip("difference", "picks the size nearest in frames (a difference)", _granularity_linear,
             "you compared durations by their difference in frames: then 3 frames is as near 2 as 4 and 12 "
             "as near 8 as 16. The sizes double from one to the next: compare ratios, on a log-2 axis"),
        Slip("index", "returns the size's position in the list", _granularity_index,
             "you returned where the size is in the list (0, 1, 2, ...), not the size itself (1, 2, 4, ... "
             "frames)"),
        Slip("any_power", "rounds log2 of the duration, ignoring the list", _granularity_any_power,
             "your answer is not always one of the sizes: a gesture longer than the largest size still "
             "gets a size from the list (the largest), not the next power of two"),
        Slip("ratio_from_one", "takes |duration / size - 1| as the distance", _granularity_ratio,
             "you measured how far duration / size is from 1, which is not symmetric: twice as long is 1 "
             "away, half as long only 0.5, so 11 frames comes out nearer 16 than 8. The logarithm of the "
             "ratio is symmetric"),
    ),
    "gesture_share": (
        Slip("double_counts", "adds up the gestures' lengths", _share_double_counts,
             "your share counts a frame twice where two gestures of the level overlap (it can pass 1): mark "
             "the frames covered, then count each frame once"),
        Slip("end_included", "counts a gesture's end frame as part of it", _share_end_included,
             "your share is a little too large: a gesture's end is the first frame AFTER it (exclusive, as "
             "in a Python slice)"),
        Slip("frames", "returns the number of frames, not the fraction", _share_frames,
             "you returned how many frames are covered: the share is that count as a fraction of the "
             "clip's frames"),
        Slip("any_level", "counts the gestures of every level", _share_any_level,
             "your share is the same for every level: count only the gestures of the level asked for"),
    ),
    "nearest_code": (
        Slip("plus_cross_term", "adds the cross term instead of subtracting it", _nearest_plus,
             "your distance has the cross term's sign flipped: |z - c|^2 = |z|^2 - 2 z.c + |c|^2, so a code "
             "pointing the way z points must come out nearer, not farther"),
        Slip("dot_product", "takes the largest dot product (drops |c|^2)", _nearest_dot,
             "you dropped |c|^2: only |z|^2, the same for every code, may go. A long code has a large dot "
             "product with everything, so a code's own length changes which one is nearest"),
        Slip("per_code", "takes the minimum over the inputs (one index per code)", _nearest_per_code,
             "you returned one index per code (the input nearest each code): take the minimum over the "
             "codes, one index per input vector"),
    ),
    "ema_step": (
        Slip("counts_add_up", "adds this batch's wins to the counts without decaying them",
             _ema_counts_add_up,
             "your counts grow by each batch's wins: a running average keeps decay x the old count and "
             "adds only (1 - decay) x this batch's, so the counts stay on the scale of one batch"),
        Slip("weights_swapped", "swaps decay and 1 - decay", _ema_weights_swapped,
             "your averages follow this batch almost entirely: decay (0.99) is the weight of the OLD value "
             "and 1 - decay of this batch's, so a code moves slowly"),
        Slip("sum_as_code", "returns the running sum as the codebook", _ema_sum_as_code,
             "your codebook is the running SUM of the vectors each code won: a code is their mean, that sum "
             "divided by the code's smoothed count"),
    ),
    "geodesic_loss": (
        Slip("no_clamp", "takes acos of the cosine unclamped", _geodesic_no_clamp,
             "your loss or its gradient is nan for identical rotations: rounding puts the cosine at or a "
             "hair above 1, where acos is undefined or infinitely steep. Keep acos's argument strictly "
             "inside (-1, 1)"),
        Slip("no_transpose", "uses the trace of one matrix times the other, not its transpose",
             _geodesic_no_transpose,
             "your angle is not zero for identical rotations: the rotation from one to the other is one "
             "matrix times the other's TRANSPOSE (its inverse), and its trace gives the angle"),
        Slip("joint_major", "splits the 6 J numbers as six blocks of J", _geodesic_joint_major,
             "your loss pairs up the wrong numbers: the last axis holds joint after joint, six numbers each, "
             "so it splits as (..., J, 6), not (..., 6, J)"),
    ),
    "velocity_loss": (
        Slip("channels", "takes the differences along the channels", _velocity_channels,
             "your differences run along the channels (the last axis): a velocity is the change from one "
             "FRAME to the next, along dim 1"),
        Slip("squared", "squares the velocity errors (MSE)", _velocity_squared,
             "you squared the velocity errors (MSE): Eq. 7's L_vel is L1, the mean of their absolute "
             "values"),
        Slip("positions", "compares the positions, not their changes", _velocity_positions,
             "you compared the positions themselves: a sequence shifted by a constant moves exactly as the "
             "original does, so its velocity loss is 0. Take the frame-to-frame differences first"),
        Slip("summed", "sums the absolute differences instead of averaging", _velocity_summed,
             "your loss is a sum, so it grows with the batch and the clip length: average the absolute "
             "differences"),
    ),
    "scaled_conv": (
        Slip("bias_undivided", "divides the weights but not the bias", _ConvBiasUndivided,
             "only your weights are divided: Eq. 6 divides the convolution's OUTPUT by the kernel size, "
             "so the bias is divided too"),
        Slip("undivided", "leaves the output undivided (a plain nn.Conv1d)", _ConvUndivided,
             "your layer gives what a plain nn.Conv1d gives: Eq. 6 divides that output by the kernel size"),
        Slip("fan_in", "divides by in_channels x kernel size", _ConvByFanIn,
             "you divided by in_channels x kernel size (an initialisation's fan-in): Eq. 6 divides by the "
             "kernel size alone"),
    ),
    "mean_pool": (
        Slip("zero_padding", "completes the last block with zeros", _pool_zeros,
             "your last block's mean is pulled toward zero: when T is not a multiple of 2^i, complete the "
             "last block with copies of the last frame, not zeros"),
        Slip("drops_tail", "leaves out the frames that do not fill a block", _pool_drop_tail,
             "you have a row too few when T is not a multiple of 2^i: the frames left over at the end still "
             "make a block (padded), so there are ceil(T / 2^i) rows"),
        Slip("strided", "reshapes to (B, 2^i, T / 2^i, D), averaging frames far apart", _pool_strided,
             "your blocks are not consecutive frames: reshaping to (B, 2^i, T/2^i, D) groups frames t, "
             "t + T/2^i, ...; the block's index must come before the position within the block"),
        Slip("xor", "writes 2 ^ i for the block size", _pool_xor,
             "your block sizes are wrong for most i: in Python 2 ^ i is a bitwise XOR (2 ^ 3 is 1); a power "
             "is written with ** (2**i)"),
    ),
    "pool_max": (
        Slip("mean", "averages each frame's fine values", _pool_max_mean,
             "you averaged each motion frame's fine values: the pooled value is their LARGEST, so an onset "
             "anywhere in the frame counts in full"),
        Slip("first", "keeps each frame's first fine value", _pool_max_first,
             "you kept each motion frame's first fine value: take the largest of all the values frame_of "
             "assigns to that frame"),
        Slip("last", "keeps each frame's last fine value (each assignment overwrites)", _pool_max_last,
             "you kept each motion frame's last fine value (a loop that assigns overwrites the values before "
             "it): keep the largest"),
    ),
    "fusion_step": (
        Slip("over_channels", "takes the softmax over the channels", _fusion_over_channels,
             "your softmax runs over the channels: each channel's own two logits compete, so take it over "
             "the last axis, the pair"),
        Slip("over_time", "takes the softmax over time", _fusion_over_time,
             "your softmax runs over time (the first axis): each channel's own two logits compete, so take "
             "it over the last axis, the pair"),
        Slip("alpha_on_c", "puts alpha on c instead of r", _fusion_alpha_on_c,
             "your alpha is right but weights the wrong input: alpha is the weight on r (the rhythm), "
             "1 - alpha the weight on c"),
        Slip("first_logit", "takes a sigmoid of the first logit alone", _fusion_first_logit,
             "your alpha uses the first logit alone: a channel's two logits compete (a softmax over the "
             "pair), so the second one moves alpha too"),
    ),
    "coarse_upsample": (
        Slip("tiled", "repeats the whole sequence, not each token", _up_tiled,
             "your rows come in the order 1 2 3 ... 1 2 3: each coarse token covers two consecutive fine "
             "tokens, so each row appears twice IN A ROW (1 1 2 2 ...)"),
        Slip("no_crop", "does not crop to n_fine", _up_uncropped,
             "you return 2N rows where n_fine were asked: when n_fine is odd the last coarse token covers "
             "one fine token only, so crop to n_fine rows"),
        Slip("chosen", "uses the most likely token's row, not the probabilities", _up_chosen,
             "each of your rows is one row of W: Eq. 16's coarse input is the probabilities times W (every "
             "code weighted by its probability), not the most likely code's row"),
        Slip("front_cropped", "crops the first rows instead of the last", _up_front_cropped,
             "you cropped at the start: the fine tokens begin where the coarse ones begin, so the row to "
             "drop is the last"),
    ),
    "hint_mask": (
        Slip("no_channel", "zeroes the hidden frames but adds no known channel", _mask_no_channel,
             "your output has C channels: add one more, last, that is 1 on the known frames and 0 on the "
             "hidden ones"),
        Slip("removed", "cuts the hidden frames off", _mask_removed,
             "your output is shorter than the input: the hidden frames stay in the sequence, as zeros, so "
             "the model sees all T frames"),
        Slip("inverted", "marks the hidden frames with 1", _mask_inverted,
             "your extra channel is 1 on the hidden frames: it must say which frames are KNOWN (1), the "
             "hidden ones 0"),
        Slip("one_more", "shows one frame too many (off by one)", _mask_one_more,
             "one frame too many is known: frames 0 .. known - 1 are known, frame `known` is the first "
             "hidden one"),
        Slip("channel_first", "puts the known channel first", _mask_channel_first,
             "your known channel comes first: it goes after the C body channels, last"),
    ),
    "diversity": (
        Slip("with_root", "measures the joints where they are, root travel included", _diversity_with_root,
             "your diversity counts where the body walks, and the root's travel is not gesture: subtract the "
             "root joint from every joint first"),
        Slip("euclidean", "sums each joint's Euclidean distance (L2), not |x| + |y| + |z|",
             _diversity_euclidean,
             "you measured each joint's Euclidean distance from its mean: L1div sums the absolute "
             "differences of every coordinate, x, y and z separately"),
        Slip("averaged", "averages over joints and axes instead of summing", _diversity_averaged,
             "your value is an average over the joints and axes too: L1div sums |pose - mean pose| over a "
             "frame's joints and axes, then averages over frames"),
        Slip("mean_over_joints", "takes the mean pose over the joints, not over the frames",
             _diversity_mean_over_joints,
             "your mean pose is each frame's average joint: the mean pose is one pose, the average over the "
             "clip's FRAMES, and each frame is compared with it"),
    ),
    "beat_score": (
        Slip("over_beats", "averages over the beats (each beat's nearest onset)", _beat_over_beats,
             "you averaged over the motion beats, each with its nearest onset: the score averages over the "
             "ONSETS, each scored by its nearest beat (the two are not symmetric)"),
        Slip("no_two", "leaves the 2 out of 2 sigma^2", _beat_no_two,
             "your Gaussian is too narrow: its exponent is -d^2 / (2 sigma^2), with the 2"),
        Slip("sigma_not_squared", "divides by 2 sigma, not 2 sigma^2", _beat_sigma_not_squared,
             "your Gaussian has the wrong width: the denominator is 2 sigma SQUARED (d^2 is in seconds "
             "squared, so sigma must be too)"),
        Slip("every_beat", "averages over every (onset, beat) pair", _beat_every_pair,
             "you scored every onset against every beat: each onset counts only against its NEAREST beat"),
    ),
}
