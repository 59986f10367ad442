"""The Multi-Granular Token Predictor of M3G (paper, Eq. 8-17).

From speech to the tokenizers' tokens, every part and granularity at once::

    f_face, f_body = Fusion_face(r, c), Fusion_body(r, c)                  Eq. 8   (m3g_lite.fusion)
    h_face  = MLP(f_face (+) p_f)                                           Eq. 9
    h_hints = SAN(g_masked + p_t)          first 8 frames known, rest 0    Eq. 9   (m3g_lite.attention)
    h_body  = h_hints + TCAT(h_hints + p_t, f_body (+) p_f)                 Eq. 9
    h_upper, h_lower, h_hands = MLP_part(h_body)                            Eq. 10
    H_mean = [mean of h over 2^i frames]_i                                  Eq. 11
    H_tcn  = [TCN_i(h)]_i       isomorphic to the tokenizer's encoders     Eq. 12  (m3g_lite.tcn)
    H_rec  = MLP(TCAT(H_mean, H_tcn)),  L_rec = MSE(H_rec, F^)              Eq. 13-14
    H_full = H_tcn^upper + H_tcn^hands + H_tcn^lower;  H~ = TCAT(H_mean, H_full)   Eq. 15
    q_{G-1} = MLP(h~_{G-1});  q_i = MLP(h~_i + q_{i+1})   coarse to fine    Eq. 16
    L_cls = CrossEntropy(q, Q)                                              Eq. 17

Each line is one module below (or in the two modules named), written so a
reader can hold the equation next to it. :class:`m3g_lite.bundle.M3G` bundles a frozen
:class:`~m3g_lite.part_tokenizers.PartTokenizers` with the predictor: it computes
the targets (tokens Q and codes F^) from ground-truth motion, the losses, and
is what one checkpoint holds (:mod:`m3g_lite.generate` needs nothing else).

Choices where the paper is open (commented at the line; notebook 06 teaches them):

- Widths (paper: none): fused d = hidden h = 64, 4 heads, feed-forward 128,
  one block per SAN / TCAT, TCN width 32; about 1.3 M parameters.
- Speaker: p_f is added to both streams (Eq. 9 writes it for the face; the
  text says "the audio-text embedding" is combined with it). (+) is concatenation.
- Body hints: the tokenizers' own model-side features of upper, hands and
  lower (319 channels) plus a 0/1 "known" channel; frames >= 8 are zero.
- Face: no hints, no full-body latent (Eq. 15 lists only body parts); its
  token heads read TCAT(H_mean, H_tcn), the same output the latent head reads.
- Coarse to fine (Eq. 16 adds a K-way prediction of length N_{i+1} to an
  h-wide series of length N_i): the coarser softmax probabilities are mapped
  to h channels by a learned K x h matrix (an expected code embedding) and
  repeated twice in time. Gradients flow through it (no teacher forcing).
- Loss weights: every token of a part and granularity counts the same within
  its series; series, parts and the latent MSE are summed with weight 1
  (``w_cls``, ``w_latent``).

Ablation switches (the paper's Table 3): ``separate_body_latents`` (Eq. 10),
``use_text`` (Eq. 8), ``use_tcn_view`` (Eq. 12; off: H_tcn := H_mean),
``use_full_body`` (Eq. 15). The tokenizer's "w/o TransTCN" is a tokenizer
switch (:mod:`m3g_lite.tokenizer`).

Shapes: B batch, T frames, d fused width, h hidden width, D code width, K codebook size,
G granularities, N_i = ceil(T / 2^i) tokens of series i, E word-vector width.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import nn

from .attention import SAN, TCAT, MultiGranularPositions, token_positions
from .audio import AUDIO_DIMS  # PredictorConfig.audio_dim: onset and amplitude, + the band energies
from .errors import DataError
from .fusion import AudioTextFusion
from .motion import BODY_PARTS, PART_DIMS, PART_NAMES
from .tcn import TCNEncoder
from .part_tokenizers import PartTokenizers
from .tokenizer import token_lengths, token_sizes

__all__ = ["PredictorConfig", "PredictorOutput", "mean_views", "MultiGranularTCN", "CoarseToFineHeads",
           "TokenPredictor", "BODY_PARTS", "SEED_FRAMES", "hint_dim", "require_body_parts"]

SEED_FRAMES = 8  # Eq. 9: "the first 8 frames are set to be the ground truth"
# The temperature scheduled sampling draws the coarse tokens at: generation's default for the coarse series
# (m3g_lite.generate.DEFAULT_TEMPERATURE; tests/test_predictor.py keeps the two equal).
SAMPLE_TEMPERATURE = 0.8


def require_body_parts(tokenizers: PartTokenizers, path=None) -> None:
    """A DataError (naming ``path``, the tokenizer checkpoint, when given) unless ``tokenizers`` has every body
    part: the body stream's hints (Eq. 9) are the three body parts' features."""
    if any(p not in tokenizers.parts for p in BODY_PARTS):
        raise DataError(path, "parts", f"tokenizers of every body part {list(BODY_PARTS)} (the predictor's body "
                        "stream reads all three)", f"parts {list(tokenizers.parts)} (train-tokenizer --parts)")


def hint_dim() -> int:
    """Channels of the masked body motion g_masked: the body parts' model-side features + 1 mask channel."""
    return sum(PART_DIMS[p] for p in BODY_PARTS) + 1


