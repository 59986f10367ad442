"""The one training loop: learning, determinism, checkpoints, resume, load_or_train."""
import dataclasses

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from m3g_lite import DataError
from m3g_lite.quantize import QuantizerConfig, VectorQuantizer
from m3g_lite.checkpoint import load_checkpoint, save_checkpoint
from m3g_lite.train import LossOutput, TrainConfig, collate, epoch_batches, load_or_train, show_progress, train


@dataclasses.dataclass(frozen=True)
class ToyConfig:
    width: int = 16              # hidden width of the encoder / decoder
    quantizer: QuantizerConfig = QuantizerConfig(codebook_size=16, dim=4)


class ToyVQAE(nn.Module):
    """2-D point -> MLP -> VQ -> MLP -> 2-D point: the course's VQ-VAE in miniature."""

    def __init__(self, config: ToyConfig = ToyConfig()):
        super().__init__()
        self.config = config
        D = config.quantizer.dim
        self.encoder = nn.Sequential(nn.Linear(2, config.width), nn.ReLU(), nn.Linear(config.width, D))
        self.vq = VectorQuantizer(config.quantizer)
        self.decoder = nn.Sequential(nn.Linear(D, config.width), nn.ReLU(), nn.Linear(config.width, 2))

    def loss(self, batch):
        x = batch["x"]                                   # (B, 2)
        q = self.vq(self.encoder(x))
        rec = F.mse_loss(self.decoder(q.quantized), x)
        return LossOutput(rec + q.loss, {"rec": rec, "vq": q.loss, "usage": q.usage, "perplexity": q.perplexity})


def points(n=512, centers=8, seed=0):
    """Items like m3g_lite.data.Windows': dicts of numpy arrays and ints."""
    rng = np.random.default_rng(seed)
    angles = 2 * np.pi * np.arange(centers) / centers
    c = 2 * np.stack([np.cos(angles), np.sin(angles)], 1)
    label = rng.integers(centers, size=n)
    x = (c[label] + 0.05 * rng.normal(size=(n, 2))).astype(np.float32)
    return [{"x": x[i], "label": int(label[i]), "name": f"p{i}"} for i in range(n)]


CFG = TrainConfig(steps=40, batch_size=32, lr=3e-3, log_every=10, val_every=20, seed=0)


def make(seed=0, **quantizer):
    torch.manual_seed(seed)
    return ToyVQAE(ToyConfig(quantizer=QuantizerConfig(codebook_size=16, dim=4, **quantizer)))


def codes_used(model, data):
    x = collate(data)["x"]
    with torch.no_grad():
        return len(torch.unique(model.vq.encode(model.encoder(x))))


def test_collate_and_epoch_batches():
    batch = collate(points(5))
    assert batch["x"].shape == (5, 2) and batch["x"].dtype == torch.float32
    assert batch["label"].dtype == torch.int64 and batch["name"] == ["p0", "p1", "p2", "p3", "p4"]
    it = epoch_batches(10, 4, seed=1)
    first = [next(it) for _ in range(6)]              # 2 full batches per epoch, the ragged tail dropped
    assert all(len(b) == 4 for b in first)
    assert len(set(torch.cat(first[:2]).tolist())) == 8  # no repeats within an epoch
    resumed = epoch_batches(10, 4, seed=1, start_step=3)
    assert all(torch.equal(next(resumed), b) for b in first[3:])


def test_training_lowers_loss_and_raises_usage():
    data = points()
    model = make(reset_dead_codes=True)
    used_before = codes_used(model, data)
    result = train(model, data, points(128, seed=1), TrainConfig(steps=300, batch_size=64, lr=3e-3, log_every=50,
                                                                   val_every=100), progress=False)
    h = result.history
    assert result.steps_done == 300 and [e["step"] for e in h] == [50, 100, 150, 200, 250, 300]
    assert h[-1]["rec"] < 0.2 * h[0]["rec"] and h[-1]["val_rec"] < 0.05
    assert h[-1]["usage"] > h[0]["usage"]
    assert codes_used(model, data) >= 8 > used_before  # all 8 clusters get their own code
    assert not model.training  # train() leaves the model in eval mode


def test_same_seed_same_history_other_seed_differs():
    runs = [train(make(), points(), points(64, seed=1), CFG, progress=False).history for _ in range(2)]
    assert runs[0] == runs[1]
    other = train(make(), points(), None, dataclasses.replace(CFG, seed=1), progress=False).history
    assert [e["loss"] for e in other] != [e["loss"] for e in runs[0]]


