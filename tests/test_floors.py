"""Floors of the results tables: trivial reconstructions that need no tokenizer (m3g_lite.floors)."""
from pathlib import Path

import numpy as np
import pytest
import torch

from m3g_lite.stage1 import tokenizer_data
from m3g_lite.data import Clip
from m3g_lite.floors import (RIDGE_NAME, best_model_scores, clip_mean, flag_columns, floor_table, format_floor_rows,
                             kmeans_frames, mean_pose_motion, no_translation, ridge_from_audio, training_mean)
from m3g_lite.metrics import diversity, face_mse, jrmse
from m3g_lite.motion import Motion
from m3g_lite.rotations import rot6d_to_matrix

DATA = Path(__file__).resolve().parents[1] / "data_samples"
POSE = ("face", "upper", "hands", "lower")


def random_clip(T, seed, moving=True):
    """Random joint rotations (< ~0.5 rad), expressions and, if ``moving``, a walk across the room."""
    rng = np.random.default_rng(seed)
    trans = np.cumsum(rng.normal(0, 0.02, (T, 3)), axis=0) if moving else np.zeros((T, 3))
    return Motion(rng.normal(0, 0.3, (T, 55, 3)), rng.normal(0, 1, (T, 100)), trans)


def constant_clip(T, seed):
    c = random_clip(1, seed)
    return Motion(np.repeat(c.poses, T, 0), np.repeat(c.expressions, T, 0), np.zeros((T, 3)) + [0.1, 0.9, -0.3])


@pytest.fixture(scope="module")
def corpus():
    torch.set_num_threads(1)
    return tokenizer_data(DATA)


def test_training_mean_of_one_constant_clip_reproduces_it():
    clip = constant_clip(12, seed=0)
    floor = training_mean([clip])
    rec = floor(clip)
    assert len(rec) == len(clip) and floor.name == "training mean" and not floor.oracle
    for p in POSE:
        assert jrmse(clip, rec, p) < 1e-12, p
    # Another clip of another length: the same still pose, at that clip's own first position.
    other = random_clip(30, seed=1)
    rec = floor(other)
    assert len(rec) == 30 and np.allclose(rec.poses, clip.poses[0], atol=1e-5)
    assert np.array_equal(rec.trans, np.repeat(other.trans[:1], 30, 0))


def test_mean_rotation_is_the_frame_weighted_rot6d_mean_made_a_rotation_again():
    # Spine1 (an upper-body joint) turned about z by 0.2 rad for 10 frames and 0.9 rad for 30.
    a, b = Motion.rest(10), Motion.rest(30)
    a.poses[:, 3] = (0, 0, 0.2)
    b.poses[:, 3] = (0, 0, 0.9)
    rec = training_mean([a, b])(Motion.rest(5))
    d6 = rec.to_features()[:, 3 * 6:4 * 6].astype(np.float64)  # (T, 6) spine1's Rot6D rows
    R = rot6d_to_matrix(d6)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-5) and np.allclose(np.linalg.det(R), 1, atol=1e-5)
    assert np.allclose(np.linalg.norm(d6[:, :3], axis=1), 1, atol=1e-5)  # the raw mean's row is shorter than 1
    # The first Rot6D row of R_z(t) is (cos t, -sin t, 0): its frame-weighted mean points at angle ...
    c, s = (10 * np.cos(0.2) + 30 * np.cos(0.9)) / 40, (10 * np.sin(0.2) + 30 * np.sin(0.9)) / 40
    assert np.hypot(c, s) < 0.99 and np.allclose(rec.poses[:, 3], (0, 0, np.arctan2(s, c)), atol=1e-5)
    # ... and not at the unweighted mean of the two clips' angles.
    assert abs(np.arctan2(s, c) - 0.55) > 0.1


def test_clip_mean_is_an_oracle_of_the_clip_itself():
    clip = random_clip(40, seed=2)
    floor = clip_mean()
    assert floor.oracle and floor.name.endswith("(oracle)")
    # On its own clip it beats the mean of an unrelated training set.
    train = [random_clip(40, seed=3)]
    for p in POSE:
        assert jrmse(clip, floor(clip), p) < jrmse(clip, training_mean(train)(clip), p), p


