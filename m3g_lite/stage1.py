"""Stage 1 of M3G: training and loading the part tokenizers, on any BEAT2-layout folder.

A *variant* names one tokenizer row of the paper's tables (:data:`VARIANTS`):

    vqvae            the single-granular baseline (EMAGE-style VQ-VAE; Table 4 "VQ-VAE")
    mgvqvae          the shipped MGVQ-VAE (Eq. 2-5, 7: TransTCN decoders) with G granularities (Table 2 sweeps
                     G = 1..5); Eq. 6 off (the paper's "Unscaled" row), coarse-to-fine dropout on
    eq6-compensated  + Eq. 6's division, weights started x ks (Table 4 "MGVQ-VAE", repaired start)
    eq6-literal      + Eq. 6's division on PyTorch's default weights (Table 4 "MGVQ-VAE", read literally)
    plain-sum        without coarse-to-fine dropout: the G decoders trained only as a sum (Eq. 5 as written)
    tcn-decoder      a plain TCN decoder instead of TransTCN (Table 3 "w/o TransTCN"); every upper and hands
                     series lives in 5 of 5 seeds, but the predictor on it stops following the speech
    part-tuned       TransTCN everywhere, each body part with the recipe under which its series lived in 5 of 5
                     seeds when trained part by part (scripts/experiments/recipe_seeds.py): the upper body with Eq. 6, the
                     compensated start and Adam's step x ks ("compensated-step", no dropout), the hands with
                     heavier coarse-to-fine dropout (0.75); lower body and face as mgvqvae. A candidate, not
                     shipped (:data:`SHIPPED_VARIANT`); its rows were trained jointly (see below)
    part-recipes     each part with the recipe whose series lived in 5 of 5 seeds part by part, keeping the
                     margin: the upper body as part-tuned's (Eq. 6, compensated start, Adam's step x ks, no
                     dropout), the hands and the face with tcn-decoder's TCN decoders, the lower body as mgvqvae
    tuned-tcn-face   part-recipes with part-tuned's hands (TransTCN, coarse-to-fine dropout 0.75)

The codebook cures (k-means start, dead-code reset), the constant-channel mask and the translation
path term are in every variant, the VQ-VAE's included (m3g_lite.tokenizer.TokenizerConfig).

Training: each part's tokenizer trains on its own (:func:`train_parts`): its own seed, initial weights, data
order, dropout draws, optimizer and gradient clip, so a part comes out the same whichever parts train beside
it. ``joint=True`` trains the bundle as one model (the sum of the parts' losses, one clip on the global
gradient norm), as every tokenizer was trained before; there the face's and lower body's gradients (2-7x
the hands', scripts/experiments/bundle_coupling.py) set how far the global clip scales the hands' and upper
body's steps, in 99 % of steps. Measured downstream (scripts/experiments/reship_diagnosis.py's "real speech"
rows, notebook 04 section 5): the shipped predictor recipe follows a real reader's voice on the shipped bundle
(seed 1) more often than on any seed-0 bundle, trained jointly or part by part alike, so not for the rule;
over five draws of the shipped recipe (seeds 0-4, three predictors each) the draws differ no more than the
predictor's training seeds do (p = 0.09), and 4 of the 15 models clear issue 30's real-speech bar.

Data: windows of the folder's train split (64 frames, stride 20 as EMAGE), whole clips of its test
split (else val) for evaluation; a folder without such a split is cut in time instead
(:func:`m3g_lite.data.split_folder`). Comparing variants is :mod:`m3g_lite.experiments.ablate_tokenizer`'s.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import torch

from .data import HOLDOUT, Beat2Folder, Clip, Split, Windows, split_folder
from .errors import DataError
from .motion import Motion
from .part_tokenizers import LEGACY_FIELDS, PART_NAMES, PartTokenizers, part_config, vqvae_part_config
from .tokenizer import TokenizerConfig
from .checkpoint import fit_checkpoint, load_checkpoint, save_checkpoint
from .train import TrainConfig, TrainResult, load_or_train, train

__all__ = ["TOKENIZER_STEPS", "VARIANTS", "SHIPPED_VARIANT", "variant_config", "TokenizerData", "tokenizer_data",
           "train_tokenizers", "train_parts", "part_checkpoint", "load_or_train_tokenizers", "tokenizers_from_checkpoint", "tokenizers_from_config"]

TOKENIZER_STEPS = 1500  # the shipped tokenizers' recipe (scripts/recipes/train_checkpoints.sh); the CLI's default too
VARIANTS = ("vqvae", "mgvqvae", "eq6-compensated", "eq6-literal", "plain-sum", "tcn-decoder", "part-tuned",
            "part-recipes", "tuned-tcn-face")
_VARIANT_FIELDS = {"mgvqvae": {}, "eq6-compensated": dict(scaled=True, scaled_init="compensated"),
                   "eq6-literal": dict(scaled=True, scaled_init="pytorch"), "plain-sum": dict(drop_fine=0.0),
                   "tcn-decoder": dict(decoder="tcn"), "part-tuned": {}, "part-recipes": {},
                   "tuned-tcn-face": {}}
# variants whose parts differ: part -> its fields, on top of the variant's (the part-by-part recipe rows of
# results/recipe_seeds.jsonl that kept every series alive in 5 of 5 seeds: "compensated-step" upper JRMSE
# 0.085 +- 0.008 against the shipped recipe's 0.110 +- 0.007 x1e-2, "dropout-0.75" hands 0.160 +- 0.005 against
# 0.156 +- 0.004)
_UPPER_STEP = dict(scaled=True, scaled_init="compensated-step", drop_fine=0.0)
_PART_FIELDS = {"part-tuned": {"upper": _UPPER_STEP, "hands": dict(drop_fine=0.75)},
                # m3g_lite's choice: hands with TCN decoders, not part-tuned's dropout 0.75, whose weakest series
                # part by part was x1.052 (at the bar) where the TCN decoders' was x1.067 (val) / x1.093 (test)
                # the face with TCN decoders too: the predictor's face MSE on the held-out corpus was 3.46-3.48 x1e-3
                # on a bundle whose face decodes so, 3.53-3.63 on TransTCN faces (results/reship_diagnosis.jsonl),
                # against issue 30's bar of 20 % below the statue (3.57); the face has its own stream in the
                # predictor (Eq. 8), so its decoder leaves the body's timing alone. On part-recipes itself the face
                # came out 3.51-3.59 over training seeds 0-4: seeds 0, 3 and 4 short of the bar (notebook 04 section 5)
                "part-recipes": {"upper": _UPPER_STEP, "hands": dict(decoder="tcn"), "face": dict(decoder="tcn")},
                # part-recipes with part-tuned's TransTCN hands (dropout 0.75): does the hands' TCN decoder cost
                # the predictor real speech? (part-recipes' predictors followed 8 of 25 real recordings)
                "tuned-tcn-face": {"upper": _UPPER_STEP, "hands": dict(drop_fine=0.75), "face": dict(decoder="tcn")}}
# The variant checkpoints/tokenizer_mgvqvae.pt is (scripts/recipes/train_checkpoints.sh; the notebooks load it with it):
# the paper's TransTCN decoders, trained jointly (--joint), seed 1 by a selection rule. "tcn-decoder" keeps every
# upper and hands series alive in 5 of 5 seeds, but the shipped predictor trained on it stops following the
# speech (held-out Sync gap about 0 against the ground truth's 0.072; scripts/experiments/reship_diagnosis.py,
# notebook 04 section 5). "part-recipes" keeps them alive in 5 of 5 seeds (each part trained on its own, so its
# parts are recipe_seeds.py's runs) and the predictor on it follows the corpus's speech, but not a real reader's:
# at training seed 0 it passes 1 of 5 recordings of issue 30's real-speech test (at least 4 are needed; 8 of 25
# over seeds 0-4, against 13 of 15 for the shipped model's seeds 0-2), and its face is 19.5 % below the statue
# there (the bar: 20 %). So it is not shipped (scripts/experiments/reship_diagnosis.py, its "real speech" rows).
# Against all five draws of the shipped recipe it is not significantly worse on real speech (1.6 recordings a
# model against 2.67, p = 0.09), but no seed-0 model of either recipe can be counted on to clear that bar
# (4 of the shipped recipe's 15 models do, 0 of part-recipes' 5), so seed 0 with no rule cannot ship yet.
SHIPPED_VARIANT = "mgvqvae"


def variant_config(variant: str, part: str, granularities: int = 4, **overrides) -> TokenizerConfig:
    """The tokenizer config of one table row for one part."""
    if variant == "vqvae":
        return vqvae_part_config(part, **overrides)  # G = 1 by definition: one token per frame
    if variant not in _VARIANT_FIELDS:
        raise ValueError(f"unknown tokenizer variant {variant!r}; known: {', '.join(VARIANTS)}")
    fields = {**_VARIANT_FIELDS[variant], **_PART_FIELDS.get(variant, {}).get(part, {})}
    return part_config(part, granularities=granularities, **{**fields, **overrides})


@dataclasses.dataclass
class TokenizerData:
    train: Windows            # training windows, raw (un-normalised) 437-d features
    eval_motions: list[Motion]  # whole held-out clips
    eval_ids: list[str]
    how: str                  # what was held out, for the printed table


def _motion_clip(folder: Beat2Folder, clip_id: str) -> Clip:
    """Only the motion of a clip (tokenizers need no audio): fast, and no audio file required."""
    m = Motion.load(folder.paths(clip_id).npz)
    return Clip(clip_id, m, None, None, None, Beat2Folder._speaker(clip_id), split=folder.split_of.get(clip_id))


def tokenizer_data(root, length: int = 64, stride: int = 20, max_train_clips: int | None = None,
                   speakers: list[int] | None = None) -> TokenizerData:
    """Training windows and held-out clips of a BEAT2-layout folder (the rule: :func:`m3g_lite.data.split_folder`)."""
    folder = Beat2Folder(root)
    split = split_folder(folder, speakers)
    if not split.tails:
        train_ids = split.train[:max_train_clips]
        clips = [_motion_clip(folder, i) for i in train_ids]
        evals = [Motion.load(folder.paths(i).npz) for i in split.held_out]
        how = f"{len(train_ids)} train clips, {len(split.held_out)} held-out clips ({split.held_split} split)"
    else:  # no split to speak of: hold out the end of every clip
        clips, evals = [], []
        for i in split.held_out:
            c = _motion_clip(folder, i)
            cut = Split.cut(len(c.motion))
            clips.append(dataclasses.replace(c, motion=c.motion.slice(0, cut)))
            evals.append(c.motion.slice(cut, len(c.motion)))
        how = f"{len(split.held_out)} clips, last {HOLDOUT:.0%} of each held out"
    if not clips:
        raise DataError(root, "train_test_split.csv", "at least one clip" + (f" of speakers {speakers}" if speakers
                                                                             else ""), "none")
    return TokenizerData(Windows(clips, length=length, stride=stride), evals, list(split.held_out), how)


def train_tokenizers(data: TokenizerData, variant: str = SHIPPED_VARIANT, granularities: int = 4,
                     parts=PART_NAMES, cfg: TrainConfig = TrainConfig(steps=TOKENIZER_STEPS, batch_size=32),
                     checkpoint=None, progress=None, overrides=None,
                     joint: bool = False) -> tuple[PartTokenizers, TrainResult]:
    """Build one variant's part tokenizers, fit their normalisation on the training windows, train.

    ``overrides``: TokenizerConfig fields set for every part (e.g. ``{"hidden": 80}``). ``joint``: train the
    bundle as one model (the way before :func:`train_parts`; one part trains the same either way)."""
    torch.manual_seed(cfg.seed)
    tok = PartTokenizers(lambda p: variant_config(variant, p, granularities, **(overrides or {})), parts=parts)
    if joint or len(tok.parts) == 1:
        tok.fit_stats([c.motion.to_features() for c in data.train.clips])
        return tok, train(tok, data.train, None, cfg, checkpoint=checkpoint, progress=progress)
    return tok, train_parts(tok, data, cfg, checkpoint=checkpoint, progress=progress)  # it normalises each part


def part_checkpoint(checkpoint, part: str) -> Path:
    """Where :func:`train_parts` keeps one part's run while the bundle trains: beside the bundle's file."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(f"{checkpoint.stem}.{part}{checkpoint.suffix}")