def test_checkpoint_round_trip(tmp_path):
    model = make(ema=True)
    result = train(model, points(), None, CFG, checkpoint=tmp_path / "toy.pt", progress=False)
    assert result.checkpoint == tmp_path / "toy.pt"
    ck = load_checkpoint(tmp_path / "toy.pt")
    assert ck.step == 40 and ck.model_class == "ToyVQAE" and ck.history == result.history
    assert ck.model_config["quantizer"]["ema"] is True and ck.train_config["batch_size"] == 32
    fresh = make(seed=5, ema=True)
    load_checkpoint(tmp_path / "toy.pt", fresh)
    for (k, a), (_, b) in zip(model.state_dict().items(), fresh.state_dict().items()):
        assert torch.equal(a, b), k  # parameters and buffers (EMA sums, counts) alike
    # The optimizer state round-trips too: Adam's moments of every parameter.
    opt = torch.optim.AdamW(fresh.parameters(), lr=1.0)
    opt.load_state_dict(ck.optimizer_state)
    assert len(ck.optimizer_state["state"]) == len(list(model.parameters()))
    assert torch.equal(opt.state_dict()["state"][0]["exp_avg"], ck.optimizer_state["state"][0]["exp_avg"])
    save_checkpoint(tmp_path / "again.pt", fresh, opt, ck.step, ck.history, extra={"note": "x", "mean": [1.0, 2.0]})
    again = load_checkpoint(tmp_path / "again.pt")
    assert again.extra == {"note": "x", "mean": [1.0, 2.0]} and again.step == 40
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temporary files behind


def test_checkpoint_weights_are_packed_and_version_1_files_still_load(tmp_path):
    """A checkpoint keeps its weights as one long tensor per dtype (torch.load rebuilds each tensor in
    Python: 1106 of them took 0.37 s of a fresh generate process); the unpacked views equal the model's."""
    model = make(ema=True)
    path = save_checkpoint(tmp_path / "toy.pt", model, None, 3, [])
    raw = torch.load(path, weights_only=True)
    state = model.state_dict()
    assert raw["version"] == 2 and raw["model_state"]["packed"] is True
    assert set(raw["model_state"]["data"]) == {str(t.dtype).removeprefix("torch.") for t in state.values()}
    ck = load_checkpoint(path)
    assert list(ck.model_state) == list(state)
    assert all(torch.equal(ck.model_state[k], v) and ck.model_state[k].dtype == v.dtype for k, v in state.items())
    raw["model_state"], raw["version"] = state, 1  # as version 1 wrote it: the plain state dict
    torch.save(raw, tmp_path / "v1.pt")
    fresh = make(seed=5, ema=True)
    load_checkpoint(tmp_path / "v1.pt", fresh)
    assert all(torch.equal(a, b) for a, b in zip(fresh.state_dict().values(), state.values()))
    raw = torch.load(path, weights_only=True)
    raw["model_state"]["shapes"][0] = [10_000]  # more values than the file holds
    torch.save(raw, tmp_path / "short.pt")
    with pytest.raises(DataError, match=r"short\.pt: field 'model_state'.*fewer values"):
        load_checkpoint(tmp_path / "short.pt")
    del raw["model_state"]["names"]  # not a pack at all
    torch.save(raw, tmp_path / "torn.pt")
    with pytest.raises(DataError, match=r"torn\.pt: field 'model_state'.*no \['names'\]"):
        load_checkpoint(tmp_path / "torn.pt")


def test_mismatched_config_missing_and_corrupt_files(tmp_path):
    path = save_checkpoint(tmp_path / "toy.pt", make(), None, 0, [])
    with pytest.raises(DataError, match=r"field 'config'.*quantizer\.codebook_size=8") as info:
        load_checkpoint(path, ToyVQAE(ToyConfig(quantizer=QuantizerConfig(codebook_size=8, dim=4))))
    assert "quantizer.dim" not in str(info.value)  # only the fields that differ are listed
    with pytest.raises(DataError, match="field 'model_class'"):
        load_checkpoint(path, VectorQuantizer(QuantizerConfig(codebook_size=16, dim=4)))
    with pytest.raises(DataError, match="no such file"):
        load_checkpoint(tmp_path / "absent.pt")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match="bad.pt: field 'file'"):
        load_checkpoint(tmp_path / "bad.pt")
    torch.save({"some": "dict"}, tmp_path / "other.pt")
    with pytest.raises(DataError, match="field 'format'"):
        load_checkpoint(tmp_path / "other.pt")


