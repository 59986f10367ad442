"""Checks for the notebooks' coding exercises: your function against the library's, on fresh inputs.

Every build exercise of notebooks 01-07 ends with one call::

    from m3g_lite.course import checks
    checks.rot6d_to_matrix(my_rot6d_to_matrix)

Each check runs the student's function on several *cases* (new random inputs
each run, plus the edge cases that catch common slips), compares with the
reference implementation, and prints one line per case: what was expected
(shape, dtype, value) and what came back, where the largest difference is, and
a hint. When the answer behaves as one of the plausible wrong answers the check
knows (:mod:`m3g_lite.course.slips`: a missing crop, no root removal, an MSE velocity
loss, ...), the hint answers that slip; otherwise it is the check's general hint.
It returns a :class:`CheckResult`
(``bool(result)`` is ``passed``). A stub that still raises ``NotImplementedError``
is not caught: the student edition stops there, which is how CI knows the stub
is in place.

The references are the library's own functions (the exercise's solution in
the instructor edition calls nothing else), so a passing check means "agrees
with m3g_lite", nothing more.

These are the checks of the *build* exercises. The investigate / repair exercises have no reference
answer: their checks measure what the student made (:mod:`m3g_lite.course.outcomes`).

Shapes: B batch, T frames, N vectors, K codes, D width, J joints.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch

from .slips import recognise

__all__ = ["CheckResult", "rot6d_to_matrix", "foot_contacts", "granularity_of", "gesture_share",
           "nearest_code", "ema_step", "geodesic_loss", "velocity_loss", "scaled_conv", "mean_pool", "pool_max", "fusion_step",
           "coarse_upsample", "hint_mask", "diversity", "beat_score", "CHECKS"]


class CheckResult(NamedTuple):
    passed: bool
    name: str
    lines: list[str]  # one per case
    slip: str = ""    # the recognised slip's name (m3g_lite.course.slips), "" when none was

    def __bool__(self) -> bool:
        return self.passed

    def __str__(self) -> str:
        return "\n".join(self.lines)

    def __repr__(self) -> str:
        return f"CheckResult({'passed' if self.passed else 'FAILED'}: checks.{self.name})"

    def _ipython_display_(self) -> None:
        """Nothing: the check has printed its report already (a notebook cell ending in a check
        would otherwise show it twice)."""


def _as_array(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def _compare(got, want, atol: float, rtol: float = 1e-5) -> str | None:
    """None when they agree, else what differs (type, shape, or where and by how much)."""
    if got is None:
        return "your function returned None (a missing `return`?)"
    g, w = _as_array(got), _as_array(want)
    if g.shape != w.shape:
        return f"expected shape {tuple(w.shape)}, got {tuple(g.shape)}"
    if w.ndim == 0:  # scalars: compare as one-element arrays (argwhere on 0-d arrays finds nothing)
        if g.dtype == object:
            return f"expected a number, got {type(got).__name__}"
        g, w = g.reshape(1), w.reshape(1)
    if w.dtype == bool or np.issubdtype(w.dtype, np.integer):
        bad = np.argwhere(g != w)
        if bad.size:
            i = tuple(int(v) for v in bad[0])
            return f"{len(bad)} of {w.size} entries differ, first at index {i}: expected {w[i]}, got {g[i]}"
        return None
    if not np.all(np.isfinite(g)):
        return f"the output holds NaN or inf at index {tuple(int(v) for v in np.argwhere(~np.isfinite(g))[0])}"
    diff = np.abs(g.astype(np.float64) - w.astype(np.float64))
    tol = atol + rtol * np.abs(w)
    if np.any(diff > tol):
        i = np.unravel_index(np.argmax(diff - tol), diff.shape)
        return (f"largest difference {diff[i]:.3g} at index {tuple(int(v) for v in i)} "
                f"(expected {w[i]:.6g}, got {g[i]:.6g}; tolerance {tol[i]:.1g})")
    return None


def _run(name: str, cases: list[tuple[str, Callable[[], object], Callable[[], object], float]],
         hint: str = "", quiet: bool = False, answer=None) -> CheckResult:
    """cases: (label, call the student's fn, call the reference, atol); ``answer``: the student's function,
    run on the slips' probe inputs when a case fails, to choose the hint."""
    lines, ok = [], True
    for label, mine, ref, atol in cases:
        try:
            got = mine()
        except NotImplementedError:
            raise  # a stub: the student edition stops here on purpose
        except Exception as e:  # noqa: BLE001 -- report any error as a failed case
            ok = False
            lines.append(f"  x {label}: raised {type(e).__name__}: {e}")
            continue
        problem = _compare(got, ref(), atol)
        ok &= problem is None
        lines.append(f"  {'ok' if problem is None else 'x '} {label}" + ("" if problem is None else f": {problem}"))
    head = f"{'PASSED' if ok else 'FAILED'} checks.{name}: {sum(l.startswith('  ok') for l in lines)} of {len(cases)} cases"
    slip = recognise(name, answer) if not ok and answer is not None else None
    hint = slip.hint if slip else hint
    if not ok and hint:
        lines.append(f"  hint: {hint}")
    result = CheckResult(ok, name, [head] + lines, slip.name if slip else "")
    if not quiet:
        print(result)
    return result


def _rng(seed: int | None) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---- notebook 01 ------------------------------------------------------------------------------------

def rot6d_to_matrix(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(d6)``: (..., 6) numpy, rows convention -> (..., 3, 3) rotation matrices (Gram-Schmidt)."""
    from ..rotations import axis_angle_to_rot6d, rot6d_to_matrix as ref

    r = _rng(seed)
    real = axis_angle_to_rot6d(r.normal(size=(50, 3)))                      # real rotations
    scaled = real * r.uniform(0.5, 3.0, size=(50, 1))                       # rows not unit length
    raw = r.normal(size=(4, 7, 6))                                          # not rotations at all, batched
    cases = [("identity", lambda: fn(np.array([1.0, 0, 0, 0, 1, 0])), lambda: ref(np.array([1.0, 0, 0, 0, 1, 0])), 1e-6),
             ("50 random rotations", lambda: fn(real.copy()), lambda: ref(real), 1e-5),
             ("rows of other lengths", lambda: fn(scaled.copy()), lambda: ref(scaled), 1e-5),
             ("arbitrary 6-vectors, shape (4, 7, 6)", lambda: fn(raw.copy()), lambda: ref(raw), 1e-5)]
    return _run("rot6d_to_matrix", cases, "the six numbers are the first two ROWS of the matrix, not its columns, and a network's "
               "six numbers are not orthonormal: your rows must come out unit length and perpendicular "
               "whatever the input, and the first two fix the third", quiet, fn)


def foot_contacts(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(joints, threshold)``: (T, 55, 3) metres -> (T, 4) float {0, 1} for joints 7, 8, 10, 11."""
    from ..skeleton import FOOT_JOINTS

    def ref(j, th):
        feet = j[:, list(FOOT_JOINTS)]
        step = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)
        c = (step < th).astype(np.float32)
        return np.concatenate([c, c[-1:]], axis=0)

    r = _rng(seed)
    walk = np.cumsum(r.normal(0, 0.008, size=(60, 55, 3)), axis=0)
    cases = [(f"random walk, threshold {th} m", lambda th=th: fn(walk.copy(), th), lambda th=th: ref(walk, th), 0)
             for th in (0.005, 0.01, 0.02)]
    return _run("foot_contacts", cases, "which joints are the ankles and the feet (skeleton.JOINT_NAMES)? A foot is planted when "
               "it barely moves from one frame to the NEXT; the output needs one row for every frame, "
               "the last one included", quiet, fn)


# ---- notebook 01b ----------------------------------------------------------------------------------

def granularity_of(fn, quiet: bool = False, seed: int | None = None) -> CheckResult:
    """``fn(duration_frames, sizes)``: the size closest to the duration in log 2 (ties: the smaller)."""
    def ref(d, sizes):
        s = np.asarray(sizes, float)
        return int(sizes[int(np.argmin(np.abs(np.log2(d) - np.log2(s))))])

    r = _rng(seed)
    sizes = [1, 2, 4, 8, 16]
    ds = [1, 3, 6, 11, 12, 45, 110, int(r.integers(1, 200))]
    cases = [(f"{d} frames" if k < 7 else "a random duration", lambda d=d: np.int64(fn(d, sizes)),
              lambda d=d: np.int64(ref(d, sizes)), 0) for k, d in enumerate(ds)]
    return _run("granularity_of", cases, "compare durations as ratios (on a log-2 axis), not as differences: there, 12 frames is "
               "nearer 16 than 8; on an exact tie the smaller size wins", quiet, fn)


def gesture_share(fn, quiet: bool = False, seed: int | None = None) -> CheckResult:
    """``fn(annotations, level)``: fraction of the clip's frames covered by gestures of ``level``."""
    def ref(notes, level, T):
        covered = np.zeros(T, bool)
        for a in notes:
            if a["level"] == level:
                covered[a["start"]:a["end"]] = True
        return covered.mean()

    r = _rng(seed)
    notes = [{"level": lv, "start": int(s), "end": int(s + r.integers(4, 40))}
             for lv, s in zip(r.choice(["beat", "word", "phrase"], 30), r.integers(0, 560, 30))]
    cases = [(f"level {lv!r}, overlapping gestures", lambda lv=lv: np.float64(fn(notes, lv, 600)),
              lambda lv=lv: np.float64(ref(notes, lv, 600)), 1e-9) for lv in ("beat", "word", "phrase")]
    return _run("gesture_share", cases, "two gestures of one level can overlap, and a frame covered twice is still one frame; a "
               "gesture's end frame is not part of it", quiet, fn)


# ---- notebook 02 ------------------------------------------------------------------------------------

def nearest_code(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(z, C)``: (N, D), (K, D) torch -> (N,) int64 index of the nearest code (squared L2)."""
    g = torch.Generator().manual_seed(seed if seed is not None else int(np.random.SeedSequence().entropy % 2 ** 31))
    z, C = torch.randn(5000, 16, generator=g), torch.randn(64, 16, generator=g)
    z1, C1 = torch.randn(300, 1, generator=g), torch.randn(7, 1, generator=g)

    def ref(z, C):
        return torch.cdist(z.double(), C.double()).argmin(1)

    cases = [("N=5000, K=64, D=16", lambda: fn(z, C), lambda: ref(z, C), 0),
             ("D=1", lambda: fn(z1, C1), lambda: ref(z1, C1), 0),
             ("a code equal to an input", lambda: fn(C[:5].clone(), C), lambda: torch.arange(5), 0)]
    return _run("nearest_code", cases, "the tokens must be the library's exactly: the same distance, the same tie-break (the "
               "first code), every chunk including a last, shorter one; a term that is the same for "
               "every code cannot change which one is nearest", quiet, fn)


def _ema_reference(codebook, embed_sum, count, z, indices, decay, eps):
    """The EMA update of ``VectorQuantizer(ema=True)`` written out (``tests/test_checks.py`` holds it to the class)."""
    K = codebook.shape[0]
    wins = torch.bincount(indices, minlength=K).to(count.dtype)                      # (K,)
    count = decay * count + (1 - decay) * wins
    sums = torch.zeros_like(embed_sum).index_add_(0, indices, z.to(embed_sum.dtype))  # (K, D)
    embed_sum = decay * embed_sum + (1 - decay) * sums
    n = count.sum()
    smoothed = (count + eps) / (n + K * eps) * n
    return embed_sum / smoothed[:, None], embed_sum, count


def ema_step(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(codebook, embed_sum, count, z, indices, decay, eps)`` -> (codebook, embed_sum, count) after one
    EMA step, as ``VectorQuantizer`` with ``ema=True`` does it."""
    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    K, D = 16, 4
    C = torch.randn(K, D, generator=g)
    state = (C, C.clone(), torch.ones(K))
    cases = []
    for step in range(3):  # three steps, each from the reference's previous state
        z = torch.randn(200, D, generator=g) * 2
        idx = torch.cdist(z, state[0]).argmin(1)
        want = _ema_reference(*[t.clone() for t in state], z, idx, 0.99, 1e-5)
        for k, name in ((0, "codebook"), (2, "count")):
            cases.append((f"step {step + 1}: {name}",
                          lambda k=k, st=state, z=z, idx=idx: fn(*[t.clone() for t in st], z, idx, 0.99, 1e-5)[k],
                          lambda k=k, w=want: w[k], 1e-5))
        state = want
    return _run("ema_step", cases, "compare your three outputs one by one in the failing case. Both running averages keep "
               "decay of their old value and take (1 - decay) of this batch's (what each code won, and "
               "the sum of the vectors it won); the smoothed counts must add up to the same total as the "
               "counts", quiet, fn)


# ---- notebook 03 ------------------------------------------------------------------------------------

def geodesic_loss(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(pred6d, target6d)``: (..., 6 J) torch -> () mean geodesic angle in radians."""
    from ..rotations import axis_angle_to_rot6d
    from ..tokenizer import geodesic_loss as ref

    r = _rng(seed)
    a = torch.from_numpy(axis_angle_to_rot6d(r.normal(size=(8, 13, 3))).reshape(8, 78)).float()
    b = torch.from_numpy(axis_angle_to_rot6d(r.normal(size=(8, 13, 3))).reshape(8, 78)).float()
    near = a + 1e-4 * torch.from_numpy(r.normal(size=a.shape)).float()
    cases = [("random rotations, 13 joints", lambda: fn(a, b), lambda: ref(a, b), 1e-4),
             ("identical inputs (acos(1): clamp!)", lambda: fn(a, a.clone()), lambda: ref(a, a), 1e-3),
             ("nearly identical", lambda: fn(a, near), lambda: ref(a, near), 1e-3),
             ("half a turn apart", lambda: fn(torch.tensor([[1.0, 0, 0, 0, 1, 0]]), torch.tensor([[-1.0, 0, 0, 0, -1, 0]])),
              lambda: ref(torch.tensor([[1.0, 0, 0, 0, 1, 0]]), torch.tensor([[-1.0, 0, 0, 0, -1, 0]])), 1e-2)]
    return _run("geodesic_loss", cases, "the angle between two rotations comes from the trace of one times the other's transpose; "
               "acos has an infinite slope at +-1, so the gradient at identical rotations is nan unless "
               "its argument stays strictly inside; the last axis holds 6 numbers per joint", quiet, fn)


def velocity_loss(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(pred, target)``: (B, T, C) -> () L1 between first temporal differences (Eq. 7's L_vel)."""
    import torch.nn.functional as F

    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    a, b = torch.randn(4, 32, 6, generator=g), torch.randn(4, 32, 6, generator=g)

    def ref(x, y):
        return F.l1_loss(x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1])

    cases = [("random", lambda: fn(a, b), lambda: ref(a, b), 1e-6),
             ("a constant offset costs nothing", lambda: fn(a, a + 3.0), lambda: torch.tensor(0.0), 1e-5)]
    return _run("velocity_loss", cases, "compare how each sequence changes from one frame to the next along TIME (dim 1, not the "
               "channels), and average the absolute differences (L1, not squared)", quiet, fn)


# ---- notebook 04 ------------------------------------------------------------------------------------

def scaled_conv(cls, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``cls(in_channels, out_channels, kernel_size, stride=1, padding=0)``: an ``nn.Conv1d`` whose
    output (bias included) is divided by the kernel size (Eq. 6)."""
    from ..tcn import ScaledConv1d

    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    cases = []
    for k, s, p in ((3, 1, 1), (4, 2, 1), (1, 1, 0)):
        x = torch.randn(2, 5, 16, generator=g)
        ref = ScaledConv1d(5, 7, k, stride=s, padding=p)
        try:
            mine = cls(5, 7, k, stride=s, padding=p)
            mine.load_state_dict(ref.state_dict())
        except NotImplementedError:
            raise
        except Exception as e:  # noqa: BLE001
            mine = e

        def run(mine=mine, x=x):
            if isinstance(mine, Exception):
                raise mine
            with torch.no_grad():
                return mine(x)

        cases.append((f"kernel {k}, stride {s}, padding {p}", run, lambda ref=ref, x=x: ref(x).detach(), 1e-6))
    return _run("scaled_conv", cases, "Eq. 6 divides the convolution's whole output by its kernel size, the bias included, for "
               "every kernel size; your layer must load an nn.Conv1d's weights and give that result", quiet, cls)


def mean_pool(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(h, i)``: (B, T, D) -> (B, ceil(T / 2^i), D), means of blocks of 2^i frames, T padded by
    repeating the last frame (Eq. 11's mean view)."""
    from ..predictor import mean_views

    from ..tokenizer import token_size

    def ref(h, i):
        m = token_size(i)
        extra = (-h.shape[1]) % m
        hp = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], 1) if extra else h
        return mean_views(hp, i + 1)[i]

    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    h = torch.randn(3, 64, 5, generator=g)
    odd = torch.randn(2, 37, 4, generator=g)
    cases = [(f"T=64, i={i}", lambda i=i: fn(h, i), lambda i=i: ref(h, i), 1e-6) for i in (0, 1, 3)]
    cases.append(("T=37 (padding), i=2", lambda: fn(odd, 2), lambda: ref(odd, 2), 1e-6))
    return _run("mean_pool", cases, "each output row is the mean of 2^i consecutive frames; when T is not a multiple of 2^i "
               "the last block is completed with copies of the last frame (zeros would pull its mean "
               "down)", quiet, fn)


# ---- notebook 05 ------------------------------------------------------------------------------------

def pool_max(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(fine, frame_of, T)``: fine-grid values (K,), their motion frame (K,) non-decreasing -> (T,) max."""
    r = _rng(seed)
    cases = []
    for K, T in ((100, 30), (7, 2)):
        frame_of = np.sort(r.integers(0, T, K))
        frame_of[:T] = np.arange(T) if K >= T else frame_of[:T]
        frame_of = np.sort(frame_of)
        fine = r.random(K)
        want = np.array([fine[frame_of == t].max() for t in range(T)])
        cases.append((f"K={K} fine frames into T={T}", lambda f=fine, fo=frame_of, T=T: fn(f.copy(), fo.copy(), T),
                      lambda w=want: w, 1e-12))
    return _run("pool_max", cases, "each motion frame takes the LARGEST of the fine values assigned to it by frame_of (not "
               "their mean, not the first), and every motion frame 0..T-1 gets one value", quiet, fn)


def fusion_step(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(r, c, logits)``: r, c (T, d), logits (T, d, 2) -> (f, alpha), Eq. 8 with the softmax over the pair."""
    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    r_, c_, lg = torch.randn(20, 8, generator=g), torch.randn(20, 8, generator=g), torch.randn(20, 8, 2, generator=g) * 3

    def ref():
        a = lg.softmax(-1)[..., 0]
        return a * r_ + (1 - a) * c_, a

    def part(k):
        def mine():
            out = fn(r_, c_, lg)
            if not isinstance(out, tuple) or len(out) != 2:
                raise TypeError("return a pair (f, alpha)")
            return out[k]
        return mine

    cases = [("alpha", part(1), lambda: ref()[1], 1e-6), ("f", part(0), lambda: ref()[0], 1e-6)]
    return _run("fusion_step", cases, "a channel's two logits compete with each other (a softmax over the pair, the last axis), "
               "and alpha is the weight on r, the rhythm", quiet, fn)


# ---- notebook 06 ------------------------------------------------------------------------------------

def coarse_upsample(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(probs, W, n_fine)``: (B, N, K) probabilities, W (K, h) -> (B, n_fine, h): probs @ W, each
    coarse token repeated twice in time, cropped to n_fine (Eq. 16's coarse input)."""
    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    p = torch.randn(2, 5, 12, generator=g).softmax(-1)
    W = torch.randn(12, 6, generator=g)

    def ref(n):
        return (p @ W).repeat_interleave(2, dim=1)[:, :n]

    cases = [(f"n_fine={n}", lambda n=n: fn(p, W, n), lambda n=n: ref(n), 1e-6) for n in (10, 9)]
    return _run("coarse_upsample", cases, "each coarse token covers two fine ones, so each coarse row must appear twice IN A ROW "
               "(not the whole sequence twice), and the output has exactly n_fine rows", quiet, fn)


def hint_mask(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(body, known)``: (B, T, C) -> (B, T, C + 1): frames >= known zeroed, plus a 0/1 "known" channel."""
    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    body = torch.randn(2, 16, 5, generator=g)

    def ref(known):
        mask = torch.zeros(2, 16, 1)
        mask[:, :known] = 1
        return torch.cat([body * mask, mask], -1)

    cases = [(f"known={k}", lambda k=k: fn(body.clone(), k), lambda k=k: ref(k), 0) for k in (8, 0, 16)]
    return _run("hint_mask", cases, "the time axis keeps all T frames: hidden frames are zeros, not removed; the extra "
               "channel says, frame by frame, which frames are known", quiet, fn)


# ---- notebook 07 ------------------------------------------------------------------------------------

def diversity(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(motion)`` -> L1div in metres (``m3g_lite.metrics.diversity``)."""
    from ..metrics import diversity as ref
    from ..motion import Motion

    r = _rng(seed)
    moving = Motion(r.normal(0, 0.3, (40, 55, 3)), np.zeros((40, 100)), r.normal(0, 1, (40, 3)))
    cases = [("a static pose", lambda: np.float64(fn(Motion.rest(20))), lambda: np.float64(0.0), 1e-9),
             ("random poses, moving root", lambda: np.float64(fn(moving)), lambda: np.float64(ref(moving)), 1e-6)]
    return _run("diversity", cases, "diversity measures how far the body moves from its own mean pose, so the root's travel "
               "must not count (joints relative to the root first); L1 means absolute values, summed "
               "over joints and axes", quiet, fn)


def beat_score(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(onsets, beats, sigma)``: seconds -> mean over onsets of exp(-d^2 / (2 sigma^2)), d to the nearest beat."""
    r = _rng(seed)
    on, bt = np.sort(r.uniform(0, 10, 30)), np.sort(r.uniform(0, 10, 12))

    def ref(s):
        d = np.abs(on[:, None] - bt[None]).min(1)
        return np.exp(-d ** 2 / (2 * s ** 2)).mean()

    cases = [(f"sigma {s}", lambda s=s: np.float64(fn(on.copy(), bt.copy(), s)), lambda s=s: np.float64(ref(s)), 1e-9)
             for s in (0.3, 0.1)]
    return _run("beat_score", cases, "the score averages over the ONSETS (each onset's nearest motion beat), not over the "
               "beats; and look at the Gaussian's width: two sigma squared in the denominator", quiet, fn)


# notebook -> the checks its exercises end with (the student-edition tests use this)
CHECKS = {"01": ("rot6d_to_matrix", "foot_contacts"), "01b": ("granularity_of", "gesture_share"),
          "02": ("nearest_code", "ema_step"), "03": ("geodesic_loss", "velocity_loss"), "04": ("scaled_conv", "mean_pool"),
          "05": ("pool_max", "fusion_step"), "06": ("coarse_upsample", "hint_mask"), "07": ("diversity", "beat_score")}