def train_parts(bundle: PartTokenizers, data: TokenizerData, cfg: TrainConfig, checkpoint=None,
                progress=None) -> TrainResult:
    """Train each part of ``bundle`` on its own, in place: the part is built afresh after seeding torch with
    ``cfg.seed`` (as :func:`train_tokenizers` builds a bundle of that part alone), normalised on the training
    windows and trained with its own optimizer and gradient clip. So a part's weights do not depend on which
    other parts are in the bundle (tests/test_stage1.py), and a part trained alone
    (scripts/experiments/recipe_seeds.py) is the part a bundle ships.

    m3g_lite's choice, the paper being silent on how its part tokenizers train: one model over all parts
    couples them through the random stream (a part's initial weights and dropout draws depend on the parts
    built and drawn before it) and through the one clip on the global gradient norm, which the face's and the
    lower body's gradients trigger in 99 % of steps, scaling the other parts' steps by a factor they set.

    With ``checkpoint``, each part's run is kept (and resumed) in :func:`part_checkpoint` and removed once the
    bundle is saved there; a bundle already trained to ``cfg.steps`` there is loaded instead."""
    checkpoint = Path(checkpoint) if checkpoint is not None else None
    if checkpoint is not None and checkpoint.exists():
        ck = load_checkpoint(checkpoint, bundle)  # another model's file is refused, naming what differs (as train's)
        if ck.step < cfg.steps:  # only a joint run saves a bundle part-way: restarting it part by part would lose it
            raise DataError(checkpoint, "step", f"a bundle trained to {cfg.steps} steps, or none (each part resumes from "
                            "its own file; a bundle saved part-way was trained as one model: --joint resumes it)",
                            f"{ck.step} steps")
        bundle.eval()
        return TrainResult(list(ck.history), ck.step, 0.0, checkpoint)
    clips = [c.motion.to_features() for c in data.train.clips]
    results = {}
    for p, config in bundle.config.parts:
        torch.manual_seed(cfg.seed)
        one = PartTokenizers({p: config})
        one.fit_stats(clips)
        path = part_checkpoint(checkpoint, p) if checkpoint is not None else None
        results[p] = train(one, data.train, None, cfg, checkpoint=path, progress=progress)
        bundle.tokenizers[p].load_state_dict(one.tokenizers[p].state_dict())
        for stat in ("mean", "std"):
            getattr(bundle, f"{p}_{stat}").copy_(getattr(one, f"{p}_{stat}"))
    bundle.stats_fitted.fill_(True)
    history = _merge_histories([r.history for r in results.values()])
    step = min(r.steps_done for r in results.values())
    if checkpoint is not None:
        save_checkpoint(checkpoint, bundle, None, step, history, train_config=cfg)
        for p in results:
            part_checkpoint(checkpoint, p).unlink(missing_ok=True)
    bundle.eval()
    return TrainResult(history, step, sum(r.seconds for r in results.values()), checkpoint,
                       min(r.steps_run for r in results.values()))


