"""Stage 2 accuracies (m3g_lite.stage2): seeded tokens left out, speech silenced or swapped, the majority baseline."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from m3g_lite.motion import FEATURE_DIM
from m3g_lite.bundle import M3G
from m3g_lite.stage2 import majority_accuracy, scored_tokens, token_accuracy
from m3g_lite.train import collate

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


@pytest.fixture(scope="module")
def model(tiny_m3g) -> M3G:
    return tiny_m3g()  # tests/conftest.py


def windows(clips=("a", "a", "b", "c"), T=64, seed=0) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [{"features": rng.normal(size=(T, FEATURE_DIM)).astype(np.float32), "speaker": 1, "clip": c, "start": 0,
             "audio": rng.random((T, 2), dtype=np.float32), "words": rng.integers(0, 100, T)} for c in clips]


def by_hand(model, wins, drive=None, keep_seed=False) -> dict[str, list[float]]:
    """Accuracy computed window by window, the speech taken from ``drive`` (default: the window itself)."""
    c = model.config.predictor
    hits = {p: np.zeros(c.granularities) for p in c.parts}
    counts = np.zeros(c.granularities)
    with torch.no_grad():
        for w, d in zip(wins, drive or wins):
            batch = collate([w])
            toks, _ = model.targets(batch["features"])
            speech = collate([d])
            batch = {**batch, "audio": speech["audio"]}
            if "words" in speech:
                batch["words"] = speech["words"]
            else:
                batch.pop("words", None)
            out = model(batch)
            for i in range(c.granularities):
                keep = scored_tokens(toks["face"][i].shape[1], i, 0 if keep_seed else c.seed_frames)
                for p in hits:
                    hits[p][i] += (out.logits[p][i].argmax(-1) == toks[p][i])[0, keep].sum().item()
                counts[i] += keep.sum()
    return {p: (h / counts).tolist() for p, h in hits.items()}


def test_scored_tokens_leave_out_exactly_the_seeded_frames():
    assert scored_tokens(64, 0, 8).tolist() == [False] * 8 + [True] * 56
    assert scored_tokens(8, 3, 8).tolist() == [False] + [True] * 7  # the one 8-frame token of the seed
    assert scored_tokens(16, 2, 6).tolist() == [False] + [True] * 15  # a token half-seeded is scored
    assert scored_tokens(5, 1, 0).all()


def test_token_accuracy_matches_a_window_by_window_count(model):
    wins = windows()
    got = token_accuracy(model, wins, batch_size=3)
    want = by_hand(model, wins)
    assert all(np.allclose(got[p], want[p]) for p in want)
    seeded = token_accuracy(model, wins, skip_seed=False)
    assert all(np.allclose(seeded[p], by_hand(model, wins, keep_seed=True)[p]) for p in want)


def test_silence_and_mismatched_speech_are_what_they_say(model):
    wins = windows()
    silent = [{k: (np.zeros_like(v) if k == "audio" else v) for k, v in w.items() if k != "words"} for w in wins]
    got = token_accuracy(model, wins, speech="silence")
    assert all(np.allclose(got[p], by_hand(model, wins, drive=silent)[p]) for p in got)
    # window 0 and 1 are clip "a": each takes the speech of the next window of ANOTHER clip (2, 2, 3, 0)
    got = token_accuracy(model, wins, speech="mismatched", batch_size=2)
    want = by_hand(model, wins, drive=[wins[2], wins[2], wins[3], wins[0]])
    assert all(np.allclose(got[p], want[p]) for p in got)
    with pytest.raises(ValueError, match="at least two clips"):
        token_accuracy(model, windows(clips=("a", "a")), speech="mismatched")
    with pytest.raises(ValueError, match="speech must be one of"):
        token_accuracy(model, wins, speech="loud")


def test_majority_baseline_answers_the_most_frequent_training_token(model):
    train, val = windows(("a", "b", "c"), seed=1), windows(("d", "e"), seed=2)
    got = majority_accuracy(model, train, val)
    c = model.config.predictor
    for p in c.parts:
        for i in range(c.granularities):
            with torch.no_grad():
                tr = torch.cat([t[i].reshape(-1) for t in [model.targets(collate(train)["features"])[0][p]]])
                va, _ = model.targets(collate(val)["features"])
            top = torch.bincount(tr).argmax()
            keep = torch.from_numpy(scored_tokens(va[p][i].shape[1], i, c.seed_frames))
            assert got[p][i] == pytest.approx((va[p][i][:, keep] == top).float().mean().item())


def test_token_cache_gives_each_window_the_window_its_seed_is_generated_in(tiny_m3g):
    """generated_seeds: the window before ends where this window's seed ends (L - O frames earlier)."""
    from m3g_lite.data import Clip, Windows
    from m3g_lite.motion import Motion
    from m3g_lite.stage2 import TokenCache

    rng = np.random.default_rng(0)
    clips = [Clip(c, Motion.from_features(rng.normal(size=(T, FEATURE_DIM)).astype(np.float32) * 0.1),
                  rng.random((T, 5), dtype=np.float32), ["w"] * T, None, 1) for c, T in (("a", 200), ("b", 100))]
    wins = Windows(clips, length=64, stride=20)
    O = 8
    plain = TokenCache(wins, tiny_m3g())
    assert not any(k.startswith("before/") for k in plain[0])  # the paper's training: nothing added
    cache = TokenCache(wins, tiny_m3g(generated_seeds=0.5))
    starts = [wins.index[i] for i in range(len(wins))]
    for i, (ci, s) in enumerate(starts):
        item = cache[i]
        assert item["before/ok"] == float(s >= 64 - O)
        if s >= 64 - O:
            np.testing.assert_array_equal(item["before/features"][-O:], item["features"][:O])
            np.testing.assert_array_equal(item["before/audio"], clips[ci].audio[s - 56:s + 8])
        else:
            np.testing.assert_array_equal(item["before/features"], item["features"])
    assert {cache[i]["before/ok"] for i in range(len(wins))} == {0.0, 1.0}
