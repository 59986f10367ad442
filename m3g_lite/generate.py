"""Audio-driven generation: speech (+ transcript) -> tokens of every part and granularity -> Motion.

The pipeline of the paper's Figure 1, stage 2 at inference::

    wav --librosa--> onset, amplitude (T, 2) (+ 3 band energies)   m3g_lite.audio.frame_features
    transcript --TextGrid or pocketsphinx--> word per frame (T,)   m3g_lite.text / m3g_lite.align
    windows of 64 frames --TokenPredictor--> token scores per part and series
    tokens (argmax, or sampled) --the tokenizers' decoders, windows cross-faded--> Motion (BEAT2 npz)
    (then a Gaussian low-pass of ``decode_sigma`` frames, m3g_lite's deviation: m3g_lite.smoothing)

Audio of any length is cut into windows of L = 64 frames (the training
length). Window w starts at w * S with S = L - O: its first O = 8 frames
overlap the previous window, and their generated motion is what the
predictor receives as the 8 "seed frames" of its body hints (Eq. 9), so each
window continues the pose and motion of the last. The first window's seed is
the mean pose of training (or a ``seed_motion`` given by the caller).

Seams: each window's tokens are decoded on their own and neighbouring windows are cross-faded over
the O frames they share (linear ramps on the decoders' outputs, before translation is integrated):
decoding all windows in one pass still jumps at the boundaries, because two windows disagree in their
*tokens*, not in the decoder (notebook 06 measures the speed at the seams).
``Generation.tokens`` holds the tokens of the frames each window adds (window 0's all, then each
window's frames after the overlap).

Translation: the lower-body tokenizer carries x/z as per-frame velocity;
decoding integrates it over the whole clip, so errors add up. :func:`drift`
reports how far the root wanders; the shipped model's figure over 60 s is in
notebook 06 and ``bench generate``.

A recording and its words become the predictor's per-frame inputs in :mod:`m3g_lite.inputs`
(:func:`~m3g_lite.inputs.speech_inputs`).

Shapes: T frames, L window, O overlap, S stride, G granularities, N_i tokens of series i, d fused width.
"""
from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from .bounds import DECODE_SIGMA as _SIGMA_RANGE
from ._env import release_memory
from .bounds import SEED, TEMPERATURE
from .errors import DataError
from .inputs import SpeechInputs, speech_inputs
from .motion import BODY_PARTS, FPS, Motion
from .paths import CHECKPOINTS
from .bundle import M3G
from .smoothing import DECODE_SIGMA
from .tokenizer import token_lengths, token_size

__all__ = ["DEFAULT_TEMPERATURE", "Generation", "generate_motion", "generate_reference", "generate_file", "drift",
           "DEFAULT_CHECKPOINT", "WINDOW"]

DEFAULT_CHECKPOINT = CHECKPOINTS / "predictor_m3g.pt"
WINDOW = 64  # frames per predictor window: the training length (m3g_lite.data.Windows)
# How tokens are read from the predicted distributions (the paper does not say). Measured on the
# corpus's val split (4 clips, shipped model, right wrist, ratios to the ground truth's mean speed /
# mean acceleration): argmax everywhere 0.46 / 0.93 (a calm speaker); sampling every series at
# temperature 0.8: 1.19 / 3.05 (lively but jittery: the one-token-per-frame series, sampled frame
# by frame, flickers); sampling the series of 2, 4 and 8 frames at 0.8 and taking the argmax of
# the finest: 1.01 / 2.00. That last one is the default; ``sample_finest=True`` samples all.
# Sampling is seeded, so (seed, temperature) always gives the same motion.
DEFAULT_TEMPERATURE = 0.8
# How the face is read out of its predicted token distributions (the paper does not say). "tokens": decode
# the tokens chosen as for the body (temperature, argmax of the finest). "expected": decode, per token, the
# probability-weighted mean of the codebook (softmax at temperature 1). Most of the face's varying channels
# (brows, blinks, the slow idle variation: m3g_lite.corpus.face) are not determined by the speech; a chosen
# token gives them values uncorrelated with the truth, which costs up to twice their variance in face MSE,
# while the expected code gives their conditional mean. Measured on the corpus's held-out windows, shipped
# M3G: face MSE 4.46e-3 (tokens) vs 3.55e-3 (expected), floor 4.44e-3, ridge baseline 3.69e-3. "expected" then
# shrinks each channel towards the training face by a gain fitted on the training windows (M3G.read_face,
# m3g_lite.face_readout): the channels the speech does not determine (brows, blinks) go to their mean.
FACE_READOUTS = ("expected", "tokens")
FACE_READOUT = "expected"
WINDOWS_PER_CHAIN, MAX_CHAINS = 4, 8  # generate_motion's default batching of windows (see its docstring)