def _merge_histories(histories: list[list[dict]]) -> list[dict]:
    """The parts' histories as one bundle's: per logged step, every part's terms ("upper/rec", ...) and the
    summed loss, as one joint run logs them."""
    merged: dict[int, dict] = {}
    for history in histories:
        for entry in history:
            row = merged.setdefault(entry["step"], {"step": entry["step"], "loss": 0.0})
            row["loss"] += entry["loss"]
            row.update({k: v for k, v in entry.items() if k not in ("step", "loss")})
    return [merged[s] for s in sorted(merged)]


def load_or_train_tokenizers(checkpoint, data: TokenizerData | None = None, variant: str = SHIPPED_VARIANT,
                             granularities: int = 4, parts=PART_NAMES,
                             cfg: TrainConfig = TrainConfig(steps=TOKENIZER_STEPS, batch_size=32)) -> PartTokenizers:
    """The notebooks' one call: the shipped tokenizer checkpoint if it fits, else train it (and save it).

    ``data`` is only needed when training; :func:`train_tokenizers` is what runs then.
    """
    def make():
        return PartTokenizers(lambda p: variant_config(variant, p, granularities), parts=parts)

    def fit(model):
        if data is None:
            raise ValueError(f"no usable checkpoint at {checkpoint} and no data given to train one")
        if len(model.parts) > 1:
            return train_parts(model, data, cfg, checkpoint=checkpoint)  # it normalises each part
        model.fit_stats([c.motion.to_features() for c in data.train.clips])
        return train(model, data.train, None, cfg, checkpoint=checkpoint, progress=None)

    model, _ = load_or_train(make, checkpoint, cfg=cfg, train_fn=fit)
    return model


