"""The Multi-Granular VQ-VAE (MGVQ-VAE) of M3G and its single-granular baseline, for one body part.

Paper, "Multi-Granular VQ-VAE" (Eq. 2-7). A motion ``g`` of T frames becomes
G token series, series i holding one token per 2^i frames:

    F   = [TCN_0(g), ..., TCN_{G-1}(g)]         Eq. 2: f_i is (T / 2^i, D)
    Q   = Q(F),  F^ = lookup(Z, Q)               Eq. 3-4: ONE codebook Z (K x D) for all i
    g^  = sum_i TransTCN_i(f^_i)                 Eq. 5: the G reconstructions are added
    L   = L_rec + L_vel + L_acc + ||sg[F] - F^||^2 + ||F - sg[F^]||^2      Eq. 7

:class:`MGVQVAE` is that model for one body part (the TCNs are in
:mod:`m3g_lite.tcn`, the quantizer in :mod:`m3g_lite.quantize`). :class:`VQVAE`
is the baseline the paper compares with (EMAGE's VQ-VAE, Liu et al. CVPR 2024):
one token per frame, a plain TCN decoder, no kernel-size scaling. It is not a
second implementation: it is :class:`MGVQVAE` with G = 1, ``decoder="tcn"`` and
``scaled=False`` (the shipped MGVQ-VAE has no Eq. 6 either, see TokenizerConfig.scaled), so against it
the comparison changes the number of series and the decoder, nothing else.
:class:`m3g_lite.part_tokenizers.PartTokenizers` holds one tokenizer per body part (face, upper,
hands, lower) with each part's normalisation, and turns :class:`~m3g_lite.motion.Motion` clips into
tokens and back.

Choices where the paper is open (each commented where it is made):

- Indexing: Eq. 2 writes T / 2^i with i = 1..n, but the granularity sizes of
  the ablation are [1, 2, 4, 8] (one token per frame first). m3g_lite counts
  i = 0..G-1, series i has one token per 2^i frames, so G = 4 gives [1, 2, 4, 8].
- Sizes (paper: none): hidden width 40, latent width D = 64, codebook K = 256
  (EMAGE's size; the widths are far below EMAGE's 256 to train on a laptop CPU:
  300k-430k parameters per part at G = 4), 2 residual blocks per TCN.
- Lengths not divisible by 2^(G-1): padded at the end by repeating the last
  frame, cropped back after decoding; series i keeps ceil(T / 2^i) tokens (the
  ones that cover at least one real frame), never a truncated clip.
- The shared codebook: all G series are quantised in ONE quantizer call, so the
  codebook and commitment terms are means over every token of every
  granularity (a fine token weighs as much as a coarse one).
- Loss on channels that are not rotations (expressions, translation, contacts;
  the paper is silent): L1, like its velocity and acceleration terms; the
  velocity and acceleration terms cover all channels of the part.

Shapes: B batch, T frames, C channels of a part, D latent width, K codebook
size, G granularities, N_i = ceil(T / 2^i) tokens of series i, J joints.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Literal, NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

from .bounds import GRANULARITIES
from .losses import LossOutput, geodesic_loss
from .losses import weighted_l1 as _l1  # the name bench.kernels' step profile times
from .motion import FEATURE_DIM
from .quantize import QuantizerConfig, VectorQuantizer, perplexity
from .tcn import DECODERS, TCNEncoder

__all__ = ["TokenizerConfig", "TokenizerOutput", "MGVQVAE", "VQVAE", "geodesic_loss", "token_size", "token_sizes",
           "token_lengths"]


def token_size(i: int) -> int:
    """Frames per token of series i (i = 0 the finest): 2^i. The one place the course writes it down."""
    return 2 ** i


def token_sizes(granularities: int) -> tuple[int, ...]:
    """Frames per token of each series, 2^i for i = 0 .. G-1: (1, 2, 4, 8) at G = 4."""
    return tuple(token_size(i) for i in range(granularities))


def token_lengths(T: int, granularities: int) -> list[int]:
    """N_i = ceil(T / 2^i), i = 0 .. G-1: the tokens of each series that cover at least one of T frames."""
    return [-(-T // m) for m in token_sizes(granularities)]



@dataclasses.dataclass(frozen=True)
class TokenizerConfig:
    """One body part's tokenizer. The defaults are the upper body's MGVQ-VAE."""

    in_dim: int = 78                  # C: channels per frame (upper body: 13 joints x Rot6D)
    # Channel ranges [start, stop) that hold Rot6D, 6 per joint: they get the geodesic loss.
    # For every part they are its first 6 * n_joints channels (see part_config).
    rot_slices: tuple[tuple[int, int], ...] = ((0, 78),)
    hidden: int = 40                  # H: width of every TCN layer (paper: not given; 300k-430k parameters per part)
    latent_dim: int = 64              # D: width of encoder outputs and codes (paper: not given; EMAGE 256)
    codebook_size: int = 256          # K: shared by all granularities (paper: not given; EMAGE 256)
    granularities: int = 4            # G: token sizes 1, 2, 4, ..., 2^(G-1) frames (paper's best: 4, Table 2)
    n_res: int = 2                    # residual blocks per TCN (receptive field (2 n_res + 5) 2^i frames)
    # Eq. 6: divide every conv output by its kernel size. Off in the shipped recipe, measured: under Adam it
    # only shrinks each conv's step to lr / ks once the start is fixed, which lost at our 1500-step budget, and
    # PyTorch's fan-in init already puts every granularity's latents on one scale (m3g_lite.tcn, notebook 04).
    scaled: bool = False
    # How Eq. 6's convs start when scaled (the paper is silent): "pytorch" = PyTorch's default weights, then
    # divided (the literal reading: coarse latents start input-independent); "compensated" = weights x ks, so
    # each conv starts as its unscaled twin and Eq. 6 only changes the step size (m3g_lite.tcn).
    # "compensated-step" = compensated, and Adam's step on those weights x ks (the mechanism test, m3g_lite.tcn).
    scaled_init: Literal["pytorch", "compensated", "compensated-step"] = "compensated"
    decoder: str = "transtcn"  # m3g_lite.tcn.DECODERS: Eq. 5's TransTCN; "tcn" = the "w/o TransTCN" ablation
    commitment: float = 1.0           # weight of ||F - sg[F^]||^2; Eq. 7 sets it to 1
    ema: bool = False                 # EMA codebook updates (T2M-GPT); off: the paper's plain codebook loss
    # Deviations from the paper (its VQ is plain; notebook 02's cures): without them every codebook collapses
    # to 3-15 % use on the course corpus. False / "random" gives the paper's recipe.
    reset_dead_codes: bool = True     # re-seed a code whose running win count drops below 1 per batch (T2M-GPT)
    codebook_init: Literal["random", "first_batch", "kmeans"] = "kmeans"  # codebook starts on the first batch's latents
    w_rec: float = 1.0                # geodesic rotation loss, radians (Eq. 7 weight 1)
    w_vel: float = 1.0                # L1 on first temporal differences, all channels (Eq. 7 weight 1)
    w_acc: float = 1.0                # L1 on second temporal differences, all channels (Eq. 7 weight 1)
    w_other: float = 1.0              # L1 on the non-rotation channels (the paper is silent; 1 like the rest)
    # Channels that hold per-frame velocities (the lower body's translation x, z): their running sum over the
    # window also gets an L1 term, so velocity errors that integrate to drift cost what the drift costs.
    path_slices: tuple[tuple[int, int], ...] = ()
    w_path: float = 0.02              # weight of that term (m3g_lite's addition; 1 drowned the lower body's rotations)
    # Coarse-to-fine dropout (m3g_lite's addition, like quantizer dropout in residual VQ): in training, this
    # share of the windows is decoded from its coarsest series only, down to a random cut-off, so the coarse
    # series must carry the motion alone and the fine ones what is left. 0 = the paper's plain sum (Eq. 5).
    drop_fine: float = 0.5

    def __post_init__(self):
        if self.decoder not in DECODERS:
            raise ValueError(f"TokenizerConfig.decoder must be one of {list(DECODERS)}, got {self.decoder!r}")
        GRANULARITIES.check("TokenizerConfig.granularities", self.granularities)
        for a, b in self.path_slices:
            if not 0 <= a < b <= self.in_dim:
                raise ValueError(f"TokenizerConfig.path_slices: ({a}, {b}) is not a channel range of the {self.in_dim} channels")
        for a, b in self.rot_slices:
            if not (0 <= a < b <= self.in_dim) or (b - a) % 6:
                raise ValueError(f"TokenizerConfig.rot_slices: ({a}, {b}) is not a range of whole Rot6D "
                                 f"joints inside the {self.in_dim} channels")

    @property
    def sizes(self) -> tuple[int, ...]:
        """Frames per token of each series: (1, 2, 4, 8) for G = 4 (the paper's size list)."""
        return token_sizes(self.granularities)

    def quantizer_config(self) -> QuantizerConfig:
        """The ONE quantizer's config: every granularity is quantised against this codebook (Eq. 3)."""
        return QuantizerConfig(codebook_size=self.codebook_size, dim=self.latent_dim, commitment=self.commitment,
                               ema=self.ema, reset_dead_codes=self.reset_dead_codes, init=self.codebook_init)


class TokenizerOutput(NamedTuple):
    recon: torch.Tensor                 # (B, T, C) g^, the sum of per_granularity (Eq. 5)
    per_granularity: list[torch.Tensor]  # G x (B, T, C): TransTCN_i(f^_i), cropped to T
    indices: list[torch.Tensor]         # G x (B, N_i) int64 tokens q_i, N_i = ceil(T / 2^i)
    latents: list[torch.Tensor]         # G x (B, N_i, D) encoder outputs f_i (Eq. 2)
    quantized: list[torch.Tensor]       # G x (B, N_i, D) f^_i (straight-through: gradients reach f_i)
    vq_loss: torch.Tensor               # () codebook + commitment terms, over all tokens of all series
    perplexity: list[torch.Tensor]      # G x () exp(entropy) of each series' code use in this batch
    usage: torch.Tensor                 # () fraction of the K codes used by this batch (all series together)


class MGVQVAE(nn.Module):
    """Multi-granular VQ-VAE for one body part (Eq. 2-7).

    ``encoders[i]`` / ``decoders[i]`` serve series i (tokens of 2^i frames);
    ``quantizer`` is the one shared codebook. ``forward(x)`` returns a
    :class:`TokenizerOutput`, ``loss(batch)`` Eq. 7, ``encode(x)`` the G token
    series, ``decode(indices, only=None)`` the motion (``only=i``: series i alone,
    the others contributing zero). Inputs (B, T, C) with the part's Rot6D
    channels as they are (not normalised) and any other channels normalised.

    ``rot_slices``, when given, replaces ``cfg.rot_slices`` (the config stays
    the single record of the model, as checkpoints need).
    """

    def __init__(self, cfg: TokenizerConfig = TokenizerConfig(), rot_slices: Sequence[slice | tuple[int, int]] | None = None):
        super().__init__()
        if rot_slices is not None:
            pairs = tuple((s.start, s.stop) if isinstance(s, slice) else tuple(s) for s in rot_slices)
            cfg = dataclasses.replace(cfg, rot_slices=pairs)
        self.config = cfg
        rot = sorted({c for a, b in cfg.rot_slices for c in range(a, b)})
        other = [c for c in range(cfg.in_dim) if c not in set(rot)]  # expressions, translation, contacts
        # Channel index lists as non-persistent buffers: they follow .to(device), stay out of checkpoints.
        self.register_buffer("rot_idx", torch.tensor(rot, dtype=torch.long), persistent=False)
        self.register_buffer("other_idx", torch.tensor(other, dtype=torch.long), persistent=False)
        path = sorted({c for a, b in cfg.path_slices for c in range(a, b)})
        self.register_buffer("path_idx", torch.tensor(path, dtype=torch.long), persistent=False)
        # keep[c] = 0 for a normalised channel that never varies in training (88 of the face's 100 expressions
        # in the course corpus): the model outputs its mean there, and the losses average over the others
        # only, so constant channels neither dilute the loss nor cost error. Set by PartTokenizers.fit_stats.
        self.register_buffer("keep", torch.ones(cfg.in_dim))
        # Encoder i (i = 0..G-1; Eq. 2 counts 1..n but its size list starts at 1 frame per token)
        # reaches stride 2^i with i stride-2 stages (see m3g_lite.tcn for why).
        self.encoders = nn.ModuleList(
            TCNEncoder(cfg.in_dim, cfg.hidden, cfg.latent_dim, i, cfg.scaled, cfg.n_res, cfg.scaled_init)
            for i in range(cfg.granularities))
        self.quantizer = VectorQuantizer(cfg.quantizer_config())  # ONE codebook for every granularity (Eq. 3)
        Decoder = DECODERS[cfg.decoder]
        self.decoders = nn.ModuleList(
            Decoder(cfg.latent_dim, cfg.hidden, cfg.in_dim, i, cfg.scaled, cfg.n_res, cfg.scaled_init)
            for i in range(cfg.granularities))

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # Checkpoints from before the ``keep`` buffer existed kept every channel: load them as such.
        state_dict.setdefault(prefix + "keep", torch.ones_like(self.keep))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    # ---- lengths ---------------------------------------------------------------------------

    def token_lengths(self, T: int) -> list[int]:
        """N_i = ceil(T / 2^i) for each series: the tokens that cover at least one real frame."""
        return token_lengths(T, self.config.granularities)

    def _pad(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, C) -> (B, T', C), T' the next multiple of 2^(G-1), repeating the last frame.

        Repeating (not zeros) keeps the padded frames a plausible pose: zero Rot6D
        is no rotation at all, and zeros would be a jump the encoders must explain.
        """
        if x.ndim != 3 or x.shape[-1] != self.config.in_dim:
            raise ValueError(f"MGVQVAE: expected (B, T, {self.config.in_dim}), got {tuple(x.shape)}")
        T, m = x.shape[1], self.config.sizes[-1]
        if T == 0:
            raise ValueError("MGVQVAE: cannot tokenize a sequence of 0 frames")
        extra = -T % m
        return x if extra == 0 else torch.cat([x, x[:, -1:].expand(-1, extra, -1)], dim=1)

    # ---- the three stages --------------------------------------------------------------------

    def _latents(self, x: torch.Tensor) -> list[torch.Tensor]:
        """F = [TCN_0(g), ..., TCN_{G-1}(g)] (Eq. 2), each cropped to its N_i tokens."""
        xp = self._pad(x)  # (B, T', C)
        # Series i on the padded clip has T'/2^i tokens; those past N_i cover padding only: dropped,
        # so the decoder sees exactly the tokens encode() returns (decode(encode(x)) == forward(x).recon).
        return [enc(xp)[:, :n] for enc, n in zip(self.encoders, self.token_lengths(x.shape[1]))]

    def _decode_levels(self, quantized: Sequence[torch.Tensor], T: int, only: int | None = None) -> list[torch.Tensor]:
        """TransTCN_i(f^_i) for each series, cropped to T frames; series other than ``only`` give zeros."""
        outs = []
        for i, (dec, z) in enumerate(zip(self.decoders, quantized)):  # z (B, N_i, D)
            if only is not None and i != only:
                outs.append(z.new_zeros(z.shape[0], T, self.config.in_dim))
                continue
            outs.append(dec(z)[:, :T] * self.keep)  # (B, N_i 2^i, C) -> (B, T, C): N_i 2^i >= T; dead channels 0
        return outs

    def forward(self, x: torch.Tensor) -> TokenizerOutput:
        """x (B, T, C) -> :class:`TokenizerOutput` (recon of the same length T)."""
        T = x.shape[1]
        latents = self._latents(x)  # G x (B, N_i, D)
        lengths = [f.shape[1] for f in latents]
        # One quantizer call on the tokens of all series: one codebook, one set of statistics
        # (EMA and dead-code tricks then update once per step, not G times).
        q = self.quantizer(torch.cat(latents, dim=1))  # (B, sum N_i, D)
        quantized = list(q.quantized.split(lengths, dim=1))  # G x (B, N_i, D)
        indices = list(q.indices.split(lengths, dim=1))  # G x (B, N_i)
        per_g = self._decode_levels(quantized, T)
        if self.training and self.config.drop_fine > 0 and len(per_g) > 1:
            per_g = self._drop_fine(per_g)
        K = self.config.codebook_size
        ppl = [perplexity(torch.bincount(ix.reshape(-1), minlength=K)) for ix in indices]
        return TokenizerOutput(recon=torch.stack(per_g).sum(0), per_granularity=per_g, indices=indices,
                               latents=latents, quantized=quantized, vq_loss=q.loss, perplexity=ppl, usage=q.usage)

    def _drop_fine(self, per_g: list[torch.Tensor]) -> list[torch.Tensor]:
        """Per window (B): with probability drop_fine, zero the series finer than a cut-off drawn in 1..G-1."""
        B, G = per_g[0].shape[0], len(per_g)
        dropped = torch.rand(B, device=per_g[0].device) < self.config.drop_fine  # (B,)
        cut = torch.randint(1, G, (B,), device=per_g[0].device) * dropped  # (B,) 0 = keep every series
        return [y * (i >= cut).to(y.dtype)[:, None, None] for i, y in enumerate(per_g)]

    @torch.no_grad()
    def encode(self, x: torch.Tensor) -> list[torch.Tensor]:
        """x (B, T, C) -> G token series, series i (B, N_i) int64. Never changes the codebook."""
        return [self.quantizer.encode(f) for f in self._latents(x)]

    @torch.no_grad()
    def encode_quantized(self, x: torch.Tensor) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """x (B, T, C) -> (tokens, codes): G series (B, N_i) int64 and their codebook vectors (B, N_i, D).

        The codes are F^ of Eq. 3, what the token predictor's latent head regresses to (Eq. 14).
        """
        indices = self.encode(x)
        return indices, [self.quantizer.decode(ix) for ix in indices]

    def decode(self, indices: Sequence[torch.Tensor], only: int | None = None) -> torch.Tensor:
        """G token series (B, N_i) -> motion (B, T, C), T = N_0 (series 0 has one token per frame).

        ``only=i`` decodes series i alone (the other decoders contribute zero),
        which shows what each granularity carries. Without ``only`` this is the
        sum of Eq. 5.
        """
        G = self.config.granularities
        if len(indices) != G:
            raise ValueError(f"MGVQVAE.decode: expected {G} token series, got {len(indices)}")
        if only is not None and not 0 <= only < G:
            raise ValueError(f"MGVQVAE.decode: only must be in [0, {G}), got {only}")
        T = indices[0].shape[-1]
        want = self.token_lengths(T)
        if [ix.shape[-1] for ix in indices] != want:
            raise ValueError(f"MGVQVAE.decode: series lengths {[ix.shape[-1] for ix in indices]} do not fit "
                             f"T = {T} frames (expected ceil(T / 2^i) = {want})")
        quantized = [self.quantizer.decode(ix) for ix in indices]  # G x (B, N_i, D): lookup of Eq. 4
        return torch.stack(self._decode_levels(quantized, T, only)).sum(0)

    def decode_expected(self, probs: Sequence[torch.Tensor], only: int | None = None) -> torch.Tensor:
        """G series of distributions over the codebook (B, N_i, K) -> motion (B, T, C), T = N_0.

        Each token's code is the probability-weighted mean of the codebook (the expected code under the
        predicted distribution) instead of one chosen code; the G series are then decoded as :meth:`decode`
        decodes chosen ones (m3g_lite's deviation, used by generation for the face:
        :data:`m3g_lite.generate.FACE_READOUT`).
        """
        G = self.config.granularities
        if len(probs) != G:
            raise ValueError(f"MGVQVAE.decode_expected: expected {G} series, got {len(probs)}")
        codebook = self.quantizer.codebook.detach()  # (K, D)
        quantized = [q.to(codebook.dtype) @ codebook for q in probs]  # G x (B, N_i, D)
        return torch.stack(self._decode_levels(quantized, probs[0].shape[1], only)).sum(0)

    # ---- Eq. 7 ---------------------------------------------------------------------------------

    def loss(self, batch: Mapping[str, torch.Tensor]) -> LossOutput:
        """Eq. 7 on ``batch["features"]`` (B, T, C): the part's channels, prepared as for ``forward``.

        total = w_rec geodesic + w_vel L1(g', g^') + w_acc L1(g'', g^'') + w_other L1(other channels) + VQ.
        """
        x = batch["features"]
        if x.shape[-1] != self.config.in_dim:
            hint = (" (whole-body features: train a PartTokenizers bundle, which cuts out each part)"
                    if x.shape[-1] == FEATURE_DIM else "")
            raise ValueError(f"MGVQVAE.loss: features have {x.shape[-1]} channels, the model {self.config.in_dim}{hint}")
        out = self(x)
        y = out.recon
        c = self.config
        zero = y.new_zeros(())
        rec = geodesic_loss(y[..., self.rot_idx], x[..., self.rot_idx]) if len(self.rot_idx) else zero
        # The paper is silent on expressions, translation and contacts: L1, like its vel/acc terms,
        # averaged over the channels that vary (keep), not diluted by constant ones.
        other = _l1(y[..., self.other_idx], x[..., self.other_idx], self.keep[self.other_idx]) if len(self.other_idx) else zero
        # Eq. 7's g' and g'' on every varying channel of the part (Rot6D numbers and normalised others).
        vel = _l1(y.diff(dim=1), x.diff(dim=1), self.keep) if x.shape[1] > 1 else zero
        acc = _l1(y.diff(n=2, dim=1), x.diff(n=2, dim=1), self.keep) if x.shape[1] > 2 else zero
        # Velocity channels integrated over the window: the drift their errors add up to (in units of their std).
        path = (F.l1_loss(y[..., self.path_idx].cumsum(1), x[..., self.path_idx].cumsum(1)) if len(self.path_idx)
                else zero)
        total = c.w_rec * rec + c.w_vel * vel + c.w_acc * acc + c.w_other * other + c.w_path * path + out.vq_loss
        terms = {"rec": rec.detach(), "vel": vel.detach(), "acc": acc.detach(), "other": other.detach(),
                 "path": path.detach(), "vq": out.vq_loss.detach(), "usage": out.usage.detach()}
        terms.update({f"perplexity_{s}": p.detach() for s, p in zip(c.sizes, out.perplexity)})
        K = c.codebook_size
        terms.update({f"usage_{s}": (torch.bincount(ix.reshape(-1), minlength=K) > 0).float().mean()
                      for s, ix in zip(c.sizes, out.indices)})
        return LossOutput(total, terms)


class VQVAE(MGVQVAE):
    """The single-granular baseline (EMAGE's VQ-VAE, Liu et al. CVPR 2024; "VQ-VAE" of Table 4).

    One token per frame, a plain TCN decoder, no kernel-size scaling: the
    :class:`MGVQVAE` machinery with ``granularities=1, decoder="tcn",
    scaled=False`` forced onto ``cfg`` (every other field, sizes and losses
    included, is kept, so a comparison changes only what makes it multi-granular).
    At G = 1 the TCN and TransTCN decoders are the same network anyway.
    Differences from EMAGE kept on purpose: EMAGE's widths (256) and its loss.
    """

    def __init__(self, cfg: TokenizerConfig = TokenizerConfig(), rot_slices=None):
        super().__init__(dataclasses.replace(cfg, granularities=1, decoder="tcn", scaled=False), rot_slices)
