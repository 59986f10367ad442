"""The four body parts' tokenizers as one bundle: each part's config, its normalisation, clips to tokens and back.

M3G tokenizes the body in parts (paper: separate latents for face, upper body, hands and lower body), each
with its own :class:`~m3g_lite.tokenizer.MGVQVAE` (or single-granular :class:`~m3g_lite.tokenizer.VQVAE`).
:func:`part_config` is a part's default config (its width and where its Rot6D channels are);
:class:`PartTokenizers` holds one tokenizer per part with the part's normalisation statistics, cuts each
part's channels out of the 437-d features (:mod:`m3g_lite.motion`), and turns
:class:`~m3g_lite.motion.Motion` clips into tokens and back, whole clips and windows alike.

Choices where the paper is open (each commented where it is made): the lower body carries the root's
horizontal translation as per-frame velocity; Rot6D channels are not normalised (the geodesic loss needs
real rotations), every other channel is, by its training mean and std; constant channels are masked.

Shapes: B batch, T frames, C channels of a part, D latent width, G granularities, N_i tokens of series i.
"""
from __future__ import annotations

import contextlib
import dataclasses
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
import torch
from torch import nn

from ._env import release_memory
from .losses import LossOutput
from .motion import _CHUNK, FEATURE_DIM, FEATURE_SLICES, PART_DIMS, PART_NAMES, Motion, features_from_parts, part_features
from .skeleton import PARTS
from .tokenizer import MGVQVAE, TokenizerConfig

__all__ = ["part_config", "vqvae_part_config", "LEGACY_FIELDS", "PartTokenizersConfig", "PartTokenizers", "PART_NAMES"]

# Columns of each part inside the 437-d feature vector: part_features applied to the column numbers.
_PART_COLUMNS = {p: c.astype(np.int64) for p, c in part_features(np.arange(FEATURE_DIM, dtype=np.float64)).items()}
# Inside "lower": 54 Rot6D, then translation x, y, z (54, 55, 56), then 4 contacts.
_TRANS = slice(54, 57)


def part_config(part: str, **overrides) -> TokenizerConfig:
    """The default MGVQ-VAE config of a body part: its width and its Rot6D channels.

    Every part's Rot6D joints come first (motion.part_features), so rot_slices
    is ``((0, 6 n_joints),)``: upper 78 of 78, hands 180 of 180, lower 54 of 61
    (then translation 3, contacts 4), face 6 of 106 (then 100 expressions).
    """
    if part not in PART_DIMS:
        raise ValueError(f"part_config: part must be one of {list(PART_DIMS)}, got {part!r}")
    n_rot = 6 * len(PARTS[part])
    # "lower" carries the translation after its Rot6D: x and z as per-frame velocity (channels 54 and 56).
    path = ((_TRANS.start, _TRANS.start + 1), (_TRANS.start + 2, _TRANS.stop)) if part == "lower" else ()
    return dataclasses.replace(TokenizerConfig(in_dim=PART_DIMS[part], rot_slices=((0, n_rot),), path_slices=path),
                               **overrides)


def vqvae_part_config(part: str, **overrides) -> TokenizerConfig:
    """The default config of a part's single-granular VQ-VAE baseline (what :class:`VQVAE` would force)."""
    return part_config(part, granularities=1, decoder="tcn", scaled=False, **overrides)


# Fields added to TokenizerConfig after checkpoints were shipped, with the value those checkpoints had.
LEGACY_FIELDS = {"scaled_init": "pytorch", "path_slices": [], "w_path": 1.0, "drop_fine": 0.0}


@dataclasses.dataclass(frozen=True)
class PartTokenizersConfig:
    """The bundle: (part name, its tokenizer config) pairs, in order."""

    parts: tuple[tuple[str, TokenizerConfig], ...] = tuple((p, part_config(p)) for p in PART_NAMES)


@contextlib.contextmanager
def _evaluating(module: nn.Module):
    """Eval mode and no autograd for the duration, then the previous mode back."""
    was = module.training
    if was:  # (train() walks every submodule: skipped when there is nothing to change)
        module.eval()
    try:
        with torch.no_grad():
            yield
    finally:
        if was:
            module.train(True)