def tokenizers_from_checkpoint(path) -> PartTokenizers:
    """Rebuild a :class:`PartTokenizers` from a checkpoint written by ``train-tokenizer`` (configs are stored in it)."""
    ck = load_checkpoint(path)
    if ck.model_class != "PartTokenizers" or not ck.model_config:
        raise DataError(path, "model_class", "a PartTokenizers checkpoint (python -m m3g_lite train-tokenizer)",
                        ck.model_class)
    tok = tokenizers_from_config(ck.model_config)
    fit_checkpoint(ck, tok)  # checks the config again and loads weights and statistics (the file read once)
    return tok.eval()


def tokenizers_from_config(model_config: dict) -> PartTokenizers:
    """An untrained :class:`PartTokenizers` of the shape a checkpoint's stored config describes."""
    fields = {f.name for f in dataclasses.fields(TokenizerConfig)}
    configs = {}
    for name, cfg in model_config["parts"]:
        # A field a checkpoint does not store was added later: the value such checkpoints were trained with.
        cfg = {**LEGACY_FIELDS, **{k: v for k, v in cfg.items() if k in fields}}
        for key in ("rot_slices", "path_slices"):  # JSON lists back to tuples
            if key in cfg:
                cfg[key] = tuple(tuple(r) for r in cfg[key])
        configs[name] = TokenizerConfig(**cfg)
    return PartTokenizers(configs)
