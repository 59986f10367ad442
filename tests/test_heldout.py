"""The held-out set with power (m3g_lite.heldout): made on demand, every clip new; the evaluation over training
seeds resumes, runs the seed-independent rows once, and says what difference each column can detect."""
import shutil
from pathlib import Path

import numpy as np
import pytest

from m3g_lite import heldout as H
from m3g_lite.experiments import heldout_evaluation as HE
from m3g_lite.seedstats import detectable_difference
from m3g_lite.errors import DataError
from m3g_lite.evaluate import GROUND_TRUTH, METRIC_TABLE

HAVE_FLITE = shutil.which("flite") is not None


def test_the_detectable_difference_is_found_with_the_asked_power():
    from scipy import stats

    for (sa, na, sb, nb) in [(1.0, 3, 1.0, 3), (0.5, 3, 2.0, 5), (1.0, 1, 1.0, 3)]:
        d = detectable_difference(sa, na, sb, nb)
        va = sa ** 2 / na if na > 1 else 0.0
        vb = sb ** 2 / nb
        se = np.sqrt(va + vb)
        df = (va + vb) ** 2 / ((va ** 2 / (na - 1) if va else 0.0) + vb ** 2 / (nb - 1))
        crit = stats.t.ppf(0.975, df)
        power = stats.nct.sf(crit, df, d / se) + stats.nct.cdf(-crit, df, d / se)  # Welch's test at that difference
        assert 0.75 < power < 0.85, (sa, na, sb, nb, d, power)
    assert detectable_difference(0.0, 3, 0.0, 3) is None  # no spread on either side: nothing to go on
    assert detectable_difference(1.0, 3, 1.0, 3) > detectable_difference(1.0, 10, 1.0, 10)  # more seeds, finer


def _rows(method, train_seed, values, gen_seeds=2):
    return [{"method": method, "train_seed": train_seed, "seed": g,
             **{c: float(values[c]) + 0.01 * g for c in METRIC_TABLE}} for g in range(gen_seeds)]


def test_summary_averages_generation_seeds_then_tests_over_training_seeds():
    base = {c: 1.0 for c in METRIC_TABLE}
    rows = []
    for s, shift in [(0, 0.0), (1, 0.2), (2, 0.4)]:
        rows += _rows("M3G", s, {**base, "Sync gap": 0.1 + shift})
        rows += _rows("single-granular", s, {**base, "FGD": 5.0 + shift})
    rows += _rows(GROUND_TRUTH, None, {**base, "Sync gap": 0.2}, gen_seeds=1)
    out = HE.summarize(rows)
    by = {e["method"]: e for e in out["summary"]}
    assert by["M3G"]["n"] == 3 and by["single-granular"]["n"] == 3 and by[GROUND_TRUTH]["n"] == 1
    # the mean over generation seeds (+0.00, +0.01) of each training seed, then over training seeds
    assert by["M3G"]["Sync gap"]["mean"] == pytest.approx(0.1 + 0.2 + 0.005)
    assert by["M3G"]["Sync gap"]["std"] == pytest.approx(0.2)
    assert by["single-granular"]["FGD"]["p_vs_M3G"] < 0.01  # 5.x against 1.x, three seeds a side
    assert by["single-granular"]["FGD"]["detectable"] == pytest.approx(detectable_difference(0.2, 3, 0.0, 3))
    assert out["per_training_seed"]["M3G"]["1"]["Sync gap"] == pytest.approx(0.305)
    assert out["sync_gap_vs_truth"]["2"] == pytest.approx(0.505 / 0.2)


def test_the_evaluation_runs_each_training_seed_once_and_resumes(tmp_path, monkeypatch):
    calls = []

    def fake_evaluate(clips, wavs, model, baseline, seeds, methods, log=None, train_clips=None):
        calls.append((model, tuple(methods)))
        return [{"method": m, "seed": 0, **{c: 1.0 for c in METRIC_TABLE}} for m in methods]

    import m3g_lite.stage2 as S

    monkeypatch.setattr(HE, "evaluate_methods", fake_evaluate)
    monkeypatch.setattr(S, "m3g_from_checkpoint", lambda path: str(path))
    held = H.HeldOut(tmp_path, 1, 1.0, [], [])
    results = tmp_path / "rows.jsonl"
    pairs = {0: ("a0", "b0"), 1: ("a1", "b1")}
    rows = HE.run(pairs, held, [], 2, results=results)
    assert [c[0] for c in calls] == ["a0", "a0", "a1"]  # seed 0's rows, the rows run once, seed 1's rows
    assert calls[1][1] == HE.ONCE and calls[0][1] == calls[2][1] == HE.PER_TRAINING_SEED
    assert {r["train_seed"] for r in rows} == {0, 1, None}
    calls.clear()
    again = HE.run({**pairs, 2: ("a2", "b2")}, held, [], 2, results=results)
    assert calls == [("a2", HE.PER_TRAINING_SEED)]  # only the new seed; the rows run once are not run again
    assert len(again) == len(rows) + len(HE.PER_TRAINING_SEED)


def test_seed_0_is_refused_it_is_the_training_corpus(tmp_path):
    with pytest.raises(DataError, match="seed"):
        H.heldout_set(0, 0.5, folder=tmp_path / "h")


