"""Per-seed health of a tokenizer sweep (m3g_lite.experiments.sweep_health): freeze ratios of every kept run, resumable."""
import json

import pytest
import torch

from m3g_lite.errors import DataError
from m3g_lite.experiments.sweep_health import ALIVE, healthy_seeds, held_out_clips
from m3g_lite.experiments import sweep_health
from m3g_lite.part_tokenizers import PartTokenizers, part_config
from m3g_lite.checkpoint import save_checkpoint

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py

TINY = dict(hidden=8, latent_dim=8, codebook_size=16, n_res=1, granularities=2)


def tiny_bundle(seed: int, clips) -> PartTokenizers:
    torch.manual_seed(seed)
    tok = PartTokenizers(lambda p: part_config(p, **TINY), parts=("upper", "hands"))
    tok.fit_stats([m.to_features() for m in clips.values()])
    return tok.eval()


def test_sweep_health_measures_each_kept_run_finds_a_dead_series_and_resumes(tmp_path):
    clips = held_out_clips("data_samples", "test")
    assert len(clips) == 4
    save = tmp_path / "sweep"
    save.mkdir()
    alive = tiny_bundle(0, clips)
    dead = tiny_bundle(1, clips)
    with torch.no_grad():  # hands' 2-frame encoder outputs its bias whatever the input: one token, no information
        dead["hands"].encoders[1].out.weight.zero_()
    save_checkpoint(save / "mgvqvae_G2_seed0.pt", alive, None, 0, [])
    save_checkpoint(save / "mgvqvae_G2_seed1.pt", dead, None, 0, [])
    (save / "vqvae_G1_seed0.pt").write_text("single-granular: skipped before it is read")
    (save / "notes.pt").write_text("not a sweep run")
    results = tmp_path / "health.jsonl"
    logged = []
    rows = sweep_health.run(save, "data_samples", results, splits=("test",), log=logged.append)
    assert len(logged) == 2 and len(rows) == 4
    assert [json.loads(line) for line in results.read_text().splitlines()] == rows
    by = {(r["seed"], r["part"]): r for r in rows}
    assert by[(1, "hands")]["freeze"][1] == 1.0  # frozen = what it always was
    assert by[(1, "hands")]["input_dependence"][1] == 0.0
    assert all(len(r["freeze"]) == len(r["perplexity"]) == 2 and r["jrmse"] > 0 for r in rows)
    # resumed: nothing left to measure, the same rows back
    assert sweep_health.run(save, "data_samples", results, splits=("test",), log=logged.append) == rows
    assert len(logged) == 2
    summary = {(s["part"], s["series"]): s for s in sweep_health.summarize(rows, "test")}
    hands_2 = summary[("hands", 1)]
    both = {seed: by[(seed, "hands")]["freeze"][1] for seed in (0, 1)}
    assert hands_2["n"] == 2 and hands_2["worst"] == min(both.values())
    assert hands_2["worst_seed"] == min(both, key=both.get)
    assert hands_2["alive"] == int(by[(0, "hands")]["freeze"][1] >= ALIVE)
    text = sweep_health.format_summary(sweep_health.summarize(rows, "test"))
    assert f"(seed {hands_2['worst_seed']}: x{hands_2['worst']:.3f})" in text and "upper" in text
    assert 1 not in healthy_seeds(rows, "mgvqvae", 2, split="test")


def test_healthy_seeds_are_the_alive_runs_on_the_split_asked_for_in_seed_order():
    def row(seed, part, freeze, err, split="val"):
        return {"variant": "mgvqvae", "granularities": 4, "seed": seed, "split": split, "part": part,
                "freeze": freeze, "jrmse": err}
    rows = [row(0, "upper", [2, 2, 2, 1.2], 1.0), row(0, "hands", [2, 2, 2, 1.0], 1.0),
            row(1, "upper", [2, 2, 2, 1.2], 2.0), row(1, "hands", [2, 2, 2, 1.1], 2.0),
            row(2, "upper", [2, 2, 2, 1.2], 1.0), row(2, "hands", [2, 2, 2, 1.1], 1.5),
            row(3, "upper", [2, 2, 2, 1.2], 0.1, split="test"), row(3, "hands", [2, 2, 2, 1.2], 0.1, split="test")]
    assert healthy_seeds(rows) == [1, 2]  # seed 0: hands' last series dead; seed 3: test split only
    assert healthy_seeds(rows, parts=("upper",)) == [0, 1, 2]
    assert healthy_seeds(rows, split="test") == [3]


