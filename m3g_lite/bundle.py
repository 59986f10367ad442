"""The M3G bundle: a frozen set of part tokenizers and the token predictor, the unit that stage 2 trains.

:class:`M3G` holds the :class:`~m3g_lite.part_tokenizers.PartTokenizers` (frozen, always in eval mode) and the
:class:`~m3g_lite.predictor.TokenPredictor` (Eq. 8-17). It turns a batch of training windows into the
predictor's four inputs (normalised audio, word vectors, the masked body hints of Eq. 9, the speaker),
computes the targets (tokens Q and codes F^) from the ground-truth motion, and the loss of Eq. 14 and 17.
It is what one checkpoint holds: :mod:`m3g_lite.generate` needs nothing else. Where the paper is open
(the face read-out, seed dropout, generated seeds: deviations named in :mod:`m3g_lite.stage2`), the choice is
commented at its line.

Shapes: B batch, T frames, E word-vector width.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .errors import DataError
from .fileio import to_plain
from .losses import LossOutput
from .motion import BODY_PARTS
from .predictor import SAMPLE_TEMPERATURE, PredictorConfig, PredictorOutput, TokenPredictor, hint_dim, require_body_parts
from .part_tokenizers import PartTokenizers

__all__ = ["M3GConfig", "M3G"]

@dataclasses.dataclass(frozen=True)
class M3GConfig:
    predictor: PredictorConfig
    tokenizers: dict  # the PartTokenizers' config as plain values (checked when a checkpoint loads)


class M3G(nn.Module):
    """A frozen :class:`PartTokenizers` plus a :class:`TokenPredictor`: the trainable unit of stage 2.

    ``loss(batch)`` takes windows as :class:`m3g_lite.data.Windows` gives them
    (built with ``vocab=`` and without ``stats``): ``features`` (B, T, 437),
    ``audio`` (B, T, 2), ``words`` (B, T) int64 vocabulary indices, ``speaker`` (B,).
    Only the predictor trains: the tokenizers are frozen and stay in eval mode.
    """

    @staticmethod
    def upgrade_config(stored: dict) -> dict:
        """A checkpoint's stored config with the tokenizer fields it predates filled in."""
        return {**stored, "predictor": {"tcn_init": "pytorch", "coarse_input": "soft", "body_audio": "attention",
                                               "seed_dropout": 0.0, "scheduled_sampling": 0.0, "generated_seeds": 0.0,
                                               **stored["predictor"]},
                "tokenizers": PartTokenizers.upgrade_config(stored["tokenizers"])}

    def __init__(self, tokenizers: PartTokenizers, config: PredictorConfig | None = None, word_table=None):
        super().__init__()
        from .text import WordVectors

        table = np.asarray(word_table if word_table is not None else WordVectors.load().weights, np.float32)
        require_body_parts(tokenizers)
        c = config or PredictorConfig()
        tc = {p: cfg for p, cfg in tokenizers.config.parts}
        G, K, D = {cfg.granularities for cfg in tc.values()}, {cfg.codebook_size for cfg in tc.values()}, \
            {cfg.latent_dim for cfg in tc.values()}
        if len(G) != 1 or len(K) != 1 or len(D) != 1:
            raise ValueError("M3G: every part's tokenizer must have the same granularities, codebook size and width")
        c = dataclasses.replace(c, parts=tokenizers.parts, granularities=G.pop(), codebook_size=K.pop(),
                                latent_dim=D.pop(), vocab_size=table.shape[0], word_dim=table.shape[1])
        self.config = M3GConfig(c, to_plain(tokenizers.config))
        self.tokenizers = tokenizers.requires_grad_(False).eval()
        self.predictor = TokenPredictor(c)
        self.register_buffer("word_table", torch.from_numpy(table), persistent=False)  # shipped asset, not trained
        self.register_buffer("audio_mean", torch.zeros(c.audio_dim))
        self.register_buffer("audio_std", torch.ones(c.audio_dim))
        # where generation starts when no seed motion is given: the mean body pose of training (model side)
        self.register_buffer("seed_pose", torch.zeros(hint_dim() - 1))
        ids = torch.full((max(c.speakers) + 1,), -1, dtype=torch.int64)
        ids[list(c.speakers)] = torch.arange(len(c.speakers))
        self.register_buffer("speaker_rows", ids, persistent=False)
        # the face read-out's per-channel shrink towards the training face (m3g_lite.face_readout; the paper
        # does not say how the face is read out): identity until fit_face_readout sets it
        face = dict(tokenizers.config.parts).get("face")
        n_face = face.in_dim if face is not None else 0
        self.register_buffer("face_center", torch.zeros(n_face))
        self.register_buffer("face_gain", torch.ones(n_face))

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # A checkpoint from before the face read-out's gains loads with the identity (gain 1: the plain expected code).
        state_dict.setdefault(prefix + "face_center", torch.zeros_like(self.face_center))
        state_dict.setdefault(prefix + "face_gain", torch.ones_like(self.face_gain))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def read_face(self, y: torch.Tensor) -> torch.Tensor:
        """(..., T, C) the face's expected-code decoder output -> the same, each channel shrunk towards the
        training face by its fitted gain (m3g_lite.face_readout)."""
        return self.face_center + self.face_gain * (y - self.face_center)

    def train(self, mode: bool = True) -> "M3G":
        super().train(mode)
        self.tokenizers.eval()  # frozen: never in training mode (no EMA, no dead-code resets)
        return self

    # ---- inputs ------------------------------------------------------------------------------

    @torch.no_grad()
    def fit_stats(self, windows) -> "M3G":
        """Audio normalisation and the default seed pose from training windows (items with
        ``audio`` (T, >= audio_dim) and ``features`` (T, 437))."""
        audio = torch.cat([self.audio_columns(torch.as_tensor(w["audio"])) for w in windows]).double()  # (sum T, C)
        self.audio_mean.copy_(audio.mean(0))
        self.audio_std.copy_(audio.std(0).clamp_min(1e-4))
        feats = torch.stack([torch.as_tensor(w["features"][0]) for w in windows])  # (W, 437) first frames
        self.seed_pose.copy_(self.body_features(feats[:, None])[:, 0].mean(0))
        return self

    def body_features(self, features: torch.Tensor) -> torch.Tensor:
        """(B, T, 437) -> (B, T, 319): upper, hands, lower as their tokenizers see them (hint channels)."""
        return torch.cat([self.tokenizers.to_model(p, features) for p in BODY_PARTS], dim=-1)

    def speaker_index(self, speaker: torch.Tensor) -> torch.Tensor:
        """Speaker ids (B,) -> embedding rows; an unknown id is an error naming the known ones."""
        known = self.config.predictor.speakers
        bad = [int(s) for s in speaker.reshape(-1) if not 0 <= int(s) < len(self.speaker_rows)
               or int(self.speaker_rows[int(s)]) < 0]
        if bad:
            raise DataError(None, "speaker", f"one of the speakers this model was trained on: {list(known)}",
                            f"speaker {bad[0]}")
        return self.speaker_rows[speaker]

    def hints(self, body: torch.Tensor, known: int) -> torch.Tensor:
        """Masked body motion (Eq. 9's g_masked): body (B, T, 319) -> (B, T, 320), frames >= known zeroed,
        plus the 0/1 known channel."""
        mask = torch.zeros(*body.shape[:2], 1, dtype=body.dtype, device=body.device)
        mask[:, :known] = 1.0
        return torch.cat([body * mask, mask], dim=-1)

    def audio_columns(self, audio: torch.Tensor) -> torch.Tensor:
        """(..., T, >= audio_dim) frame features -> (..., T, audio_dim): the columns this predictor reads."""
        C = self.config.predictor.audio_dim
        if audio.shape[-1] < C:
            raise DataError(None, "audio", f"{C} feature columns per frame (onset, amplitude, band energies: "
                            "m3g_lite.audio.frame_features(..., bands=True))", f"{audio.shape[-1]}")
        return audio[..., :C]

    def _speech(self, batch: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Normalised audio (B, T, C), word vectors (B, T, E) (zeros when words are absent: audio only)
        and speaker rows (B,) of a batch."""
        audio = (self.audio_columns(batch["audio"]) - self.audio_mean.float()) / self.audio_std.float()
        words = batch.get("words")
        vecs = (F.embedding(words, self.word_table) if words is not None
                else audio.new_zeros(*audio.shape[:2], self.word_table.shape[1]))  # (B, T, E)
        return {"audio": audio, "words": vecs, "speaker": self.speaker_index(batch["speaker"])}

    def inputs(self, batch: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The predictor's four inputs from a batch (words may be absent: audio only, zeros)."""
        c = self.config.predictor
        x = self._speech(batch)
        hints = batch.get("hints")
        if hints is None:
            hints = self.hints(self.body_features(batch["features"]), c.seed_frames)
            if self.training and c.generated_seeds > 0 and "before/features" in batch:
                hints = self._generated_seeds(batch, hints)  # deviation: seeds as generation makes them
            if self.training and c.seed_dropout > 0:  # deviation: some windows start from the speech alone (no seed)
                keep = (torch.rand(hints.shape[0], 1, 1, device=hints.device) >= c.seed_dropout).to(hints.dtype)
                hints = hints * keep  # (B, T, 320)
        return {**x, "hints": hints}

    @torch.no_grad()
    def _generated_seeds(self, batch: Mapping[str, torch.Tensor], hints: torch.Tensor) -> torch.Tensor:
        """PredictorConfig.generated_seeds: for a share of the windows whose ``before/*`` window exists
        (m3g_lite.stage2.TokenCache adds it), the seed frames become the last O frames of the motion
        generated for that window (sampled coarse to fine, decoded); hints (B, T, 320) -> (B, T, 320)."""
        c = self.config.predictor
        O = c.seed_frames
        use = (torch.rand(hints.shape[0], device=hints.device) < c.generated_seeds) & (batch["before/ok"] > 0)  # (B,)
        if not use.any() or not O:
            return hints
        prev = {k.split("/", 1)[1]: v[use] for k, v in batch.items() if k.startswith("before/")}
        prev["speaker"] = batch["speaker"][use]
        x = self._speech(prev)
        x["hints"] = self.hints(self.body_features(prev["features"]), O)  # the window before: ground-truth seed

        def sample(lg: torch.Tensor, i: int) -> torch.Tensor:  # generation's default: the finest takes its argmax
            return torch.distributions.Categorical(logits=lg / SAMPLE_TEMPERATURE).sample() if i else lg.argmax(-1)

        if c.coarse_input == "chosen":
            toks = self.predictor(**x, latents=False, choose=lambda p, i, lg: sample(lg, i)).tokens
        else:
            logits = self.predictor(**x, latents=False).logits
            toks = {p: [sample(lg, i) for i, lg in enumerate(lgs)] for p, lgs in logits.items()}
        L = hints.shape[1]
        seed = torch.cat([self.tokenizers[p].decode(toks[p])[:, L - O:] for p in BODY_PARTS], dim=-1)  # (b, O, 319)
        hints = hints.clone()
        hints[use, :O, :-1] = seed.to(hints.dtype)
        return hints

    @torch.no_grad()
    def targets(self, features: torch.Tensor) -> tuple[dict[str, list[torch.Tensor]], dict[str, list[torch.Tensor]]]:
        """Ground truth (B, T, 437) -> (tokens Q, codes F^) per part: G x (B, N_i) and G x (B, N_i, D)."""
        toks, codes = {}, {}
        for p in self.tokenizers.parts:
            toks[p], codes[p] = self.tokenizers[p].encode_quantized(self.tokenizers.to_model(p, features))
        return toks, codes

    def forward(self, batch: Mapping[str, torch.Tensor], latents: bool = True, coarse_tokens=None,
                choose=None) -> PredictorOutput:
        return self.predictor(**self.inputs(batch), latents=latents, coarse_tokens=coarse_tokens, choose=choose)

    # ---- Eq. 14 and 17 -------------------------------------------------------------------------

    def loss(self, batch: Mapping[str, torch.Tensor]) -> LossOutput:
        """w_cls * sum over parts of the mean CE over series (Eq. 17) + w_latent * the MSE of Eq. 14.

        Terms: "<part>/ce", "<part>/mse", "<part>/acc_<i>" (token accuracy of series i).
        """
        c = self.config.predictor
        if f"tokens/{c.parts[0]}/0" in batch:  # cached by m3g_lite.stage2.TokenCache: only the lookup is left
            toks = {p: [batch[f"tokens/{p}/{i}"] for i in range(c.granularities)] for p in c.parts}
            with torch.no_grad():
                codes = {p: [self.tokenizers[p].quantizer.decode(q) for q in toks[p]] for p in c.parts}
        else:
            toks, codes = self.targets(batch["features"])
        # coarse_input="chosen": each finer head sees the true token above it (teacher forcing)
        out = self(batch, coarse_tokens=toks if c.coarse_input == "chosen" else None)
        total, terms = batch["features"].new_zeros(()), {}
        for p in c.parts:
            ce = torch.stack([F.cross_entropy(lg.flatten(0, 1), q.flatten())
                              for lg, q in zip(out.logits[p], toks[p])]).mean()
            mse = torch.stack([F.mse_loss(h, z) for h, z in zip(out.latents[p], codes[p])]).mean()
            total = total + c.w_cls * ce + c.w_latent * mse
            terms[f"{p}/ce"], terms[f"{p}/mse"] = ce.detach(), mse.detach()
            for i, (lg, q) in enumerate(zip(out.logits[p], toks[p])):
                terms[f"{p}/acc_{i}"] = (lg.argmax(-1) == q).float().mean()
        return LossOutput(total, terms)
