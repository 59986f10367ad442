"""The face read-out's per-channel gains (m3g_lite.face_readout): fitted within [0, 1], never worse on the
windows they are fitted on, applied by generation, absent from old checkpoints without harm."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from m3g_lite.face_readout import fit_face_readout
from m3g_lite.metrics import FACE_CHANNELS, channel_errors
from m3g_lite.motion import FEATURE_DIM, Motion
from m3g_lite.train import collate

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def windows(n=6, T=64, seed=0) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [{"features": rng.normal(size=(T, FEATURE_DIM)).astype(np.float32), "speaker": 1, "clip": str(i),
             "start": 0, "audio": rng.random((T, 2), dtype=np.float32), "words": rng.integers(0, 100, T)}
            for i in range(n)]


def per_channel_error(model, wins) -> torch.Tensor:
    """(C,) squared error of the read-out (gains applied) against the windows' model-side face."""
    with torch.no_grad():
        batch = collate(wins)
        logits = model(batch, latents=False).logits["face"]
        y = model.read_face(model.tokenizers["face"].decode_expected([lg.softmax(-1) for lg in logits]))
        t = model.tokenizers.to_model("face", batch["features"])
    return ((y - t) ** 2).sum((0, 1))


def test_fitted_gains_lie_in_0_1_and_never_raise_a_channels_error(tiny_m3g):
    model = tiny_m3g()
    wins = windows()
    before = per_channel_error(model, wins)  # gains 1: the plain expected code
    out = fit_face_readout(model, wins)
    after = per_channel_error(model, wins)
    gain = torch.tensor(out["gain"])
    assert out["frames"] == 6 * 64 and len(gain) == model.tokenizers["face"].config.in_dim
    assert torch.all((gain >= 0) & (gain <= 1))
    # the clipped least-squares gain minimises each channel's error over [0, 1], and 1 is in [0, 1]
    assert torch.all(after <= before * (1 + 1e-5) + 1e-6)
    # an untrained model's face follows nothing in random windows: the shrink takes its own variation away
    # (here 8 % of the error: the targets' variance, which no read-out removes, is most of it)
    assert after.sum() < 0.97 * before.sum()
    assert torch.allclose(model.face_gain, gain.float()) and not model.training


def test_a_refit_gives_the_same_gains(tiny_m3g):
    """The fit starts from the identity, so fitting twice is fitting once (a resumed training refits)."""
    model = tiny_m3g()
    first = fit_face_readout(model, windows())["gain"]
    assert fit_face_readout(model, windows())["gain"] == pytest.approx(first, abs=1e-6)


def test_generation_reads_the_face_through_the_gains(tiny_m3g):
    """Gains 0 hold every face channel at the centre: the generated face does not move."""
    from m3g_lite.generate import generate_motion

    model = tiny_m3g()
    rng = np.random.default_rng(1)
    audio, words = rng.random((96, 2), dtype=np.float32), rng.integers(0, 100, 96)
    moving = generate_motion(model, audio, words).motion
    model.face_gain.zero_()
    still = generate_motion(model, audio, words).motion
    assert np.ptp(moving.expressions, axis=0).max() > 1e-4
    assert np.ptp(still.expressions, axis=0).max() < 1e-5
    np.testing.assert_allclose(still.poses[:, :22], moving.poses[:, :22], atol=1e-6)  # the body: untouched


def test_a_state_dict_from_before_the_gains_loads_with_the_identity(tiny_m3g):
    model = tiny_m3g()
    state = {k: v for k, v in model.state_dict().items() if k not in ("face_center", "face_gain")}
    fresh = tiny_m3g()
    fresh.face_gain.fill_(0.5)
    fresh.load_state_dict(state)  # strict: no missing-key error
    assert torch.all(fresh.face_gain == 1) and torch.all(fresh.face_center == 0)


def test_rewrite_weights_keeps_everything_but_the_weights(tmp_path, tiny_m3g):
    from m3g_lite.checkpoint import load_checkpoint, rewrite_weights, save_checkpoint

    model = tiny_m3g()
    path = save_checkpoint(tmp_path / "m.pt", model, None, 7, [{"step": 7, "loss": 1.5}], {"note": "kept"})
    model.face_gain.fill_(0.25)
    rewrite_weights(path, model)
    ck = load_checkpoint(path)
    assert ck.step == 7 and ck.history == [{"step": 7, "loss": 1.5}] and ck.extra == {"note": "kept"}
    assert torch.all(ck.model_state["face_gain"] == 0.25)


def test_fit_refuses_no_windows(tiny_m3g):
    with pytest.raises(ValueError, match="no windows"):
        fit_face_readout(tiny_m3g(), [])


def test_channel_errors_add_up_to_the_face_mse():
    from m3g_lite.metrics import face_mse

    rng = np.random.default_rng(0)

    def motion(T):
        return Motion(rng.normal(0, 0.1, (T, 55, 3)), rng.normal(0, 0.3, (T, 100)), np.zeros((T, 3)))

    truth, pred = [motion(30), motion(20)], [motion(30), motion(20)]
    out = channel_errors(truth, {"pred": pred})
    assert out.names == FACE_CHANNELS and out.errors["pred"].shape == (103,)
    assert out.total("pred") == pytest.approx(face_mse(truth, pred), rel=1e-9)
    with pytest.raises(ValueError, match="2 clips"):
        channel_errors(truth, {"short": pred[:1]})


def test_without_gains_copies_and_leaves_the_model_alone(tiny_m3g):
    from m3g_lite.face_readout import without_gains

    model = tiny_m3g()
    model.face_gain.fill_(0.3)
    plain = without_gains(model)
    assert torch.all(plain.face_gain == 1) and torch.all(model.face_gain == 0.3)
