"""Stage 1's training rule: each part of a bundle trains on its own (m3g_lite.stage1.train_parts)."""
from pathlib import Path

import torch

from m3g_lite.checkpoint import load_checkpoint
from m3g_lite.stage1 import part_checkpoint, tokenizer_data, train_tokenizers, variant_config
from m3g_lite.train import TrainConfig

ROOT = Path(__file__).resolve().parents[1]
SLICE = ROOT / "data_samples" / "slice"
CFG = TrainConfig(steps=4, batch_size=4, log_every=2, seed=3, threads=1)


def _weights(tok, part):
    return {k: v.clone() for k, v in tok.tokenizers[part].state_dict().items()}


def test_a_part_trains_the_same_alone_and_in_a_bundle(one_thread):
    data = tokenizer_data(SLICE)
    bundle, res = train_tokenizers(data, "part-recipes", 2, ("face", "upper", "hands"), CFG)
    alone, _ = train_tokenizers(data, "part-recipes", 2, ("hands",), CFG)
    pair, _ = train_tokenizers(data, "part-recipes", 2, ("upper", "hands"), CFG)
    for other in (alone, pair):
        for k, v in _weights(other, "hands").items():
            torch.testing.assert_close(bundle.tokenizers["hands"].state_dict()[k], v, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(bundle.hands_std, other.hands_std)
    # the joint rule couples them: the hands' first weights already depend on the parts built before them
    joint, _ = train_tokenizers(data, "part-recipes", 2, ("face", "upper", "hands"), CFG, joint=True)
    differ = [k for k, v in _weights(joint, "hands").items() if v.is_floating_point()
              and not torch.allclose(v, bundle.tokenizers["hands"].state_dict()[k], rtol=1e-3, atol=1e-5)]
    assert differ, "a jointly trained bundle gave the hands the weights of the hands trained alone"
    # one history, as a joint run logs it: each part's terms, the loss their sum
    assert [h["step"] for h in res.history] == [2, 4] and res.steps_done == 4
    alone_runs = [train_tokenizers(data, "part-recipes", 2, (p,), CFG)[1] for p in ("face", "upper", "hands")]
    for i, entry in enumerate(res.history):
        assert abs(entry["loss"] - sum(r.history[i]["loss"] for r in alone_runs)) < 1e-4 * entry["loss"]
        for r in alone_runs:
            assert all(entry[k] == v for k, v in r.history[i].items() if k not in ("step", "loss"))


def test_the_bundle_checkpoint_is_written_and_part_files_removed(tmp_path, one_thread):
    data = tokenizer_data(SLICE)
    path = tmp_path / "tok.pt"
    tok, res = train_tokenizers(data, "mgvqvae", 2, ("upper", "hands"), CFG, checkpoint=path)
    assert path.exists() and load_checkpoint(path).step == 4
    assert not part_checkpoint(path, "upper").exists() and not part_checkpoint(path, "hands").exists()
    again, res2 = train_tokenizers(data, "mgvqvae", 2, ("upper", "hands"), CFG, checkpoint=path)
    assert res2.seconds == 0.0  # loaded, not trained again
    for k, v in _weights(tok, "upper").items():
        torch.testing.assert_close(again.tokenizers["upper"].state_dict()[k], v)


def test_part_recipes_names_each_parts_recipe():
    assert variant_config("part-recipes", "hands", 4).decoder == "tcn"
    upper = variant_config("part-recipes", "upper", 4)
    assert (upper.scaled, upper.scaled_init, upper.drop_fine) == (True, "compensated-step", 0.0)
    assert variant_config("part-recipes", "face", 4) == variant_config("tcn-decoder", "face", 4)
    assert variant_config("part-recipes", "lower", 4) == variant_config("mgvqvae", "lower", 4)


def test_a_joint_bundle_saved_part_way_is_not_restarted_part_by_part(tmp_path, one_thread):
    import pytest

    from m3g_lite.errors import DataError

    data = tokenizer_data(SLICE)
    path = tmp_path / "tok.pt"
    train_tokenizers(data, "mgvqvae", 2, ("upper", "hands"), CFG, checkpoint=path, joint=True)
    before = path.read_bytes()
    more = TrainConfig(steps=6, batch_size=4, log_every=2, seed=3, threads=1)
    with pytest.raises(DataError, match=r"tok\.pt: field 'step': expected a bundle trained to 6 steps.*--joint"):
        train_tokenizers(data, "mgvqvae", 2, ("upper", "hands"), more, checkpoint=path)
    assert path.read_bytes() == before  # nothing on disk lost
    _, res = train_tokenizers(data, "mgvqvae", 2, ("upper", "hands"), more, checkpoint=path, joint=True)
    assert res.steps_done == 6 and res.steps_run == 2  # --joint resumes it
