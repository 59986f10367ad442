"""The hands-capacity study (m3g_lite.experiments.hands_capacity): resumable, one row per finished run."""
from __future__ import annotations

import pytest

from m3g_lite.experiments import hands_capacity as hc
from m3g_lite.fileio import append_jsonl, read_jsonl
from m3g_lite.paths import DATA_SAMPLES


def test_a_rerun_skips_the_runs_already_in_the_results(tmp_path, monkeypatch):
    results = tmp_path / "hands.jsonl"
    done = {"variant": "vqvae", "setting": "shipped", "hidden": 40, "steps": 1500, "seed": 0, "jrmse": 0.1, "seconds": 1}
    append_jsonl(results, [done])
    trained = []

    def fake_train(data, variant, g, parts, cfg, overrides):  # stands for training: records what would run
        trained.append((variant, cfg.steps, overrides["hidden"], parts))
        raise KeyboardInterrupt  # a kill in the middle of the second run

    monkeypatch.setattr(hc, "train_tokenizers", fake_train)
    with pytest.raises(KeyboardInterrupt):
        hc.run(DATA_SAMPLES, results, seeds=1, settings=["shipped"], log=lambda _: None)
    assert trained == [("mgvqvae", 1500, 40, ("hands",))]  # the vqvae row was there: only mgvqvae ran
    assert read_jsonl(results) == [done]  # the killed run left no partial row


def test_every_setting_is_hidden_and_steps():
    assert hc.SETTINGS["shipped"] == (40, 1500)
    assert {s for s, (h, n) in hc.SETTINGS.items() if h == 80} == {"width x2"}
    assert {s for s, (h, n) in hc.SETTINGS.items() if n == 3000} == {"steps x2"}
