"""The generation ablation (Table 3, Table 2's generation half): rows, resume, summary over training seeds."""
import json
from pathlib import Path

import numpy as np
import pytest

from m3g_lite.experiments import ablate_predictor as GA
from m3g_lite.errors import DataError
from m3g_lite.evaluate import METRICS, PAIRED

ROOT = Path(__file__).resolve().parents[1]


def _row(name, seed, gen_seed, value, gaps=(0.1, 0.2)):
    r = {"ablation": name, "seed": seed, "gen_seed": gen_seed, "steps": 2}
    r.update({m: value for m in (*METRICS, *PAIRED)})
    r["gap_per_clip"] = list(gaps)
    return r


def test_summary_averages_generation_seeds_before_the_test():
    # full: training seed 0 generates 1 and 3 (mean 2), seed 1 generates 4 and 4 (mean 4)
    rows = [_row("full", 0, 0, 1.0), _row("full", 0, 1, 3.0), _row("full", 1, 0, 4.0), _row("full", 1, 1, 4.0),
            _row("no-text", 0, 0, 10.0), _row("no-text", 0, 1, 10.0), _row("no-text", 1, 0, 12.0),
            _row("no-text", 1, 1, 12.0)]
    out = GA.summarize(rows)
    full = next(e for e in out["summary"] if e["ablation"] == "full")
    other = next(e for e in out["summary"] if e["ablation"] == "no-text")
    assert full["n"] == 2 and other["n"] == 2  # the unit is the trained model, not the generation
    assert full["FGD"]["mean"] == pytest.approx(3.0)
    assert full["FGD"]["std"] == pytest.approx(np.std([2.0, 4.0], ddof=1))
    assert other["FGD"]["p_vs_full"] is not None and other["FGD"]["p_vs_full"] < 0.05
    gap = next(t for t in out["gap_tests"] if t["method"] == "full")
    assert gap["n"] == 8 and gap["positive"] == 8  # pooled over clips x generation x training seeds


def test_unknown_row_is_refused():
    with pytest.raises(ValueError, match="no-such-row"):
        GA.run(ROOT / "data_samples", ["no-such-row"])


def test_missing_sweep_checkpoint_fails_before_any_training(tmp_path):
    with pytest.raises(DataError) as e:
        GA.run(ROOT / "data_samples", ["full", "no-transtcn"], sweep_dir=tmp_path)
    assert "tcn-decoder_G4_seed0.pt" in str(e.value) and "tokenizer_sweep.sh" in str(e.value)


def test_tokenizer_rows_name_sweep_checkpoints():
    from m3g_lite.stage1 import VARIANTS

    for name, file in GA.TOKENIZER_ROWS.items():
        variant, g, seed = file.removesuffix(".pt").rsplit("_", 2)
        assert variant in VARIANTS and g.startswith("G") and seed == "seed0"
        if name.startswith("G="):
            assert g == "G" + name[2:]


def test_runs_resume_from_the_results_file(tmp_path, monkeypatch, tiny_m3g):
    """A finished (row, training seed) is read back, not retrained; a half-written one is redone."""
    import m3g_lite.stage2 as stage2
    from m3g_lite.train import TrainResult

    calls = []

    def fake_train(data, tok, config, cfg, checkpoint=None, progress=None):
        calls.append(cfg.seed)
        return tiny_m3g(), TrainResult(history=[], steps_done=0, seconds=0.0, checkpoint=None)

    monkeypatch.setattr(stage2, "train_predictor", fake_train)
    monkeypatch.setattr(stage2, "token_accuracy", lambda model, windows: {"upper": [0.5]})
    monkeypatch.setattr(GA, "score", lambda gt, gen, wavs: {m: 1.0 for m in (*METRICS, *PAIRED)})
    results = tmp_path / "rows.jsonl"
    kw = dict(rows=["full"], steps=2, seeds=2, gen_seeds=2, tokenizer=ROOT / "checkpoints" / "tokenizer_mgvqvae.pt",
              results=results)
    first = GA.run(ROOT / "data_samples", **kw)
    assert calls == [0, 1] and len(first) == 4
    assert [(r["seed"], r["gen_seed"]) for r in first] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    lines = results.read_text().splitlines()
    results.write_text("\n".join(lines[:3]) + "\n")  # seed 1 lost its last generation seed (a kill)
    again = GA.run(ROOT / "data_samples", **kw)
    assert calls == [0, 1, 1] and len(again) == 4


