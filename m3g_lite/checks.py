"""Checks for the notebooks' coding exercises: your function against the library's, on fresh inputs.

Every exercise of notebooks 01-07 that asks for code ends with one call::

    from m3g_lite import checks
    checks.rot6d_to_matrix(my_rot6d_to_matrix)

Each check runs the student's function on several *cases* (new random inputs
each run, plus the edge cases that catch common slips), compares with the
reference implementation, and prints one line per case: what was expected
(shape, dtype, value) and what came back, where the largest difference is, and
a hint for the slip that usually causes it. It returns a :class:`CheckResult`
(``bool(result)`` is ``passed``). A stub that still raises ``NotImplementedError``
is not caught: the student edition stops there, which is how CI knows the stub
is in place.

The references are the library's own functions (the exercise's solution in
the instructor edition calls nothing else), so a passing check means "agrees
with m3g_lite", nothing more.

Shapes: B batch, T frames, N vectors, K codes, D width, J joints.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch

from .paths import DATA_SAMPLES

__all__ = ["CheckResult", "rot6d_to_matrix", "foot_contacts", "granularity_of", "gesture_share",
           "nearest_code", "ema_step", "geodesic_loss", "velocity_loss", "scaled_conv", "mean_pool", "pool_max", "fusion_step",
           "coarse_series_alive", "coarse_upsample", "hint_mask", "diversity", "beat_score", "CHECKS"]


class CheckResult(NamedTuple):
    passed: bool
    name: str
    lines: list[str]  # one per case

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
         hint: str = "", quiet: bool = False) -> CheckResult:
    """cases: (label, call the student's fn, call the reference, atol)."""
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
    if not ok and hint:
        lines.append(f"  hint: {hint}")
    result = CheckResult(ok, name, [head] + lines)
    if not quiet:
        print(result)
    return result


def _rng(seed: int | None) -> np.random.Generator:
    return np.random.default_rng(seed)


# ---- notebook 01 ------------------------------------------------------------------------------------

def rot6d_to_matrix(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(d6)``: (..., 6) numpy, rows convention -> (..., 3, 3) rotation matrices (Gram-Schmidt)."""
    from .rotations import axis_angle_to_rot6d, rot6d_to_matrix as ref

    r = _rng(seed)
    real = axis_angle_to_rot6d(r.normal(size=(50, 3)))                      # real rotations
    scaled = real * r.uniform(0.5, 3.0, size=(50, 1))                       # rows not unit length
    raw = r.normal(size=(4, 7, 6))                                          # not rotations at all, batched
    cases = [("identity", lambda: fn(np.array([1.0, 0, 0, 0, 1, 0])), lambda: ref(np.array([1.0, 0, 0, 0, 1, 0])), 1e-6),
             ("50 random rotations", lambda: fn(real.copy()), lambda: ref(real), 1e-5),
             ("rows of other lengths", lambda: fn(scaled.copy()), lambda: ref(scaled), 1e-5),
             ("arbitrary 6-vectors, shape (4, 7, 6)", lambda: fn(raw.copy()), lambda: ref(raw), 1e-5)]
    return _run("rot6d_to_matrix", cases, "rows convention: the 6 numbers are the matrix's first two ROWS; "
                "normalise row 1, remove its component from row 2 and normalise, row 3 = cross(row 1, row 2), "
                "stack them as rows", quiet)


def foot_contacts(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(joints, threshold)``: (T, 55, 3) metres -> (T, 4) float {0, 1} for joints 7, 8, 10, 11."""
    from .skeleton import FOOT_JOINTS

    def ref(j, th):
        feet = j[:, list(FOOT_JOINTS)]
        step = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)
        c = (step < th).astype(np.float32)
        return np.concatenate([c, c[-1:]], axis=0)

    r = _rng(seed)
    walk = np.cumsum(r.normal(0, 0.008, size=(60, 55, 3)), axis=0)
    cases = [(f"random walk, threshold {th} m", lambda th=th: fn(walk.copy(), th), lambda th=th: ref(walk, th), 0)
             for th in (0.005, 0.01, 0.02)]
    return _run("foot_contacts", cases, "the joints are 7, 8, 10, 11 (L/R ankle, L/R foot); compare each joint's "
                "move to the NEXT frame with the threshold; the last frame copies the one before", quiet)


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
    return _run("granularity_of", cases, "compare log2(duration) with log2(size); 3 frames is as close to 2 as to "
                "4 in log 2 only by accident: compute, do not guess", quiet)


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
    return _run("gesture_share", cases, "two gestures of one level can overlap: count a frame once "
                "(mark frames in a boolean array, end exclusive)", quiet)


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
    return _run("nearest_code", cases, "argmin over codes (dim 1) of ||z||^2 - 2 z C^T + ||C||^2; "
                "the ||z||^2 term does not change the argmin", quiet)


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
    return _run("ema_step", cases, "count <- decay count + (1 - decay) wins, embed_sum likewise with the sum of "
                "the assigned z; codebook = embed_sum / smoothed count, smoothed = (count + eps) / (n + K eps) n", quiet)


# ---- notebook 03 ------------------------------------------------------------------------------------

def geodesic_loss(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(pred6d, target6d)``: (..., 6 J) torch -> () mean geodesic angle in radians."""
    from .rotations import axis_angle_to_rot6d
    from .tokenizer import geodesic_loss as ref

    r = _rng(seed)
    a = torch.from_numpy(axis_angle_to_rot6d(r.normal(size=(8, 13, 3))).reshape(8, 78)).float()
    b = torch.from_numpy(axis_angle_to_rot6d(r.normal(size=(8, 13, 3))).reshape(8, 78)).float()
    near = a + 1e-4 * torch.from_numpy(r.normal(size=a.shape)).float()
    cases = [("random rotations, 13 joints", lambda: fn(a, b), lambda: ref(a, b), 1e-4),
             ("identical inputs (acos(1): clamp!)", lambda: fn(a, a.clone()), lambda: ref(a, a), 1e-3),
             ("nearly identical", lambda: fn(a, near), lambda: ref(a, near), 1e-3),
             ("half a turn apart", lambda: fn(torch.tensor([[1.0, 0, 0, 0, 1, 0]]), torch.tensor([[-1.0, 0, 0, 0, -1, 0]])),
              lambda: ref(torch.tensor([[1.0, 0, 0, 0, 1, 0]]), torch.tensor([[-1.0, 0, 0, 0, -1, 0]])), 1e-2)]
    return _run("geodesic_loss", cases, "acos(clamp((trace(R1 R2^T) - 1) / 2, -1 + eps, 1 - eps)), then the mean "
                "over joints and batch; reshape (..., 6 J) to (..., J, 6) first", quiet)


def velocity_loss(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(pred, target)``: (B, T, C) -> () L1 between first temporal differences (Eq. 7's L_vel)."""
    import torch.nn.functional as F

    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    a, b = torch.randn(4, 32, 6, generator=g), torch.randn(4, 32, 6, generator=g)

    def ref(x, y):
        return F.l1_loss(x[:, 1:] - x[:, :-1], y[:, 1:] - y[:, :-1])

    cases = [("random", lambda: fn(a, b), lambda: ref(a, b), 1e-6),
             ("a constant offset costs nothing", lambda: fn(a, a + 3.0), lambda: torch.tensor(0.0), 1e-5)]
    return _run("velocity_loss", cases, "difference along time (dim 1), x[:, 1:] - x[:, :-1], for both, then the "
                "mean absolute difference", quiet)


# ---- notebook 04 ------------------------------------------------------------------------------------

def scaled_conv(cls, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``cls(in_channels, out_channels, kernel_size, stride=1, padding=0)``: an ``nn.Conv1d`` whose
    output (bias included) is divided by the kernel size (Eq. 6)."""
    from .tcn import ScaledConv1d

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
    return _run("scaled_conv", cases, "subclass nn.Conv1d and return super().forward(x) / self.kernel_size[0]: "
                "the bias is divided too", quiet)


def mean_pool(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(h, i)``: (B, T, D) -> (B, ceil(T / 2^i), D), means of blocks of 2^i frames, T padded by
    repeating the last frame (Eq. 11's mean view)."""
    from .predictor import mean_views

    def ref(h, i):
        m = 2 ** i
        extra = (-h.shape[1]) % m
        hp = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], 1) if extra else h
        return mean_views(hp, i + 1)[i]

    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    h = torch.randn(3, 64, 5, generator=g)
    odd = torch.randn(2, 37, 4, generator=g)
    cases = [(f"T=64, i={i}", lambda i=i: fn(h, i), lambda i=i: ref(h, i), 1e-6) for i in (0, 1, 3)]
    cases.append(("T=37 (padding), i=2", lambda: fn(odd, 2), lambda: ref(odd, 2), 1e-6))
    return _run("mean_pool", cases, "reshape (B, T', D) to (B, T'/2^i, 2^i, D) and average dim 2; pad with "
                "h[:, -1:] repeated, not zeros", quiet)


# The paper's recipe read literally, what notebook 04's repair exercise starts from and the check reports
# changes against: Eq. 6 on PyTorch's default weights, a random codebook, no dead-code reset, the G decoders
# trained only as a sum (Eq. 5). Every one of these differs from the shipped TokenizerConfig defaults.
LITERAL_RECIPE = {"scaled": True, "scaled_init": "pytorch", "reset_dead_codes": False, "codebook_init": "random",
                  "drop_fine": 0.0}
# The 8-frame series must carry at least one bit per token. Measured at 300 steps, seeds 0-4: the literal
# recipe 1.08-1.17; compensated start + k-means + reset 2.10-7.62; the shipped defaults 2.31-5.50.
ALIVE_PERPLEXITY = 2.0
DEAD_LATENT = 0.01       # input dependence at or below this: the latent is the same for every clip
_CORPUS = DATA_SAMPLES  # the course corpus of a checkout


def coarse_series_alive(make_config, steps: int = 300, seed: int = 0, quiet: bool = False) -> CheckResult:
    """``make_config(part)`` -> a ``TokenizerConfig``: does the upper body's 8-frame series (G = 4) stay alive?

    Trains an upper-body :class:`~m3g_lite.tokenizer.PartTokenizers` built from
    ``make_config("upper")`` for ``steps`` (at most 300) optimizer steps on the
    course corpus (batch 32, 1 CPU thread, ``seed``: the same config gives the
    same report on one machine), then encodes the held-out clips. Prints, per
    token series, its perplexity, the codes it used and the input dependence of
    its latents (:func:`m3g_lite.granularity.input_dependence`, over 64-frame
    windows of those clips). Passes when the 8-frame series' perplexity is at
    least ``ALIVE_PERPLEXITY`` (2: one bit per token; a collapsed series has
    about 1.1). The hint on failure depends on what failed: latents that do not
    depend on the input, or latents that do but land on a few codes. Takes
    20-50 s (300 steps at 1 thread). Leaves the caller's torch RNG and thread
    count as they were; ``make_config`` raising ``NotImplementedError`` (the
    student edition's stub) propagates.
    """
    import dataclasses

    from .stage1 import tokenizer_data
    from .granularity import part_input_dependence, series_usage
    from .motion import PART_DIMS
    from .tokenizer import PartTokenizers, TokenizerConfig, part_config
    from .train import TrainConfig, train

    if not 1 <= steps <= 300:
        raise ValueError(f"checks.coarse_series_alive: steps must be 1..300 (the check trains on a CPU), got {steps}")
    name = "coarse_series_alive"

    def verdict(ok: bool, head: str, lines: list[str], hint: str = "") -> CheckResult:
        lines = [f"{'PASSED' if ok else 'FAILED'} checks.{name}: {head}"] + lines
        if not ok and hint:
            lines.append(f"  hint: {hint}")
        result = CheckResult(ok, name, lines)
        if not quiet:
            print(result)
        return result

    # ---- the config the student's function returns -------------------------------------------
    try:
        cfg = make_config("upper")
    except NotImplementedError:
        raise  # a stub: the student edition stops here on purpose
    except Exception as e:  # noqa: BLE001 -- report any error as a failed check
        return verdict(False, "make_config('upper') raised an error",
                       [f"  x  make_config('upper') raised {type(e).__name__}: {e}"])
    problem = None
    if cfg is None:
        problem = "make_config('upper') returned None (a missing `return`?)"
    elif not isinstance(cfg, TokenizerConfig):
        problem = (f"make_config('upper') returned a {type(cfg).__name__}, expected a TokenizerConfig "
                   "(part_config(part, ...) makes one)")
    elif cfg.in_dim != PART_DIMS["upper"]:
        other = next((p for p, d in PART_DIMS.items() if d == cfg.in_dim), None)
        problem = (f"in_dim={cfg.in_dim}" + (f" is the {other} part's width" if other else "")
                   + f": make_config('upper') must return the upper body's config ({PART_DIMS['upper']} channels); "
                   "build it from the `part` argument")
    elif cfg.granularities != 4:
        problem = f"granularities={cfg.granularities}: the exercise is about the 8-frame series of G=4"
    if problem is not None:
        return verdict(False, "not the upper body's G=4 config", [f"  x  {problem}"])
    literal = part_config("upper", **LITERAL_RECIPE)
    changes = [f"{f.name}={getattr(cfg, f.name)!r}" + (" (unused: scaled=False)" if f.name == "scaled_init"
                                                        and not cfg.scaled else "")
               for f in dataclasses.fields(cfg) if getattr(cfg, f.name) != getattr(literal, f.name)]
    lines = ["  changed from the literal recipe: " + (", ".join(changes) if changes else "nothing")]

    # ---- train it, then measure every series on the held-out clips -----------------------------------
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)  # all of it, statistics and measurements too: bit-reproducible at a fixed count
        data = tokenizer_data(_CORPUS)
        with torch.random.fork_rng(devices=[]):  # the caller's torch RNG comes back untouched
            torch.manual_seed(seed)
            tok = PartTokenizers(lambda part: cfg, parts=("upper",))
            tok.fit_stats([c.motion.to_features() for c in data.train.clips])
            train(tok, data.train, None, TrainConfig(steps=steps, batch_size=32, seed=seed, threads=1, device="cpu",
                                                     log_every=steps), progress=False)
        stats = series_usage(tok, data.eval_motions, "upper")
        feats = [torch.from_numpy(m.to_features()) for m in data.eval_motions]
        L = min(64, min(len(f) for f in feats))
        wins = torch.stack([f[s:s + L] for f in feats for s in range(0, len(f) - L + 1, L)])  # (B, L, 437)
        dep = part_input_dependence(tok, "upper", wins)  # G values
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001 -- e.g. a config value the quantizer rejects
        return verdict(False, "training with your config raised an error",
                       lines + [f"  x  training raised {type(e).__name__}: {e}"])
    finally:
        torch.set_num_threads(threads)  # the caller's thread count back

    K = cfg.codebook_size
    frames = sum(len(m) for m in data.eval_motions)
    lines.append(f"  trained {steps} steps (batch 32, seed {seed}); tokens of {len(data.eval_motions)} held-out clips "
                 f"({frames} frames), input dependence over {len(wins)} windows of {L} frames")
    lines.append(f"     {'series':16s}{'perplexity':>11s}{'codes used':>14s}{'input dependence':>18s}")
    for st, d in zip(stats, dep):
        coarse = st.series == cfg.granularities - 1
        mark = ("ok" if st.perplexity >= ALIVE_PERPLEXITY else "x ") if coarse else "  "
        label = f"{st.frames_per_token} frame{'s' if st.frames_per_token > 1 else ''}/token"
        dtxt = f"{d:.3f}" if d >= 0.01 else f"{d:.1e}"  # nan fails both tests: printed as nan
        lines.append(f"  {mark} {label:16s}{st.perplexity:>11.2f}{f'{st.distinct} of {K}':>14s}{dtxt:>18s}"
                     + (f"   <- must reach {ALIVE_PERPLEXITY:g}" if coarse else ""))
    last, d8 = stats[-1], dep[-1]
    lines.append(f"  (input dependence: rms(f - mean f) / rms(mean f) of a series' latents f over the windows; "
                 f"{DEAD_LATENT:g} or less: the same latent for every clip)")
    if last.perplexity >= ALIVE_PERPLEXITY:
        return verdict(True, f"the 8-frame series is alive (perplexity {last.perplexity:.2f} >= {ALIVE_PERPLEXITY:g})",
                       lines)
    head = f"the 8-frame series has collapsed (perplexity {last.perplexity:.2f} < {ALIVE_PERPLEXITY:g})"
    if not d8 > DEAD_LATENT:  # (also nan: an all-zero latent)
        hint = (f"the 8-frame latents barely depend on the input (input dependence {d8:.1e}): every clip gets "
                "about the same latent, so no codebook can tell clips apart (a codebook cure cannot fix this on "
                "its own). Compare the finer series' input dependence above, and ask what sets the size of a "
                "coarse encoder's output when training starts (m3g_lite/tcn.py's docstring, on Eq. 6)")
    else:
        hint = (f"the 8-frame latents do depend on the input (input dependence {d8:.3f}), yet they land on "
                f"{last.distinct} code{'s' if last.distinct > 1 else ''}: the encoder is not the problem, the "
                "codebook is. Notebook 02, section 3 ('Codebook collapse, and three cures') shows how codes die "
                "and what brings them back; which of those does your config use?")
    return verdict(False, head, lines, hint)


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
    return _run("pool_max", cases, "np.maximum.reduceat(fine, starts) with starts = np.searchsorted(frame_of, "
                "np.arange(T)): the first fine frame of each motion frame", quiet)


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
    return _run("fusion_step", cases, "alpha = softmax over the LAST axis (the pair r / c), then take index 0; "
                "f = alpha * r + (1 - alpha) * c", quiet)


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
    return _run("coarse_upsample", cases, "project first (probs @ W), then repeat_interleave(2, dim=1) -- not "
                "repeat(), which tiles the whole sequence -- and crop to n_fine", quiet)