class PartTokenizers(nn.Module):
    """One tokenizer per body part (paper: separate latents for face, upper, hands, lower).

    ``PartTokenizers(config_for, parts)`` builds ``config_for(part)`` for each
    part (default :func:`part_config`, the MGVQ-VAEs; :func:`vqvae_part_config`
    gives the baselines; a dict of configs works too). ``bundle["upper"]`` is
    that part's :class:`MGVQVAE`.

    What a part's tokenizer sees (``to_model``), computed from the 437-d features:

    - Rot6D channels as they are: the geodesic loss needs real rotations;
    - every other channel normalised by the part's mean and std (buffers, so a
      checkpoint carries them; set by :meth:`fit_stats`);
    - translation (in "lower", with the foot contacts; the paper does not say
      which part carries it, m3g_lite follows EMAGE): x and z as per-frame
      velocity, y (height) as is. Raw x/z would make a token mean "this gesture
      at this spot in the room"; velocity makes tokens position-free, at the
      cost EMAGE users report (PantoMatrix issue tracker): decoding integrates it
      (``from_model``), so velocity errors add up to drift over long clips.

    The Motion API (``encode_motion``, ``decode_tokens``, ``reconstruct``) runs
    in eval mode without gradients and restores the mode afterwards.
    """

    def __init__(self, config_for: Callable[[str], TokenizerConfig] | Mapping[str, TokenizerConfig] = part_config,
                 parts: Sequence[str] | None = None):
        super().__init__()
        if isinstance(config_for, Mapping):
            parts = tuple(config_for) if parts is None else parts
            config_for = config_for.__getitem__
        parts = PART_NAMES if parts is None else tuple(parts)
        unknown = [p for p in parts if p not in PART_DIMS]
        if unknown or not parts:
            raise ValueError(f"PartTokenizers: parts must be a non-empty subset of {list(PART_NAMES)}, got {list(parts)}")
        self.config = PartTokenizersConfig(tuple((p, config_for(p)) for p in parts))
        self.tokenizers = nn.ModuleDict({p: MGVQVAE(c) for p, c in self.config.parts})
        for p, c in self.config.parts:
            if c.in_dim != PART_DIMS[p]:
                raise ValueError(f"PartTokenizers: the {p} config has in_dim {c.in_dim}, the part {PART_DIMS[p]}")
            # Identity until fit_stats: mean 0, std 1 (Rot6D channels keep these forever).
            self.register_buffer(f"{p}_mean", torch.zeros(c.in_dim))
            self.register_buffer(f"{p}_std", torch.ones(c.in_dim))
        self.register_buffer("stats_fitted", torch.tensor(False))
        self._warned = False

    @property
    def parts(self) -> tuple[str, ...]:
        return tuple(p for p, _ in self.config.parts)

    @staticmethod
    def upgrade_config(stored: dict) -> dict:
        """A checkpoint's stored config with the fields it predates filled in (see :data:`LEGACY_FIELDS`)."""
        return {**stored, "parts": [[p, {**LEGACY_FIELDS, **c}] for p, c in stored["parts"]]}

    def __getitem__(self, part: str) -> MGVQVAE:
        return self.tokenizers[part]

    # ---- features <-> what each tokenizer sees ----------------------------------------------

    def to_model(self, part: str, features: torch.Tensor) -> torch.Tensor:
        """Whole-body features (B, T, 437) -> the part's model input (B, T, C), see the class docstring."""
        x = features[..., torch.as_tensor(_PART_COLUMNS[part], device=features.device)]  # (B, T, C)
        if part == "lower":
            x = x.clone()
            x[..., _TRANS] = _trans_to_velocity(x[..., _TRANS])
        return (x - getattr(self, f"{part}_mean")) / getattr(self, f"{part}_std")

    def from_model(self, part: str, y: torch.Tensor, start_trans: torch.Tensor | None = None) -> torch.Tensor:
        """Inverse of :meth:`to_model` for one part: (B, T, C) -> the part's features (B, T, C).

        ``start_trans`` (B, 3) or (3,): the translation of frame 0 that the x/z
        velocities are integrated from (zeros when None: a clip then starts at
        the origin).
        """
        x = y * getattr(self, f"{part}_std") + getattr(self, f"{part}_mean")
        if part == "lower":
            x = x.clone()
            x[..., _TRANS] = _velocity_to_trans(x[..., _TRANS], start_trans)
        return x

    @torch.no_grad()
    def fit_stats(self, data: Iterable[np.ndarray | Mapping], min_std: float = 1e-4) -> "PartTokenizers":
        """Set each part's normalisation from training clips or windows (un-normalised 437-d features).

        ``data``: (T, 437) arrays, or dataset items with a "features" key (e.g. a
        :class:`m3g_lite.data.Windows` built WITHOUT ``stats``: the Rot6D channels
        must stay rotations). Mean and std are over all frames, of the model-side
        channels (translation as velocity); channels that never vary get std 1,
        like :class:`m3g_lite.data.FeatureStats`; Rot6D channels keep mean 0, std 1.
        """
        feats = [np.asarray(d["features"] if isinstance(d, Mapping) else d, np.float64) for d in data]
        if not feats:
            raise ValueError("PartTokenizers.fit_stats: no data")
        for p, c in self.config.parts:
            mean_buf, std_buf = getattr(self, f"{p}_mean"), getattr(self, f"{p}_std")
            mean_buf.zero_()  # identity statistics: to_model then gives the raw model-side channels
            std_buf.fill_(1.0)
            x = torch.cat([self.to_model(p, torch.from_numpy(f)[None].to(mean_buf.device))[0] for f in feats])  # (sum T, C)
            mean, std = x.mean(0), x.std(0, unbiased=False)  # (C,) each
            live = std >= min_std
            std = torch.where(live, std, torch.ones_like(std))
            rot = self.tokenizers[p].rot_idx
            mean[rot], std[rot] = 0.0, 1.0  # Rot6D stays as it is: the geodesic loss needs rotations
            live[rot] = True  # (a constant joint's Rot6D is not 0: its output is never forced)
            self.tokenizers[p].keep.copy_(live.to(self.tokenizers[p].keep.dtype))
            mean_buf.copy_(mean)
            std_buf.copy_(std)
        self.stats_fitted.fill_(True)
        return self

    # ---- training -----------------------------------------------------------------------------

    def loss(self, batch: Mapping[str, torch.Tensor]) -> LossOutput:
        """The sum of every part's Eq. 7 on ``batch["features"]`` (B, T, 437); terms as "upper/rec", ..."""
        if not bool(self.stats_fitted) and not self._warned:
            warnings.warn("PartTokenizers.loss: fit_stats() was never called; non-rotation channels "
                          "(translation, contacts, expressions) are used unnormalised", stacklevel=2)
            self._warned = True
        feats = batch["features"]
        total, terms = feats.new_zeros(()), {}
        for p in self.parts:
            out = self.tokenizers[p].loss({"features": self.to_model(p, feats)})
            total = total + out.total
            terms.update({f"{p}/{k}": v for k, v in out.terms.items()})
        return LossOutput(total, terms)

    # ---- Motion in, Motion out ---------------------------------------------------------------------

    def _device(self) -> torch.device:
        return next(self.parameters()).device

    def encode_motion(self, motion: Motion) -> dict[str, list[torch.Tensor]]:
        """A clip -> {part: G series of tokens, series i (N_i,) int64, N_i = ceil(T / 2^i)}."""
        feats = torch.from_numpy(motion.to_features())[None].to(self._device())  # (1, T, 437)
        with _evaluating(self):
            return {p: [ix[0] for ix in self.tokenizers[p].encode(self.to_model(p, feats))] for p in self.parts}

    def decode_tokens(self, tokens: Mapping[str, Sequence[torch.Tensor]], only: int | None = None,
                      start_trans=None, betas=None, fill: Mapping[str, np.ndarray] | None = None,
                      sigma: float = 0.0) -> Motion:
        """{part: G series (N_i,)} -> a :class:`Motion` of T = N_0 frames.

        ``only=i``: every part decodes its series i alone. ``start_trans`` (3,):
        where the clip starts (translation integrates from it; default origin).
        Parts the bundle lacks come from ``fill`` {part: (T, C) features} or
        rest: identity rotations, zero expressions. ``sigma`` > 0: the decoders'
        output low-passed over that many frames (see :meth:`motion_from_model`).
        """
        with _evaluating(self):
            ys = {}
            for p in self.parts:
                ix = [torch.as_tensor(s, device=self._device())[None] for s in tokens[p]]  # G x (1, N_i)
                ys[p] = self.tokenizers[p].decode(ix, only)[0]  # (T, C)
            return self.motion_from_model(ys, start_trans, betas, fill, sigma)

    @torch.no_grad()
    def motion_from_model(self, outputs: Mapping[str, torch.Tensor], start_trans=None, betas=None,
                          fill: Mapping[str, np.ndarray] | None = None, sigma: float = 0.0) -> Motion:
        """{part: (T, C) model-side decoder output} -> a :class:`Motion` (see :meth:`decode_tokens`).

        ``sigma`` > 0 (frames): every output is first low-passed along time by
        :func:`m3g_lite.smoothing.smooth_time` (m3g_lite's deviation, not the paper's: 0, the
        default here, decodes as the paper does; generation defaults to
        :data:`m3g_lite.smoothing.DECODE_SIGMA`).
        """
        from .smoothing import radius, smooth_time

        T = len(next(iter(outputs.values())))
        st = None if start_trans is None else torch.as_tensor(np.asarray(start_trans, np.float32))
        trans = None
        if "lower" in outputs:  # integrated over the whole clip at once (T x 3 numbers), so the chunks join exactly
            m, s = self.lower_mean[_TRANS], self.lower_std[_TRANS]
            y = outputs["lower"][:, _TRANS]
            trans = _velocity_to_trans((smooth_time(y, sigma) * s + m)[None], None if st is None else st.to(y.device))[0]
        fill = fill or {}
        # the rest pose only where a part is neither decoded nor filled
        need_rest = any(p not in outputs and p not in fill for p in PART_NAMES)
        r = radius(sigma)  # frames of context the low-pass reads on each side
        pieces = []
        # _CHUNK frames at a time, so what a long clip allocates on the way stays flat (10 minutes once peaked
        # at +300 MB here); each chunk low-passes with r frames of its neighbours, the same numbers as one pass
        for a in range(0, T, _CHUNK):
            b = min(T, a + _CHUNK)
            lo, hi = max(0, a - r), min(T, b + r)
            out = {}
            for p, y in outputs.items():
                x = self.from_model(p, smooth_time(y[lo:hi], sigma)[None])[0, a - lo:b - lo]  # (b - a, C)
                if p == "lower":
                    x[:, _TRANS] = trans[a:b]
                out[p] = x.cpu().numpy()
            rest = part_features(_rest_features(b - a)) if need_rest else {}
            parts = {p: out[p] if p in out else np.asarray(fill[p][a:b] if p in fill else rest[p]) for p in PART_NAMES}
            pieces.append(Motion.from_features(features_from_parts(parts)))
            if T > _CHUNK:  # a long clip: each chunk's intermediates go back before the next one's
                release_memory()
        return Motion.concat(pieces, betas=betas)

    def reconstruct(self, motion: Motion, only: int | None = None, sigma: float = 0.0) -> Motion:
        """decode_tokens(encode_motion(motion)): the clip through its tokens, same length.

        Starts at the clip's own first translation; parts outside the bundle are
        copied from ``motion``; the eyes, which no part models, come back at rest.
        ``sigma``: as in :meth:`decode_tokens` (0: the paper's decoding).
        """
        feats = motion.to_features()
        return self.decode_tokens(self.encode_motion(motion), only, start_trans=motion.trans[0],
                                  betas=motion.betas, fill=part_features(feats), sigma=sigma)