def test_no_translation_copies_the_pose_and_stands_still():
    clip = random_clip(50, seed=4)
    rec = no_translation()(clip)
    for p in POSE:
        assert jrmse(clip, rec, p) == 0.0, p  # exactly: the pose is the clip's own
    assert jrmse(clip, rec, "global") > 0
    assert np.array_equal(rec.trans, np.repeat(clip.trans[:1], 50, 0))


@pytest.mark.parametrize("K", [5, 8])
def test_kmeans_reconstructs_exactly_when_codes_are_not_fewer_than_distinct_frames(K):
    frames = random_clip(5, seed=5)
    order = np.arange(40) % 5
    train = Motion(frames.poses[order], frames.expressions[order], frames.trans[order])
    floor = kmeans_frames([train], K=K)
    held_out = Motion(frames.poses[[4, 0, 0, 2]], frames.expressions[[4, 0, 0, 2]], frames.trans[[4, 0, 0, 2]])
    for clip in (train, held_out):
        rec = floor(clip)
        for p in POSE:
            assert jrmse(clip, rec, p) < 1e-10, (K, p)


def test_kmeans_is_seeded_and_leaves_the_callers_random_state(corpus):
    train = [c.motion for c in corpus.train.clips]
    state = torch.get_rng_state()
    a = kmeans_frames(train, K=32, parts="face", seed=0)(corpus.eval_motions[0])
    assert torch.equal(state, torch.get_rng_state())
    b = kmeans_frames(train, K=32, parts="face", seed=0)(corpus.eval_motions[0])
    assert np.array_equal(a.expressions, b.expressions) and np.array_equal(a.poses, b.poses)
    # Only the face changed: the other parts are the clip's own.
    assert jrmse(corpus.eval_motions[0], a, "upper") == 0.0 and jrmse(corpus.eval_motions[0], a, "face") > 0


def test_kmeans_error_falls_as_the_codebook_grows(corpus):
    train = [c.motion for c in corpus.train.clips]
    w = [len(m) for m in corpus.eval_motions]

    def err(floor):
        return np.average([jrmse(m, floor(m), "upper") for m in corpus.eval_motions], weights=w)

    errs = [err(kmeans_frames(train, K=K, parts="upper")) for K in (4, 32, 256)]
    assert errs[0] >= errs[1] >= errs[2] > 0
    assert errs[-1] < err(training_mean(train))


def test_mean_pose_motion_is_the_training_mean_held_still():
    train = [random_clip(20, seed=6), random_clip(7, seed=7)]
    m = mean_pose_motion(train, 25, start_trans=(1.0, 0.9, 2.0))
    assert len(m) == 25 and np.array_equal(m.trans, np.tile((1.0, 0.9, 2.0), (25, 1)))
    assert diversity(m) < 1e-9  # a statue: no movement at all
    ref = training_mean(train)(Motion.rest(25))
    assert np.array_equal(m.poses, ref.poses) and np.array_equal(m.expressions, ref.expressions)


def test_flag_columns():
    floors = {"training mean": {"face": 1.0, "upper": 1.0, "hands": 1.0, "global": 0.5},
              "k-means of frames (K=256)": {"hands": 0.4, "global": 0.5},
              "clip mean (oracle)": {"face": 0.01, "upper": 0.01},  # never a model's floor
              "no translation": {"face": 0.0, "upper": 0.0, "global": 0.5}}  # 0: copies the pose, no floor of it
    model = {"face": 1.0, "upper": 0.5, "hands": 0.45, "global": 0.6, "lower": 0.1}
    # face at the training mean, global above it: cannot rank; hands clears the mean but not k-means
    assert flag_columns(model, floors) == {"face": "at floor: cannot rank", "upper": "", "hands": "above k-means",
                                           "global": "at floor: cannot rank", "lower": ""}
    assert flag_columns({"hands": 0.35}, floors) == {"hands": ""}  # below k-means too
    assert flag_columns({"upper": 0.8}, floors) == {"upper": ""}  # exactly 20 % below clears it
    assert flag_columns({"upper": 0.8}, floors, margin=0.25) == {"upper": "at floor: cannot rank"}
    summary = [{"part": "upper", "mean": 0.7}, {"part": "upper", "mean": 0.5}, {"part": "face", "mean": 2.0}]
    assert best_model_scores(summary) == {"upper": 0.5, "face": 2.0}
    with pytest.raises(ValueError, match="margin"):
        flag_columns(model, floors, margin=1.0)
    with pytest.raises(ValueError, match="finite"):
        flag_columns({"upper": float("nan")}, floors)


