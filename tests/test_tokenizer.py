"""The MGVQ-VAE (m3g_lite.tokenizer) and its temporal convolutions (m3g_lite.tcn): shapes, Eq. 5-7, switches."""
import dataclasses
import math

import numpy as np
import pytest
import torch
from torch import nn

from m3g_lite import tcn
from m3g_lite.motion import FEATURE_DIM, Motion, PART_DIMS
from m3g_lite.rotations import axis_angle_to_rot6d
from m3g_lite.part_tokenizers import PART_NAMES, PartTokenizers, part_config, vqvae_part_config
from m3g_lite.tokenizer import MGVQVAE, VQVAE, TokenizerConfig, geodesic_loss
from m3g_lite.checkpoint import load_checkpoint, save_checkpoint
from m3g_lite.train import TrainConfig, train

# A tiny tokenizer: every test runs in well under a second on 2 CPU cores.
TINY = dict(hidden=16, latent_dim=8, codebook_size=32, n_res=1)


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def tiny(G=4, **kw) -> TokenizerConfig:
    return TokenizerConfig(granularities=G, **{**TINY, **kw})


def smooth_rot6d(n, T, n_joints=13, seed=0, n_latent=3):
    """(n, T, 6 n_joints) float32 Rot6D of smooth motion: a few sinusoids mixed into every joint angle.

    Like real motion, the joints move together (a few latent signals), so a
    small codebook can learn it in a few hundred steps.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(T)[None, :, None] / 30.0  # seconds
    freq = rng.uniform(0.3, 1.5, (n, 1, n_latent))
    phase = rng.uniform(0, 2 * np.pi, (n, 1, n_latent))
    z = np.sin(2 * np.pi * freq * t + phase)  # (n, T, n_latent)
    mix = rng.normal(0, 0.35, (n_latent, n_joints * 3))
    aa = (z @ mix).reshape(n, T, n_joints, 3) + rng.normal(0, 0.1, (1, 1, n_joints, 3))
    return axis_angle_to_rot6d(aa).reshape(n, T, n_joints * 6).astype(np.float32)


def smooth_motion(T=70, seed=0) -> Motion:
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / 30.0
    poses = 0.2 * np.sin(2 * np.pi * rng.uniform(0.3, 1.0, (1, 165)) * t + rng.uniform(0, 6, (1, 165)))
    expr = 0.2 * np.sin(2 * np.pi * 0.5 * t + rng.uniform(0, 6, (1, 100)))
    trans = np.concatenate([0.1 * t, 0.0 * t + 0.02 * np.sin(t), -0.05 * t], axis=1)
    return Motion(poses, expr, trans)


# ---- tcn.py -----------------------------------------------------------------------------------

@pytest.mark.parametrize("k,stride,pad", [(1, 1, 0), (3, 1, 1), (4, 2, 1), (7, 3, 2)])
def test_scaled_conv_is_plain_conv_divided_by_kernel_size(k, stride, pad):
    torch.manual_seed(0)
    x = torch.randn(2, 5, 24)  # (B, C, T)
    scaled = tcn.ScaledConv1d(5, 6, k, stride=stride, padding=pad, scaled=True)
    plain = nn.Conv1d(5, 6, k, stride=stride, padding=pad)
    plain.load_state_dict(scaled.state_dict())
    torch.testing.assert_close(scaled(x), plain(x) / k)  # Eq. 6, bias included
    scaled.scaled = False
    torch.testing.assert_close(scaled(x), plain(x))  # the "Unscaled" ablation is a plain conv

    tscaled = tcn.ScaledConvTranspose1d(5, 6, k, stride=stride, padding=pad, scaled=True)
    tplain = nn.ConvTranspose1d(5, 6, k, stride=stride, padding=pad)
    tplain.load_state_dict(tscaled.state_dict())
    torch.testing.assert_close(tscaled(x), tplain(x) / k)


@pytest.mark.parametrize("i", [0, 1, 2, 3])
def test_encoder_and_decoders_lengths_and_receptive_field(i, monkeypatch):
    # ReLU as identity: the nets become linear, so "depends on" is exactly "has a nonzero Jacobian".
    monkeypatch.setattr(nn.ReLU, "forward", lambda self, x: x)
    torch.manual_seed(0)
    T, s = 160, 2 ** i
    enc = tcn.TCNEncoder(3, 8, 5, i, scaled=True, n_res=2).double()
    x = torch.randn(1, T, 3, dtype=torch.double, requires_grad=True)
    z = enc(x)
    assert z.shape == (1, T // s, 5)
    n = z.shape[1] // 2
    z[0, n].sum().backward()
    seen = (x.grad[0].abs().sum(-1) > 0).nonzero()[:, 0]
    assert int(seen.max() - seen.min() + 1) == tcn.receptive_field(i, n_res=2)
    for Decoder in (tcn.TransTCNDecoder, tcn.TCNDecoder):
        dec = Decoder(5, 8, 3, i, scaled=True, n_res=2).double()
        q = torch.randn(1, T // s, 5, dtype=torch.double)
        assert dec(q).shape == (1, T, 3)
        nudged = q.clone()
        nudged[0, n] += torch.randn(5, dtype=torch.double)  # the net is affine: the change shows the reach
        reached = ((dec(nudged) - dec(q))[0].abs().sum(-1) > 1e-12).nonzero()[:, 0]
        # Eq. 5: a decoder's token reaches as many frames as the encoder's token saw.
        assert int(reached.max() - reached.min() + 1) == tcn.receptive_field(i, n_res=2)


def test_encoder_refuses_lengths_it_cannot_halve():
    with pytest.raises(ValueError, match="multiple of 4"):
        tcn.TCNEncoder(3, 8, 5, 2)(torch.zeros(1, 10, 3))


# ---- MGVQVAE: shapes ----------------------------------------------------------------------------

@pytest.mark.parametrize("G", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("T", [64, 61, 17, 8, 1])
def test_shapes_for_any_length(G, T):
    torch.manual_seed(0)
    model = MGVQVAE(tiny(G)).eval()
    x = torch.randn(2, T, 78)
    out = model(x)
    want = [math.ceil(T / 2 ** i) for i in range(G)]
    assert out.recon.shape == x.shape  # padded inside, cropped back: never truncated
    assert [ix.shape for ix in out.indices] == [(2, n) for n in want]
    assert [f.shape for f in out.latents] == [(2, n, 8) for n in want]
    assert [f.shape for f in out.quantized] == [(2, n, 8) for n in want]
    assert len(out.per_granularity) == len(out.perplexity) == G
    tokens = model.encode(x)
    assert [t.shape for t in tokens] == [(2, n) for n in want]
    assert all(t.dtype == torch.int64 and 0 <= int(t.min()) and int(t.max()) < 32 for t in tokens)
    torch.testing.assert_close(model.decode(tokens), out.recon)  # decode(encode(x)) is forward's recon


def test_decode_rejects_series_that_do_not_fit():
    model = MGVQVAE(tiny(3)).eval()
    tokens = model.encode(torch.randn(1, 20, 78))
    with pytest.raises(ValueError, match="ceil"):
        model.decode([tokens[0], tokens[1][:, :-1], tokens[2]])
    with pytest.raises(ValueError, match="3 token series"):
        model.decode(tokens[:2])


def test_granularity_reconstructions_sum_and_decode_alone():
    torch.manual_seed(0)
    model = MGVQVAE(tiny(4)).eval()
    x = torch.randn(3, 40, 78)
    out = model(x)
    torch.testing.assert_close(sum(out.per_granularity), out.recon)  # Eq. 5
    tokens = model.encode(x)
    for i in range(4):
        torch.testing.assert_close(model.decode(tokens, only=i), out.per_granularity[i], atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(sum(model.decode(tokens, only=i) for i in range(4)), model.decode(tokens),
                               atol=1e-6, rtol=1e-5)


def test_one_shared_codebook():
    model = MGVQVAE(tiny(4))
    assert sum(isinstance(m, type(model.quantizer)) for m in model.modules()) == 1
    assert model.quantizer.codebook.shape == (32, 8)


def test_vqvae_is_one_token_per_frame_tcn_unscaled():
    torch.manual_seed(0)
    model = VQVAE(tiny(4, scaled=True, decoder="transtcn")).eval()
    c = model.config
    assert (c.granularities, c.decoder, c.scaled) == (1, "tcn", False)  # the three baseline fields
    assert (c.hidden, c.latent_dim, c.codebook_size) == (16, 8, 32)  # everything else kept
    tokens = model.encode(torch.randn(2, 37, 78))
    assert [t.shape for t in tokens] == [(2, 37)]
    assert isinstance(model.decoders[0], tcn.TCNDecoder)
    assert not any(m.scaled for m in model.modules() if isinstance(m, tcn.ScaledConv1d))
    assert vqvae_part_config("hands") == dataclasses.replace(part_config("hands"), granularities=1,
                                                             decoder="tcn", scaled=False)


# ---- ablation switches change exactly the named structure ----------------------------------------

def _structure(model):
    return {name: (type(m).__name__, tuple(p.shape for p in m.parameters(recurse=False)))
            for name, m in model.named_modules()}


def test_decoder_switch_changes_only_the_upsampling_stages():
    a, b = _structure(MGVQVAE(tiny(3, decoder="transtcn"))), _structure(MGVQVAE(tiny(3, decoder="tcn")))
    changed = {n for n in a.keys() | b.keys() if a.get(n) != b.get(n)}
    # The decoder classes, and inside them only the upsampling stages (decoder 0 has none).
    assert changed - {"decoders.0", "decoders.1", "decoders.2"}
    assert all(n.startswith(("decoders.1.up", "decoders.2.up")) for n in changed - {"decoders.0", "decoders.1", "decoders.2"})
    assert a["decoders.1.up.0.1"] == ("ScaledConvTranspose1d", ((16, 16, 4), (16,)))  # kernel 4, stride 2
    assert b["decoders.1.up.0.0"][0] == "Upsample" and b["decoders.1.up.0.1"] == ("ScaledConv1d", ((16, 16, 3), (16,)))
    assert a["decoders.0"][0] == "TransTCNDecoder" and b["decoders.0"][0] == "TCNDecoder"
    assert a["decoders.0.out"] == b["decoders.0.out"]


def test_scaled_switch_changes_no_parameter_only_the_division():
    on, off = MGVQVAE(tiny(3, scaled=True)), MGVQVAE(tiny(3, scaled=False))
    assert _structure(on) == _structure(off)
    convs = lambda m: [c.scaled for c in m.modules() if isinstance(c, (tcn.ScaledConv1d, tcn.ScaledConvTranspose1d))]
    assert all(convs(on)) and not any(convs(off)) and len(convs(on)) == len(convs(off))


def test_granularity_switch_adds_one_encoder_and_one_decoder():
    three, four = _structure(MGVQVAE(tiny(3))), _structure(MGVQVAE(tiny(4)))
    assert set(three) < set(four)
    assert {n.split(".")[0] + "." + n.split(".")[1] for n in set(four) - set(three)} == {"encoders.3", "decoders.3"}
    assert all(three[n] == four[n] for n in three)


# ---- Eq. 7 ----------------------------------------------------------------------------------------

def test_geodesic_loss_zero_when_equal_positive_otherwise():
    x = torch.from_numpy(smooth_rot6d(2, 16))
    assert float(geodesic_loss(x, x)) < 1e-3  # acos clamped at 1 - eps: sqrt(2 eps) ~ 4e-4, not 0
    assert float(geodesic_loss(2.5 * x, x)) < 1e-3  # only the rotation counts, not the 6D scale
    assert float(geodesic_loss(x.flip(1), x)) > 0.05
    model = MGVQVAE(tiny(2, w_vel=0.0, w_acc=0.0, w_other=0.0))
    terms = model.loss({"features": x}).terms
    assert float(terms["rec"]) > 0.05 and set(terms) >= {"rec", "vel", "acc", "other", "vq", "usage",
                                                         "perplexity_1", "perplexity_2"}


def test_loss_refuses_whole_body_features_with_a_hint():
    with pytest.raises(ValueError, match="PartTokenizers"):
        MGVQVAE(tiny(2)).loss({"features": torch.zeros(1, 8, FEATURE_DIM)})


def test_gradients_reach_every_encoder_through_straight_through():
    torch.manual_seed(0)
    model = MGVQVAE(tiny(4))
    model.loss({"features": torch.from_numpy(smooth_rot6d(4, 32))}).total.backward()
    for i, enc in enumerate(model.encoders):
        grads = [p.grad for p in enc.parameters()]
        assert all(g is not None for g in grads), f"encoder {i}"
        assert sum(float(g.abs().sum()) for g in grads) > 0, f"encoder {i}"
        # The reconstruction (not only the commitment term) reaches it: its output layer gets a
        # gradient even with the commitment weight at 0.
    model.zero_grad()
    no_commit = MGVQVAE(tiny(4, commitment=0.0))
    no_commit.load_state_dict(model.state_dict())
    no_commit.loss({"features": torch.from_numpy(smooth_rot6d(4, 32))}).total.backward()
    assert all(float(e.out.weight.grad.abs().sum()) > 0 for e in no_commit.encoders)


def test_short_training_lowers_reconstruction_and_raises_usage():
    torch.manual_seed(0)
    model = MGVQVAE(tiny(4))  # the paper's G = 4, scaled, TransTCN, plain VQ (random codebook start)
    data = torch.from_numpy(smooth_rot6d(256, 64, seed=1))
    val = {"features": torch.from_numpy(smooth_rot6d(32, 64, seed=2))}

    def measure():
        model.eval()
        with torch.no_grad():
            t = model.loss(val).terms
        model.train()
        return float(t["rec"]), float(t["usage"])

    rec0, use0 = measure()
    opt = torch.optim.Adam(model.parameters(), 2e-3)
    g = torch.Generator().manual_seed(0)
    for _ in range(150):
        batch = {"features": data[torch.randint(0, len(data), (16,), generator=g)]}  # 16 windows of 64 frames
        out = model.loss(batch)
        opt.zero_grad()
        out.total.backward()
        opt.step()
    rec1, use1 = measure()
    assert rec1 < 0.7 * rec0, (rec0, rec1)
    assert use1 > use0, (use0, use1)


# ---- PartTokenizers ------------------------------------------------------------------------------

def _tiny_parts(part):
    return part_config(part, **TINY)


def test_part_tokenizers_round_trip_a_motion():
    torch.manual_seed(0)
    bundle = PartTokenizers(_tiny_parts)
    motion = smooth_motion(70)
    bundle.fit_stats([motion.to_features()])
    tokens = bundle.encode_motion(motion)
    assert set(tokens) == set(PART_NAMES)
    assert all([t.shape for t in tokens[p]] == [(70,), (35,), (18,), (9,)] for p in PART_NAMES)
    for only in (None, 2):
        back = bundle.reconstruct(motion, only=only)
        assert len(back) == 70
        assert back.poses.shape == (70, 55, 3) and back.expressions.shape == (70, 100) and back.trans.shape == (70, 3)
    np.testing.assert_allclose(back.trans[0, 0::2], motion.trans[0, 0::2], atol=1e-4)  # starts where the clip does
    decoded = bundle.decode_tokens(tokens)
    assert len(decoded) == 70 and bundle.training  # the Motion API restores the mode


def test_part_subset_keeps_the_other_parts_of_the_clip():
    bundle = PartTokenizers(_tiny_parts, parts=["upper"])
    motion = smooth_motion(24)
    back = bundle.reconstruct(motion)
    hands = list(range(25, 55))
    np.testing.assert_allclose(back.poses[:, hands], motion.poses[:, hands], atol=1e-4)
    np.testing.assert_allclose(back.trans, motion.trans, atol=1e-4)


def test_translation_is_velocity_inside_and_round_trips():
    bundle = PartTokenizers(_tiny_parts, parts=["lower"])
    motion = smooth_motion(30)
    feats = torch.from_numpy(motion.to_features())[None]  # (1, T, 437)
    bundle.fit_stats([feats[0].numpy()])
    x = bundle.to_model("lower", feats)
    lower = feats[..., torch.as_tensor(_lower_columns())]
    torch.testing.assert_close(x[..., :54], lower[..., :54])  # Rot6D untouched: mean 0, std 1
    back = bundle.from_model("lower", x, start_trans=feats[0, 0, 434:437])
    torch.testing.assert_close(back, lower, atol=1e-5, rtol=1e-5)
    raw_x = x[..., 54] * bundle.lower_std[54] + bundle.lower_mean[54]
    torch.testing.assert_close(raw_x[0, 1:], feats[0, 1:, 434] - feats[0, :-1, 434], atol=1e-6, rtol=1e-5)


def _lower_columns():
    from m3g_lite.part_tokenizers import _PART_COLUMNS
    return _PART_COLUMNS["lower"]


def test_fit_stats_leaves_rotations_unnormalised():
    bundle = PartTokenizers(_tiny_parts).fit_stats([smooth_motion(40, s).to_features() for s in range(2)])
    for p in PART_NAMES:
        rot = bundle[p].rot_idx
        assert float(getattr(bundle, f"{p}_mean")[rot].abs().max()) == 0.0
        assert float((getattr(bundle, f"{p}_std")[rot] - 1).abs().max()) == 0.0
    assert float(bundle.face_std[6:16].sub(1).abs().max()) > 0  # expressions are normalised
    assert bool(bundle.stats_fitted)


def test_bundle_trains_and_checkpoints_with_the_course_loop(tmp_path):
    torch.manual_seed(0)
    motion = smooth_motion(200)
    feats = motion.to_features()
    items = [{"features": feats[s:s + 32]} for s in range(0, 160, 10)]
    bundle = PartTokenizers(_tiny_parts, parts=["upper", "lower"]).fit_stats([feats])
    result = train(bundle, items, None, TrainConfig(steps=3, batch_size=4, log_every=1, threads=1), checkpoint=tmp_path / "t.pt",
                   progress=False)
    assert {"upper/rec", "lower/other", "lower/usage"} <= set(result.history[-1])
    again = PartTokenizers(_tiny_parts, parts=["upper", "lower"])
    load_checkpoint(tmp_path / "t.pt", again)
    torch.testing.assert_close(again.lower_std, bundle.lower_std)  # the statistics travel with the weights
    with pytest.raises(Exception, match="config"):
        load_checkpoint(tmp_path / "t.pt", PartTokenizers(lambda p: part_config(p, **{**TINY, "hidden": 8}),
                                                          parts=["upper", "lower"]))


def test_part_configs_fit_the_parts():
    for p in PART_NAMES:
        c = part_config(p)
        assert c.in_dim == PART_DIMS[p]
        assert c.rot_slices == ((0, {"face": 6, "upper": 78, "hands": 180, "lower": 54}[p]),)


# ---- Eq. 6's initialisation, constant channels, the translation path, old checkpoints ---------------

def test_compensated_scaled_conv_starts_as_its_unscaled_twin():
    x = torch.randn(2, 16, 20)
    for cls, k in ((tcn.ScaledConv1d, 3), (tcn.ScaledConv1d, 4), (tcn.ScaledConvTranspose1d, 4)):
        torch.manual_seed(0)
        plain = cls(16, 8, k, stride=2, padding=1, scaled=False)
        torch.manual_seed(0)
        comp = cls(16, 8, k, stride=2, padding=1, scaled=True, init="compensated")
        torch.manual_seed(0)
        literal = cls(16, 8, k, stride=2, padding=1, scaled=True, init="pytorch")
        assert torch.allclose(comp(x), plain(x), atol=1e-6), cls
        assert torch.allclose(literal(x) * k, plain(x), atol=1e-6)  # the literal reading starts ks times smaller
    with pytest.raises(ValueError, match="init must be one of"):
        tcn.ScaledConv1d(4, 4, 3, init="kaiming")


def test_compensated_step_keeps_eq6_forward_and_trains_as_the_unscaled_twin():
    """Under Adam a weight ks times larger given ks times the step moves its effective weight w / ks exactly
    as the unscaled conv's moves: the two stay one function up to Adam's eps (and float rounding)."""
    from m3g_lite.train import train

    x = torch.randn(2, 16, 20)
    torch.manual_seed(0)
    comp = tcn.ScaledConv1d(16, 8, 4, stride=2, padding=1, scaled=True, init="compensated")
    torch.manual_seed(0)
    step = tcn.ScaledConv1d(16, 8, 4, stride=2, padding=1, scaled=True, init="compensated-step")
    assert torch.equal(step(x), comp(x)) and torch.equal(step.weight, comp.weight)  # same forward, same start
    assert step.weight.lr_scale == step.bias.lr_scale == 4.0 and not hasattr(comp.weight, "lr_scale")

    class Fit(torch.nn.Module):  # one conv fitted to a fixed target: train()'s smallest model
        def __init__(self, conv):
            super().__init__()
            self.conv = conv

        def loss(self, batch):
            from m3g_lite.train import LossOutput
            err = ((self.conv(batch["x"]) - batch["y"]) ** 2).mean()
            return LossOutput(err, {})

    g = torch.Generator().manual_seed(1)
    data = [{"x": torch.randn(16, 20, generator=g).numpy(), "y": torch.randn(8, 10, generator=g).numpy()}
            for _ in range(8)]
    out = {}
    for name, init, scaled in (("unscaled", "pytorch", False), ("compensated", "compensated", True),
                               ("compensated-step", "compensated-step", True)):
        torch.manual_seed(0)
        model = Fit(tcn.ScaledConv1d(16, 8, 4, stride=2, padding=1, scaled=scaled, init=init))
        # no clipping: the global-norm clip (train()'s default) sees gradients ks times smaller and breaks the tie
        train(model, data, None, TrainConfig(steps=60, batch_size=4, lr=1e-2, log_every=60, grad_clip=None),
              progress=False)
        out[name] = model.conv(x).detach()
    assert torch.allclose(out["compensated-step"], out["unscaled"], atol=1e-4)
    assert (out["compensated"] - out["unscaled"]).abs().max() > 100 * (out["compensated-step"] - out["unscaled"]).abs().max()


def test_literal_eq6_shrinks_the_coarse_series_and_compensation_undoes_it():
    from m3g_lite.granularity import input_dependence

    x = torch.from_numpy(smooth_rot6d(8, 64))
    deps = {}
    for init in ("pytorch", "compensated"):
        torch.manual_seed(0)
        deps[init] = input_dependence(MGVQVAE(TokenizerConfig(scaled=True, scaled_init=init)), x)
    torch.manual_seed(0)
    unscaled = input_dependence(MGVQVAE(TokenizerConfig(scaled=False)), x)
    assert deps["pytorch"][3] < 0.1 * deps["compensated"][3]  # the 8-frame series starts as its biases
    assert np.allclose(deps["compensated"], unscaled, rtol=1e-4)  # starts as the unscaled network


def test_constant_channels_are_output_as_their_mean_and_left_out_of_the_loss():
    feats = [smooth_motion(70, seed=s).to_features() for s in range(3)]
    for f in feats:
        f[:, 340:] = 0.25  # expressions 10..99 never move in these clips
    tok = PartTokenizers(lambda p: part_config(p, **TINY), parts=("face",))
    tok.fit_stats(feats)
    keep = tok["face"].keep
    assert keep[:6].all() and keep[6:16].all() and not keep[16:].any()  # jaw Rot6D + 10 live expressions kept
    m = Motion.from_features(feats[0])
    rec = tok.reconstruct(m)
    assert np.allclose(rec.expressions[:, 10:], 0.25, atol=1e-6)  # exactly the constant, whatever the weights
    # The "other" term is the mean over the 10 live expression channels only.
    batch = {"features": torch.from_numpy(np.stack([f[:64] for f in feats]))}
    x = tok.to_model("face", batch["features"])
    tok.eval()  # (training mode would drop fine series at random and re-seed codes between the two calls)
    with torch.no_grad():
        y = tok["face"](x).recon
    want = (y[..., 6:16] - x[..., 6:16]).abs().mean()
    assert torch.isclose(tok["face"].loss({"features": x}).terms["other"], want, atol=1e-6)


def test_path_term_charges_integrated_velocity_errors_of_the_translation():
    cfg = part_config("lower", **TINY)
    assert cfg.path_slices == ((54, 55), (56, 57))  # translation x and z, as velocity
    model = MGVQVAE(cfg)
    x = torch.randn(2, 32, cfg.in_dim) * 0.1
    out = model.loss({"features": x}).terms
    assert out["path"] > 0
    assert MGVQVAE(part_config("upper", **TINY)).loss({"features": torch.randn(2, 32, 78)}).terms["path"] == 0
    with pytest.raises(ValueError, match="path_slices"):
        TokenizerConfig(path_slices=((70, 90),))


def test_loss_logs_usage_and_perplexity_per_series():
    terms = MGVQVAE(tiny(G=3)).loss({"features": torch.from_numpy(smooth_rot6d(4, 32))}).terms
    for s in (1, 2, 4):
        assert 0 < float(terms[f"usage_{s}"]) <= 1 and float(terms[f"perplexity_{s}"]) >= 1


def test_checkpoints_from_before_the_new_fields_still_load(tmp_path):
    from m3g_lite.stage1 import tokenizers_from_checkpoint
    from m3g_lite.checkpoint import _unpack

    tok = PartTokenizers(lambda p: part_config(p, scaled_init="pytorch", **TINY), parts=("upper", "lower"))
    path = tmp_path / "old.pt"
    save_checkpoint(path, tok, None, 0, [])
    ck = torch.load(path, weights_only=False)
    ck["model_state"], ck["version"] = _unpack(path, ck["model_state"]), 1  # version 1: a plain state dict
    for _, c in ck["model_config"]["parts"]:  # what a checkpoint written before these fields holds
        for field in ("scaled_init", "path_slices", "w_path"):
            c.pop(field)
    for key in [k for k in ck["model_state"] if k.endswith(".keep")]:
        del ck["model_state"][key]
    torch.save(ck, path)
    old = tokenizers_from_checkpoint(path)
    assert old["upper"].config.scaled_init == "pytorch" and old["lower"].config.path_slices == ()
    assert bool(old["upper"].keep.all())


def test_coarse_to_fine_dropout_trains_coarse_series_alone_and_only_in_training():
    torch.manual_seed(0)
    model = MGVQVAE(tiny(G=3, drop_fine=1.0))  # every window dropped, at a cut-off in 1..2
    x = torch.from_numpy(smooth_rot6d(64, 16))
    model.train()
    out = model(x)
    zero = [(y.abs().sum((1, 2)) == 0) for y in out.per_granularity]  # G x (B,) series i silent for window b
    assert bool(zero[0].all())  # the finest series is always below a cut-off of at least 1
    assert bool(zero[1].any()) and not bool(zero[1].all())  # cut-off 2 silences series 1 too, cut-off 1 does not
    assert not bool(zero[2].any())  # the coarsest series is never dropped
    model.eval()
    assert not any(bool((y.abs().sum((1, 2)) == 0).any()) for y in model(x).per_granularity)
    assert MGVQVAE(tiny(G=1, drop_fine=1.0)).train()(x[..., :78] if x.shape[-1] > 78 else x).recon.abs().sum() > 0


def test_a_new_decoder_is_one_class_and_one_registry_entry(monkeypatch):
    """tcn.DECODERS: a decoder class registered under a name is what TokenizerConfig.decoder picks."""
    from m3g_lite import tcn

    class Linear(tcn.TCNDecoder):  # a stand-in: any (B, N, D) -> (B, N 2^i, C) module with the same arguments
        pass

    monkeypatch.setitem(tcn.DECODERS, "linear", Linear)
    cfg = part_config("upper", hidden=8, latent_dim=8, codebook_size=16, granularities=3, decoder="linear")
    model = MGVQVAE(cfg)
    assert all(type(d) is Linear for d in model.decoders)
    x = torch.randn(2, 16, cfg.in_dim)
    assert model(x).recon.shape == x.shape
    with pytest.raises(ValueError, match="decoder must be one of"):
        part_config("upper", decoder="unknown")
