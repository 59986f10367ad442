"""Generated motion follows a real person's speech (m3g_lite.experiments.human_speech, run by
scripts/experiments/human_speech.py; issue 30, deliverable 5).

The recordings (LJ Speech, public domain) live beside the checkout in ../shared/real_speech/ljspeech
(or $M3G_REAL_SPEECH), never in the repository: the tests that read them skip, with the reason, where
they are absent."""
from __future__ import annotations


import numpy as np
import pytest
import torch

from m3g_lite.experiments import human_speech
from m3g_lite.generate import DEFAULT_CHECKPOINT



HS = human_speech
FOLDER = HS.speech_folder()
needs_speech = pytest.mark.skipif(
    not HS.utterances(FOLDER),
    reason=f"no LJ Speech recordings in {FOLDER} (the real speech lives beside the checkout, in "
           f"../shared/real_speech/ljspeech; set ${HS.ENV} to another folder)")
needs_ckpt = pytest.mark.skipif(not DEFAULT_CHECKPOINT.exists(), reason="no shipped predictor checkpoint")


def test_seed_shift_test_passes_motion_that_follows_its_audio_and_fails_motion_that_does_not():
    """The per-recording test itself, on synthetic envelopes (needs no recording): speed that follows the
    onsets passes over every seed; the same speed against other audio does not."""
    rng = np.random.default_rng(0)
    onset = rng.random(900)
    follows = [onset + rng.normal(0, 2.0, 900) for _ in range(5)]
    out = HS.seed_shift_test(follows, onset)
    assert out["passes"] and out["p"] < 0.05 and len(out["per_seed"]) == 5, out
    assert not HS.seed_shift_test(follows, rng.random(900))["passes"]


@needs_speech
def test_recordings_join_consecutive_utterances_to_at_least_20_s():
    recs = HS.recordings(FOLDER)
    stems = [w.stem for w in HS.utterances(FOLDER)]
    assert len(recs) == HS.N_RECORDINGS
    flat = [u for r in recs for u in r.utterances]
    assert flat == stems[:len(flat)]  # consecutive, in file order, none skipped or repeated
    for r in recs:
        assert len(r.samples) >= HS.MIN_SECONDS * HS.SAMPLE_RATE
        assert len(r.utterances) >= 2  # no single utterance of these is 20 s long


@pytest.mark.slow
@needs_ckpt
@needs_speech
def test_generated_motion_follows_real_speech_on_4_of_5_recordings():
    """The must-show of issue 30: on >= 4 of 5 recordings of >= 20 s the shipped M3G's motion (mean synchrony
    over 5 generation seeds) beats the 95th percentile of its circularly shifted audio. And the test can fail:
    each recording's audio against another recording's motion does not hold it. About 30 s."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        out = HS.run(FOLDER, log=lambda *_: None)
    finally:
        torch.set_num_threads(before)
    table = [(r["seconds"], r["synchrony"], r["shifted_p95"], r["p"]) for r in out["recordings"]]
    assert all(r["seconds"] >= HS.MIN_SECONDS for r in out["recordings"])
    assert out["must_show"]["passed"] >= HS.MUST_PASS, table
    control = out["control_mismatched_motion"]
    assert control["passed"] < HS.MUST_PASS, [(r["synchrony"], r["shifted_p95"]) for r in control["recordings"]]


@pytest.mark.slow
@needs_ckpt
@needs_speech
def test_an_audio_map_changes_what_the_model_hears_not_the_onsets_it_is_tested_against():
    """run(audio_map=...) feeds the model the mapped features and tests its motion against each recording's own
    onsets: features played backwards take the shipped model's synchrony to near zero (measured: mean 0.095 ->
    0.007 over 2 seeds), which they could not if the onsets were mapped too. About 12 s."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        own, backwards = (HS.run(FOLDER, seeds=2, log=lambda *_: None, audio_map=f)
                          for f in (None, lambda a: a[::-1].copy()))
    finally:
        torch.set_num_threads(before)
    mean = {name: np.mean([r["synchrony"] for r in o["recordings"]]) for name, o in (("own", own), ("back", backwards))}
    assert mean["back"] < mean["own"] / 3, mean
    assert backwards["must_show"]["passed"] < HS.MUST_PASS <= own["must_show"]["passed"], mean


def _reship_diagnosis():
    import importlib.util

    from m3g_lite.paths import ROOT

    spec = importlib.util.spec_from_file_location("reship_diagnosis", ROOT / "scripts" / "experiments" / "reship_diagnosis.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_corpus_level_map_keeps_every_frames_order_and_takes_the_corpus_levels():
    """reship_diagnosis.level_matcher (the --matched rows): onset and amplitude remapped by rank onto the
    corpus's values, so a louder frame stays louder (ties stay tied), the remapped columns' quantiles are the
    corpus's, the band columns and the input are untouched."""
    from types import SimpleNamespace

    rng = np.random.default_rng(0)
    corpus = [SimpleNamespace(audio=np.column_stack([rng.exponential(2.0, 3000), rng.uniform(0, 0.2, 3000),
                                                     rng.normal(-40, 5, (3000, 3))]).astype(np.float32))
              for _ in range(3)]
    voice = np.column_stack([rng.gamma(4.0, 1.0, 1500), rng.uniform(0.05, 0.4, 1500),
                             rng.normal(-30, 5, (1500, 3))]).astype(np.float32)
    voice[:100, :2] = 0.0  # a stretch of digital silence: tied frames
    before = voice.copy()
    out = _reship_diagnosis().level_matcher(corpus)(voice)
    assert out.shape == voice.shape and out.dtype == np.float32
    np.testing.assert_array_equal(voice, before)
    np.testing.assert_array_equal(out[:, 2:], voice[:, 2:])
    pooled = np.concatenate([c.audio for c in corpus])
    for k in (0, 1):
        order = np.argsort(voice[:, k], kind="stable")
        assert np.all(np.diff(out[order, k]) >= 0)  # monotone: no frame overtakes a louder one
        assert np.ptp(out[:100, k]) == 0  # tied frames share one value
        q = [10, 50, 90]
        spread = np.ptp(pooled[:, k])
        np.testing.assert_allclose(np.percentile(out[:, k], q), np.percentile(pooled[:, k], q), atol=0.02 * spread)
        assert abs(np.median(voice[:, k]) - np.median(pooled[:, k])) > 0.1 * spread  # the map had work to do
