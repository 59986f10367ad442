"""The evaluate command: every column, and baselines in the expected order."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from m3g_lite.evaluate import METRICS, RIDGE, TRAINING_MEAN, format_table, summarize

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    import contextlib
    import io

    from m3g_lite.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):  # the floor rows asked for early: format_table must still print them last
        rc = main(["evaluate", "--data", str(ROOT / "data_samples"), "--seeds", "2", "--threads", "1", "--json",
                   "--methods", "ground truth", TRAINING_MEAN, RIDGE, "reconstruction", "M3G", "random tokens",
                   "mismatched audio"])
    assert rc == 0
    return json.loads(buf.getvalue())


def test_every_method_has_every_column(evaluation):
    rows = evaluation["results"]
    assert {r["method"] for r in rows} == {"ground truth", "reconstruction", "M3G", "random tokens", "mismatched audio",
                                           RIDGE, TRAINING_MEAN}
    for r in rows:
        assert all(isinstance(r[m], float) for m in METRICS)
    by = {e["method"]: e for e in evaluation["summary"]}
    assert by["M3G"]["n"] == 2 and by["ground truth"]["n"] == 1


def test_baselines_order_as_expected(evaluation):
    by = {e["method"]: {m: e[m]["mean"] for m in METRICS} for e in evaluation["summary"]}
    fgd = {k: v["FGD"] for k, v in by.items()}
    # among the rows that decode tokens; the floors (the ridge, the statue) may be worse still
    tokens = {k: v for k, v in fgd.items() if k not in (RIDGE, TRAINING_MEAN)}
    assert min(fgd, key=fgd.get) == "ground truth" and max(tokens, key=tokens.get) == "random tokens"
    assert by["ground truth"]["MSE"] == 0.0 and by["reconstruction"]["MSE"] < by["random tokens"]["MSE"]
    # the reconstruction (perfect tokens) is closer to the data than any generation
    assert fgd["reconstruction"] < fgd["M3G"]


def test_training_mean_pose_is_a_statue_floor(evaluation):
    rows = [r for r in evaluation["results"] if r["method"] == TRAINING_MEAN]
    assert len(rows) == 1 and rows[0]["seed"] == 0  # deterministic: run once, like ground truth
    floor, = rows
    assert all(isinstance(floor[m], float) and floor[m] == floor[m] for m in METRICS)  # every column, no NaN
    by = {e["method"]: {m: e[m]["mean"] for m in METRICS} for e in evaluation["summary"]}
    # held still: no movement (up to the forward kinematics' round-off) and no motion beats
    assert by[TRAINING_MEAN]["Diversity"] == pytest.approx(0.0, abs=1e-9) and by[TRAINING_MEAN]["BC"] == 0.0
    assert by[TRAINING_MEAN]["FGD"] > by["ground truth"]["FGD"]
    assert by[TRAINING_MEAN]["MSE"] > 0.0 and by[TRAINING_MEAN]["LVD"] > 0.0  # the average face is not this face
    lines = format_table(evaluation["summary"]).splitlines()
    printed = [ln for ln in lines if ln.endswith(")") and "(n=" in ln]  # one line per row, in printed order
    assert len(printed) == len(evaluation["summary"]) and printed[-1].startswith(TRAINING_MEAN)  # the bottom row
    assert printed[-2].startswith(RIDGE)  # the learned floor just above it
    assert lines[-1].startswith(f"{TRAINING_MEAN}: the floor")  # and its legend


def test_ridge_row_runs_once_and_hears_the_face(evaluation):
    """The ridge from audio is deterministic (one run whatever --seeds) and, fitted on the training clips,
    beats the mean face: the corpus's mouth follows the amplitude."""
    rows = [r for r in evaluation["results"] if r["method"] == RIDGE]
    assert len(rows) == 1 and rows[0]["seed"] == 0
    by = {e["method"]: {m: e[m]["mean"] for m in METRICS} for e in evaluation["summary"]}
    assert by[RIDGE]["MSE"] < 0.9 * by[TRAINING_MEAN]["MSE"]
    assert by[RIDGE]["Diversity"] > 0.5  # it moves: a linear map of the speech, not a statue
    lines = format_table(evaluation["summary"]).splitlines()
    check = [ln for ln in lines if ln.startswith("M3G vs ridge")]
    assert len(check) == 2  # the check line and its legend
    assert any(ln.startswith(f"{RIDGE}: the learned floor") for ln in lines)