def test_missing_split_and_missing_folder_are_named(tmp_path):
    with pytest.raises(DataError, match="train_test_split.csv.*val"):
        held_out_clips("data_samples/slice", "val")
    with pytest.raises(DataError, match="no such folder"):
        sweep_health.run(tmp_path / "nowhere", "data_samples", tmp_path / "h.jsonl")


# ---- recipes and gesture levels over seeds ------------------------------------------------------------------

def _recipe_row(part, recipe, seed, jrmse, freeze, split="test"):
    return {"part": part, "recipe": recipe, "seed": seed, "steps": 1500, "split": split, "jrmse": jrmse,
            "freeze": freeze}


def test_recipe_summary_counts_alive_seeds_and_pairs_by_seed():
    from m3g_lite.experiments.sweep_health import format_recipes, recipe_summary

    rows = [_recipe_row("upper", "shipped", s, 1.0 + 0.1 * s, [2.0, 1.2, 1.0 if s == 1 else 1.1]) for s in range(3)]
    rows += [_recipe_row("upper", "other", s, 0.9 + 0.1 * s + 0.01 * s * s, [2.0, 1.3, 1.2]) for s in range(3)]
    rows += [_recipe_row("upper", "vq", s, 1.5, [9.0]) for s in range(2)]
    rows += [_recipe_row("upper", "other", 0, 99.0, [1.0, 1.0, 1.0], split="val")]  # another split: ignored
    got = {r.recipe: r for r in recipe_summary(rows, "test")}
    assert got["shipped"].alive == 2 and got["shipped"].worst == 1.0 and got["shipped"].p is None
    assert got["other"].alive == 3 and got["other"].n == 3
    assert got["other"].jrmse == pytest.approx((0.9 + 1.01 + 1.14) / 3)
    # paired over the seeds both have: differences -0.1, -0.09, -0.06, a consistent shift
    from scipy import stats
    want = stats.ttest_rel([0.9, 1.01, 1.14], [1.0, 1.1, 1.2]).pvalue
    assert got["other"].p == pytest.approx(want)
    from m3g_lite.experiments.sweep_health import recipe_difference
    d = recipe_difference(rows, "upper", "other", "shipped")
    assert d.n == 3 and d.mean == pytest.approx(-0.25 / 3) and d.p == pytest.approx(want)
    assert recipe_difference(rows, "upper", "other", "vq").n == 2
    assert got["vq"].alive is None and got["vq"].worst is None  # one series: nothing to freeze against
    text = format_recipes(list(got.values()))
    assert "alive 2/3, weakest x1.000" in text and "(single-granular)" in text


def test_level_preference_slope_rises_when_coarse_series_favour_long_gestures():
    from m3g_lite.experiments.sweep_health import level_preference

    def row(seed, prefs):
        return {"recipe": "shipped", "part": "hands", "seed": seed, "frames_per_token": [1, 2, 4, 8],
                "frames": {"all": 10, "beat": 3, "phrase": 7},
                "freeze_by_level": [{"beat": 2.0, "phrase": 2.0 * p} for p in prefs]}

    rising = [row(s, [1.0, 1.1 + 0.01 * s, 1.21, 1.33]) for s in range(4)]
    t = level_preference(rising, "hands", ("beat", "phrase"))
    assert t.rises == 4 and t.mean > 0 and t.p is not None and t.p < 0.01
    assert t.prefs[0] == pytest.approx([1.0, 1.1, 1.21, 1.33])
    assert t.frames == {"all": 10, "beat": 3, "phrase": 7}
    flat = level_preference([row(s, [1.0, 1.0, 1.0, 1.0]) for s in range(3)], "hands")
    assert flat.mean == 0 and flat.p is None and flat.rises == 0
    with pytest.raises(ValueError, match="no rows of part 'upper'"):
        level_preference(rising, "upper")
