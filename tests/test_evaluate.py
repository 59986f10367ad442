"""The evaluate command: every column, and baselines in the expected order."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from m3g_lite.evaluate import METRICS, TRAINING_MEAN, format_table, summarize

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    import contextlib
    import io

    from m3g_lite.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):  # the floor row asked for early: format_table must still print it last
        rc = main(["evaluate", "--data", str(ROOT / "data_samples"), "--seeds", "2", "--threads", "1", "--json",
                   "--methods", "ground truth", TRAINING_MEAN, "reconstruction", "M3G", "random tokens",
                   "mismatched audio"])
    assert rc == 0
    return json.loads(buf.getvalue())


def test_every_method_has_every_column(evaluation):
    rows = evaluation["results"]
    assert {r["method"] for r in rows} == {"ground truth", "reconstruction", "M3G", "random tokens", "mismatched audio",
                                           TRAINING_MEAN}
    for r in rows:
        assert all(isinstance(r[m], float) for m in METRICS)
    by = {e["method"]: e for e in evaluation["summary"]}
    assert by["M3G"]["n"] == 2 and by["ground truth"]["n"] == 1


def test_baselines_order_as_expected(evaluation):
    by = {e["method"]: {m: e[m]["mean"] for m in METRICS} for e in evaluation["summary"]}
    fgd = {k: v["FGD"] for k, v in by.items()}
    # among the rows that decode tokens; the statue (training mean pose) may be worse still
    tokens = {k: v for k, v in fgd.items() if k != TRAINING_MEAN}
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
    assert lines[-1].startswith(f"{TRAINING_MEAN}: the floor")  # and its legend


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