def test_table_prints_units_and_significance(evaluation):
    table = format_table(evaluation["summary"])
    assert "FGD x1e-3" in table and "lower is better" in table and "NOT FLAME vertices" in table


def test_summarize_welch_p_values():
    rows = [{"method": m, "seed": s, **{k: v + 0.01 * s for k in METRICS}}
            for m, v in (("M3G", 1.0), ("other", 2.0)) for s in range(3)]
    out = {e["method"]: e for e in summarize(rows)}
    assert out["other"]["FGD"]["p_vs_M3G"] < 0.001 and out["M3G"]["FGD"]["p_vs_M3G"] is None


def test_training_mean_pose_needs_the_training_motions():
    from m3g_lite.evaluate import evaluate_methods

    with pytest.raises(ValueError, match="train_motions"):
        evaluate_methods([], [], None, methods=(TRAINING_MEAN,), vocab=object())


def test_ridge_row_needs_training_clips_with_audio():
    from m3g_lite.data import Clip
    from m3g_lite.evaluate import evaluate_methods
    from m3g_lite.motion import Motion

    with pytest.raises(ValueError, match="needs train_clips"):  # the motions alone are not enough: it reads audio
        evaluate_methods([], [], None, methods=(RIDGE,), vocab=object(), train_motions=[Motion.rest(10)])
    with pytest.raises(ValueError, match="train_clips: expected at least one Clip"):
        evaluate_methods([], [], None, methods=(RIDGE,), vocab=object(), train_clips=[])
    silent = Clip("2_silent_0", Motion.rest(10), None, None, None, 2)
    with pytest.raises(ValueError, match="has no audio"):
        evaluate_methods([], [], None, methods=(RIDGE,), vocab=object(), train_clips=[silent])
    # the training-mean row takes its motions from train_clips (the audio is not read)
    from m3g_lite.evaluate import fit_floor_rows

    assert list(fit_floor_rows((TRAINING_MEAN,), train_clips=[silent])) == [TRAINING_MEAN]


def test_ridge_row_is_fitted_once_and_run_once_whatever_the_seeds(monkeypatch):
    """Not per seed: the ridge is closed-form. It reads the model's audio columns."""
    import numpy as np

    from m3g_lite import evaluate as E
    from m3g_lite.data import Clip
    from m3g_lite.motion import Motion

    fits = []
    real_fit = E.ridge_from_audio
    monkeypatch.setattr(E, "ridge_from_audio",
                        lambda clips, audio_dim: fits.append(audio_dim) or real_fit(clips, audio_dim))
    monkeypatch.setattr(E, "score", lambda gt, gen, wavs, onsets=None: {m: 1.0 for m in E.METRIC_TABLE})
    monkeypatch.setattr(E.P, "onset_envelope", lambda w, n_frames=None: np.ones(n_frames))
    rng = np.random.default_rng(0)
    clips = [Clip(f"2_c_{i}", Motion.rest(30), rng.normal(size=(30, 5)).astype(np.float32), None, None, 2)
             for i in range(3)]
    model = type("Model", (), {"config": type("Config", (), {"predictor": E.PredictorConfig(audio_dim=5)})})()
    rows = E.evaluate_methods(clips[:2], [None, None], model, seeds=4, methods=(RIDGE, TRAINING_MEAN), vocab=object(),
                              train_clips=clips[2:])
    assert [(r["method"], r["seed"]) for r in rows] == [(RIDGE, 0), (TRAINING_MEAN, 0)]
    assert fits == [5]


def _summary(rows: dict, key: str = "method", reference: str = "M3G") -> list[dict]:
    """Synthetic summary entries {name: {column: mean}} in summarize's layout (std 0, no p)."""
    return [{key: name, "n": 1, **{m: {"mean": v, "std": 0.0, "p_vs_" + reference: None} for m, v in cols.items()}}
            for name, cols in rows.items()]