def test_baseline_rows_join_the_summary_and_the_ridge_check():
    """Deterministic rows (ground truth, ridge, statue) are summarised as n = 1, kept out of the gap tests, and
    the table marks the columns where full does not beat the ridge."""
    from m3g_lite.evaluate import GROUND_TRUTH, RIDGE, TRAINING_MEAN, format_table

    rows = [_row("full", s, g, 2.0 + s) for s in range(2) for g in range(2)]
    baselines = [_row(GROUND_TRUTH, 0, 0, 2.5, gaps=()), _row(RIDGE, 0, 0, 1.0, gaps=()),
                 _row(TRAINING_MEAN, 0, 0, 9.0, gaps=())]
    out = GA.summarize(rows, baselines)
    by = {e["ablation"]: e for e in out["summary"]}
    assert set(by) == {"full", GROUND_TRUTH, RIDGE, TRAINING_MEAN}
    assert by[RIDGE]["n"] == 1 and by[RIDGE]["FGD"]["p_vs_full"] is None and by["full"]["n"] == 2
    assert [t["method"] for t in out["gap_tests"]] == ["full"]
    table = format_table(out["summary"], key="ablation")
    check = next(ln for ln in table.splitlines() if ln.startswith("full vs ridge"))
    # full (2.5) is worse than the ridge (1.0) on the lower-is-better columns; on BC and Diversity it equals the
    # ground truth (2.5), which the ridge does not: better there
    assert check.count("not better") == 3
    assert GA.summarize(rows)["summary"] == [e for e in out["summary"] if e["ablation"] == "full"]


def test_baseline_rows_on_the_corpus():
    import torch

    from m3g_lite.evaluate import GROUND_TRUTH, RIDGE, TRAINING_MEAN

    torch.set_num_threads(1)
    out = GA.baseline_rows(ROOT / "data_samples")
    assert [(r["ablation"], r["seed"], r["gen_seed"]) for r in out] == [(GROUND_TRUTH, 0, 0), (RIDGE, 0, 0),
                                                                        (TRAINING_MEAN, 0, 0)]
    by = {r["ablation"]: r for r in out}
    assert by[GROUND_TRUTH]["MSE"] == 0.0 and by[RIDGE]["MSE"] < 0.9 * by[TRAINING_MEAN]["MSE"]
    assert all(isinstance(r[m], float) for r in out for m in (*METRICS, *PAIRED))
    with pytest.raises(ValueError, match="unknown baseline rows"):
        GA.baseline_rows(ROOT / "data_samples", rows=("M3G",))


def _fake_training(monkeypatch, tiny_m3g) -> list[int]:
    """Training, scoring and generation replaced by instant stand-ins: each "training" saves a tiny model to its
    checkpoint and records its seed in the returned list."""
    import m3g_lite.stage2 as stage2
    from m3g_lite.checkpoint import save_checkpoint
    from m3g_lite.train import TrainResult

    calls = []

    def fake_train(data, tok, config, cfg, checkpoint=None, progress=None):
        calls.append(cfg.seed)
        model = tiny_m3g(speakers=data.speakers)
        save_checkpoint(checkpoint, model, None, cfg.steps, [])
        return model, TrainResult(history=[], steps_done=cfg.steps, seconds=1.5, checkpoint=checkpoint)

    monkeypatch.setattr(stage2, "train_predictor", fake_train)
    monkeypatch.setattr(stage2, "token_accuracy", lambda model, windows: {"upper": [0.5]})
    monkeypatch.setattr(GA, "score", lambda gt, gen, wavs: {m: 1.0 for m in (*METRICS, *PAIRED)})
    monkeypatch.setattr(GA, "generate_for", lambda model, clip, vocab, seed, decode_sigma: clip.motion)
    return calls


def test_kept_models_are_scored_again_without_training_and_one_file_holds_one_test_set(tmp_path, monkeypatch,
                                                                                        tiny_m3g):
    """save_dir keeps each trained model and a rerun loads it (re-scoring: no training); rows name their test
    set (the held-out corpus here), and a results file of another set is refused, naming the file."""
    from m3g_lite.heldout import HeldOut

    calls = _fake_training(monkeypatch, tiny_m3g)
    clips, wavs, _ = GA.test_clips(ROOT / "data_samples")
    held = HeldOut(tmp_path / "heldout", 7, 1.0, clips[:2], wavs[:2])
    kw = dict(rows=["full"], steps=2, seeds=1, gen_seeds=1, tokenizer=ROOT / "checkpoints" / "tokenizer_mgvqvae.pt",
              heldout=held, save_dir=tmp_path / "kept")
    first = GA.run(ROOT / "data_samples", **kw)
    again = GA.run(ROOT / "data_samples", **kw)  # no results file: scored again, not trained
    assert calls == [0] and (tmp_path / "kept" / "full_seed0.pt").exists()
    assert first[0]["test_set"] == again[0]["test_set"] == "held-out corpus: generator seed 7, 2 clips, " \
        f"{sum(len(c) for c in clips[:2]) / 30:.0f} s"
    assert first[0]["train_seconds"] == again[0]["train_seconds"] == 1.5
    results = tmp_path / "rows.jsonl"
    results.write_text(json.dumps({**first[0], "test_set": "another set"}) + "\n")
    with pytest.raises(DataError) as e:
        GA.run(ROOT / "data_samples", **kw, results=results)
    assert "rows.jsonl" in str(e.value) and "another set" in str(e.value)