class Generation(NamedTuple):
    motion: Motion                      # T frames, BEAT2 layout
    tokens: dict[str, list[np.ndarray]]  # part -> G series (N_i,) int64, N_i = ceil(T / 2^i)
    alpha_face: np.ndarray              # (T, d) Eq. 8 weights, face stream (1 = audio, 0 = words)
    alpha_body: np.ndarray              # (T, d) body stream
    windows: int
    seconds: float                      # wall time of the predictor and decoder (features excluded)
    stages: dict = {}                   # seconds: "windows" (predictor + seed decoding), "decode" (cross-fade + Motion)


def _choose(logits: torch.Tensor, temperature: float, gen: torch.Generator | None) -> torch.Tensor:
    """(B, N, K) scores -> (B, N) tokens: argmax at temperature 0, else a sample of softmax(logits / t).

    Sampling by the Gumbel-max trick: argmax(logits / t + g), g = -log(-log(u)), u ~ U(0, 1), is
    distributed as softmax(logits / t) and costs one random draw per score (measured: 2.5x faster
    here than softmax + torch.multinomial on the 16 series of a batch).
    """
    if temperature <= 0:
        return logits.argmax(-1)
    u = torch.rand(logits.shape, generator=gen).clamp_(1e-10, 1.0 - 1e-7)
    return (logits / temperature - torch.log(-torch.log(u))).argmax(-1)  # (B, N)