def _check_cells(table: str, label: str, metrics) -> dict:
    """{column: the check line's cell under it} of a format_table output (cells are 22 wide after a 22-wide name)."""
    line = next(ln for ln in table.splitlines() if ln.startswith(label)).ljust(22 + 22 * len(metrics))
    return {m: line[22 + 22 * i: 44 + 22 * i].strip() for i, m in enumerate(metrics)}


def test_format_table_flags_the_columns_where_the_model_does_not_beat_the_ridge():
    truth = {"FGD": 0.0, "BC": 0.68, "Diversity": 6.2, "MSE": 0.0, "LVD": 0.0}
    ridge = {"FGD": 1.0e-3, "BC": 0.85, "Diversity": 3.2, "MSE": 3.8e-3, "LVD": 2.1e-3}
    # FGD and MSE worse (higher); BC higher than the ridge's but further from the data's; Diversity closer
    # to the data's; LVD better
    m3g = {"FGD": 2.0e-3, "BC": 0.87, "Diversity": 4.1, "MSE": 4.5e-3, "LVD": 2.0e-3}
    table = format_table(_summary({"ground truth": truth, "M3G": m3g, RIDGE: ridge}))
    assert _check_cells(table, "M3G vs ridge", METRICS) == {"FGD": "not better", "BC": "not better",
                                                             "Diversity": "", "MSE": "not better", "LVD": ""}
    printed = [ln.split()[0] for ln in table.splitlines()[2:5]]
    assert printed == ["ground", "M3G", "ridge"]  # the ridge among the floors, at the bottom
    # better on every column: the check line is there, with no flag
    good = {"FGD": 0.5e-3, "BC": 0.70, "Diversity": 6.0, "MSE": 3.0e-3, "LVD": 1.0e-3}
    table = format_table(_summary({"ground truth": truth, "M3G": good, RIDGE: ridge}))
    assert "M3G vs ridge" in table and "not better" not in table.split("\n± :")[0]
    assert set(_check_cells(table, "M3G vs ridge", METRICS).values()) == {""}
    # no ground-truth row: BC and Diversity by their arrows (higher), and the legend says so
    table = format_table(_summary({"M3G": m3g, RIDGE: ridge}))
    assert _check_cells(table, "M3G vs ridge", METRICS)["BC"] == "" and "(no ground truth row here: higher)" in table
    # no ridge row: no check line
    assert "vs ridge" not in format_table(_summary({"ground truth": truth, "M3G": m3g}))


def test_ridge_check_on_the_ablation_and_paired_columns():
    from m3g_lite.evaluate import PAIRED, beats, ridge_check

    ridge = {"Sync": 0.18, "Sync gap": 0.14, "BC excess": 0.13, "Accel": 1.6}
    full = {"Sync": 0.20, "Sync gap": float("nan"), "BC excess": 0.01, "Accel": 0.7}
    summary = _summary({"full": full, RIDGE: ridge}, key="ablation", reference="full")
    assert ridge_check(summary, key="ablation", metrics=PAIRED) == {"Sync": True, "Sync gap": None,
                                                                    "BC excess": False, "Accel": True}
    cells = _check_cells(format_table(summary, key="ablation", metrics=PAIRED), "full vs ridge", PAIRED)
    assert cells == {"Sync": "", "Sync gap": "?", "BC excess": "not better", "Accel": ""}
    assert ridge_check(summary, key="ablation", reference="no-text") == {}  # no such row: nothing to check
    # Accel: the ratio's distance to 1 in log, so 0.5 (2x too smooth) is as far as 2.0 (2x too jerky);
    # a tie does not beat
    assert beats(0.8, 1.3, "Accel") and not beats(0.5, 2.0, "Accel") and not beats(1.0, 1.0, "FGD")
    assert beats(6.0, 3.0, "Diversity", truth=6.2) and not beats(9.5, 3.0, "Diversity", truth=6.2)
    assert beats(9.5, 3.0, "Diversity")  # without the truth: by the arrow


