"""Generation: windows, determinism, the generate command, bad input, transcript alignment."""
from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from m3g_lite.errors import DataError
from m3g_lite.generate import DEFAULT_CHECKPOINT, drift, generate_motion
from m3g_lite.inputs import speech_inputs
from m3g_lite.motion import Motion
from m3g_lite.bundle import M3G
from m3g_lite.tokenizer import token_lengths, token_size

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parent.parent
WAV = ROOT / "data_samples" / "wave16k" / "1_kal_0_1_1.wav"
TEXTGRID = ROOT / "data_samples" / "textgrid" / "1_kal_0_1_1.TextGrid"


@pytest.fixture(scope="module")
def model(tiny_m3g) -> M3G:
    return tiny_m3g()  # tests/conftest.py


def features(T: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.random((T, 2), dtype=np.float32), rng.integers(0, 100, T)


@pytest.mark.parametrize("T", [8, 63, 64, 65, 500])
def test_windowed_generation_keeps_the_frame_count_exactly(model, T):
    audio, words = features(T)
    gen = generate_motion(model, audio, words)
    assert len(gen.motion) == T
    assert [len(q) for q in gen.tokens["upper"]] == token_lengths(T, 4)
    assert gen.alpha_body.shape[0] == T
    assert gen.windows == max(1, -(-(T - 8) // 56))


def test_generation_is_deterministic_for_a_seed(model):
    audio, words = features(200)
    a = generate_motion(model, audio, words, temperature=1.0, seed=3)
    b = generate_motion(model, audio, words, temperature=1.0, seed=3)
    c = generate_motion(model, audio, words, temperature=1.0, seed=4)
    assert all(np.array_equal(x, y) for x, y in zip(a.tokens["hands"], b.tokens["hands"]))
    assert np.array_equal(a.motion.poses, b.motion.poses)
    assert not all(np.array_equal(x, y) for x, y in zip(a.tokens["hands"], c.tokens["hands"]))


def test_the_shipped_model_generates_the_same_tokens_at_one_and_two_threads():
    """`generate` defaults to one thread (faster here, see m3g_lite/cli/generate.py): that must not change what
    is generated, or the CLI would disagree with the notebooks, which run at two. The tokens are the same, and so
    is the body's decoding (plain convolutions); the face, decoded by oneDNN's convolutions after the window
    loop, can differ in its last bits (measured on this clip: 7e-7 in the decoder's output, 4e-8 rad in the
    jaw's rotation)."""
    from m3g_lite.stage2 import m3g_from_checkpoint

    shipped = m3g_from_checkpoint(DEFAULT_CHECKPOINT)
    inputs = speech_inputs(WAV)
    before = torch.get_num_threads()
    runs = []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            runs.append(generate_motion(shipped, inputs.audio[:600], inputs.words[:600], seed=5))  # the clip's 17.5 s: 10 windows
    finally:
        torch.set_num_threads(before)
    one, two = runs
    assert all(np.array_equal(x, y) for p in one.tokens for x, y in zip(one.tokens[p], two.tokens[p]))
    assert np.array_equal(one.motion.trans, two.motion.trans)
    for field in ("poses", "expressions"):
        assert np.abs(getattr(one.motion, field) - getattr(two.motion, field)).max() < 1e-6, field


def test_each_window_continues_from_the_previous_one(model):
    """Window 1's seed frames (its body hints, Eq. 9) are window 0's decoded motion at frames 56-63."""
    seen = []
    handle = model.predictor.register_forward_pre_hook(lambda mod, args, kwargs: seen.append(kwargs),
                                                       with_kwargs=True)
    outs = []
    handle2 = model.predictor.register_forward_hook(lambda mod, args, kwargs, out: outs.append(out), with_kwargs=True)
    try:
        generate_motion(model, *features(120), temperature=0.0)
    finally:
        handle.remove()
        handle2.remove()
    assert len(seen) == 2
    hints = seen[1]["hints"][0]  # (64, 320)
    assert hints[:8, -1].eq(1).all() and hints[8:].eq(0).all()  # 8 known frames, the rest masked
    tok0 = {p: [lg.argmax(-1) for lg in outs[0].logits[p]] for p in ("upper", "hands", "lower")}
    want = torch.cat([model.tokenizers[p].decode(tok0[p])[0, 56:64] for p in ("upper", "hands", "lower")], dim=-1)
    assert torch.allclose(hints[:8, :-1], want, atol=1e-6)
    first = seen[0]["hints"][0]
    assert torch.allclose(first[:8, :-1], model.seed_pose.float().expand(8, -1))  # window 0 starts from the seed pose


def test_too_short_audio_is_rejected(model):
    with pytest.raises(DataError, match="at least 8 frames"):
        generate_motion(model, np.zeros((5, 2), np.float32))


def test_speech_inputs_modes_and_notes(tmp_path):
    with_grid = speech_inputs(WAV, textgrid=TEXTGRID)
    assert with_grid.mode == "textgrid" and with_grid.words.max() > 1
    audio_only = speech_inputs(WAV)
    assert audio_only.mode == "audio only" and not audio_only.words.any()
    assert any("audio only" in n for n in audio_only.notes)
    from m3g_lite.audio import write_wav

    write_wav(tmp_path / "silence.wav", np.zeros(16000, np.float32))
    assert any("silent" in n for n in speech_inputs(tmp_path / "silence.wav").notes)
    write_wav(tmp_path / "click.wav", np.zeros(1000, np.float32))  # 0.06 s: 2 frames
    with pytest.raises(DataError, match="click.wav.*duration|duration.*click.wav"):
        speech_inputs(tmp_path / "click.wav")
    with pytest.raises(DataError, match="no such file"):
        speech_inputs(tmp_path / "missing.wav")


def test_mismatched_transcript_falls_back_to_audio_only():
    wrong = speech_inputs(WAV, transcript="the quick brown fox jumps over the lazy dog " * 3)
    assert wrong.mode == "audio only" and any("alignment failed" in n for n in wrong.notes)
    right = speech_inputs(WAV, transcript=" ".join(w for _, _, w in speech_inputs(WAV, textgrid=TEXTGRID).intervals))
    assert right.mode == "aligned transcript" and right.words.max() > 1


def test_drift_measures_the_floor_distance():
    m = Motion.rest(30)
    m.trans[:, 0] = np.linspace(0, 3, 30)
    m.trans[:, 1] = 5.0  # height does not count
    d = drift(m)
    assert d["end_m"] == pytest.approx(3.0) and d["max_m"] == pytest.approx(3.0)


# ---- the command, on the shipped checkpoint ------------------------------------------------------

needs_ckpt = pytest.mark.skipif(not DEFAULT_CHECKPOINT.exists(), reason="no shipped predictor checkpoint")


@needs_ckpt
def test_generate_command_on_a_corpus_wav(tmp_path, capsys):
    from m3g_lite.cli import main

    out = tmp_path / "gen.npz"
    assert main(["generate", str(WAV), "--textgrid", str(TEXTGRID), "-o", str(out), "--json", "--threads", "1"]) == 0
    figures = json.loads(capsys.readouterr().out)
    m = Motion.load(out)
    n_audio = speech_inputs(WAV).audio.shape[0]
    assert len(m) == n_audio == figures["frames"] and figures["mode"] == "textgrid"
    with np.load(out) as z:  # BEAT2 keys and shapes, so the SMPL-X Blender add-on opens it
        assert z["poses"].shape == (len(m), 165) and z["expressions"].shape == (len(m), 100)
        assert z["trans"].shape == (len(m), 3) and np.isfinite(z["poses"]).all()
    # the shift test of m3g_lite.pairing on the written motion and this speech, reported as computed
    from m3g_lite import pairing as P

    t = P.shift_test(P.speed_envelope(m), P.onset_envelope(speech_inputs(WAV).audio, n_frames=len(m)))
    assert figures["synchrony"] == round(t.r, 4) and figures["synchrony_p"] == round(t.p, 4)
    assert figures["synchrony_shifted_p95"] == round(t.percentile95, 4)
    # --decode-sigma 0 decodes as the paper does: the same length, jerkier (m3g_lite.smoothing)
    raw = tmp_path / "raw.npz"
    assert main(["generate", str(WAV), "--textgrid", str(TEXTGRID), "-o", str(raw), "--decode-sigma", "0",
                 "--threads", "1"]) == 0
    r = Motion.load(raw)
    assert len(r) == len(m) and P.smoothness(r).acceleration > 1.3 * P.smoothness(m).acceleration


@needs_ckpt
def test_generate_command_on_another_sample_rate(tmp_path, capsys):
    import librosa
    import soundfile as sf

    from m3g_lite.audio import load_audio
    from m3g_lite.cli import main

    x, _ = load_audio(WAV)
    y = librosa.resample(x, orig_sr=16000, target_sr=44100)
    sf.write(tmp_path / "speech44k.wav", y, 44100)
    out = tmp_path / "gen.npz"
    assert main(["generate", str(tmp_path / "speech44k.wav"), "-o", str(out), "--threads", "1"]) == 0
    printed = capsys.readouterr().out
    assert "audio only" in printed and "joint speed vs the speech's onsets: r = " in printed
    assert abs(len(Motion.load(out)) - speech_inputs(WAV).audio.shape[0]) <= 1


ESPEAK_TEXT = ("When I was a student, I walked to school every morning, and the road was long. But you know, "
               "the best part was the people. We talked about everything: books, music, and the strange weather. "
               "Some days it rained so hard that we ran, laughing, from one door to the next. Later, when I moved "
               "away, I missed that walk more than I expected. So here is my advice. Take the long way, now and "
               "then, and listen to the people beside you.")


@needs_ckpt
@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed (.ci/run installs it)")
def test_generated_motion_follows_a_voice_the_corpus_never_had(tmp_path, capsys):
    """An unseen voice (espeak-ng's formant synthesis; the corpus is flite's voices), at 22.05 kHz, audio
    only: the motion's joint speed follows its onsets above the 95th percentile of shifted audio. A second
    synthetic voice; a real person's speech is tests/test_human_speech.py."""
    import subprocess

    from m3g_lite.cli import main

    wav = tmp_path / "unseen.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(wav), ESPEAK_TEXT], check=True,
                   capture_output=True)
    out = tmp_path / "gen.npz"
    assert main(["generate", str(wav), "-o", str(out), "--json", "--threads", "1"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["mode"] == "audio only" and figures["frames"] > 600
    assert figures["synchrony"] > figures["synchrony_shifted_p95"], figures


@needs_ckpt
def test_generate_command_bad_input(tmp_path, capsys):
    from m3g_lite.cli import main

    assert main(["generate", str(WAV), "-o", str(tmp_path / "x.npz"), "--speaker", "99"]) == 2
    assert "speaker 99" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # refused where it is parsed (tests/test_hostile_inputs.py)
        main(["generate", str(WAV), "-o", str(tmp_path / "x.txt")])
    assert e.value.code == 2 and ".npz" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


@needs_ckpt
def test_checkpoint_of_another_configuration_is_a_clear_error(tmp_path):
    from m3g_lite.stage2 import m3g_from_checkpoint
    from m3g_lite.checkpoint import load_checkpoint

    good = m3g_from_checkpoint(DEFAULT_CHECKPOINT)
    other = M3G(good.tokenizers, dataclasses.replace(good.config.predictor, width=32))
    with pytest.raises(DataError, match="width"):
        load_checkpoint(DEFAULT_CHECKPOINT, other)
    tok_ck = ROOT / "checkpoints" / "tokenizer_mgvqvae.pt"
    with pytest.raises(DataError, match="model_class"):
        m3g_from_checkpoint(tok_ck)
    ck = load_checkpoint(DEFAULT_CHECKPOINT)
    assert ck.model_class == "M3G"


@pytest.mark.parametrize("chains", [1, 3, 7])
def test_chains_cover_every_window_and_seed_each_from_its_predecessor(model, chains):
    """Batched chains: every window but window 0 is (finally) seeded by its predecessor's motion."""
    T = 8 + 7 * 56  # 7 windows
    seen = []
    handle = model.predictor.register_forward_pre_hook(lambda mod, args, kwargs: seen.append(kwargs["hints"]),
                                                       with_kwargs=True)
    try:
        gen = generate_motion(model, *features(T), temperature=0.0, chains=chains)
    finally:
        handle.remove()
    per = -(-7 // chains)
    n_chains = len(range(0, 7, per))
    assert len(seen) == per + (1 if n_chains > 1 else 0)  # one batch per step, plus the chain-start pass
    assert sum(h.shape[0] for h in seen) == 7 + n_chains - 1
    assert len(gen.motion) == T and gen.windows == 7


def test_sampling_follows_the_softmax_of_the_scores():
    from m3g_lite.generate import _choose

    logits = torch.tensor([0.0, 1.0, 2.0]).expand(1, 40000, 3)
    g = torch.Generator().manual_seed(0)
    for t in (1.0, 0.5):
        freq = torch.bincount(_choose(logits, t, g).flatten(), minlength=3) / 40000
        assert torch.allclose(freq, torch.softmax(logits[0, 0] / t, 0), atol=0.01)
    assert torch.equal(_choose(logits, 0.0, None), torch.full((1, 40000), 2))


def test_crossfade_keeps_single_windows_and_blends_only_the_overlaps(model):
    from m3g_lite.generate import _crossfade_decode

    g = torch.Generator().manual_seed(0)
    win = [{p: [torch.randint(0, 16, (64 // token_size(i),), generator=g) for i in range(4)] for p in model.tokenizers.parts}
           for _ in range(3)]
    one = _crossfade_decode(model, win[:1], 56, 8, None)
    ref = model.tokenizers.decode_tokens(win[0])
    assert np.allclose(one.poses, ref.poses, atol=1e-5)  # one window: exactly its own decoding
    three = _crossfade_decode(model, win, 56, 8, None)
    assert len(three) == 8 + 3 * 56
    mid = model.tokenizers.decode_tokens(win[1])  # window 1 alone, frames 56..120 of the clip
    # outside the overlaps the clip is window 1's own motion (rotations; translation integrates)
    assert np.allclose(three.poses[64:112], mid.poses[8:56], atol=1e-4)


def test_long_recordings_decode_in_batches_to_the_same_motion(model, monkeypatch):
    """The cross-fade decodes DECODE_BATCH windows at a time (flat memory for long speech): the motion is the
    one a single batch gives, up to rounding."""
    import m3g_lite.generate as G

    audio, words = features(8 + 40 * 56)  # 40 windows
    batched = generate_motion(model, audio, words, seed=3)
    monkeypatch.setattr(G, "DECODE_BATCH", 10_000)
    whole = generate_motion(model, audio, words, seed=3)
    assert batched.windows == 40 and G.DECODE_BATCH == 10_000  # (restored after the test)
    # the same up to float rounding: a convolution may take another kernel for another batch size
    assert np.abs(batched.motion.poses - whole.motion.poses).max() < 1e-5
    assert np.abs(batched.motion.trans - whole.motion.trans).max() < 1e-5


@needs_ckpt
def test_train_predictor_command_on_a_single_clip_folder(tmp_path, capsys):
    """A folder with one clip and no split file: the last 20 % is held out, training runs, JSON comes out."""
    from m3g_lite.cli import main
    from m3g_lite.stage2 import m3g_from_checkpoint

    out = tmp_path / "m3g.pt"
    assert main(["train-predictor", "--data", str(ROOT / "data_samples" / "slice"), "--steps", "3",
                 "--batch-size", "4", "--threads", "1", "--ship", "--json", "-o", str(out)]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["steps"] == 3 and "last 20%" in figures["held_out"]
    assert set(figures["token_accuracy"]) == {"face", "upper", "hands", "lower"}
    assert all(0 <= a <= 1 for accs in figures["token_accuracy"].values() for a in accs)
    model = m3g_from_checkpoint(out)
    assert model.config.predictor.speakers == (2,)
    # the face read-out's gains were fitted after training and shipped with the weights (m3g_lite.face_readout)
    assert bool((model.face_gain != 1).any()) and torch.all((model.face_gain >= 0) & (model.face_gain <= 1))


def test_chosen_coarse_input_trains_teacher_forced_and_generates_coarse_to_fine(tiny_m3g):
    """coarse_input="chosen": the loss feeds the true coarser tokens, generation the ones it chose."""
    from m3g_lite.train import collate

    m = tiny_m3g(coarse_input="chosen")
    rng = np.random.default_rng(0)
    batch = collate([{"features": rng.normal(size=(64, 437)).astype(np.float32), "speaker": 1,
                      "audio": rng.random((64, 2), dtype=np.float32), "words": rng.integers(0, 100, 64)}])
    loss = m.loss(batch).total
    loss.backward()
    toks, _ = m.targets(batch["features"])
    grad = m.predictor.branches["upper"].heads.coarse[0].weight.grad  # (h, K): rows of the true 2-frame tokens
    used = set(toks["upper"][1].flatten().tolist())
    assert torch.isfinite(loss) and all(grad[:, k].abs().sum() > 0 for k in used)
    assert all(grad[:, k].abs().sum() == 0 for k in set(range(16)) - used)  # only the true tokens were seen
    audio, words = features(200)
    a = generate_motion(m, audio, words, seed=3)
    b = generate_motion(m, audio, words, seed=3)
    assert len(a.motion) == 200 and all(np.array_equal(x, y) for x, y in zip(a.tokens["upper"], b.tokens["upper"]))
    greedy = generate_motion(m, audio, words, temperature=0.0)
    assert not all(np.array_equal(x, y) for x, y in zip(a.tokens["upper"], greedy.tokens["upper"]))


@pytest.mark.parametrize("coarse_input", ["soft", "chosen"])
@pytest.mark.parametrize("temperature", [0.0, 0.8])
def test_the_plain_loop_is_the_batched_path_with_one_chain(tiny_m3g, coarse_input, temperature):
    """generate_reference (one window after another, written to be read) == generate_motion(chains=1);
    with several chains the batched path differs (each chain starts from the mean pose first)."""
    from m3g_lite.generate import generate_reference

    model = tiny_m3g(coarse_input=coarse_input)
    T = 8 + 5 * 56 + 13  # 6 windows, the last one padded
    audio, words = features(T, seed=3)
    ref = generate_reference(model, audio, words, temperature=temperature, seed=5)
    fast = generate_motion(model, audio, words, temperature=temperature, seed=5, chains=1).motion
    assert len(ref) == len(fast) == T
    np.testing.assert_array_equal(ref.to_features(), fast.to_features())
    if temperature > 0:
        other = generate_motion(model, audio, words, temperature=temperature, seed=5, chains=3).motion
        assert not np.array_equal(other.to_features(), fast.to_features())


@pytest.mark.parametrize("sigma", [0.0, 0.75, 3.0])
def test_motion_from_model_in_chunks_equals_one_pass(model, monkeypatch, sigma):
    """A long clip is converted 2048 frames at a time: the same numbers as the whole clip at once."""
    import m3g_lite.part_tokenizers as tk

    rng = np.random.default_rng(0)
    outputs = {p: torch.from_numpy(rng.normal(size=(5000, d)).astype(np.float32))
               for p, d in (("upper", 78), ("hands", 180), ("lower", 61), ("face", 106))}
    start = np.array([0.5, 0.9, -1.0])
    chunked = model.tokenizers.motion_from_model(outputs, start, sigma=sigma)
    monkeypatch.setattr(tk, "_CHUNK", 10 ** 6)
    whole = model.tokenizers.motion_from_model(outputs, start, sigma=sigma)
    for f in ("poses", "expressions", "trans"):
        assert np.array_equal(getattr(chunked, f), getattr(whole, f)), f


def test_release_memory_is_safe_to_call_anywhere():
    from m3g_lite import _env

    _env.release_memory()
    _env.release_memory()  # the C library is looked up once
    assert _env._LIBC is not None  # decided: the library, or False where there is no malloc_trim


def test_the_face_readout_changes_the_face_only_and_tokens_keeps_the_old_one(model):
    """face_readout='expected' (the default) decodes the face from its expected codes; the body, its tokens and
    the translation are the same numbers as with 'tokens', which decodes the face's chosen tokens."""
    from m3g_lite.skeleton import JOINT_NAMES

    audio, words = features(150, seed=3)
    a = generate_motion(model, audio, words, seed=2)
    b = generate_motion(model, audio, words, seed=2, face_readout="tokens")
    jaw = JOINT_NAMES.index("jaw")  # the face part's one joint
    body = [j for j in range(a.motion.poses.shape[1]) if j != jaw]
    assert np.array_equal(a.motion.poses[:, body], b.motion.poses[:, body])
    assert np.array_equal(a.motion.trans, b.motion.trans)
    assert all(np.array_equal(x, y) for p in a.tokens for x, y in zip(a.tokens[p], b.tokens[p]))
    assert not np.allclose(a.motion.expressions, b.motion.expressions)
    with pytest.raises(ValueError, match="face_readout"):
        generate_motion(model, audio, words, face_readout="mean")


def test_expected_codes_of_one_hot_distributions_are_the_chosen_codes(model):
    tok = model.tokenizers["face"]
    torch.manual_seed(0)
    G, K = tok.config.granularities, tok.config.codebook_size
    toks = [torch.randint(K, (2, 64 // token_size(i))) for i in range(G)]
    onehot = [torch.nn.functional.one_hot(t, K).float() for t in toks]
    torch.testing.assert_close(tok.decode_expected(onehot), tok.decode(toks))