@dataclasses.dataclass(frozen=True)
class PredictorConfig:
    parts: tuple[str, ...] = PART_NAMES  # must be the tokenizers' parts
    granularities: int = 4          # G: must equal the tokenizers'
    codebook_size: int = 256        # K: the tokenizers'
    latent_dim: int = 64            # D: the tokenizers' code width (Eq. 14 regresses to it)
    # Eq. 8's r: onset, amplitude (m3g_lite.audio.frame_features). 5 = m3g_lite's deviation "band-audio": also
    # the three band energies (m3g_lite.audio.BAND_NAMES). The predictor reads the first audio_dim columns.
    audio_dim: int = 2
    word_dim: int = 50              # E: GloVe 6B 50-d (the paper: fastText 300-d)
    vocab_size: int = 6046          # rows of the word table incl. silence and unknown
    speakers: tuple[int, ...] = (1, 2, 3, 4)  # speaker ids with an embedding p_f
    width: int = 64                 # d = h (paper: not given)
    heads: int = 2                  # 2 heads of 32 (4 of 16 made a CPU training step ~10 % slower)
    ff: int = 128                   # feed-forward width of SAN / TCAT blocks
    layers: int = 1                 # blocks per SAN / TCAT
    tcn_hidden: int = 32            # width inside the Eq. 12 TCNs (the tokenizer's is 40)
    n_res: int = 2                  # residual blocks per TCN, as the tokenizer's encoders
    # Eq. 6 in the Eq. 12 TCNs. Unlike the shipped tokenizer, which leaves Eq. 6 out (scaled=False, the paper's
    # "Unscaled" row, notebook 04), the predictor keeps the paper's division, started "compensated" (each scaled
    # conv starts as its unscaled twin); "pytorch" is the literal reading, under which the coarse views start
    # ~1e-3 input-dependent (m3g_lite.tcn). Eq. 6 against the unscaled conv is not measured for the predictor.
    tcn_init: str = "compensated"
    dropout: float = 0.0            # off: on this CPU dropout (bernoulli) cost a quarter of a training step
    # Eq. 16's up(q_{i+1}): the paper leaves open what of the coarser prediction the finer head sees.
    # "soft": its softmax probabilities through a learned K x h matrix (the expected code embedding), while
    # generation samples the coarse tokens afterwards, so the fine head never sees what was chosen above it;
    # "chosen": that matrix's row of the token actually chosen above (teacher-forced in training, sampled
    # coarse to fine in generation), so training and generation condition on the same thing.
    coarse_input: str = "soft"
    # With "chosen" only: in training, this share of the coarse tokens each finer head sees is the model's
    # own sample (at generation's temperature) instead of the true token, so training meets the tokens
    # generation will feed it (scheduled sampling, Bengio et al., NeurIPS 2015, here at a constant rate
    # instead of a schedule: m3g_lite's choice, untuned). 0: pure teacher forcing.
    scheduled_sampling: float = 0.0
    seed_frames: int = SEED_FRAMES
    # Deviations from the paper, off by default (issue "gestures that follow the speech"; notebook 06 and 07
    # compare them). body_audio: Eq. 9 lets the body hear the speech only through TCAT's cross-attention,
    # whose queries after the seed frames carry nothing but their position; "attention+frame" also adds the
    # fused audio of each frame to h_body (a frame-wise path, as the face stream has).
    body_audio: str = "attention"
    # seed_dropout: in training, this share of the windows gets no seed frames (g_masked all zero), so the
    # model must start from the speech alone, as generation's first window nearly does (mean pose held still).
    seed_dropout: float = 0.0
    # generated_seeds: in training, this share of the windows gets as its seed frames the motion the model itself
    # generates there, as generation's windows do: the window before (56 frames earlier, seeded by the ground
    # truth) is generated without gradient, sampled coarse to fine at SAMPLE_TEMPERATURE, decoded, and its last
    # 8 frames become this window's seed (a window that starts too early keeps its ground-truth seed).
    # One step of generation's chain, not the whole chain: m3g_lite's choice, untuned.
    generated_seeds: float = 0.0
    separate_body_latents: bool = True  # Eq. 10; False = "w/o separate body latents": one MLP for all three
    use_text: bool = True               # Eq. 8; False = "w/o text": alpha = 1, f = r
    use_tcn_view: bool = True           # Eq. 12; False = "w/o TCN encoder": H_tcn := H_mean
    use_full_body: bool = True          # Eq. 15; False = "w/o full-body latent": heads read Eq. 13's TCAT
    w_cls: float = 1.0                  # Eq. 17 cross-entropy
    w_latent: float = 1.0               # Eq. 14 MSE

    def __post_init__(self):
        unknown = [p for p in self.parts if p not in PART_DIMS]
        if unknown or not self.parts:
            raise ValueError(f"PredictorConfig.parts must be a non-empty subset of {list(PART_DIMS)}, got {self.parts}")
        if self.width % self.heads:
            raise ValueError(f"PredictorConfig.width ({self.width}) must be a multiple of heads ({self.heads})")
        if self.seed_frames < 0:
            raise ValueError(f"PredictorConfig.seed_frames must be >= 0, got {self.seed_frames}")
        if self.coarse_input not in ("soft", "chosen"):
            raise ValueError(f"PredictorConfig.coarse_input must be 'soft' or 'chosen', got {self.coarse_input!r}")
        if not 0.0 <= self.scheduled_sampling <= 1.0:
            raise ValueError(f"PredictorConfig.scheduled_sampling must be in [0, 1], got {self.scheduled_sampling}")
        if self.scheduled_sampling and self.coarse_input != "chosen":
            raise ValueError("PredictorConfig.scheduled_sampling needs coarse_input='chosen' (with 'soft' the finer "
                             "heads see scores, not tokens)")
        if self.body_audio not in ("attention", "attention+frame"):
            raise ValueError(f"PredictorConfig.body_audio must be 'attention' or 'attention+frame', got {self.body_audio!r}")
        if not 0.0 <= self.seed_dropout <= 1.0:
            raise ValueError(f"PredictorConfig.seed_dropout must be in [0, 1], got {self.seed_dropout}")
        if not 0.0 <= self.generated_seeds <= 1.0:
            raise ValueError(f"PredictorConfig.generated_seeds must be in [0, 1], got {self.generated_seeds}")
        if self.audio_dim not in AUDIO_DIMS:
            raise ValueError(f"PredictorConfig.audio_dim must be one of {AUDIO_DIMS} (onset and amplitude, "
                             f"+ the band energies), got {self.audio_dim}")

    @property
    def body_parts(self) -> tuple[str, ...]:
        return tuple(p for p in BODY_PARTS if p in self.parts)