def test_every_cell_says_the_smallest_difference_its_seeds_could_detect():
    from m3g_lite.seedstats import detectable_difference

    rows = [_row("full", s, 0, v) for s, v in enumerate((1.0, 2.0, 3.0))] + \
        [_row("no-text", s, 0, v) for s, v in enumerate((2.0, 2.5, 3.0))]
    by = {e["ablation"]: e for e in GA.summarize(rows)["summary"]}
    assert by["no-text"]["FGD"]["detectable"] == pytest.approx(detectable_difference(0.5, 3, 1.0, 3))
    assert by["full"]["FGD"]["detectable"] == pytest.approx(detectable_difference(1.0, 3, 1.0, 3))


def test_significant_differences_say_which_way_by_each_columns_arrow():
    rows = [_row("full", s, 0, v) for s, v in enumerate((1.0, 1.1, 0.9))] + \
        [_row("no-text", s, 0, v) for s, v in enumerate((3.0, 3.1, 2.9))]
    lines = GA.significant_differences(GA.summarize(rows)["summary"])
    by = {ln.split(":")[1].split()[0]: ln for ln in lines}
    assert "worse" in by["FGD"]  # lower is better: 3 is worse than 1
    assert "better" in by["Sync"]  # higher is better
    assert "worse" in by["Accel"]  # 1 is best: 3 is further from it than 1
    assert not any(ln.startswith("no-text: BC significantly") for ln in lines)  # left out: jitter raises it
    same = [_row(n, s, 0, 1.0 + 0.1 * s) for n in ("full", "no-text") for s in range(3)]
    assert GA.significant_differences(GA.summarize(same)["summary"]) == []


def test_a_results_file_holds_one_tokenizer_and_kept_models_of_another_are_trained_again(tmp_path, monkeypatch,
                                                                                       tiny_m3g):
    """Rows and kept models name their tokenizer by its weights (checkpoint.weights_id): a resume against
    another tokenizer is refused, naming the file and the field, and a kept model of another is not reused.
    Rows without the field were trained on the MGVQ-VAE shipped when they were written (LEGACY_TOKENIZER_ID)."""
    from m3g_lite.checkpoint import load_checkpoint, weights_id

    calls = _fake_training(monkeypatch, tiny_m3g)
    shipped = ROOT / "checkpoints" / "tokenizer_mgvqvae.pt"
    kw = dict(rows=["full"], steps=2, seeds=1, gen_seeds=1, tokenizer=shipped, save_dir=tmp_path / "kept")
    results = tmp_path / "rows.jsonl"
    first = GA.run(ROOT / "data_samples", **kw, results=results)
    assert first[0]["tokenizer_id"] == weights_id(load_checkpoint(shipped).model_state)
    legacy = {k: v for k, v in first[0].items() if k != "tokenizer_id"}  # a row as the first runs wrote it
    monkeypatch.setattr(GA, "LEGACY_TOKENIZER_ID", "f" * 12)  # as if the shipped tokenizer had changed since
    (tmp_path / "old.jsonl").write_text(json.dumps(legacy) + "\n")
    with pytest.raises(DataError) as e:
        GA.run(ROOT / "data_samples", **kw, results=tmp_path / "old.jsonl")
    assert "old.jsonl" in str(e.value) and "tokenizer_id" in str(e.value) and "f" * 12 in str(e.value)
    note = tmp_path / "kept" / "full_seed0.json"
    note.write_text(json.dumps({**json.loads(note.read_text()), "tokenizer_id": "0" * 12}))
    GA.run(ROOT / "data_samples", **kw)  # the kept model is another tokenizer's: trained again
    assert calls == [0, 0]
    GA.run(ROOT / "data_samples", **kw)  # now kept on this one: loaded
    assert calls == [0, 0]