def test_paired_columns_see_the_pairing(evaluation):
    """Sync gap: matched minus mismatched; ground truth follows its own audio, mismatched audio does not."""
    import numpy as np

    from m3g_lite.evaluate import PAIRED, paired_gap_test

    rows = evaluation["results"]
    for r in rows:
        assert all(isinstance(r[m], float) for m in PAIRED)
        assert len(r["sync_per_clip"]) == len(r["gap_per_clip"]) == 4
        assert r["Sync"] == pytest.approx(np.mean(r["sync_per_clip"])) and r["Sync gap"] == pytest.approx(np.mean(r["gap_per_clip"]))
    by = {e["method"]: {m: e[m]["mean"] for m in PAIRED} for e in evaluation["summary"]}
    assert by["ground truth"]["Accel"] == 1.0 and by["random tokens"]["Accel"] > 5
    assert by["ground truth"]["Sync gap"] > 0.05 > by["mismatched audio"]["Sync gap"]
    assert by[TRAINING_MEAN]["Sync"] == 0.0  # a statue's speed is constant: it correlates with nothing
    # BC excess: the data's beats sit on its own onsets; random tokens' jitter has a high BC, no excess
    bc = {e["method"]: e["BC"]["mean"] for e in evaluation["summary"]}
    assert bc["random tokens"] > bc["ground truth"]
    assert by["ground truth"]["BC excess"] > 0.02 > abs(by["random tokens"]["BC excess"])
    assert by[TRAINING_MEAN]["BC excess"] == 0.0  # no beats at all: BC 0 against any audio
    gap = paired_gap_test(rows, "M3G")
    assert gap["n"] == 8 and 0 <= gap["positive"] <= 8 and 0 < gap["p"] <= 1
    with pytest.raises(ValueError, match="at least 2"):
        paired_gap_test(rows, "no such method")
    text = format_table(summarize(rows), metrics=PAIRED)
    assert "Sync gap" in text and "1 is best" in text and "FGD" not in text.splitlines()[0]


def test_a_new_column_is_one_registry_entry(monkeypatch):
    """Adding a metric is one Metric in evaluate.METRIC_TABLE (plus its function): score, summarize, the
    table and format_metric take it from there."""
    import numpy as np

    from m3g_lite import evaluate as E
    from m3g_lite.motion import Motion

    frames = E.Metric("Frames", lambda r: float(sum(len(g) for g in r.gen)), "frames", "higher", 1e1, 1.0)
    monkeypatch.setitem(E.METRIC_TABLE, "Frames", frames)
    monkeypatch.setattr(E.P, "onset_envelope", lambda w, n_frames=None: np.ones(n_frames))  # no audio needed
    for name in [n for n in E.METRIC_TABLE if n != "Frames"]:  # only the new column is computed
        monkeypatch.setitem(E.METRIC_TABLE, name, E.Metric(name, lambda r: 0.0, "u", "lower", 1.0, 1.0))
    rows = [{"method": m, **E.score([Motion.rest(40)], [Motion.rest(40 + k)], [None])} for m, k in
            (("M3G", 0), ("M3G", 2), ("other", 10), ("other", 12))]
    assert [r["Frames"] for r in rows] == [40.0, 42.0, 50.0, 52.0]
    summary = E.summarize(rows)
    assert summary[1]["Frames"]["mean"] == 51.0
    table = E.format_table(summary, metrics=("Frames",))
    assert "Frames x1e+01" in table and "higher is better" in table and "Frames frames" in table
    assert E.format_metric("Frames", 51.0).startswith("Frames 5.100 (x1e1, frames")


def test_mismatched_audio_needs_two_clips(tiny_m3g):
    """With one held-out clip there is no other clip's speech: the row is skipped and the log says why."""
    from m3g_lite.data import Beat2Folder
    from m3g_lite.evaluate import evaluate_methods

    clip = Beat2Folder(Path(__file__).resolve().parent.parent / "data_samples" / "slice").clips()[0]
    said = []
    rows = evaluate_methods([clip], [clip.wav_path], tiny_m3g(), methods=["mismatched audio"], log=said.append)
    assert rows == [] and "needs at least two held-out clips" in said[0]
