"""Training and comparing tokenizers on BEAT2-layout folders (the train-tokenizer / ablate-tokenizer verbs)."""
import json
import shutil
from pathlib import Path

import pytest

from m3g_lite.experiments import ablate_tokenizer
from m3g_lite.stage1 import tokenizer_data, tokenizers_from_checkpoint, variant_config
from m3g_lite.cli import main

ROOT = Path(__file__).resolve().parents[1]
SLICE = ROOT / "data_samples" / "slice"


def test_variants_change_only_what_they_name():
    base = variant_config("mgvqvae", "upper", 3)
    replace = lambda **kw: base.__class__(**{**base.__dict__, **kw})
    assert variant_config("eq6-compensated", "upper", 3) == replace(scaled=True, scaled_init="compensated")
    assert variant_config("eq6-literal", "upper", 3) == replace(scaled=True, scaled_init="pytorch")
    assert variant_config("plain-sum", "upper", 3) == replace(drop_fine=0.0)
    assert variant_config("tcn-decoder", "upper", 3) == base.__class__(**{**base.__dict__, "decoder": "tcn"})
    vq = variant_config("vqvae", "upper", 3)
    assert (vq.granularities, vq.decoder, vq.scaled) == (1, "tcn", False)
    with pytest.raises(ValueError, match="unknown tokenizer variant"):
        variant_config("diffusion", "upper")


def test_folder_without_split_is_cut_in_time(tmp_path):
    root = tmp_path / "one"
    shutil.copytree(SLICE, root)
    (root / "train_test_split.csv").unlink()
    data = tokenizer_data(root)
    assert "held out" in data.how and len(data.eval_motions) == 1
    total = len(data.train.clips[0].motion) + len(data.eval_motions[0])
    assert len(data.eval_motions[0]) == total - int(total * 0.8)


def test_ablation_rows_summary_and_table():
    out = ablate_tokenizer.run(SLICE, parts=("upper",), granularities=(2,), variants=("vqvae", "mgvqvae"), steps=3,
                       seeds=2, batch_size=4, log=lambda *_: None)
    rows = out["results"]
    assert {(r["variant"], r["granularities"], r["seed"]) for r in rows} == {
        ("vqvae", 1, 0), ("vqvae", 1, 1), ("mgvqvae", 2, 0), ("mgvqvae", 2, 1)}
    assert all(r["part"] == "upper" and r["jrmse"] > 0 for r in rows)
    summary = ablate_tokenizer.summarize(rows, reference=("mgvqvae", 2))
    vq = next(s for s in summary if s["variant"] == "vqvae")
    assert vq["n"] == 2 and vq["p_vs_reference"] is not None and 0 <= vq["p_vs_reference"] <= 1
    table = ablate_tokenizer.format_summary(summary)
    assert "vqvae G=1" in table and "upper x1e-2" in table


def test_train_tokenizer_verb_writes_a_checkpoint_that_loads(tmp_path, capsys):
    ck = tmp_path / "tok.pt"
    assert main(["train-tokenizer", "--data", str(SLICE), "--parts", "upper", "lower", "--steps", "3",
                 "--batch-size", "4", "--threads", "1", "-o", str(ck), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert set(figures["jrmse"]) == {"upper", "lower", "global"} and figures["steps"] == 3
    tok = tokenizers_from_checkpoint(ck)
    assert tok.parts == ("upper", "lower") and bool(tok.stats_fitted)


def test_sweep_appends_runs_and_resumes_without_redoing_them(tmp_path):
    path = tmp_path / "sweep.jsonl"
    kw = dict(parts=("upper",), granularities=(2,), variants=("vqvae", "mgvqvae"), steps=2, batch_size=4,
              log=lambda *_: None, results=path)
    first = ablate_tokenizer.run(SLICE, seeds=1, **kw)
    lines = path.read_text().splitlines()
    assert len(lines) == 2 and len(first["results"]) == 2
    runs = []
    second = ablate_tokenizer.run(SLICE, seeds=2, **{**kw, "log": runs.append})  # seed 0 is read back, seed 1 is run
    assert len(runs) == 2 and all("seed=1" in r for r in runs)
    assert len(path.read_text().splitlines()) == 4 and path.read_text().startswith("\n".join(lines))
    assert sorted((r["variant"], r["seed"]) for r in second["results"]) == [
        ("mgvqvae", 0), ("mgvqvae", 1), ("vqvae", 0), ("vqvae", 1)]
    row = next(r for r in second["results"] if r["variant"] == "mgvqvae")
    assert len(row["perplexity"]) == 2 and len(row["usage"]) == 2  # per token series
    with open(path, "a") as f:
        f.write('{"variant": "vqvae", "gran')  # a run killed while writing its line
    third = ablate_tokenizer.run(SLICE, seeds=2, **kw)
    assert len(third["results"]) == 4
    assert "floors" in third and "training mean" in third["floors"]


def test_the_part_tuned_variant_is_the_part_by_part_recipes_that_lived():
    """stage1's "part-tuned" gives each part the recipe of scripts/experiments/recipe_seeds.py that kept every series of
    that part alive in 5 of 5 seeds (upper: compensated-step; hands: dropout-0.75), the others mgvqvae's."""
    import importlib.util

    from m3g_lite.stage1 import variant_config

    spec = importlib.util.spec_from_file_location("recipe_seeds", ROOT / "scripts" / "experiments" / "recipe_seeds.py")
    recipes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipes)
    for part, recipe in (("upper", "compensated-step"), ("hands", "dropout-0.75")):
        variant, overrides, steps = recipes.RECIPES[recipe]
        assert variant_config("part-tuned", part) == variant_config(variant, part, **overrides)
        assert variant_config("part-tuned", part) != variant_config("mgvqvae", part)
    for part in ("lower", "face"):
        assert variant_config("part-tuned", part) == variant_config("mgvqvae", part)
