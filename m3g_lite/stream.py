"""Streaming generation: speech pushed in chunks, motion frames out as soon as their window allows.

Offline generation (:mod:`m3g_lite.generate`) reads the whole recording before the first frame comes
out. A live system (a talking avatar, a video call) cannot wait: each frame must come out a bounded time
after the speech it belongs to was heard. The paper has no streaming mode; this one is m3g_lite's, built
from the same trained model, and every choice below is m3g_lite's.

One **step** makes H = 8 new frames (one token of the coarsest series, 2^(G-1) frames). Step k runs the
predictor on one short window of L = 32 frames starting at frame s = 8k::

    frames   s ........ s+8 ........ s+16 ............................ s+32
    window   | seed (O) |   new (H)  |          context (16)           |
    audio    |  heard   |   heard    | heard for A frames, then silence |

- *seed*: the O = 8 frames already emitted: the predictor's seed frames of Eq. 9, as offline, so each
  step continues the motion the viewer has seen (step 0: ``seed_motion`` or the mean pose of training).
- *new*: the frames this step emits, cross-faded with what the step before predicted for them in its
  context (ramp (j + 0.5) / H up for this step, down for the last: the offline cross-fade, over H frames).
- *context*: frames the step predicts provisionally; the next step blends with its first 8. Only the
  first A of them have audio yet (A = ``lookahead``): the rest are zeros, as offline pads a recording's
  end. They also keep the new frames away from the window's end, where the motion came out jerky
  (:class:`StreamConfig` has the measurements).

**Algorithmic latency** (how much future audio a frame waits for): the first new frame of a step, s + 8,
waits for audio up to frame s + 16 + A, plus the 32 ms the audio features' centred windows reach ahead:
(8 + A) / 30 s + 0.032 s; A = 4 frames gives 0.43 s. The very first step also emits its seed frames
(as offline's first window does), which wait 8 frames longer once, at the start. :attr:`Streamer.latency_s`
states it; a 100 ms chunk adds up to 100 ms of waiting for the chunk itself, and the compute comes on top
(:attr:`Streamer.compute_ms`, measured per push).

Features arrive as the audio does (:class:`StreamFeatures`): :func:`m3g_lite.audio.frame_features` over
a short trailing buffer, a frame taken once every sample its analysis windows read has arrived. They equal
the offline features but for one difference, which is the price of causality: the onset's 80 dB floor is
measured from the loudest sound heard *so far*, not in the whole recording (tests/test_stream.py measures it).

The low-pass (``decode_sigma``, :mod:`m3g_lite.smoothing`) runs over the emitted frames with r = 3 sigma
frames on each side: the last r emitted before them and the first r of this step's provisional context
after them (offline it runs over the whole blended clip). Translation integrates frame by frame from the
last emitted frame, as offline integrates over the clip.

``python -m m3g_lite generate --stream`` reads a wav as if it arrived live; notebook 06 plays a clip
through it and compares it with offline generation (``python -m m3g_lite bench stream``: the timings).

Shapes: T frames, L window, O seed frames, H new frames per step, C channels of a part.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch

from .audio import SAMPLE_RATE, frame_features, loudest_db, n_motion_frames
from .bounds import DECODE_SIGMA as _SIGMA_RANGE
from .bounds import LOOKAHEAD, SEED, TEMPERATURE
from .errors import DataError
from .generate import DEFAULT_TEMPERATURE, FACE_READOUT, _check_readout, _expected_face, _plain_convolutions
from .motion import BODY_PARTS, FPS, Motion
from .bundle import M3G
from .smoothing import DECODE_SIGMA, radius, smooth_time
from .tokenizer import token_size

__all__ = ["StreamConfig", "StreamFeatures", "Streamer", "stream_motion", "stream_figures", "CHUNK_S"]

CHUNK_S = 0.1  # seconds of audio per push in generate --stream, the bench and the notebook (the 100 ms)
_FEATURE_REACH = 512  # samples a frame's analysis windows read past its end (n_fft / 2 of frame_features)
_ALIGN = 1600  # samples in 3 motion frames = 10 fine frames: a buffer starting at a multiple keeps both grids


@dataclasses.dataclass(frozen=True)
class StreamConfig:
    lookahead: int = 4     # A: frames of audio past a step's new frames that it waits for (0 .. 16)
    # Frames a step predicts past its new frames (>= H and >= lookahead; rounded up to whole H). m3g_lite's
    # choice, measured on the test split at lookahead 4 (3 seeds; Jerk and Accel over the ground truth's):
    # context 8 put the new frames next to the window's end, and the jerk piled up at every step boundary
    # (Jerk 1.43, offline 1.31); context 16: Jerk 1.13, Accel 0.88, Sync gap 0.101; context 24: Jerk 1.03,
    # Accel 0.81 (calmer still), Sync gap 0.081. Compute grows with the window (L = 16 + context).
    context: int = 16

    def __post_init__(self):
        LOOKAHEAD.check("StreamConfig: lookahead (frames)", self.lookahead)
        if self.context < 1:
            raise ValueError(f"StreamConfig: context must be >= 1 frame, got {self.context}")


class StreamFeatures:
    """:func:`m3g_lite.audio.frame_features` (bands included) as 16 kHz audio arrives.

    ``push(samples)`` returns the feature frames that became final, in order, (n, 5); ``finish()`` the rest
    (the recording's end zero-padded, as offline). A frame is final once the audio reaches the end of its
    last analysis window (:data:`_FEATURE_REACH` samples past the frame). Only a trailing buffer is kept.
    ``loudest_db``: the level the onset's 80 dB floor starts from, if known ahead (e.g. measured once on the
    speaker's microphone): with the recording's own loudest (:func:`m3g_lite.audio.loudest_db`) the features
    are offline's bit for bit; without, the floor rises with the loudest sound heard so far."""

    def __init__(self, loudest_db: float | None = None):
        self.buffer = np.zeros(0, np.float32)
        self.start = 0        # global index of buffer[0], a multiple of _ALIGN
        self.received = 0     # samples pushed so far
        self.done = 0         # feature frames handed out
        self.loudest = loudest_db  # dB of the loudest mel bin heard so far (or known ahead: a calibration)

    def _final_frames(self) -> int:
        """Frames whose every analysis window lies inside the audio received (frame t's last fine frame is
        ceil((t + 1) * 10 / 3) - 1, its window reaching _FEATURE_REACH samples past that fine frame's centre)."""
        # largest t + 1 with 160 * (ceil((t + 1) * 10 / 3) - 1) + reach <= received
        last_centre = (self.received - _FEATURE_REACH) // 160  # the last fine frame whose window is complete
        return max(0, ((last_centre + 1) * 3) // 10)

    def _take(self, stop: int, end: bool) -> np.ndarray:
        if stop <= self.done:
            return np.zeros((0, 5), np.float32)
        feats = frame_features(self.buffer, sr=SAMPLE_RATE, bands=True, loudest_db=self.loudest)  # (T_buffer, 5)
        first = self.start // _ALIGN * 3  # global frame of the buffer's frame 0
        out = feats[self.done - first:stop - first]
        if not end and len(out) != stop - self.done:
            raise RuntimeError("StreamFeatures: the buffer lost frames it still needed")  # a bug, never input
        self.done = stop
        # keep 2 x 3 frames before the next frame still to compute: the left edge's zero padding and the
        # onset's 4 fine frames of delay reach no further than that
        keep = max(0, (self.done // 3 - 2) * _ALIGN)
        self.buffer, self.start = self.buffer[keep - self.start:], keep
        return out

    def push(self, samples: np.ndarray) -> np.ndarray:
        x = np.asarray(samples, np.float32).reshape(-1)
        if x.size == 0:
            return np.zeros((0, 5), np.float32)
        self.buffer = np.concatenate([self.buffer, x])
        self.received += x.size
        # the loudest bin of every analysis frame that now has its samples: frames centred on the global
        # 160-sample grid, from 1024 samples before this chunk (the frames it completes) to its end
        g = max(self.start, (self.received - x.size - 1024) // 160 * 160)
        heard = loudest_db(self.buffer[g - self.start:])
        self.loudest = heard if self.loudest is None else max(self.loudest, heard)
        return self._take(self._final_frames(), end=False)

    def finish(self) -> np.ndarray:
        """The frames left at the end of the recording: n_motion_frames(received) in all."""
        return self._take(n_motion_frames(self.received), end=True)


class Streamer:
    """Push audio, get motion: :meth:`push` (16 kHz float samples, any length) returns the new frames as a
    :class:`Motion` (or None), :meth:`finish` the rest; :meth:`motion` is every frame so far. See the module
    docstring for the window, the latency and what differs from offline generation. Audio only: the words
    of live speech are not known ahead of it (the "w/o text" input)."""

    def __init__(self, model: M3G, config: StreamConfig = StreamConfig(), speaker: int | None = None,
                 seed_motion: Motion | None = None, temperature: float = DEFAULT_TEMPERATURE, seed: int = 0,
                 start_trans=None, decode_sigma: float = DECODE_SIGMA, sample_finest: bool = False,
                 loudest_db: float | None = None, face_readout: str = FACE_READOUT):
        self.temperature = TEMPERATURE.check("Streamer: temperature", temperature)
        _check_readout("Streamer", face_readout)
        self.face_readout = face_readout
        self.sigma = _SIGMA_RANGE.check("Streamer: decode_sigma", decode_sigma)
        seed = SEED.check("Streamer: seed", seed)
        c = model.config.predictor
        self.model, self.config, self.sample_finest = model.eval(), config, sample_finest
        self.H = 2 ** (c.granularities - 1)  # new frames per step: one coarsest token
        self.O = -(-c.seed_frames // self.H) * self.H  # seed frames, whole coarsest tokens (as offline)
        self.ctx = -(-max(config.context, config.lookahead, self.H) // self.H) * self.H
        self.L = self.O + self.H + self.ctx
        self.A = config.lookahead
        self.speaker = c.speakers[0] if speaker is None else int(speaker)
        model.speaker_index(torch.tensor([self.speaker]))  # an unknown id fails here
        self.gen = torch.Generator().manual_seed(seed) if self.temperature > 0 else None
        self.noise: dict = {}  # (part, series) -> (first token, (n, K) uniform numbers of the tokens from there)
        self.parts = list(c.parts)
        self.body = [p for p in BODY_PARTS if p in c.parts]
        if seed_motion is not None:
            s = model.body_features(torch.from_numpy(seed_motion.to_features()[:self.O])[None])[0]
            if s.shape[0] < self.O:
                raise DataError(None, "seed_motion", f"at least {self.O} frames", f"{s.shape[0]}")
        else:
            s = model.seed_pose.float()[None].expand(self.O, -1)
        self.seed = s  # (O, 319) the seed frames of the next step, model side
        self.start_trans = None if start_trans is None else torch.as_tensor(np.asarray(start_trans, np.float32))
        self.features = StreamFeatures(loudest_db)
        self.audio = np.zeros((0, 5), np.float32)  # (n, 5) final feature frames from frame audio_start on
        self.audio_start = 0
        self.k = 0            # steps run
        self.emitted = 0      # frames emitted
        self.pending = None   # {part: (ctx, C)} the last step's provisional context, model side
        self.tail = None      # {part: (r, C)} the last r emitted frames, blended, before the low-pass
        self.last = None      # {part: (1, C)} the last emitted frame, model side, low-passed
        self.last_trans = None  # (3,) its translation
        self.pieces: list[Motion] = []
        self.compute_ms: list[float] = []  # per push: features + every step it ran
        self.steps_ms: list[float] = []    # per step
        self.heard_at: list[int] = []      # per emitted frame: samples of audio received when it came out

    def measured_latency_s(self) -> np.ndarray:
        """(T,) per emitted frame: the audio received when it came out, past the frame's own start (s)."""
        return np.asarray(self.heard_at) / SAMPLE_RATE - np.arange(len(self.heard_at)) / FPS

    @property
    def latency_s(self) -> float:
        """Algorithmic latency in steady state: the audio a frame waits for past its own start, in seconds."""
        return (self.O + self.A) / FPS + _FEATURE_REACH / SAMPLE_RATE

    # ---- one step ------------------------------------------------------------------------------------

    def _choose(self, part: str, i: int, logits: torch.Tensor, s: int) -> torch.Tensor:
        """(1, N_i, K) scores of series i for the window starting at frame s -> (1, N_i) tokens, by the policy of
        :func:`m3g_lite.generate.generate_motion` (argmax at temperature 0 and in the finest series unless
        ``sample_finest``; else a Gumbel-max sample of softmax(scores / temperature)).

        The random numbers belong to the token's place in the recording, not to the step: a token that two
        steps both predict (a step's context is the next one's new frames) is drawn with the same numbers
        both times, so where the two steps' scores agree they pick the same token (m3g_lite's choice; measured
        on the test split with 8 frames of context, lookahead 4, 5 seeds: Jerk 1.46 +- 0.05 with fresh numbers
        per step, 1.42 +- 0.03 with these; the step boundaries still carried most of the excess, which the 16
        frames of context then removed, see :class:`StreamConfig`)."""
        if self.temperature <= 0 or (i == 0 and not self.sample_finest):
            return logits.argmax(-1)
        first, n = s // token_size(i), logits.shape[1]  # the window's first token of series i, in the recording
        base, u = self.noise.get((part, i), (first, logits.new_zeros(0, logits.shape[-1])))
        u = u[first - base:]  # tokens before this window are never drawn again
        if len(u) < n:  # draw the places seen for the first time, in order
            u = torch.cat([u, torch.rand((n - len(u), logits.shape[-1]), generator=self.gen).clamp_(1e-10, 1.0 - 1e-7)])
        self.noise[(part, i)] = (first, u)
        return (logits / self.temperature - torch.log(-torch.log(u[:n]))).argmax(-1)  # (1, N_i)

    @torch.inference_mode()
    def _step(self, final: bool = False) -> Motion:
        m, c = self.model, self.model.config.predictor
        s, O, H, L = self.k * self.H, self.O, self.H, self.L
        a = np.zeros((L, 5), np.float32)  # audio past the lookahead: zeros, as offline pads the end
        w0 = s - self.audio_start
        heard = self.audio[w0:w0 + O + H + self.A]  # exactly A frames past the new ones, however large the chunks
        a[:len(heard)] = heard
        body = torch.zeros(1, L, self.seed.shape[-1])
        body[0, :O] = self.seed
        batch = {"audio": torch.from_numpy(a)[None], "words": torch.zeros(1, L, dtype=torch.int64),
                 "speaker": torch.tensor([self.speaker]), "hints": m.hints(body, c.seed_frames)}
        with _plain_convolutions():  # one short window: PyTorch's plain convolutions (see generate_motion)
            if c.coarse_input == "chosen":
                out = m(batch, latents=False, choose=lambda p, i, lg: self._choose(p, i, lg, s))
                toks = out.tokens
            else:
                out = m(batch, latents=False)
                toks = {p: [self._choose(p, i, lg, s) for i, lg in enumerate(lgs)] for p, lgs in out.logits.items()}
            y = {p: m.tokenizers[p].decode(toks[p])[0] for p in self.parts}  # (L, C) each, model side
            if self.face_readout == "expected" and "face" in y:  # as offline (m3g_lite.generate.FACE_READOUT)
                y["face"] = _expected_face(m, out.logits["face"])[0]
        first = self.k == 0
        lo = 0 if first else O  # the first step also emits its seed frames (as offline's first window)
        hi = L if final else O + H  # the last step emits its context too: nothing will blend with it
        new = {}
        for p, yp in y.items():
            z = yp[lo:hi].clone()
            if self.pending is not None:  # cross-fade with the last step's provisional frames
                # linear, offline's cross-fade (a sin^2 ramp, flat at both ends, measured no smoother with 8 frames
                # of context: Jerk 1.45 against 1.46, 5 seeds)
                ramp = (torch.arange(H, dtype=torch.float32) + 0.5) / H  # (H,) 0 -> 1
                z[:H] = ramp[:, None] * z[:H] + (1 - ramp[:, None]) * self.pending[p][:H]
            new[p] = z
        self.pending = {p: yp[O + H:] for p, yp in y.items()}  # (ctx, C)
        if self.body:  # the next step's seed: the last O frames emitted, before the low-pass (as offline)
            self.seed = torch.cat([self.seed, torch.cat([new[p] for p in self.body], dim=-1)])[-O:]
        self.k += 1
        keep = self.k * H - self.audio_start  # feature frames before the next window are never read again
        self.audio, self.audio_start = self.audio[keep:], self.audio_start + keep
        return self._emit(new, {p: yp[hi:] for p, yp in y.items()})

    def _emit(self, new: dict, ahead: dict) -> Motion:
        """Blended model-side frames {part: (n, C)} -> Motion: low-passed with the last emitted frames before
        them and this step's provisional ones after them, then converted as offline converts a whole clip
        (:meth:`m3g_lite.part_tokenizers.PartTokenizers.motion_from_model`), the translation continuing from the
        last emitted frame: that frame goes first, already placed, and is dropped again."""
        r = radius(self.sigma)
        sm = {}
        for p, z in new.items():
            before = self.tail[p] if self.tail is not None else z[:0]
            x = torch.cat([before, z, ahead[p][:r]])  # (<= r + n + r, C); at the clip's edges smooth_time
            sm[p] = smooth_time(x, self.sigma)[len(before):len(before) + len(z)]  # repeats the edge frame (n, C)
        self.tail = {p: torch.cat([(self.tail[p] if self.tail is not None else z[:0]), z])[-r:] if r else z[:0]
                     for p, z in new.items()}
        if self.last is None:  # the clip's first frame is start_trans itself (offline: the same)
            motion = self.model.tokenizers.motion_from_model(sm, self.start_trans)
        else:
            joined = {p: torch.cat([self.last[p], y]) for p, y in sm.items()}
            motion = self.model.tokenizers.motion_from_model(joined, self.last_trans)
            motion = motion.slice(1, len(motion))
        self.last = {p: y[-1:] for p, y in sm.items()}  # (1, C) each, model side, low-passed
        self.last_trans = motion.trans[-1]
        self.emitted += len(motion)
        self.pieces.append(motion)
        return motion

    # ---- the stream ----------------------------------------------------------------------------------

    def _ready(self) -> bool:
        """Step k can run once the audio reaches frame 8k + O + H + A (its new frames and A more)."""
        return self.audio_start + len(self.audio) >= self.k * self.H + self.O + self.H + self.A

    def push(self, samples: np.ndarray) -> Motion | None:
        """Audio (16 kHz, float in [-1, 1]) that just arrived -> the frames it made final (None if none)."""
        t0 = time.perf_counter()
        self.audio = np.concatenate([self.audio, self.features.push(samples)])
        out = []
        while self._ready():
            t1 = time.perf_counter()
            out.append(self._step())
            self.steps_ms.append(1000 * (time.perf_counter() - t1))
        self.compute_ms.append(1000 * (time.perf_counter() - t0))
        self._heard(sum(len(m) for m in out))
        return Motion.concat(out) if out else None

    def finish(self) -> Motion | None:
        """The end of the recording: the frames left (the recording's length in all, as offline)."""
        self.audio = np.concatenate([self.audio, self.features.finish()])
        T = self.audio_start + len(self.audio)  # the recording's frames
        if T < self.H:
            raise DataError(None, "audio", f"at least {self.H} frames ({self.H / FPS:.2f} s) of speech", f"{T} frames")
        before, out = self.emitted, []
        while self.emitted < T:
            final = self.k * self.H + self.L >= T  # this step's window reaches the end: emit all of it
            out.append(self._step(final=final))
        self._heard(self.emitted - before)
        if self.emitted > T:  # the last window ran past the end: crop to the recording, as offline
            self.pieces, self.emitted = [Motion.concat(self.pieces).slice(0, T)], T
            self.heard_at = self.heard_at[:T]
        return self.motion().slice(before, T) if T > before else None

    def _heard(self, n: int) -> None:
        self.heard_at += [self.features.received] * n

    def motion(self) -> Motion:
        """Every frame emitted so far, one clip."""
        return Motion.concat(self.pieces)


def stream_motion(model: M3G, samples: np.ndarray, chunk_s: float = CHUNK_S, **kw) -> tuple[Motion, Streamer]:
    """A whole recording (16 kHz) pushed ``chunk_s`` seconds at a time, as if it arrived live: the motion and
    the :class:`Streamer` (its ``compute_ms`` per chunk, ``latency_s``). ``kw``: :class:`Streamer`'s."""
    st = Streamer(model, **kw)
    n = max(1, int(round(chunk_s * SAMPLE_RATE)))
    x = np.asarray(samples, np.float32).reshape(-1)
    for a in range(0, len(x), n):
        st.push(x[a:a + n])
    st.finish()
    return st.motion(), st


def stream_figures(motion: Motion, st: Streamer) -> dict:
    """What ``generate --stream`` reports of a finished stream: frames and seconds, the latency (the lookahead's
    and the measured one, which adds each chunk's wait, once 16 frames are in), the compute per chunk (median,
    95th percentile, max, in ms; real time needs less than a chunk's length)."""
    from .motion import FPS

    ms = np.asarray(st.compute_ms)
    return {"frames": len(motion), "seconds_of_speech": round(len(motion) / FPS, 2), "latency_s": round(st.latency_s, 3),
            "measured_latency_s": round(float(st.measured_latency_s()[16:].max()), 3) if len(motion) > 16 else None,
            "chunks": len(ms), "chunk_compute_ms_median": round(float(np.median(ms)), 1),
            "chunk_compute_ms_p95": round(float(np.percentile(ms, 95)), 1), "chunk_compute_ms_max": round(float(ms.max()), 1)}