def _rest_features(T: int) -> np.ndarray:
    """(T, 437) features of the rest pose: identity Rot6D everywhere, zeros elsewhere."""
    f = np.zeros((T, FEATURE_DIM), np.float32)
    f[:, FEATURE_SLICES["rot6d"]] = np.tile(np.array([1, 0, 0, 0, 1, 0], np.float32), 55)
    return f


def _trans_to_velocity(t: torch.Tensor) -> torch.Tensor:
    """(B, T, 3) translation -> x/z per-frame velocity (frame 0 repeats frame 1's), y unchanged."""
    out = t.clone()
    if t.shape[1] < 2:
        out[..., 0::2] = 0.0  # one frame: no motion to speak of
        return out
    v = t[:, 1:, 0::2] - t[:, :-1, 0::2]  # (B, T-1, 2) metres per frame
    out[..., 0::2] = torch.cat([v[:, :1], v], dim=1)  # frame 0 gets frame 1's velocity: no fake stop
    return out


def _velocity_to_trans(v: torch.Tensor, start: torch.Tensor | None) -> torch.Tensor:
    """Inverse of :func:`_trans_to_velocity`: x/z = start + running sum of velocities from frame 1 on."""
    out = v.clone()
    steps = v[..., 0::2].clone()  # (B, T, 2)
    steps[:, 0] = 0.0  # frame 0's value is a copy of frame 1's velocity, not a step
    pos = steps.cumsum(dim=1)
    if start is not None:
        pos = pos + start.reshape(-1, 1, 3)[..., 0::2].to(pos.dtype)
    out[..., 0::2] = pos
    return out