def hint_mask(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(body, known)``: (B, T, C) -> (B, T, C + 1): frames >= known zeroed, plus a 0/1 "known" channel."""
    g = torch.Generator().manual_seed(seed if seed is not None else 0)
    body = torch.randn(2, 16, 5, generator=g)

    def ref(known):
        mask = torch.zeros(2, 16, 1)
        mask[:, :known] = 1
        return torch.cat([body * mask, mask], -1)

    cases = [(f"known={k}", lambda k=k: fn(body.clone(), k), lambda k=k: ref(k), 0) for k in (8, 0, 16)]
    return _run("hint_mask", cases, "multiply by the mask (do not slice: T must stay), and append the mask "
                "itself as the last channel", quiet)


# ---- notebook 07 ------------------------------------------------------------------------------------

def diversity(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(motion)`` -> L1div in metres (``m3g_lite.metrics.diversity``)."""
    from .metrics import diversity as ref
    from .motion import Motion

    r = _rng(seed)
    moving = Motion(r.normal(0, 0.3, (40, 55, 3)), np.zeros((40, 100)), r.normal(0, 1, (40, 3)))
    cases = [("a static pose", lambda: np.float64(fn(Motion.rest(20))), lambda: np.float64(0.0), 1e-9),
             ("random poses, moving root", lambda: np.float64(fn(moving)), lambda: np.float64(ref(moving)), 1e-6)]
    return _run("diversity", cases, "subtract the root joint from every joint first (root-relative), then the "
                "clip's mean pose; sum |.| over joints and axes, mean over frames", quiet)


def beat_score(fn, seed: int | None = None, quiet: bool = False) -> CheckResult:
    """``fn(onsets, beats, sigma)``: seconds -> mean over onsets of exp(-d^2 / (2 sigma^2)), d to the nearest beat."""
    r = _rng(seed)
    on, bt = np.sort(r.uniform(0, 10, 30)), np.sort(r.uniform(0, 10, 12))

    def ref(s):
        d = np.abs(on[:, None] - bt[None]).min(1)
        return np.exp(-d ** 2 / (2 * s ** 2)).mean()

    cases = [(f"sigma {s}", lambda s=s: np.float64(fn(on.copy(), bt.copy(), s)), lambda s=s: np.float64(ref(s)), 1e-9)
             for s in (0.3, 0.1)]
    return _run("beat_score", cases, "for each ONSET take the nearest motion beat (min over beats), not the other "
                "way round; the Gaussian has 2 sigma^2 in the denominator", quiet)


# notebook -> the checks its exercises end with (the student-edition tests use this)
CHECKS = {"01": ("rot6d_to_matrix", "foot_contacts"), "01b": ("granularity_of", "gesture_share"),
          "02": ("nearest_code", "ema_step"), "03": ("geodesic_loss", "velocity_loss"),
          "04": ("scaled_conv", "mean_pool", "coarse_series_alive"),
          "05": ("pool_max", "fusion_step"), "06": ("coarse_upsample", "hint_mask"), "07": ("diversity", "beat_score")}