def test_bad_inputs_name_the_argument():
    clip = random_clip(10, seed=8)
    with pytest.raises(ValueError, match="train_motions: expected at least one Motion"):
        training_mean([])
    with pytest.raises(ValueError, match=r"train_motions\[1\]: expected a clip of at least 1 frame"):
        kmeans_frames([clip, Motion.rest(0)], K=4)
    with pytest.raises(ValueError, match="motion: expected a clip of at least 1 frame, got 0"):
        no_translation()(Motion.rest(0))
    with pytest.raises(ValueError, match="K must be a whole number of codes >= 1, got 0"):
        kmeans_frames([clip], K=0)
    with pytest.raises(ValueError, match="parts: expected one or more of"):
        kmeans_frames([clip], K=4, parts="global")
    with pytest.raises(ValueError, match="T must be"):
        mean_pose_motion([clip], 0)


def test_floor_table_on_the_corpus(corpus):
    table = floor_table(corpus)
    names = ["training mean", "clip mean (oracle)", "no translation", "k-means of frames (K=256)"]
    assert list(table) == names
    for name, cols in table.items():
        assert list(cols) == ["face", "upper", "hands", "lower", "global"]
        assert all(np.isfinite(v) and v >= 0 for v in cols.values()), name
    tm, cm, nt, km = (table[n] for n in names)
    for p in ("upper", "hands"):
        assert tm[p] > cm[p] > 0, p  # knowing the clip's own average posture helps
    assert all(nt[p] == 0.0 for p in POSE) and nt["global"] > 0
    # The pose floors stand at the first frame too: one "global" value for all four rows.
    assert len({cols["global"] for cols in table.values()}) == 1
    assert all(0 < km[p] < tm[p] for p in POSE)
    # Rows line up with ablate_tokenizer.format_summary's columns, also under a name longer than its column.
    rows = format_floor_rows(table, header=True).splitlines()
    assert all(len(r) == len(rows[0]) for r in rows[2:-1]) and "(copied)" in rows[4]
    with pytest.raises(ValueError, match="floor_table: parts"):
        floor_table(corpus, parts=("arms",))


# ---- ridge from audio (m3g_lite.ridge, exported by m3g_lite.floors) -------------------------------

def audio_clip(T, seed, channel=None, columns=5):
    """A rest-pose clip with random audio (T, columns) standing at (0.1, 0.9, -0.3); ``channel(audio)`` (T,)
    becomes its expression 0."""
    rng = np.random.default_rng(seed)
    audio = rng.normal(0, 1, (T, columns)).astype(np.float32)
    motion = Motion.rest(T)
    motion.trans[:] = (0.1, 0.9, -0.3)
    if channel is not None:
        motion.expressions[:, 0] = channel(audio)
    return Clip(f"2_synthetic_{seed}", motion, audio, None, None, 2)


def shifted(x, k):
    """(T,) x[t + k], the edge frame repeated past either end (as the ridge's lagged inputs)."""
    return x[np.clip(np.arange(len(x)) + k, 0, len(x) - 1)]


def linear_in_audio(a):
    """(T, C) audio -> (T,): a channel that is an exact linear function of onset and amplitude within +-6 frames."""
    return 0.05 + 0.3 * shifted(a[:, 0], -2) - 0.7 * shifted(a[:, 1], 3) + 0.2 * shifted(a[:, 0], 6)


