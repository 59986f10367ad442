"""Stage 2 of M3G: training the token predictor on a BEAT2-layout folder, and loading it back.

The paper trains in two stages (its "Overall workflow"): the MGVQ-VAE first
(:mod:`m3g_lite.experiments.ablate_tokenizer` trains it), then the predictor against the frozen
tokenizer's tokens and codes (Eq. 14, 17). This module is the second stage:

- :func:`predictor_data`: train / val windows with audio, words and speaker,
  and whole held-out clips; a folder without a split (one clip of a user's own)
  holds out the last 20 % of every clip, as the tokenizer verbs do;
- :class:`TokenCache`: the tokenizer's tokens of every training window,
  computed once (int64, a few kB per window) instead of at every step;
- :func:`train_predictor`, :func:`load_or_train_m3g` (the notebooks' call),
  :func:`m3g_from_checkpoint` (what ``generate`` uses);
- :func:`token_accuracy`: per part and granularity, on held-out windows;
- the ``train-predictor`` verb.

Ablations (the paper's Table 3) are named as in :data:`ABLATIONS`.
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from .data import HOLDOUT, Beat2Folder, Clip, Split, Windows, split_folder
from .errors import DataError
from .bundle import M3G
from .predictor import PredictorConfig
from .stage1 import tokenizers_from_checkpoint, tokenizers_from_config
from .text import WordVectors
from .part_tokenizers import PartTokenizers
from .tokenizer import token_size, token_sizes
from .checkpoint import Checkpoint, fit_checkpoint, load_checkpoint, rewrite_weights
from .train import TrainConfig, TrainResult, collate, train

__all__ = ["PREDICTOR_STEPS", "ABLATIONS", "DEVIATIONS", "ablation_config", "PredictorData", "predictor_data", "TokenCache", "train_predictor",
           "load_or_train_m3g", "m3g_from_checkpoint", "token_accuracy", "majority_accuracy", "scored_tokens", "SPEECH", "checked_clip"]

PREDICTOR_STEPS = 1000  # the shipped predictors' recipe (scripts/recipes/train_predictor.sh); the CLI's default too

# name -> the PredictorConfig switch it turns off (Table 3 of the paper)
ABLATIONS = {
    "full": {},
    "no-separate-latents": {"separate_body_latents": False},
    "no-text": {"use_text": False},
    "no-tcn-view": {"use_tcn_view": False},
    "no-full-body": {"use_full_body": False},
}


# name -> the deviation from the paper it turns on (m3g_lite.predictor.PredictorConfig; not in Table 3)
DEVIATIONS = {
    "frame-audio": {"body_audio": "attention+frame"},
    "seed-dropout": {"seed_dropout": 0.3},  # 0.3: m3g_lite's choice, untuned
    "generated-seeds": {"generated_seeds": 0.3},  # 0.3 as seed-dropout's: m3g_lite's choice, untuned
    "band-audio": {"audio_dim": 5},  # onset, amplitude + 3 band energies (m3g_lite.audio.BAND_NAMES)
    # Eq. 16's up(q_{i+1}) read as the token chosen above (teacher-forced in training, sampled coarse to fine in
    # generation) instead of the coarser scores, and the same with scheduled sampling (a quarter of the coarse
    # tokens the finer heads see in training are the model's own samples: 0.25, m3g_lite's untuned choice)
    "chosen-coarse": {"coarse_input": "chosen"},
    "chosen-coarse+ss": {"coarse_input": "chosen", "scheduled_sampling": 0.25},
}


def ablation_config(name: str, **overrides) -> PredictorConfig:
    """The PredictorConfig of a Table 3 ablation (:data:`ABLATIONS`) or a named deviation (:data:`DEVIATIONS`)."""
    table = {**ABLATIONS, **DEVIATIONS}
    if name not in table:
        raise ValueError(f"unknown ablation {name!r}; choose from {list(table)}")
    return PredictorConfig(**{**table[name], **overrides})


@dataclasses.dataclass
class PredictorData:
    train: Windows        # training windows (raw features, audio, word indices, speaker)
    val: Windows          # held-out windows, not overlapping, 64 frames or the shortest held-out piece
    test: list[Clip]      # whole held-out clips (generation, evaluation)
    speakers: tuple[int, ...]
    how: str
    split: Split          # which clips train and which are held out (m3g_lite.data.split_folder)


def _slice_clip(c: Clip, a: int, b: int) -> Clip:
    return dataclasses.replace(c, motion=c.motion.slice(a, b),
                               audio=None if c.audio is None else c.audio[a:b],
                               words=None if c.words is None else c.words[a:b])


def checked_clip(c: Clip) -> Clip:
    """The clip as the predictor reads it: its audio required (a DataError naming the clip otherwise), a clip
    without a TextGrid silent in the text stream."""
    if c.audio is None:
        raise DataError(c.id, "wave16k/", f"a wav file for clip {c.id} (the predictor learns from speech)", "missing")
    if c.words is None:  # no TextGrid: the clip trains as audio-only (every frame silent in the text stream)
        c = dataclasses.replace(c, words=[""] * len(c))
    return c


def predictor_data(root, length: int = 64, stride: int = 20, vocab: WordVectors | None = None,
                   speakers: list[int] | None = None) -> PredictorData:
    """Windows and held-out clips of a BEAT2-layout folder (see the module docstring)."""
    folder = Beat2Folder(root)
    vocab = vocab or WordVectors.load()
    split = split_folder(folder, speakers)
    if not split.tails:
        train_clips = [checked_clip(folder.load(i)) for i in split.train]
        test = [checked_clip(folder.load(i)) for i in split.held_out]
        how = f"{len(train_clips)} train clips, {len(test)} held-out clips"
    else:
        train_clips, test = [], []
        for i in split.held_out:
            c = checked_clip(folder.load(i))
            cut = Split.cut(len(c))
            train_clips.append(_slice_clip(c, 0, cut))
            test.append(_slice_clip(c, cut, len(c)))
        how = f"{len(train_clips)} clips, last {HOLDOUT:.0%} of each held out"
    if not train_clips:
        raise DataError(root, "train_test_split.csv", "at least one training clip"
                        + (f" of speakers {speakers}" if speakers else ""), "none")
    spk = tuple(sorted({c.speaker if c.speaker is not None else 0 for c in train_clips}))
    # Held-out windows do not overlap; a held-out piece shorter than a window (the last 20 % of a
    # short clip) shortens them all, to whole coarsest tokens of the default G (8 frames at G = 4).
    m = token_sizes(PredictorConfig().granularities)[-1]
    val_len = max(m, min([length] + [len(c) for c in test]) // m * m)
    return PredictorData(Windows(train_clips, length, stride, vocab=vocab),
                         Windows(test, val_len, val_len, vocab=vocab), test, spk, how, split)


class TokenCache:
    """``windows`` plus the tokenizer's tokens of each window: items gain ``tokens/<part>/<i>`` (N_i,) int64.

    The tokenizer is frozen, so its tokens of a window never change; computing them once
    takes a second and saves a tenth of every training step (measured on the corpus).

    With ``PredictorConfig.generated_seeds`` (a deviation, m3g_lite.predictor) each item also carries
    the window L - O frames earlier, whose last O frames are this window's seed frames, as
    ``before/<key>`` (features, audio, words) and ``before/ok`` (0: the window starts too early,
    ``before/*`` repeat the window itself and go unused).
    """

    def __init__(self, windows, model: M3G, batch_size: int = 128):
        self.windows = windows
        self.tokens: list[dict] = []
        c = model.config.predictor
        self.before = windows.length - c.seed_frames if c.generated_seeds > 0 else 0
        for s in range(0, len(windows), batch_size):
            feats = collate([windows[i] for i in range(s, min(s + batch_size, len(windows)))])["features"]
            toks, _ = model.targets(feats)
            for b in range(feats.shape[0]):
                self.tokens.append({f"tokens/{p}/{i}": q[b].numpy() for p, qs in toks.items() for i, q in enumerate(qs)})

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict:
        item = {**self.windows[i], **self.tokens[i]}
        if self.before:
            ci, s = self.windows.index[i]
            ok = s >= self.before
            prev = self.windows.item_at(ci, s - self.before) if ok else self.windows[i]
            item.update({f"before/{k}": prev[k] for k in ("features", "audio", "words") if k in prev})
            item["before/ok"] = float(ok)
        return item


def _build(tokenizers: PartTokenizers, config: PredictorConfig, data: PredictorData) -> M3G:
    return M3G(tokenizers, dataclasses.replace(config, speakers=data.speakers))


def train_predictor(data: PredictorData, tokenizers: PartTokenizers, config: PredictorConfig = PredictorConfig(),
                    cfg: TrainConfig = TrainConfig(steps=PREDICTOR_STEPS, batch_size=32), checkpoint=None,
                    progress=None) -> tuple[M3G, TrainResult]:
    """Build the M3G bundle, fit its audio statistics, cache the tokens, train the predictor, then fit the
    face read-out's gains on the training clips (m3g_lite.face_readout) and save them with the weights."""
    from .face_readout import fit_face_readout

    torch.manual_seed(cfg.seed)
    model = _build(tokenizers, config, data).fit_stats(data.train)
    result = train(model, TokenCache(data.train, model), None, cfg, checkpoint=checkpoint, progress=progress)
    if "face" in model.tokenizers.parts and result.steps_done == cfg.steps:
        fit_face_readout(model, data.train)
        model.eval()
        if checkpoint is not None:
            rewrite_weights(checkpoint, model)
    return model, result


def require_same_tokenizers(checkpoint, tokenizers: PartTokenizers, source) -> None:
    """A resume keeps the tokenizers its checkpoint was trained with: resuming an M3G ``checkpoint`` with the
    tokenizers of another file (``source``) would silently train on against the old ones, so it is refused,
    naming the first weight that differs. Nothing to check when there is no checkpoint yet; a checkpoint of
    another architecture is left to the config check of :func:`m3g_lite.train.train` (it names the leaf)."""
    path = Path(checkpoint)
    if not path.is_file():
        return
    ck = load_checkpoint(path)
    if ck.model_class != "M3G":
        return
    mine = tokenizers.state_dict()
    stored = {k.removeprefix("tokenizers."): v for k, v in ck.model_state.items() if k.startswith("tokenizers.")}
    if mine.keys() != stored.keys() or any(mine[k].shape != stored[k].shape for k in mine):
        return
    for k in mine:
        if not torch.equal(mine[k].cpu(), stored[k].cpu()):
            raise DataError(path, f"tokenizers.{k}", f"the weights of the tokenizer {source}", "other weights "
                            "(this checkpoint was trained with another tokenizer, which a resume would keep); "
                            "write to a new -o, or remove the checkpoint to start over")


def m3g_from_checkpoint(path) -> M3G:
    """Rebuild the whole M3G bundle (tokenizers, predictor, statistics) from one checkpoint."""
    return _m3g_and_checkpoint(path)[0]


def _m3g_and_checkpoint(path) -> tuple[M3G, Checkpoint]:
    ck = load_checkpoint(path)
    if ck.model_class != "M3G" or not ck.model_config:
        raise DataError(path, "model_class", "an M3G checkpoint (python -m m3g_lite train-predictor)", ck.model_class)
    stored = M3G.upgrade_config(ck.model_config)  # fields added since the checkpoint was written
    pc = dict(stored["predictor"])
    pc["parts"], pc["speakers"] = tuple(pc["parts"]), tuple(pc["speakers"])
    known = {f.name for f in dataclasses.fields(PredictorConfig)}
    extra = sorted(set(pc) - known)
    if extra:
        raise DataError(path, "model_config.predictor", "fields this m3g_lite knows", f"unknown {extra}")
    model = M3G(tokenizers_from_config(stored["tokenizers"]), PredictorConfig(**pc))
    fit_checkpoint(ck, model)  # the file read once: 0.2 s of a fresh `generate` process
    return model.eval(), ck


def load_or_train_m3g(checkpoint, tokenizer_checkpoint, data: PredictorData | None = None,
                      config: PredictorConfig = PredictorConfig(),
                      cfg: TrainConfig = TrainConfig(steps=PREDICTOR_STEPS, batch_size=32)) -> M3G:
    """The notebooks' call: the shipped M3G checkpoint when it fits, else train one (needs ``data``)."""
    path = Path(checkpoint)
    if path.exists():
        try:
            model, ck = _m3g_and_checkpoint(path)
        except DataError as e:
            if data is None:
                raise
            print(f"checkpoint {path.name} does not fit ({e.field}): training")
        else:
            want = dataclasses.asdict(config)
            have = dataclasses.asdict(model.config.predictor)
            diff = [k for k in want if k not in ("parts", "granularities", "codebook_size", "latent_dim", "speakers",
                                                 "vocab_size", "word_dim") and want[k] != have[k]]
            if not diff:
                print(f"loaded checkpoint {path.name} ({ck.step} steps)")
                return model
            if data is None:
                raise DataError(path, "config", "the requested PredictorConfig", f"differs in {diff}")
            print(f"checkpoint {path.name} has another config ({diff}): training")
    elif data is None:
        raise DataError(path, "file", "an M3G checkpoint (or data to train one)", "no such file")
    tok = tokenizers_from_checkpoint(tokenizer_checkpoint)
    model, _ = train_predictor(data, tok, config, cfg, checkpoint=path)
    return model


SPEECH = ("own", "silence", "mismatched")  # what token_accuracy feeds the predictor as speech


def _other_clip_windows(windows) -> list[int]:
    """For each window k, the next window (cyclically) that comes from another clip: its speech drives k."""
    clips = [windows[i]["clip"] for i in range(len(windows))]
    out = []
    for k, c in enumerate(clips):
        j = next(((k + d) % len(clips) for d in range(1, len(clips)) if clips[(k + d) % len(clips)] != c), None)
        if j is None:
            raise ValueError("token_accuracy(speech='mismatched'): every window is from one clip; "
                             "mismatched speech needs windows of at least two clips")
        out.append(j)
    return out


def scored_tokens(n_tokens: int, i: int, seed_frames: int) -> np.ndarray:
    """(N_i,) bool: the tokens of series i (2^i frames each) that are not wholly inside the seeded frames,
    whose motion the predictor is given (Eq. 9): accuracies count only these."""
    return (np.arange(n_tokens) + 1) * token_size(i) > seed_frames


def token_accuracy(model: M3G, windows, batch_size: int = 64, skip_seed: bool = True,
                   speech: str = "own") -> dict[str, list[float]]:
    """{part: [accuracy of series 0, ..., G-1]}: argmax tokens vs the tokenizer's, on ``windows``.

    ``skip_seed``: leave out the tokens inside the first ``seed_frames`` frames (the predictor is
    given that motion, so predicting it is no test). ``speech``: "own" (each window's audio and words),
    "silence" (zero audio features, no words) or "mismatched" (the audio and words of a window of
    another clip): the last two say how much of the accuracy comes from the speech."""
    if len(windows) == 0:
        raise ValueError("token_accuracy: no held-out windows (every held-out clip is shorter than 8 frames)")
    if speech not in SPEECH:
        raise ValueError(f"token_accuracy: speech must be one of {SPEECH}, got {speech!r}")
    c = model.config.predictor
    G = c.granularities
    hits = {p: np.zeros(G) for p in c.parts}
    counts = np.zeros(G)
    driver = _other_clip_windows(windows) if speech == "mismatched" else None
    model.eval()
    with torch.no_grad():
        for s in range(0, len(windows), batch_size):
            idx = list(range(s, min(s + batch_size, len(windows))))
            batch = collate([windows[i] for i in idx])
            toks, _ = model.targets(batch["features"])
            if speech == "silence":
                batch = {**{k: v for k, v in batch.items() if k != "words"}, "audio": torch.zeros_like(batch["audio"])}
            elif speech == "mismatched":
                other = collate([windows[driver[i]] for i in idx])
                batch = {**batch, "audio": other["audio"], "words": other["words"]}
            out = model(batch)
            for i in range(G):
                keep = torch.from_numpy(scored_tokens(toks[c.parts[0]][i].shape[1], i, c.seed_frames if skip_seed else 0))
                for p in hits:
                    hits[p][i] += (out.logits[p][i].argmax(-1) == toks[p][i])[:, keep].sum().item()
                counts[i] += toks[c.parts[0]][i][:, keep].numel()
    return {p: (h / counts).tolist() for p, h in hits.items()}


def majority_accuracy(model: M3G, train_windows, windows, skip_seed: bool = True) -> dict[str, list[float]]:
    """The baseline that hears nothing: per part and series, always the token most frequent in the
    training windows' targets, scored on ``windows`` like :func:`token_accuracy`."""
    c = model.config.predictor
    train_tokens, val_tokens = TokenCache(train_windows, model), TokenCache(windows, model)
    out = {}
    for p in c.parts:
        out[p] = []
        for i in range(c.granularities):
            key = f"tokens/{p}/{i}"
            top = np.bincount(np.concatenate([t[key] for t in train_tokens.tokens])).argmax()
            va = [t[key][scored_tokens(len(t[key]), i, c.seed_frames if skip_seed else 0)] for t in val_tokens.tokens]
            out[p].append(float(np.mean(np.concatenate(va) == top)))
    return out


# ---- the command line ------------------------------------------------------------------------------

def step_profile(model: M3G, batch: dict, repeats: int = 3) -> dict[str, float]:
    """Where one training step's time goes: milliseconds per component (median over ``repeats``).

    Forward time of each predictor component is taken with forward hooks; ``targets``
    is the tokenizer encode (what :class:`TokenCache` saves), ``backward`` and
    ``optimizer`` the rest of the step. Components: fusion (Eq. 8, both streams),
    san and body_tcat (Eq. 9), part_proj (Eq. 10), tcn_views (Eq. 12),
    view_tcat + latent (Eq. 13), full_tcat (Eq. 15), token_heads (Eq. 16).
    """
    import statistics

    from .runtime import time_modules

    P = model.predictor
    groups = {"fusion": [P.fusion_face, P.fusion_body], "san": [P.san], "body_tcat": [P.body_tcat],
              "part_proj": list(P.part_proj.values()),
              "tcn_views": [b.tcn for b in P.branches.values() if b.tcn is not None],
              "view_tcat": [b.view_tcat for b in P.branches.values()] + [b.latent_head for b in P.branches.values()],
              "full_tcat": [b.full_tcat for b in P.branches.values() if b.full_tcat is not None],
              "token_heads": [b.heads for b in P.branches.values()]}
    spent, remove_hooks = time_modules(groups)
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], 3e-4)
    rows = []
    was = model.training
    model.train()
    try:
        for r in range(repeats + 1):  # the first is a warm-up
            spent.clear()
            t0 = time.perf_counter()
            toks, _ = model.targets(batch["features"])
            t1 = time.perf_counter()
            cached = {**batch, **{f"tokens/{p}/{i}": q for p, qs in toks.items() for i, q in enumerate(qs)}}
            out = model.loss(cached)
            t2 = time.perf_counter()
            opt.zero_grad()
            out.total.backward()
            t3 = time.perf_counter()
            opt.step()
            t4 = time.perf_counter()
            row = {"targets": t1 - t0, **dict(spent), "forward_total": t2 - t1, "backward": t3 - t2,
                   "optimizer": t4 - t3, "step_total": t4 - t0}
            if r:
                rows.append(row)
    finally:
        remove_hooks()
        model.train(was)
    return {k: round(statistics.median(r[k] for r in rows) * 1e3, 1) for k in rows[0]}