def test_resume_ends_identical_to_uninterrupted(tmp_path):
    data, val = points(), points(64, seed=1)
    cfg = dataclasses.replace(CFG, steps=40)
    full_model = make(reset_dead_codes=True)
    full = train(full_model, data, val, cfg, progress=False)

    part_model = make(reset_dead_codes=True)
    part = train(part_model, data, val, dataclasses.replace(cfg, steps=20), checkpoint=tmp_path / "c.pt",
                 progress=False)
    assert part.steps_done == 20
    resumed_model = make(seed=3, reset_dead_codes=True)  # other initial weights: the checkpoint must replace them
    resumed = train(resumed_model, data, val, cfg, checkpoint=tmp_path / "c.pt", progress=False)
    assert resumed.steps_done == 40 and resumed.history == full.history
    for (k, a), (_, b) in zip(full_model.state_dict().items(), resumed_model.state_dict().items()):
        assert torch.equal(a, b), k
    # Nothing left to do: a finished checkpoint returns at once.
    again = train(make(reset_dead_codes=True), data, val, cfg, checkpoint=tmp_path / "c.pt", progress=False)
    assert again.steps_done == 40 and again.seconds == 0.0 and again.history == full.history


def test_load_or_train_trains_once_then_loads(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = points(256)
    model, result = load_or_train(make, "ck/toy.pt", data, None, CFG)
    assert capsys.readouterr().out == "no checkpoint at ck/toy.pt: training 40 steps\n"
    assert result.steps_done == 40 and (tmp_path / "ck/toy.pt").exists()
    loaded, ck = load_or_train(make, "ck/toy.pt", data, None, CFG)
    assert capsys.readouterr().out == "loaded checkpoint ck/toy.pt (40 steps)\n"
    assert ck.step == 40 and not loaded.training
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), loaded.state_dict().values()))
    # Without training data a present checkpoint still loads; an absent one is a DataError.
    load_or_train(make, "ck/toy.pt")
    with pytest.raises(DataError, match="no such file"):
        load_or_train(make, "ck/absent.pt")
    # A checkpoint of another config is not loaded: the model is trained (and the file replaced).
    capsys.readouterr()
    other = lambda: ToyVQAE(ToyConfig(width=8))  # noqa: E731
    _, result = load_or_train(other, "ck/toy.pt", data, None, dataclasses.replace(CFG, steps=10))
    assert capsys.readouterr().out == "checkpoint ck/toy.pt does not fit the model (config): training 10 steps\n"
    assert load_checkpoint("ck/toy.pt").model_config["width"] == 8


def test_progress_is_quiet_under_pytest(capsys):
    assert show_progress(None) is False and show_progress(True) is True
    train(make(), points(64), None, dataclasses.replace(CFG, steps=5))
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_progress_follows_tqdm_disable_in_a_terminal(monkeypatch):
    import sys

    class Tty:
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stdout", Tty())
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    assert show_progress(None) is True  # a terminal: a bar
    for off in ("1", "true", "yes"):
        monkeypatch.setenv("TQDM_DISABLE", off)
        assert show_progress(None) is False
    monkeypatch.setenv("TQDM_DISABLE", "0")
    assert show_progress(None) is True and show_progress(False) is False


def test_model_without_loss_is_refused():
    with pytest.raises(TypeError, match="loss"):
        train(nn.Linear(2, 2), points(8), cfg=CFG)


def test_weights_id_names_the_weights_by_content():
    """The same tensors give the same id whatever their order; one changed value, or a name, gives another;
    under a prefix the id is that sub-state's, as a predictor's tokenizers.* are its tokenizer's."""
    from m3g_lite.checkpoint import weights_id

    a = {"w": torch.arange(6.0).reshape(2, 3), "b": torch.zeros(3)}
    assert weights_id(a) == weights_id(dict(reversed(list(a.items())))) and len(weights_id(a)) == 12
    changed = {**a, "w": a["w"].clone()}
    changed["w"][0, 0] += 1e-6
    assert weights_id(changed) != weights_id(a)
    assert weights_id({"v": a["w"], "b": a["b"]}) != weights_id(a)
    assert weights_id({f"tokenizers.{k}": v for k, v in a.items()} | {"head": torch.ones(1)}, "tokenizers.") == weights_id(a)