@pytest.mark.skipif(not HAVE_FLITE, reason="flite (the corpus generator's voice) is not installed")
def test_the_set_is_made_once_in_one_rename_and_every_clip_is_evaluated(tmp_path):
    folder = tmp_path / "seed3"
    h = H.heldout_set(3, 0.6, folder=folder)
    assert folder.is_dir() and not list(tmp_path.glob("seed3.partial*"))
    splits = (folder / "train_test_split.csv").read_text().splitlines()[1:]
    assert len(h.clips) == len(splits) >= 4  # every clip, whatever its row in the folder's own split
    assert {c.speaker for c in h.clips} == {1, 2, 3, 4}  # the training corpus's speakers
    assert 25 < h.seconds < 60 and all(w.exists() for w in h.wavs)
    assert H.describe(h)["clips"] == len(h.clips) and H.describe(h)["generator_seed"] == 3
    stamp = (folder / "train_test_split.csv").stat().st_mtime_ns
    assert len(H.heldout_set(3, 0.6, folder=folder).clips) == len(h.clips)  # cached: not made again
    assert (folder / "train_test_split.csv").stat().st_mtime_ns == stamp


def test_a_run_that_finds_the_set_made_meanwhile_keeps_it_and_drops_its_own(tmp_path, monkeypatch):
    import m3g_lite.corpus as C

    folder = tmp_path / "seed3"
    written = []

    def other_run_finishes_first(out_dir, **kw):  # this run's copy, and meanwhile another run's, renamed first
        written.append(Path(out_dir))
        assert Path(out_dir).parent == tmp_path and Path(out_dir) != folder
        (Path(out_dir) / "train_test_split.csv").write_text("mine\n")
        folder.mkdir()
        (folder / "train_test_split.csv").write_text("theirs\n")

    monkeypatch.setattr(C, "make_samples", other_run_finishes_first)
    H._make(folder, 3, 0.5)
    assert (folder / "train_test_split.csv").read_text() == "theirs\n"  # the first corpus in place is kept
    assert not written[0].exists() and sorted(tmp_path.iterdir()) == [folder]  # this run's copy is gone


def test_the_tokenizer_ceiling_scores_each_tokenizer_with_and_without_the_low_pass():
    from m3g_lite.data import Beat2Folder
    from m3g_lite.paths import CHECKPOINTS, DATA_SAMPLES
    from m3g_lite.smoothing import DECODE_SIGMA
    from m3g_lite.stage1 import tokenizers_from_checkpoint
    from m3g_lite.stage2 import checked_clip

    folder = Beat2Folder(DATA_SAMPLES)
    clips = [checked_clip(folder.load(i)) for i in folder.ids("test")[:2]]
    held = H.HeldOut(DATA_SAMPLES, 0, 0.0, clips, [c.wav_path for c in clips])
    rows = HE.tokenizer_ceiling(held, {"G=4": tokenizers_from_checkpoint(CHECKPOINTS / "tokenizer_mgvqvae.pt")})
    assert [(r["tokenizer"], r["decode_sigma"]) for r in rows] == [("G=4", DECODE_SIGMA), ("G=4", 0.0)]
    smooth, raw = rows
    assert set(METRIC_TABLE) <= set(smooth)
    assert raw["Accel"] > smooth["Accel"] > 0.5  # the low-pass takes the decoder's flicker out
    assert 0 < smooth["MSE"] < 0.01


def test_swap_part_takes_one_parts_joints_and_what_goes_with_them():
    from m3g_lite.motion import Motion
    from m3g_lite.skeleton import PARTS

    rng = np.random.default_rng(0)
    a, b = (Motion(rng.normal(0, 0.2, (5, 55, 3)), rng.normal(size=(5, 100)), rng.normal(size=(5, 3)))
            for _ in range(2))
    hands = HE.swap_part(a, b, "hands")
    assert np.array_equal(hands.poses[:, list(PARTS["hands"])], b.poses[:, list(PARTS["hands"])])
    assert np.array_equal(hands.poses[:, list(PARTS["upper"])], a.poses[:, list(PARTS["upper"])])
    assert np.array_equal(hands.trans, a.trans) and np.array_equal(hands.expressions, a.expressions)
    assert np.array_equal(HE.swap_part(a, b, "lower").trans, b.trans)
    assert np.array_equal(HE.swap_part(a, b, "face").expressions, b.expressions)
    eyes = HE.swap_part(a, b, "none")  # the joints of no part: the eyes
    moved = np.flatnonzero((eyes.poses != a.poses).any(axis=(0, 2)))
    assert len(moved) > 0 and not any(j in js for js in PARTS.values() for j in moved)


def test_fgd_by_part_is_zero_for_a_perfect_tokenizer_except_where_it_smooths():
    from m3g_lite.data import Beat2Folder
    from m3g_lite.paths import DATA_SAMPLES
    from m3g_lite.stage2 import checked_clip

    class Perfect:  # reconstructs every clip exactly
        def reconstruct(self, motion, sigma=0.0):
            return motion

    folder = Beat2Folder(DATA_SAMPLES)
    clips = [checked_clip(folder.load(i)) for i in folder.ids("test")[:2]]
    held = H.HeldOut(DATA_SAMPLES, 0, 0.0, clips, [c.wav_path for c in clips])
    out = HE.fgd_by_part(held, Perfect())
    assert set(out) == {"face only", "upper only", "hands only", "lower only", "none only", "every part",
                        "ground truth low-passed"}
    assert all(abs(v) < 1e-9 for k, v in out.items() if k != "ground truth low-passed")
    assert out["ground truth low-passed"] > 0