class PredictorOutput(NamedTuple):
    logits: dict[str, list[torch.Tensor]]   # part -> G x (B, N_i, K) token scores q^_i (Eq. 16)
    latents: dict[str, list[torch.Tensor]]  # part -> G x (B, N_i, D) H^_rec (Eq. 13)
    alpha_face: torch.Tensor                # (B, T, d) Eq. 8 weights of the face stream
    alpha_body: torch.Tensor                # (B, T, d) Eq. 8 weights of the body stream
    tokens: dict = {}                       # part -> G x (B, N_i) the tokens chosen coarse to fine
                                            # (coarse_input="chosen" only; empty otherwise)


# ---- Eq. 11 and 12: the two multi-granular views -------------------------------------------------

def mean_views(h: torch.Tensor, granularities: int) -> list[torch.Tensor]:
    """Eq. 11: h (B, T', h) with T' a multiple of 2^(G-1) -> G series, series i (B, T'/2^i, h),
    each token the average of its 2^i frames."""
    B, T, H = h.shape
    return [h.reshape(B, T // m, m, H).mean(dim=2) for m in token_sizes(granularities)]


class MultiGranularTCN(nn.Module):
    """Eq. 12: G TCNs isomorphic to the MGVQ-VAE's encoders (same layer pattern and strides,
    input width h instead of the part's channels). (B, T', h) -> G x (B, T'/2^i, h)."""

    def __init__(self, width: int, hidden: int, granularities: int, n_res: int = 2, init: str = "compensated"):
        super().__init__()
        self.tcns = nn.ModuleList(TCNEncoder(width, hidden, width, downsample_log2=i, scaled=True, n_res=n_res,
                                             init=init)
                                  for i in range(granularities))  # scaled as the paper's MGVQ-VAE (Eq. 6)

    def forward(self, h: torch.Tensor) -> list[torch.Tensor]:
        return [tcn(h) for tcn in self.tcns]


# ---- Eq. 16: coarse-to-fine token heads -----------------------------------------------------------

class CoarseToFineHeads(nn.Module):
    """Eq. 16: q_{G-1} = MLP(h~_{G-1}); q_i = MLP(h~_i + up(q_{i+1})) for i = G-2 .. 0.

    ``up`` (the paper leaves it open; PredictorConfig.coarse_input): "soft" takes the coarser series'
    softmax probabilities (B, N_{i+1}, K) through a learned K x h matrix; "chosen" takes that matrix's
    row of the token chosen for series i+1: ``tokens`` (teacher forcing) or ``choose(logits, i)``
    (generation; default argmax). Either is repeated twice in time and cropped to N_i.
    """

    def __init__(self, width: int, codebook_size: int, granularities: int, coarse_input: str = "soft",
                 sampled_share: float = 0.0):
        super().__init__()
        self.coarse_input, self.sampled_share = coarse_input, sampled_share
        self.heads = nn.ModuleList(nn.Sequential(nn.Linear(width, width), nn.GELU(), nn.Linear(width, codebook_size))
                                   for _ in range(granularities))
        self.coarse = nn.ModuleList(nn.Linear(codebook_size, width, bias=False) for _ in range(granularities - 1))

    def forward(self, series: Sequence[torch.Tensor], tokens: Sequence[torch.Tensor] | None = None,
                choose=None) -> tuple[list[torch.Tensor], list[torch.Tensor] | None]:
        """series: G x (B, N_i, h) -> (logits G x (B, N_i, K), chosen tokens G x (B, N_i) or None for "soft")."""
        G = len(series)
        logits: list[torch.Tensor | None] = [None] * G
        chosen: list[torch.Tensor | None] = [None] * G
        soft = self.coarse_input == "soft"
        pick = choose or (lambda lg, i: lg.argmax(-1))
        logits[G - 1] = self.heads[G - 1](series[G - 1])  # (B, N_{G-1}, K): the coarsest, on its own
        for i in range(G - 1, -1, -1):
            if not soft:  # the token of series i, fixed before series i - 1 is scored
                chosen[i] = tokens[i] if tokens is not None else pick(logits[i], i)  # (B, N_i)
                if tokens is not None and i > 0 and self.training and self.sampled_share > 0:  # scheduled sampling
                    own = torch.distributions.Categorical(logits=logits[i].detach() / SAMPLE_TEMPERATURE).sample()
                    mix = torch.rand(own.shape, device=own.device) < self.sampled_share
                    chosen[i] = torch.where(mix, own, tokens[i])  # (B, N_i)
            if i == 0:
                break
            if soft:
                up = self.coarse[i - 1](logits[i].softmax(dim=-1))  # (B, N_i, h) expected code embedding
            else:
                up = self.coarse[i - 1].weight.t()[chosen[i]]  # (B, N_i, h): the chosen code's row
            up = up.repeat_interleave(2, dim=1)[:, :series[i - 1].shape[1]]  # each coarse token covers 2
            logits[i - 1] = self.heads[i - 1](series[i - 1] + up)  # (B, N_{i-1}, K)
        return logits, None if soft else chosen


# ---- the predictor -----------------------------------------------------------------------------

def _mlp(i: int, o: int, width: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(i, width), nn.GELU(), nn.Linear(width, o))


class _PartBranch(nn.Module):
    """Eq. 11-14 (and the heads of Eq. 16) for one part."""

    def __init__(self, c: PredictorConfig, full_body: bool):
        super().__init__()
        w = c.width
        self.pos = MultiGranularPositions(w, c.granularities)
        self.tcn = MultiGranularTCN(w, c.tcn_hidden, c.granularities, c.n_res, c.tcn_init) if c.use_tcn_view else None
        self.view_tcat = TCAT(w, c.heads, c.ff, c.layers, c.dropout)       # Eq. 13's TCAT(H_mean, H_tcn)
        self.latent_head = nn.Linear(w, c.latent_dim)                        # Eq. 13's "1-layer MLP"
        self.full_tcat = TCAT(w, c.heads, c.ff, c.layers, c.dropout) if full_body else None  # Eq. 15
        self.heads = CoarseToFineHeads(w, c.codebook_size, c.granularities, c.coarse_input,
                                       c.scheduled_sampling)  # Eq. 16


class TokenPredictor(nn.Module):
    """Audio (+ words, speaker, seed frames) -> token scores and latents for every part (Eq. 8-16).

    ``forward(audio, words, speaker, hints)``:
      audio (B, T, 2) normalised onset/amplitude; words (B, T, E) word vectors (zeros = silence);
      speaker (B,) int64 embedding rows (0 .. len(speakers) - 1); hints (B, T, hint_dim()) the
      masked body motion g_masked. T any length >= 1: padded to a multiple of 2^(G-1) inside,
      series i cropped back to N_i = ceil(T / 2^i) (the tokenizer's lengths).
    """

    def __init__(self, config: PredictorConfig = PredictorConfig()):
        super().__init__()
        self.config = c = config
        w = c.width
        self.fusion_face = AudioTextFusion(c.audio_dim, c.word_dim, w, c.use_text)  # Eq. 8, face stream
        self.fusion_body = AudioTextFusion(c.audio_dim, c.word_dim, w, c.use_text)  # Eq. 8, body stream
        self.speaker = nn.Embedding(len(c.speakers), w)                           # p_f
        self.face_in = _mlp(2 * w, w, w)                                            # Eq. 9: MLP(f_face (+) p_f)
        self.hint_in = nn.Linear(hint_dim(), w)                                     # g_masked -> h
        self.san = SAN(w, c.heads, c.ff, c.layers, c.dropout)                       # Eq. 9: SAN
        self.body_in = nn.Linear(2 * w, w)                                          # f_body (+) p_f -> h
        self.body_tcat = TCAT(w, c.heads, c.ff, c.layers, c.dropout)                # Eq. 9: TCAT(h_hints, f_body)
        self.body_frame = nn.Linear(w, w) if c.body_audio == "attention+frame" else None  # deviation: f_body per frame
        body = c.body_parts
        if c.separate_body_latents:                                                 # Eq. 10: one MLP per body part
            self.part_proj = nn.ModuleDict({p: _mlp(w, w, w) for p in body})
        else:                                                                       # ablation: one shared latent
            self.part_proj = nn.ModuleDict({"shared": _mlp(w, w, w)}) if body else nn.ModuleDict()
        self.branches = nn.ModuleDict({p: _PartBranch(c, full_body=c.use_full_body and p in body) for p in c.parts})
        self.full_pos = MultiGranularPositions(w, c.granularities) if c.use_full_body and body else None

    def _pad(self, x: torch.Tensor, value: str) -> torch.Tensor:
        """(B, T, C) -> (B, T', C), T' the next multiple of 2^(G-1): 'edge' repeats the last frame, 'zero' pads 0."""
        m = 2 ** (self.config.granularities - 1)
        extra = (-x.shape[1]) % m
        if not extra:
            return x
        tail = x[:, -1:].expand(-1, extra, -1) if value == "edge" else x.new_zeros(x.shape[0], extra, x.shape[2])
        return torch.cat([x, tail], dim=1)

    def forward(self, audio: torch.Tensor, words: torch.Tensor, speaker: torch.Tensor,
                hints: torch.Tensor, latents: bool = True, coarse_tokens=None, choose=None) -> PredictorOutput:
        """``latents=False`` (generation) skips what only the Eq. 14 loss needs: the latent heads, and
        for body parts with the full-body latent their Eq. 13 TCAT (their tokens read Eq. 15's);
        ``PredictorOutput.latents`` is then empty. With ``coarse_input="chosen"``: ``coarse_tokens``
        (part -> G x (B, N_i), teacher forcing) or ``choose(part, i, logits) -> tokens`` (generation;
        default argmax) say which token each finer head sees."""
        c = self.config
        T = audio.shape[1]
        lengths = token_lengths(T, c.granularities)  # N_i = ceil(T / 2^i)
        audio, words, hints = self._pad(audio, "edge"), self._pad(words, "zero"), self._pad(hints, "zero")
        Tp = audio.shape[1]
        pos = token_positions(Tp, 1, c.width, audio.device)[None]  # (1, T', h) p_t: frame t's encoding, cached
        p_f = self.speaker(speaker)[:, None].expand(-1, Tp, -1)  # (B, T', d) speaker embedding per frame

        face = self.fusion_face(audio, words)  # Eq. 8 -> f_face (B, T', d)
        body = self.fusion_body(audio, words)  # Eq. 8 -> f_body
        h = {}
        if "face" in c.parts:
            h["face"] = self.face_in(torch.cat([face.fused, p_f], dim=-1))  # Eq. 9: (B, T', h)
        if c.body_parts:
            h_hints = self.san(self.hint_in(hints) + pos)  # Eq. 9: (B, T', h)
            memory = self.body_in(torch.cat([body.fused, p_f], dim=-1)) + pos  # (B, T', h)
            h_body = h_hints + self.body_tcat(h_hints + pos, memory)  # Eq. 9
            if self.body_frame is not None:  # deviation (PredictorConfig.body_audio): each frame's own audio
                h_body = h_body + self.body_frame(body.fused)
            for p in c.body_parts:  # Eq. 10
                h[p] = self.part_proj[p if c.separate_body_latents else "shared"](h_body)

        means = {p: mean_views(h[p], c.granularities) for p in c.parts}  # Eq. 11: G x (B, T'/2^i, h)
        views = {p: self.branches[p].tcn(h[p]) if c.use_tcn_view else means[p] for p in c.parts}  # Eq. 12
        sizes = [v.shape[1] for v in means[c.parts[0]]]

        logits, lat, mixed = {}, {}, {}
        for p in c.parts:  # Eq. 13: TCAT(H_mean, H_tcn), then the latent head
            br = self.branches[p]
            if not latents and br.full_tcat is not None:
                continue  # generation: this part's tokens read Eq. 15's TCAT below, and no loss needs Eq. 13
            y = br.view_tcat(br.pos(means[p]), br.pos(views[p]))  # (B, sum N, h)
            mixed[p] = MultiGranularPositions.split(y, sizes)
            if latents:
                lat[p] = [s[:, :n] for s, n in zip(MultiGranularPositions.split(br.latent_head(y), sizes), lengths)]
        if self.full_pos is not None:  # Eq. 15: H_full = sum of the body parts' TCN views
            full = [sum(views[p][i] for p in c.body_parts) for i in range(c.granularities)]
            full_seq = self.full_pos(full)  # (B, sum N, h)
            for p in c.body_parts:
                br = self.branches[p]
                mixed[p] = MultiGranularPositions.split(br.full_tcat(br.pos(means[p]), full_seq), sizes)
        chosen = {}
        for p in c.parts:  # Eq. 16, on the real tokens only
            pick = None if choose is None else (lambda lg, i, p=p: choose(p, i, lg))
            logits[p], got = self.branches[p].heads([s[:, :n] for s, n in zip(mixed[p], lengths)],
                                                    None if coarse_tokens is None else coarse_tokens[p], pick)
            if got is not None:
                chosen[p] = got
        return PredictorOutput(logits, lat, face.alpha[:, :T], body.alpha[:, :T], chosen)