def test_ridge_recovers_a_channel_linear_in_the_audio():
    train = [audio_clip(300, seed=s, channel=linear_in_audio) for s in range(3)]
    ridge = ridge_from_audio(train, audio_dim=2, penalty=0.0)
    assert ridge.name == RIDGE_NAME and not ridge.oracle and ridge.weights.shape == (2 * 13 + 1, 437)
    new = audio_clip(150, seed=9, channel=linear_in_audio)
    out = ridge(new)
    assert len(out) == 150 and np.allclose(out.expressions[:, 0], new.motion.expressions[:, 0], atol=1e-4)
    assert np.allclose(out.expressions[:, 1:], 0, atol=1e-5)  # a channel constant in training stays constant
    assert np.allclose(out.poses, 0, atol=1e-4)  # the rest pose, through Gram-Schmidt
    assert np.array_equal(out.trans, np.repeat(new.motion.trans[:1], 150, 0))  # held at the first position
    # The default penalty is next to ordinary least squares on ~1000 frames.
    near = ridge_from_audio(train, audio_dim=2)(new).expressions[:, 0]
    assert np.abs(near - new.motion.expressions[:, 0]).max() < 1e-2
    # Only the first audio_dim columns are read: the band energies (columns 2-4) change nothing.
    noisy = Clip(new.id, new.motion, new.audio.copy(), None, None, 2)
    noisy.audio[:, 2:] = 100.0
    assert np.array_equal(ridge(noisy).expressions, out.expressions)


def test_ridge_cannot_see_what_lies_outside_its_window():
    far = lambda a: shifted(a[:, 0], 10)  # 10 frames ahead: outside +-6, unpredictable from random audio
    train = [audio_clip(400, seed=s, channel=far) for s in range(3)]
    pred = ridge_from_audio(train, context=6)(audio_clip(400, seed=7, channel=far)).expressions[:, 0]
    assert np.std(pred) < 0.2  # about the mean (0), where the target's std is 1
    wide = ridge_from_audio(train, context=10)(audio_clip(400, seed=7, channel=far)).expressions[:, 0]
    assert np.std(wide) > 0.9


@pytest.fixture(scope="module")
def speech():
    """The predictor's split of data_samples: training clips and held-out clips, with their audio."""
    from m3g_lite.stage2 import predictor_data

    torch.set_num_threads(1)
    data = predictor_data(DATA)
    return data.train.clips, data.test


def test_ridge_beats_the_training_mean_on_the_corpus_face(speech):
    """The corpus's mouth follows the amplitude (m3g_lite.corpus.face): a linear map of the audio recovers part of
    it (issue 30: 3.795e-3 against the mean face's 4.584e-3 on data_samples' test split)."""
    train, test = speech
    ridge, floor = ridge_from_audio(train), training_mean([c.motion for c in train])
    gt = [c.motion for c in test]
    rec = [ridge(c) for c in test]
    assert [len(r) for r in rec] == [len(m) for m in gt]
    assert face_mse(gt, rec) < 0.9 * face_mse(gt, [floor(m) for m in gt])


def test_ridge_bad_inputs_say_what_is_wrong():
    good = audio_clip(20, seed=0)
    with pytest.raises(ValueError, match="train_clips: expected at least one Clip with audio, got none"):
        ridge_from_audio([])
    silent = Clip("2_silent_0", Motion.rest(20), None, None, None, 2)
    with pytest.raises(ValueError, match=r"train_clips\[1\]: clip '2_silent_0' has no audio"):
        ridge_from_audio([good, silent])
    with pytest.raises(ValueError, match=r"expected audio of shape \(20, >= 6\)"):
        ridge_from_audio([good], audio_dim=6)  # the clip has 5 columns
    short = Clip("2_short_0", Motion.rest(20), np.zeros((12, 2), np.float32), None, None, 2)
    with pytest.raises(ValueError, match=r"expected audio of shape \(20, >= 2\).*got \(12, 2\)"):
        ridge_from_audio([short])
    with pytest.raises(ValueError, match="expected a Clip with a Motion"):
        ridge_from_audio([Motion.rest(20)])
    for kw, what in (({"audio_dim": 0}, "audio_dim"), ({"context": -1}, "context"),
                     ({"penalty": float("nan")}, "penalty"), ({"penalty": -1.0}, "penalty")):
        with pytest.raises(ValueError, match=what):
            ridge_from_audio([good], **kw)
    with pytest.raises(ValueError, match="has no audio"):
        ridge_from_audio([good])(silent)  # and at prediction time