def _auto_chains(n_win: int) -> int:
    """Chains for ``n_win`` windows: about 4 windows each, at most 8 (see generate_motion)."""
    return max(1, min(MAX_CHAINS, -(-n_win // WINDOWS_PER_CHAIN)))


@torch.inference_mode()
def generate_motion(model: M3G, audio: np.ndarray, words: np.ndarray | None = None, speaker: int | None = None,
                    seed_motion: Motion | None = None, temperature: float = DEFAULT_TEMPERATURE, seed: int = 0,
                    start_trans=None, window: int = WINDOW, chains: int | None = None,
                    sample_finest: bool = False, decode_sigma: float = DECODE_SIGMA,
                    face_readout: str = FACE_READOUT) -> Generation:
    """Motion for per-frame inputs ``audio`` (T, C) and ``words`` (T,) (None: audio only); see the module docstring.

    ``speaker``: an id the model was trained on (default: its first). ``temperature`` 0 takes
    the most likely token; > 0 samples from softmax(scores / temperature), reproducibly for a
    ``seed`` (default :data:`DEFAULT_TEMPERATURE`, see its comment), in every series but the
    finest, which takes its argmax unless ``sample_finest``.

    ``chains``: the windows are cut into this many contiguous runs that advance together, one
    batch per step (default: about 4 windows per chain, at most 8; ``chains=1`` is strictly one
    window after the other). Within a chain every window is seeded by the previous one. A
    chain's first window is first seeded like window 0, then, once every chain is done, run
    again seeded by the last window of the chain before it (one batch for all chains), so every
    window but window 0 continues from its predecessor's motion; only the second window of a
    chain was seeded by the first pass of the first. The result depends on ``chains`` (and is
    the same for the same value). Speed: one step costs about as much for 8 windows as 2 steps
    for 1 (measured: 12.9 ms for one window, 42 ms for eight, at 2 threads).

    ``decode_sigma``: the low-pass over the decoded motion, in frames (m3g_lite's deviation, see
    :mod:`m3g_lite.smoothing`; 0 decodes as the paper does). It changes no token: the window seeds
    are taken before it, so the same ``seed`` gives the same tokens at every ``decode_sigma``.
    """
    temperature = TEMPERATURE.check("generate_motion: temperature", temperature)  # as --temperature
    _check_readout("generate_motion", face_readout)
    decode_sigma = _SIGMA_RANGE.check("generate_motion: decode_sigma", decode_sigma)
    seed = SEED.check("generate_motion: seed", seed)
    c = model.config.predictor
    G, O = c.granularities, c.seed_frames
    m = token_size(G - 1)
    O = -(-O // m) * m  # overlap: the seed frames rounded up to whole coarsest tokens
    S = window - O
    if S <= 0 or window % m:
        raise ValueError(f"generate_motion: window {window} must be a multiple of {m} and longer than {O} frames")
    T = len(audio)
    if T < m:
        raise DataError(None, "audio", f"at least {m} frames (the largest granularity)", f"{T} frames")
    speaker = c.speakers[0] if speaker is None else int(speaker)
    if model.training:
        model.eval()
    t0 = time.perf_counter()
    n_win = max(1, -(-(T - O) // S))
    Tp = O + n_win * S  # padded length: every window full
    a = np.zeros((Tp, audio.shape[1]), np.float32)
    a[:T] = audio  # padding is silence
    w = np.zeros(Tp, np.int64)
    if words is not None:
        w[:T] = words
    a_t, w_t = torch.from_numpy(a), torch.from_numpy(w)
    gen = torch.Generator().manual_seed(seed) if temperature > 0 else None

    if seed_motion is not None:  # the caller's first frames
        first_seed = model.body_features(torch.from_numpy(seed_motion.to_features()[:O])[None])[0]  # (<=O, 319)
        if first_seed.shape[0] < O:
            raise DataError(None, "seed_motion", f"at least {O} frames", f"{first_seed.shape[0]}")
    else:  # the mean pose of training, held still
        first_seed = model.seed_pose.float()[None].expand(O, -1)
    body_parts = [p for p in BODY_PARTS if p in c.parts]

    def run(ks: list[int], seeds: torch.Tensor) -> list[tuple]:
        """Windows ``ks`` (one batch) with seed frames (B, O, 319) -> per window
        (tokens, next seed, alpha_face, alpha_body, decoded body parts)."""
        body = torch.zeros(len(ks), window, seeds.shape[-1])
        body[:, :O] = seeds
        batch = {"audio": torch.stack([a_t[k * S:k * S + window] for k in ks]),
                 "words": torch.stack([w_t[k * S:k * S + window] for k in ks]),
                 "speaker": torch.full((len(ks),), speaker), "hints": model.hints(body, c.seed_frames)}
        if c.coarse_input == "chosen":  # sampled coarse to fine: each finer head sees the token chosen above it
            out = model(batch, latents=False, choose=lambda p, i, lg: _choose_series(lg, i, temperature, gen,
                                                                                    sample_finest))
            toks = out.tokens
        else:
            out = model(batch, latents=False)
            toks = _choose_all(out.logits, temperature, gen, sample_finest)  # part -> G x (B, L / 2^i)
        body = {p: model.tokenizers[p].decode(toks[p]) for p in body_parts}  # (B, L, C) each, model side
        if face_readout == "expected" and "face" in c.parts:  # decoded here; the cross-fade then keeps it
            body["face"] = _expected_face(model, out.logits["face"])
        nxt = (torch.cat([body[p][:, S:S + O] for p in body_parts], dim=-1)
               if body_parts else seeds)  # (B, O, 319): each window's motion where the next one starts
        # the decoded body parts are kept: the cross-fade needs them and need not decode them again
        return [({p: [q[b] for q in toks[p]] for p in c.parts}, nxt[b], out.alpha_face[b], out.alpha_body[b],
                 {p: y[b] for p, y in body.items()}) for b in range(len(ks))]

    # The window loop runs batches of <= 8 short windows: there PyTorch's plain convolutions beat
    # oneDNN's (measured at 2 threads, batch 8: predictor 29 vs 39 ms, seed decoding 10.5 vs 16 ms),
    # but from batch 16 on they are 3-8x slower, and so is decoding a whole long clip (60 s: 126 vs
    # 76 ms). Hence plain convolutions for the loop only, and at most 8 chains.
    with _plain_convolutions():
        tokens, alpha_f, alpha_b, window_tokens, decoded = _windows(model, run, first_seed, n_win, chains, O, G, T)
    if n_win > DECODE_BATCH:  # a long recording: what the window loop freed goes back before decoding starts
        release_memory()
    t1 = time.perf_counter()
    motion = _crossfade_decode(model, window_tokens, S, O, start_trans, decoded, decode_sigma).slice(0, T)
    crop = {p: [q[:n].numpy() for q, n in zip(qs, token_lengths(T, G))] for p, qs in tokens.items()}
    t2 = time.perf_counter()
    return Generation(motion, crop, alpha_f.numpy(), alpha_b.numpy(), n_win, t2 - t0,
                      {"windows": t1 - t0, "decode": t2 - t1})


@torch.inference_mode()
def generate_reference(model: M3G, audio: np.ndarray, words: np.ndarray | None = None, speaker: int | None = None,
                       seed_motion: Motion | None = None, temperature: float = DEFAULT_TEMPERATURE, seed: int = 0,
                       start_trans=None, window: int = WINDOW, sample_finest: bool = False,
                       decode_sigma: float = DECODE_SIGMA, face_readout: str = FACE_READOUT) -> Motion:
    """The generation loop written plainly, one window after the other: read this one, run
    :func:`generate_motion` (which batches windows into chains, and equals this with ``chains=1``: tested).

    Each window of ``window`` frames starts ``S = window - O`` frames after the last; its first O frames are
    the seed: the motion the previous window generated there (window 0: ``seed_motion``'s first frames,
    else the mean pose of training held still). The windows' decoded outputs are cross-faded over the O
    frames they share, then low-passed (``decode_sigma``) and turned into a Motion.
    """
    temperature = TEMPERATURE.check("generate_reference: temperature", temperature)
    decode_sigma = _SIGMA_RANGE.check("generate_reference: decode_sigma", decode_sigma)
    _check_readout("generate_reference", face_readout)
    seed = SEED.check("generate_reference: seed", seed)
    c = model.config.predictor
    m = 2 ** (c.granularities - 1)
    O = -(-c.seed_frames // m) * m  # the seed frames rounded up to whole coarsest tokens
    S = window - O
    T = len(audio)
    if S <= 0 or window % m or T < m:
        raise ValueError(f"generate_reference: window {window} (a multiple of {m}, > {O}) and >= {m} frames")
    model.eval()
    n_win = max(1, -(-(T - O) // S))
    a = np.zeros((O + n_win * S, audio.shape[1]), np.float32)  # padded: every window full; padding is silence
    a[:T] = audio
    w = np.zeros(len(a), np.int64)
    if words is not None:
        w[:T] = words
    gen = torch.Generator().manual_seed(seed) if temperature > 0 else None
    if seed_motion is not None:
        seed_frames = model.body_features(torch.from_numpy(seed_motion.to_features()[:O])[None])[0]  # (O, 319)
    else:
        seed_frames = model.seed_pose.float()[None].expand(O, -1)
    speaker = c.speakers[0] if speaker is None else int(speaker)
    all_tokens, all_body = [], []
    with _plain_convolutions():  # the convolutions generate_motion's window loop uses
        for k in range(n_win):
            body = torch.zeros(1, window, seed_frames.shape[-1])
            body[0, :O] = seed_frames  # known frames; the rest is what the model generates
            batch = {"audio": torch.from_numpy(a[k * S:k * S + window])[None],
                     "words": torch.from_numpy(w[k * S:k * S + window])[None],
                     "speaker": torch.tensor([speaker]), "hints": model.hints(body, c.seed_frames)}
            if c.coarse_input == "chosen":  # coarse to fine: each finer head sees the token chosen above it
                out = model(batch, latents=False, choose=lambda p, i, lg: _choose_series(lg, i, temperature, gen,
                                                                                          sample_finest))
                toks = out.tokens
            else:
                out = model(batch, latents=False)
                toks = _choose_all(out.logits, temperature, gen, sample_finest)
            decoded = {p: model.tokenizers[p].decode(toks[p]) for p in BODY_PARTS if p in c.parts}  # (1, L, C)
            if decoded:  # the next window's seed: this window's motion where the next one starts
                seed_frames = torch.cat([decoded[p][0, S:S + O] for p in BODY_PARTS if p in decoded], dim=-1)
            if face_readout == "expected" and "face" in c.parts:
                decoded["face"] = _expected_face(model, out.logits["face"])
            all_tokens.append({p: [q[0] for q in toks[p]] for p in c.parts})
            all_body.append({p: y[0] for p, y in decoded.items()})
    return _crossfade_decode(model, all_tokens, S, O, start_trans, all_body, decode_sigma).slice(0, T)


def _check_readout(who: str, face_readout: str) -> None:
    if face_readout not in FACE_READOUTS:
        raise ValueError(f"{who}: face_readout must be one of {FACE_READOUTS}, got {face_readout!r}")


def _expected_face(model: M3G, logits: list[torch.Tensor]) -> torch.Tensor:
    """The face decoded from its G token distributions (B, N_i, K), each token its expected code, then each
    channel shrunk by the model's fitted gain (m3g_lite.face_readout): (B, L, C)."""
    return model.read_face(model.tokenizers["face"].decode_expected([lg.softmax(dim=-1) for lg in logits]))


def _choose_series(logits: torch.Tensor, i: int, temperature: float, gen, sample_finest: bool) -> torch.Tensor:
    """One series' tokens (B, N) under the same policy as :func:`_choose_all`."""
    return _choose(logits, temperature, gen) if temperature > 0 and (i or sample_finest) else logits.argmax(-1)


def _choose_all(logits: dict[str, list[torch.Tensor]], temperature: float, gen, sample_finest: bool) -> dict:
    """:func:`_choose` for every part and series of one batch, with one random draw for all the
    sampled series (16 small draws cost more than one large one)."""
    sampled = [(p, i) for p, lgs in logits.items() for i in range(len(lgs)) if temperature > 0 and (i or sample_finest)]
    out = {p: [lg.argmax(-1) for lg in lgs] for p, lgs in logits.items()}
    if sampled:
        flat = torch.cat([logits[p][i].flatten(0, 1) for p, i in sampled])  # (sum B N_i, K)
        picked = _choose(flat[None], temperature, gen)[0].split([logits[p][i].shape[0] * logits[p][i].shape[1]
                                                                 for p, i in sampled])
        for (p, i), q in zip(sampled, picked):
            out[p][i] = q.view(logits[p][i].shape[:2])
    return out


@contextlib.contextmanager
def _plain_convolutions():
    before = torch.backends.mkldnn.enabled
    torch.backends.mkldnn.enabled = False
    try:
        yield
    finally:
        torch.backends.mkldnn.enabled = before


def _windows(model: M3G, run, first_seed: torch.Tensor, n_win: int, chains: int | None, O: int, G: int, T: int):
    """The chained window loop of :func:`generate_motion`.

    Returns (stitched tokens per part: the frames each window adds; alpha_face (T, d); alpha_body (T, d);
    every window's own tokens; every window's decoded body parts), the last two for the cross-fade.
    """
    c = model.config.predictor
    n_chains = min(n_win, chains or _auto_chains(n_win))
    per = -(-n_win // n_chains)
    starts = list(range(0, n_win, per))  # first window of each chain
    results: list = [None] * n_win
    buffers: dict = {}  # what every window keeps, in one block per kind: small tensors kept from each batch
    # would pin the allocator's memory between the batch's freed temporaries (+90 MB for 10 minutes)

    def keep(k: int, res: tuple) -> tuple:
        """Window k's (tokens, seed, alpha_face, alpha_body, decoded parts), copied into the blocks."""
        toks, nxt, af, ab, dec = res
        if not buffers:
            buffers.update({"seed": nxt.new_empty(n_win, *nxt.shape), "af": af.new_empty(n_win, *af.shape),
                            "ab": ab.new_empty(n_win, *ab.shape)},
                           **{f"dec/{p}": y.new_empty(n_win, *y.shape) for p, y in dec.items()})
        for name, x in (("seed", nxt), ("af", af), ("ab", ab), *((f"dec/{p}", y) for p, y in dec.items())):
            buffers[name][k] = x
        return ({p: [q.clone() for q in qs] for p, qs in toks.items()}, buffers["seed"][k], buffers["af"][k],
                buffers["ab"][k], {p: buffers[f"dec/{p}"][k] for p in dec})

    seeds = {k: first_seed for k in starts}
    for r in range(per):  # all chains advance one window per step
        ks = [k + r for k in starts if k + r < min(k + per, n_win)]
        for k, res in zip(ks, run(ks, torch.stack([seeds[k] for k in ks]))):
            results[k] = keep(k, res)
            seeds[k + 1] = results[k][1]
    fix = starts[1:]
    if fix:  # chain starts again, now seeded by the end of the chain before
        for k, res in zip(fix, run(fix, torch.stack([results[k - 1][1] for k in fix]))):
            results[k] = keep(k, res)

    tokens = {p: [torch.cat([results[k][0][p][i][(0 if k == 0 else O) // token_size(i):] for k in range(n_win)])
                  for i in range(G)] for p in c.parts}  # G x (Tp / 2^i,): the frames each window adds
    alpha_f = torch.cat([results[k][2][0 if k == 0 else O:] for k in range(n_win)])[:T]
    alpha_b = torch.cat([results[k][3][0 if k == 0 else O:] for k in range(n_win)])[:T]
    return tokens, alpha_f, alpha_b, [r[0] for r in results], [r[4] for r in results]


# Windows decoded per batch by the cross-fade. One batch for every window made the decoders' activations grow
# with the recording (10 minutes: 322 windows); 32 windows (about a minute of speech) keep it flat. A recording
# of up to 32 windows (every corpus clip, bench generate's 60 s) decodes in one batch as before; a longer one
# may differ from one batch in the last bits (a convolution can take another kernel for another batch size; the
# shipped model's 10 minutes came out bit for bit the same).
DECODE_BATCH = 32


def _crossfade_decode(model: M3G, window_tokens: list[dict], S: int, O: int, start_trans,
                      decoded: list[dict] | None = None, sigma: float = 0.0) -> Motion:
    """Decode every window's tokens on its own, cross-fade neighbours over their O shared frames.

    Window k's weight ramps up over its first O frames, (j + 0.5) / O, while window k-1's ramps
    down by the same amount, so the weights sum to 1 everywhere. Blending happens on the
    decoders' model-side outputs (Rot6D, normalised channels, x/z velocity), before the
    translation is integrated over the whole clip. ``decoded``: per window {part: (L, C)} outputs
    already computed (the window loop decodes the body parts for its seeds), emptied part by part as they
    are blended; the rest are decoded here.
    ``sigma``: the low-pass of :mod:`m3g_lite.smoothing`, over the whole clip after the cross-fade.
    """
    n_win = len(window_tokens)
    L = S + O
    ramp = (torch.arange(O, dtype=torch.float32) + 0.5) / O  # (O,) 0 -> 1
    w = torch.ones(n_win, L)  # (W, L) each window's weight per frame
    w[1:, :O] = ramp
    w[:-1, S:] = 1 - ramp
    outputs = {}
    for p in model.tokenizers.parts:
        full = None  # (Tp, C) the blended output, filled window by window (no (W, L, C) stack of every window)
        for a in range(0, n_win, DECODE_BATCH):
            if decoded is not None and p in decoded[0]:
                y = [d[p] for d in decoded[a:a + DECODE_BATCH]]  # each (L, C)
            else:
                G = len(window_tokens[0][p])
                y = model.tokenizers[p].decode([torch.stack([wt[p][i] for wt in window_tokens[a:a + DECODE_BATCH]])
                                                for i in range(G)])  # (<= DECODE_BATCH, L, C)
            if full is None:
                full = y[0].new_zeros(O + n_win * S, y[0].shape[-1])
            for k, yk in enumerate(y, start=a):
                full[k * S:k * S + L] += w[k, :, None] * yk
        if decoded is not None:  # blended: the windows' copies go back (26 MB for 10 minutes)
            for d in decoded:
                d.pop(p, None)
        outputs[p] = full
    return model.tokenizers.motion_from_model(outputs, start_trans, sigma=sigma)


def drift(motion: Motion) -> dict[str, float]:
    """How far the root wanders on the floor: end-to-start and the largest distance from the start (metres)."""
    xz = motion.trans[:, [0, 2]] - motion.trans[0, [0, 2]]  # (T, 2)
    dist = np.linalg.norm(xz, axis=1)
    return {"seconds": len(motion) / motion.fps, "end_m": float(dist[-1]), "max_m": float(dist.max())}


def generate_file(wav, output, transcript: str | None = None, textgrid=None, speaker: int | None = None,
                  checkpoint=DEFAULT_CHECKPOINT, temperature: float = DEFAULT_TEMPERATURE, seed: int = 0,
                  model: M3G | None = None, decode_sigma: float = DECODE_SIGMA) -> tuple[Generation, SpeechInputs]:
    """``python -m m3g_lite generate``: wav (+ transcript) -> BEAT2 npz (the verb renders the video)."""
    from .stage2 import m3g_from_checkpoint

    output = Path(output)
    if output.suffix != ".npz":
        raise DataError(output, "output", "a .npz path (the BEAT2 motion format)", repr(output.suffix or "no extension"))
    model = model or m3g_from_checkpoint(checkpoint)
    if speaker is not None:
        model.speaker_index(torch.tensor([int(speaker)]))  # an unknown id fails here, before any work
    inputs = speech_inputs(wav, transcript, textgrid, min_frames=token_size(model.config.predictor.granularities - 1))
    gen = generate_motion(model, inputs.audio, inputs.words, speaker, temperature=temperature, seed=seed,
                          decode_sigma=decode_sigma)
    gen.motion.save(output, compressed=False)  # deflate took 0.17 s for 60 s of motion: longer than generating it
    return gen, inputs
# ---- the command line ------------------------------------------------------------------------------
