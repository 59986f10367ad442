"""The token predictor (Eq. 8-17): shapes, ablation switches, losses, training."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from m3g_lite.attention import SAN, TCAT, MultiGranularPositions, sinusoidal, token_times
from m3g_lite.errors import DataError
from m3g_lite.fusion import AudioTextFusion
from m3g_lite.bundle import M3G
from m3g_lite.predictor import (CoarseToFineHeads, MultiGranularTCN, PredictorConfig, TokenPredictor, hint_dim, mean_views)
from m3g_lite.part_tokenizers import PartTokenizers, part_config
from m3g_lite.tokenizer import token_lengths
from m3g_lite.train import TrainConfig, train

torch.set_num_threads(1)

SMALL = PredictorConfig(width=16, heads=2, ff=32, tcn_hidden=8, granularities=3, codebook_size=16, latent_dim=8,
                        speakers=(1, 2))


def small_tokenizers(G: int = 3) -> PartTokenizers:
    torch.manual_seed(0)
    return PartTokenizers(lambda p: part_config(p, hidden=8, latent_dim=8, codebook_size=16, granularities=G))


def inputs(B: int, T: int, c: PredictorConfig = SMALL, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {"audio": torch.randn(B, T, 2, generator=g), "words": torch.randn(B, T, c.word_dim, generator=g),
            "speaker": torch.zeros(B, dtype=torch.int64), "hints": torch.randn(B, T, hint_dim(), generator=g)}


def motion_batch(B: int = 4, T: int = 32, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    feats = torch.randn(B, T, 437, generator=g) * 0.1
    feats[..., :330] += torch.tensor([1.0, 0, 0, 0, 1, 0]).repeat(55)  # near-identity rotations
    return {"features": feats, "audio": torch.rand(B, T, 2, generator=g),
            "words": torch.randint(0, 50, (B, T), generator=g), "speaker": torch.tensor([1, 2] * (B // 2))}


# ---- components -----------------------------------------------------------------------------

@pytest.mark.parametrize("T", [1, 5, 64])
def test_fusion_shapes_and_alpha_range(T):
    f = AudioTextFusion(2, 50, 16)
    with torch.no_grad():
        out = f(torch.randn(3, T, 2), torch.randn(3, T, 50))
    assert out.fused.shape == out.alpha.shape == (3, T, 16)
    assert float(out.alpha.min()) >= 0 and float(out.alpha.max()) <= 1
    # Eq. 8 literally: f = alpha r + (1 - alpha) c
    assert torch.allclose(out.fused, out.alpha * out.rhythm + (1 - out.alpha) * out.content, atol=1e-6)


def test_fusion_without_text_is_audio_only():
    f = AudioTextFusion(2, 50, 16, use_text=False)
    a = torch.randn(2, 10, 2)
    out1, out2 = f(a, torch.randn(2, 10, 50)), f(a, None)
    assert torch.equal(out1.alpha, torch.ones_like(out1.alpha)) and torch.equal(out1.fused, out2.fused)


def test_attention_blocks_shapes():
    x, m = torch.randn(2, 7, 16), torch.randn(2, 11, 16)
    assert SAN(16, 2, 32, layers=2)(x).shape == (2, 7, 16)
    assert TCAT(16, 2, 32)(x, m).shape == (2, 7, 16)
    assert sinusoidal(torch.arange(5), 15).shape == (5, 15)
    assert token_times(3, 4).tolist() == [1.5, 5.5, 9.5]  # centres of frames 0-3, 4-7, 8-11
    pos = MultiGranularPositions(16, 3)
    series = [torch.randn(2, n, 16) for n in (8, 4, 2)]
    cat = pos(series)
    assert cat.shape == (2, 14, 16) and [s.shape[1] for s in pos.split(cat, [8, 4, 2])] == [8, 4, 2]


def test_mean_views_average_their_frames():
    h = torch.arange(8.0).reshape(1, 8, 1).expand(1, 8, 3)
    views = mean_views(h, 3)
    assert [v.shape[1] for v in views] == [8, 4, 2]
    assert views[1][0, :, 0].tolist() == [0.5, 2.5, 4.5, 6.5]  # Eq. 11: mean of 2 consecutive frames
    assert views[2][0, :, 0].tolist() == [1.5, 5.5]


def test_tcn_views_and_heads_lengths():
    views = MultiGranularTCN(16, 8, 3)(torch.randn(2, 16, 16))
    assert [tuple(v.shape) for v in views] == [(2, 16, 16), (2, 8, 16), (2, 4, 16)]
    for mode in ("soft", "chosen"):
        logits, chosen = CoarseToFineHeads(16, 10, 3, mode)([torch.randn(2, n, 16) for n in (7, 4, 2)])  # odd finest
        assert [tuple(lg.shape) for lg in logits] == [(2, 7, 10), (2, 4, 10), (2, 2, 10)]
        assert (chosen is None) == (mode == "soft")


def test_coarse_to_fine_uses_the_coarser_prediction():
    heads = CoarseToFineHeads(16, 10, 2)
    fine, coarse = torch.randn(1, 4, 16), torch.randn(1, 2, 16)
    a = heads([fine, coarse])[0][0]
    b = heads([fine, coarse + 1.0])[0][0]  # only the coarse series changed
    assert not torch.allclose(a, b)  # ... and the finer scores moved: q_i depends on q_{i+1} (Eq. 16)


def test_chosen_coarse_input_sees_the_token_chosen_above_and_only_it():
    torch.manual_seed(0)
    heads = CoarseToFineHeads(16, 10, 3, "chosen")
    series = [torch.randn(2, n, 16) for n in (8, 4, 2)]
    tokens = [torch.randint(0, 10, (2, n)) for n in (8, 4, 2)]
    logits, chosen = heads(series, tokens)  # teacher forcing
    assert all(torch.equal(c, t) for c, t in zip(chosen, tokens))
    up = heads.coarse[0].weight.t()[tokens[1]].repeat_interleave(2, dim=1)  # the 2-frame tokens' rows
    assert torch.allclose(logits[0], heads.heads[0](series[0] + up))
    # the finest scores depend on the token above, not on how confident the coarser head was
    other = [tokens[0], (tokens[1] + 1) % 10, tokens[2]]
    assert not torch.allclose(heads(series, other)[0][0], logits[0])
    assert torch.allclose(heads([series[0], series[1], series[2] + 5.0], tokens)[0][0], logits[0])
    # generation: choose is called coarse to fine, and each head sees what was chosen above it
    calls = []

    def choose(lg, i):
        calls.append(i)
        return lg.argmin(-1)  # any rule: the next head must see *its* result
    logits_g, chosen_g = heads(series, choose=choose)
    assert calls == [2, 1, 0]
    assert all(torch.equal(c, lg.argmin(-1)) for c, lg in zip(chosen_g, logits_g))
    assert torch.allclose(logits_g[0], heads(series, chosen_g)[0][0])  # = teacher-forced on those tokens
    greedy = heads(series)[1]  # no tokens, no rule: argmax coarse to fine
    assert all(torch.equal(c, lg.argmax(-1)) for c, lg in zip(greedy, heads(series, greedy)[0]))
    with pytest.raises(ValueError, match="coarse_input must be"):
        PredictorConfig(coarse_input="mean")


@pytest.mark.parametrize("T", [4, 13, 32, 37])
def test_predictor_shapes_for_several_lengths(T):
    torch.manual_seed(0)
    model = TokenPredictor(SMALL).eval()
    out = model(**inputs(2, T))
    N = token_lengths(T, 3)
    for p in SMALL.parts:
        assert [tuple(x.shape) for x in out.logits[p]] == [(2, n, 16) for n in N]
        assert [tuple(x.shape) for x in out.latents[p]] == [(2, n, 8) for n in N]
    assert out.alpha_body.shape == (2, T, 16)


# ---- ablation switches: each changes what it names, and only that -------------------------------

def _names(cfg):
    torch.manual_seed(0)
    return {n: tuple(p.shape) for n, p in TokenPredictor(cfg).named_parameters()}


ABLATED = {
    "use_text": ("fusion_face.text", "fusion_face.mlp", "fusion_body.text", "fusion_body.mlp"),
    "use_tcn_view": tuple(f"branches.{p}.tcn" for p in SMALL.parts),
    "use_full_body": tuple(f"branches.{p}.full_tcat" for p in ("upper", "hands", "lower")) + ("full_pos",),
}


@pytest.mark.parametrize("switch", sorted(ABLATED))
def test_ablation_removes_exactly_its_modules(switch):
    full, ablated = _names(SMALL), _names(dataclasses.replace(SMALL, **{switch: False}))
    gone = set(full) - set(ablated)
    assert gone and all(n.startswith(ABLATED[switch]) for n in gone)
    assert set(ablated) <= set(full) and all(full[n] == ablated[n] for n in ablated)


def test_no_separate_latents_shares_one_projection():
    full, ablated = _names(SMALL), _names(dataclasses.replace(SMALL, separate_body_latents=False))
    assert {n.split(".")[1] for n in full if n.startswith("part_proj")} == {"upper", "hands", "lower"}
    assert {n.split(".")[1] for n in ablated if n.startswith("part_proj")} == {"shared"}
    assert set(ablated) - set(full) == {n for n in ablated if n.startswith("part_proj.shared")}


def test_without_text_words_do_not_matter_and_with_text_they_do():
    x = inputs(1, 16)
    y = {**x, "words": torch.randn_like(x["words"])}
    for use_text, same in ((False, True), (True, False)):
        torch.manual_seed(0)
        model = TokenPredictor(dataclasses.replace(SMALL, use_text=use_text)).eval()
        a, b = model(**x).logits["upper"][0], model(**y).logits["upper"][0]
        assert torch.allclose(a, b) == same


def test_full_body_latent_couples_the_parts():
    """With Eq. 15 the upper body's tokens depend on the hands' branch; without it they do not."""
    x = inputs(1, 16)
    for use_full, coupled in ((True, True), (False, False)):
        torch.manual_seed(0)
        model = TokenPredictor(dataclasses.replace(SMALL, use_full_body=use_full)).eval()
        a = model(**x).logits["upper"][0]
        with torch.no_grad():
            for p in model.part_proj["hands"].parameters():
                p.add_(1.0)
        b = model(**x).logits["upper"][0]
        assert (not torch.allclose(a, b)) == coupled


def test_without_tcn_view_the_views_are_the_means():
    torch.manual_seed(0)
    model = TokenPredictor(dataclasses.replace(SMALL, use_tcn_view=False))
    assert all(b.tcn is None for b in model.branches.values())
    assert model(**inputs(1, 8)).logits["face"][0].shape == (1, 8, 16)


# ---- the bundle: targets, losses, training ------------------------------------------------------

def small_m3g(**cfg) -> M3G:
    tok = small_tokenizers()
    torch.manual_seed(0)
    return M3G(tok, dataclasses.replace(SMALL, **cfg), word_table=np.random.default_rng(0).normal(size=(60, 50)))


def test_bundle_takes_sizes_from_the_tokenizers():
    model = small_m3g()
    c = model.config.predictor
    assert (c.granularities, c.codebook_size, c.latent_dim, c.vocab_size) == (3, 16, 8, 60)
    assert not any(p.requires_grad for p in model.tokenizers.parameters())
    model.train()
    assert not model.tokenizers.training  # frozen tokenizers stay in eval mode


def test_loss_terms_and_cached_tokens_agree():
    model = small_m3g().eval()
    batch = motion_batch()
    out = model.loss(batch)
    assert torch.isfinite(out.total)
    assert {"upper/ce", "upper/mse", "upper/acc_0", "face/acc_2"} <= set(out.terms)
    toks, _ = model.targets(batch["features"])
    cached = {**batch, **{f"tokens/{p}/{i}": q for p, qs in toks.items() for i, q in enumerate(qs)}}
    assert torch.allclose(model.loss(cached).total, out.total, atol=1e-5)


def test_unknown_speaker_is_a_clear_error():
    from m3g_lite.errors import DataError

    model = small_m3g()
    batch = {**motion_batch(), "speaker": torch.tensor([1, 7, 1, 2])}
    with pytest.raises(DataError, match=r"speaker 7.*\[1, 2\]|\[1, 2\].*speaker 7"):
        model.loss(batch)


def test_losses_decrease_on_a_tiny_overfit_run():
    model = small_m3g()
    batch = motion_batch(B=4, T=32)
    items = [{k: (v[b] if torch.is_tensor(v) else v) for k, v in batch.items()} for b in range(4)]
    res = train(model, items, cfg=TrainConfig(steps=40, batch_size=4, log_every=10, threads=1, lr=3e-3),
                progress=False)
    first, last = res.history[0], res.history[-1]
    assert last["loss"] < 0.7 * first["loss"]
    assert last["upper/ce"] < first["upper/ce"] and last["upper/mse"] < first["upper/mse"]


# ---- named deviations (m3g_lite.stage2.DEVIATIONS): off by default, each changes what it names -------

def test_frame_audio_adds_one_module_and_a_frame_local_path():
    full, dev = _names(SMALL), _names(dataclasses.replace(SMALL, body_audio="attention+frame"))
    assert set(dev) - set(full) == {"body_frame.weight", "body_frame.bias"} and set(full) <= set(dev)
    x = inputs(1, 16)
    y = {**x, "audio": x["audio"].clone()}
    y["audio"][0, 12:] += 3.0  # change the audio of frames 12.. only
    for body_audio, hears in (("attention", False), ("attention+frame", True)):
        torch.manual_seed(0)
        model = TokenPredictor(dataclasses.replace(SMALL, body_audio=body_audio)).eval()
        with torch.no_grad():
            for p in model.body_tcat.parameters():  # cut Eq. 9's attention path from the audio
                p.zero_()
            a, b = model(**x).logits["upper"][0], model(**y).logits["upper"][0]
        assert (not torch.allclose(a, b)) == hears


def test_seed_dropout_drops_seeds_in_training_only():
    model = small_m3g(seed_dropout=1.0)
    batch = motion_batch()
    model.train()
    assert torch.count_nonzero(model.inputs(batch)["hints"]) == 0  # every window: no seed, mask channel 0
    model.eval()
    hints = model.inputs(batch)["hints"]
    assert torch.all(hints[:, :SMALL.seed_frames, -1] == 1) and torch.all(hints[:, SMALL.seed_frames:] == 0)
    with pytest.raises(ValueError, match="seed_dropout"):
        PredictorConfig(seed_dropout=1.5)
    with pytest.raises(ValueError, match="body_audio"):
        PredictorConfig(body_audio="frame")


def test_scheduled_sampling_mixes_the_models_own_coarse_tokens_in_training_only():
    from m3g_lite.generate import DEFAULT_TEMPERATURE
    from m3g_lite.predictor import SAMPLE_TEMPERATURE

    assert SAMPLE_TEMPERATURE == DEFAULT_TEMPERATURE  # training draws what generation would draw
    torch.manual_seed(0)
    series = [torch.randn(32, n, 16) for n in (64, 32, 16)]
    tokens = [torch.randint(0, 10, (32, n)) for n in (64, 32, 16)]
    heads = CoarseToFineHeads(16, 10, 3, "chosen", sampled_share=0.5).train()
    _, chosen = heads(series, tokens)
    assert torch.equal(chosen[0], tokens[0])  # the finest conditions nothing below it: never replaced
    for c, t in zip(chosen[1:], tokens[1:]):
        share = (c != t).float().mean().item()  # replaced (half) and then different from the truth (~9 in 10)
        assert 0.35 < share < 0.55
    heads.eval()  # evaluation and generation: teacher forcing stays exact
    assert all(torch.equal(c, t) for c, t in zip(heads(series, tokens)[1], tokens))
    none = CoarseToFineHeads(16, 10, 3, "chosen").train()
    assert all(torch.equal(c, t) for c, t in zip(none(series, tokens)[1], tokens))
    with pytest.raises(ValueError, match="needs coarse_input='chosen'"):
        PredictorConfig(scheduled_sampling=0.3)
    with pytest.raises(ValueError, match="must be in"):
        PredictorConfig(coarse_input="chosen", scheduled_sampling=1.5)


def test_band_audio_reads_five_columns_and_the_paper_reading_two():
    batch = motion_batch()
    g = torch.Generator().manual_seed(1)
    five = {**batch, "audio": torch.rand(4, 32, 5, generator=g)}
    louder = {**five, "audio": five["audio"] + torch.tensor([0, 0, 1.0, 1.0, 1.0])}  # only the band columns move
    with torch.no_grad():
        for dim, hears in ((2, False), (5, True)):
            model = small_m3g(audio_dim=dim).eval()
            a, b = model(five).logits["upper"][0], model(louder).logits["upper"][0]
            assert (not torch.allclose(a, b)) == hears, dim
        with pytest.raises(DataError, match="5 feature columns"):
            small_m3g(audio_dim=5)(batch)  # (B, T, 2) audio for a model that reads 5
    with pytest.raises(ValueError, match="audio_dim"):
        PredictorConfig(audio_dim=3)


def test_generated_seeds_come_from_the_window_before_in_training_only():
    O = SMALL.seed_frames
    batch = motion_batch()
    before = motion_batch(seed=7)
    batch.update({f"before/{k}": before[k] for k in ("features", "audio", "words")})
    batch["before/ok"] = torch.tensor([1.0, 0.0, 1.0, 0.0])
    for coarse in ("soft", "chosen"):
        model = small_m3g(generated_seeds=1.0, coarse_input=coarse)
        truth = model.hints(model.body_features(batch["features"]), O)
        model.train()
        torch.manual_seed(0)
        hints = model.inputs(batch)["hints"]
        assert torch.equal(hints[[1, 3]], truth[[1, 3]])  # no window before: the ground-truth seed stays
        assert not torch.allclose(hints[[0, 2], :O, :-1], truth[[0, 2], :O, :-1])
        assert torch.equal(hints[..., -1], truth[..., -1]) and torch.count_nonzero(hints[:, O:]) == 0
        # the generated seed depends on the window before, not on this window's own frames
        other = {**batch, "features": batch["features"] + 1.0}
        torch.manual_seed(0)
        assert torch.equal(model.inputs(other)["hints"][[0, 2], :O], hints[[0, 2], :O])
        model.eval()
        assert torch.equal(model.inputs(batch)["hints"], truth)  # evaluation and generation: untouched
    off = small_m3g().train()
    torch.manual_seed(0)
    assert torch.equal(off.inputs(batch)["hints"], off.hints(off.body_features(batch["features"]), O))
    with pytest.raises(ValueError, match="generated_seeds"):
        PredictorConfig(generated_seeds=-0.1)


def test_cached_positions_serve_generation_then_training():
    """The time encodings are cached; one made during generation (inference mode) must still train."""
    from m3g_lite.attention import _positions, sinusoidal, token_positions, token_times

    _positions.cache_clear()
    with torch.inference_mode():
        first = token_positions(24, 2, 16)
    assert torch.equal(first, sinusoidal(token_times(24, 2), 16))
    x = torch.randn(1, 24, 16, requires_grad=True)
    (x + token_positions(24, 2, 16)[None]).square().sum().backward()  # no "inference tensor" error
    assert x.grad is not None and token_positions(24, 2, 16) is first
