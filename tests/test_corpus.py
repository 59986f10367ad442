"""The synthetic corpus (data_samples/) and its generator (m3g_lite.corpus).

Checks the committed corpus (BEAT2 format, durations, annotations, size,
speaker styles, realism), the generator's bad-input refusals, and that a clip
regenerates byte for byte. Tests that need flite are skipped where it is not
installed; everything about the committed files runs anywhere.
"""
from __future__ import annotations

import filecmp
import json
import shutil
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from m3g_lite.corpus import (PRIMITIVES, SPEAKERS, load_annotations, make_clip, make_samples, regenerate_motion,
                             speaker_by_id)
from m3g_lite.corpus.build import SLICE_NUMBER, SLICE_SPEAKER, clip_id, make_slice
from m3g_lite.corpus.curves import envelope, minimum_jerk, two_bone_ik
from m3g_lite.corpus.stats import motion_stats
from m3g_lite.corpus.transcripts import parse_sentence, vocabulary
from m3g_lite.errors import DataError
from m3g_lite.motion import Motion

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "data_samples"
SLICE = CORPUS / "slice"
SLICE_ID = clip_id(speaker_by_id(SLICE_SPEAKER), SLICE_NUMBER)
HAS_FLITE = shutil.which("flite") is not None
needs_flite = pytest.mark.skipif(not HAS_FLITE, reason="flite is not installed (sudo apt-get install flite)")
FPS = 30


def _ids(folder=CORPUS):
    return sorted(p.stem for p in (folder / "smplxflame_30").glob("*.npz"))


@pytest.fixture(scope="module")
def motions():
    return {i: Motion.load(CORPUS / "smplxflame_30" / f"{i}.npz") for i in _ids()}


# ----------------------------------------------------------------------------- the committed corpus
def test_corpus_size_speakers_minutes_and_splits():
    files = [p for p in CORPUS.rglob("*") if p.is_file()]
    size = sum(p.stat().st_size for p in files)
    assert size <= 30 * 2 ** 20, f"data_samples/ is {size / 2 ** 20:.1f} MB, over the 30 MB budget"
    ids = _ids()
    assert len({i.split("_")[0] for i in ids}) >= 4
    split = dict(line.split(",") for line in (CORPUS / "train_test_split.csv").read_text().split()[1:])
    assert set(split) == set(ids)
    assert set(split.values()) == {"train", "val", "test"}
    frames = 0
    for i in ids:
        with np.load(CORPUS / "smplxflame_30" / f"{i}.npz") as z:
            frames += len(z["poses"])
    assert frames / FPS / 60 >= 8.0
    assert (CORPUS / "README.md").is_file()
    assert _ids(SLICE) == [SLICE_ID]


def test_every_npz_has_beat2_keys_dtypes_and_shapes():
    for folder in (CORPUS, SLICE):
        for i in _ids(folder):
            with np.load(folder / "smplxflame_30" / f"{i}.npz", allow_pickle=False) as z:
                assert set(z.files) == {"poses", "trans", "betas", "expressions", "mocap_frame_rate", "model", "gender"}
                T = len(z["poses"])
                assert z["poses"].dtype == np.float32 and z["poses"].shape == (T, 165)
                assert z["trans"].dtype == np.float64 and z["trans"].shape == (T, 3)
                assert z["betas"].dtype == np.float32 and z["betas"].shape == (300,)
                assert z["expressions"].dtype == np.float64 and z["expressions"].shape == (T, 100)
                assert int(z["mocap_frame_rate"]) == 30 and str(z["model"]) == "smplx2020"
                assert str(z["gender"]) == "neutral"
                assert np.all(z["poses"][:, 69:75] == 0)  # eyes are not modelled


def test_corpus_loads_through_data_without_warnings():
    from m3g_lite.data import Beat2Folder, summarize

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        folder = Beat2Folder(CORPUS)
        clips = folder.clips()
        assert len(clips) == len(_ids()) and {c.speaker for c in clips} == {s.id for s in SPEAKERS}
        assert all(c.words is not None and c.audio is not None for c in clips)
        assert summarize(CORPUS)["problems"] == []
        assert summarize(SLICE)["problems"] == []


def test_audio_textgrid_and_motion_durations_agree_within_one_frame():
    import soundfile as sf

    from m3g_lite.textgrid import read_textgrid

    for folder in (CORPUS, SLICE):
        for i in _ids(folder):
            info = sf.info(str(folder / "wave16k" / f"{i}.wav"))
            assert info.samplerate == 16000 and info.channels == 1 and info.subtype == "PCM_16"
            with np.load(folder / "smplxflame_30" / f"{i}.npz") as z:
                T = len(z["poses"])
            tiers = read_textgrid(folder / "textgrid" / f"{i}.TextGrid")
            assert list(tiers) == ["words", "phones"]
            xmax = max(e for _, e, _ in tiers["words"])
            assert abs(info.frames / 16000 - T / FPS) <= 1 / FPS
            assert abs(xmax - T / FPS) <= 1 / FPS
            assert sum(1 for *_, w in tiers["words"] if w) >= 5


def test_annotations_lie_inside_their_clips_with_known_durations():
    labels = set()
    for folder in (CORPUS, SLICE):
        for i in _ids(folder):
            meta = json.loads((folder / "annotations" / f"{i}.json").read_text())
            gestures = load_annotations(folder / "annotations" / f"{i}.json")
            with np.load(folder / "smplxflame_30" / f"{i}.npz") as z:
                T = len(z["poses"])
            assert meta["n_frames"] == T and meta["id"] == i
            for g in gestures:
                assert 0 <= g["start"] < g["end"] <= T, (i, g)
                assert g["part"] in ("upper", "hands", "lower", "face")
                labels.add(g["label"])
                if g["label"] in PRIMITIVES:  # hand_* shapes share the span of their arm gesture
                    lo, hi = PRIMITIVES[g["label"]].frames
                    assert lo <= g["end"] - g["start"] <= hi, (i, g)
    assert set(PRIMITIVES) <= labels, f"primitives never used: {set(PRIMITIVES) - labels}"


def test_load_annotations_refuses_bad_files(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        load_annotations(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"gestures": [{"label": "beat", "part": "upper", "start": 5}]}')
    with pytest.raises(DataError, match="end"):
        load_annotations(bad)
    bad.write_text("{not json")
    with pytest.raises(DataError, match="JSON"):
        load_annotations(bad)


def _wrist_speed(m: Motion) -> np.ndarray:
    j = m.joints()
    return np.linalg.norm(np.diff(j[:, [20, 21]], axis=0), axis=-1) * FPS  # (T-1, 2) left, right


def test_speakers_differ_measurably_in_style(motions):
    speed = {s.id: [] for s in SPEAKERS}
    for i, m in motions.items():
        speed[int(i.split("_")[0])].append(_wrist_speed(m))
    mean = {k: np.concatenate(v).mean(0) for k, v in speed.items()}  # (2,) per speaker
    overall = {k: float(v.mean()) for k, v in mean.items()}
    # the energetic speaker (2, awb) moves its hands clearly faster than the calm one (1, kal)
    assert overall[2] > 1.3 * overall[1]
    # handedness: speaker 3 leads with the left hand, speakers 1 and 4 with the right
    assert mean[3][0] > 1.1 * mean[3][1]
    assert mean[1][1] > 1.1 * mean[1][0] and mean[4][1] > mean[4][0]
    # rest postures differ: speaker 2 rests with the hands by the thighs, 3 with the forearms forward,
    # 1 and 4 with the hands together in front of the belly (wrist distance when no arm gesture runs)
    apart = {k: [] for k in speed}
    for i, m in motions.items():
        busy = np.zeros(len(m), bool)
        for g in load_annotations(CORPUS / "annotations" / f"{i}.json"):
            if g["part"] == "upper" and g["level"] in ("word", "phrase") and g["side"]:
                busy[max(0, g["start"] - 10):g["end"] + 10] = True
        j = m.joints()
        apart[int(i.split("_")[0])].append(np.linalg.norm(j[~busy, 20] - j[~busy, 21], axis=-1))
    rest = {k: float(np.median(np.concatenate(v))) for k, v in apart.items()}
    assert rest[2] > max(rest[1], rest[4]) + 0.12 and rest[3] > max(rest[1], rest[4]) + 0.08, rest


def test_motion_is_plausible(motions):
    for i, m in list(motions.items())[::4]:
        s = motion_stats(m)
        assert s["foot_contact"] >= 0.9, i                 # feet planted except on steps
        assert s["max_joint_step"] < 0.2, i                # no jumps (metres per frame)
        assert s["wrist_speed_max"] < 3.0, i
        assert 0.005 < s["jaw_median"] < 0.04, i
        angles = np.degrees(np.linalg.norm(m.poses, axis=-1)).max(0)  # (J,) largest rotation from rest
        assert angles[[18, 19]].max() < 150 and angles[[4, 5]].max() < 60  # elbows, knees
        assert angles[[12, 15]].max() < 45 and angles[[20, 21]].max() < 80  # neck/head, wrists
        assert angles[25:].max() < 110                      # fingers
        j = m.joints()
        assert np.all(j[:, [20, 21], 1] < j[:, [15], 1])    # hands stay below the head


def test_hands_never_enter_the_torso(motions):
    from m3g_lite.corpus.curves import fk
    from m3g_lite.rotations import axis_angle_to_matrix

    for i, m in list(motions.items())[::3]:
        G, p = fk(axis_angle_to_matrix(m.poses.astype(np.float64)), m.trans)
        hand = [20, 21] + list(range(25, 55))
        q = np.einsum("tji,tkj->tki", G[:, 9], p[:, hand] - p[:, 9][:, None])  # chest frame
        inside = (np.abs(q[..., 0]) < 0.12) & (q[..., 1] > -0.42) & (q[..., 1] < 0.22) & (q[..., 2] > -0.12) & (q[..., 2] < 0.10)
        assert not inside.any(), i


def test_vocabulary_file_matches_the_grammar():
    listed = (ROOT / "m3g_lite" / "corpus" / "vocabulary.txt").read_text().split()
    assert listed == vocabulary()


# ----------------------------------------------------------------------------- regeneration
def same_npz(a: Path, b: Path) -> bool:
    """The same members with the same bytes (every array's .npy, header included). Not the container's own
    bytes: Python's zipfile writes "version needed to extract" 45 or 20 for numpy's zip64 members depending
    on its patch release (3.11.7 and 3.11.2 differ), which says nothing about the data."""
    with zipfile.ZipFile(a) as za, zipfile.ZipFile(b) as zb:
        names = [i.filename for i in za.infolist()]
        return names == [i.filename for i in zb.infolist()] and all(za.read(n) == zb.read(n) for n in names)


def test_slice_motion_regenerates_byte_identical_from_its_files(tmp_path):
    motion, _ = regenerate_motion(SLICE, SLICE_ID)
    motion.save(tmp_path / "regen.npz")
    assert same_npz(tmp_path / "regen.npz", SLICE / "smplxflame_30" / f"{SLICE_ID}.npz")
    # and the file is deterministic as a zip: fixed member dates
    with zipfile.ZipFile(tmp_path / "regen.npz") as z:
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}


@needs_flite
def test_slice_regenerates_byte_identical_from_scratch(tmp_path):
    make_slice(tmp_path)
    assert same_npz(tmp_path / "smplxflame_30" / f"{SLICE_ID}.npz", SLICE / "smplxflame_30" / f"{SLICE_ID}.npz")
    for sub, ext in (("wave16k", ".wav"), ("textgrid", ".TextGrid"), ("annotations", ".json")):
        assert filecmp.cmp(tmp_path / sub / f"{SLICE_ID}{ext}", SLICE / sub / f"{SLICE_ID}{ext}", shallow=False), sub
    assert (tmp_path / "train_test_split.csv").read_text() == (SLICE / "train_test_split.csv").read_text()


@needs_flite
def test_one_corpus_clip_regenerates_byte_identical(tmp_path):
    cid = "4_slt_0_2_2"
    meta = json.loads((CORPUS / "annotations" / f"{cid}.json").read_text())
    make_clip(tmp_path, speaker_by_id(4), 2, seed=meta["seed"], seconds=meta["target_seconds"])
    assert filecmp.cmp(tmp_path / "wave16k" / f"{cid}.wav", CORPUS / "wave16k" / f"{cid}.wav", shallow=False)
    assert same_npz(tmp_path / "smplxflame_30" / f"{cid}.npz", CORPUS / "smplxflame_30" / f"{cid}.npz")
    assert json.loads((tmp_path / "annotations" / f"{cid}.json").read_text()) == meta


@needs_flite
def test_same_sentence_new_seed_gives_different_plausible_motion(tmp_path):
    text = ["I think *this* is what you need, not that one."]
    a = make_clip(tmp_path / "a", speaker_by_id(3), 1, seed=1, sentences=text)
    b = make_clip(tmp_path / "b", speaker_by_id(3), 1, seed=2, sentences=text)
    wav = "wave16k/3_rms_0_1_1.wav"
    assert filecmp.cmp(tmp_path / "a" / wav, tmp_path / "b" / wav, shallow=False)  # same speech
    ma = Motion.load(tmp_path / "a" / "smplxflame_30" / f"{a['id']}.npz")
    mb = Motion.load(tmp_path / "b" / "smplxflame_30" / f"{b['id']}.npz")
    assert len(ma) == len(mb)
    wa, wb = ma.joints()[:, 21], mb.joints()[:, 21]
    assert np.abs(wa - wb).max() > 0.05  # a different gesture performance
    for m in (ma, mb):
        assert motion_stats(m)["max_joint_step"] < 0.2


@needs_flite
def test_word_timings_agree_with_pocketsphinx():
    pytest.importorskip("pocketsphinx")
    from m3g_lite.corpus.build import speech_from_files
    from m3g_lite.corpus.speech import timing_agreement

    speech, _ = speech_from_files(SLICE / "wave16k" / f"{SLICE_ID}.wav", SLICE / "textgrid" / f"{SLICE_ID}.TextGrid",
                                  SLICE / "annotations" / f"{SLICE_ID}.json")
    agreement = timing_agreement(speech)
    assert agreement["median_s"] <= 1 / FPS and agreement["within_1_frame"] >= 0.7


# ----------------------------------------------------------------------------- bad input
def test_refuses_an_empty_transcript(tmp_path):
    for text in ("", "   ", "?!", []):
        with pytest.raises(DataError, match="transcript"):
            make_clip(tmp_path, SPEAKERS[0], 1, sentences=text)
    with pytest.raises(DataError, match="digits"):
        parse_sentence("We met 3 times.")
    assert not any(tmp_path.rglob("*.npz"))


def test_refuses_a_missing_tts_binary_with_the_install_command(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "nothing-here"))
    with pytest.raises(DataError, match="apt-get install flite"):
        make_samples(tmp_path / "out", minutes=0.1)
    assert not (tmp_path / "out").exists()


@needs_flite
def test_refuses_a_folder_holding_other_files_unless_told_to_overwrite(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(DataError, match="overwrite"):
        make_samples(out, minutes=0.05, speakers=[1], with_slice=False)
    summary = make_samples(out, minutes=0.05, speakers=[1], with_slice=False, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine"         # other files are left alone
    assert summary["clips"] == 1 and (out / "train_test_split.csv").exists()
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no temporary files left behind


@needs_flite
def test_a_run_stopped_half_way_leaves_a_corpus_of_the_clips_it_finished(tmp_path):
    """Ctrl-C after the first clip: the split file already lists it, and the folder opens as a corpus."""
    from m3g_lite.data import Beat2Folder

    def stop_after_one(line):
        raise KeyboardInterrupt

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        make_samples(out, minutes=0.6, speakers=[1], with_slice=False, progress=stop_after_one)
    folder = Beat2Folder(out)
    assert len(folder.ids()) == 1 and folder.ids()[0].startswith("1_kal_0_1_")


def test_minimum_jerk_envelope_and_ik_basics():
    assert minimum_jerk(0.0) == 0 and minimum_jerk(1.0) == 1 and abs(minimum_jerk(0.5) - 0.5) < 1e-12
    w = envelope(20, 6, 8)
    assert w.max() == pytest.approx(1.0) and w[0] < 0.05 and w[-1] < 0.05 and np.all(np.abs(np.diff(w)) < 0.35)
    # two-bone IK reaches a reachable target exactly, with the middle joint on the pole's side
    rng = np.random.default_rng(0)
    root = np.zeros((50, 3))
    target = rng.normal(size=(50, 3))
    target = 0.4 * target / np.linalg.norm(target, axis=1, keepdims=True)
    pole = np.tile([0.0, 0.0, -1.0], (50, 1))
    up, low, end = two_bone_ik(root, target, pole, np.array([0.26, 0, 0]), np.array([0.26, 0, 0]),
                               np.array([0.0, 0.0, 1.0]), np.tile(np.eye(3), (50, 1, 1)))
    elbow = (up @ np.array([0.26, 0, 0]))
    wrist = elbow + (up @ low @ np.array([0.26, 0, 0]))
    np.testing.assert_allclose(wrist, target, atol=1e-9)
    for R in (up, low):
        np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.tile(np.eye(3), (50, 1, 1)), atol=1e-9)


def test_supination_turns_the_palm_up():
    from m3g_lite.corpus.arms import arm_pose, solve_arms
    from m3g_lite.corpus.hands import shape
    from m3g_lite.skeleton import forward_kinematics

    from m3g_lite.rotations import matrix_to_axis_angle

    out = {}
    for twist in (-1.0, 1.4):
        local = np.tile(np.eye(3), (1, 55, 1, 1))
        pose = arm_pose((0.05, -0.25, 0.35), twist=twist, hand=shape("open"))[None]
        solve_arms(local, np.zeros((1, 3)), {"left": pose, "right": pose})
        j = forward_kinematics(matrix_to_axis_angle(local))[0]
        normals = []
        for w, index, pinky, sign in ((20, 25, 31, -1.0), (21, 40, 46, 1.0)):
            n = sign * np.cross(j[index] - j[w], j[pinky] - j[w])
            normals.append(n[1] / np.linalg.norm(n))  # y component: +1 = palm up
        out[twist] = normals
    assert min(out[1.4]) > 0.6 and max(out[-1.0]) < -0.3


def test_every_corpus_word_has_a_shipped_vector():
    """The transcripts' vocabulary is inside the shipped word-vector table (no unknown words in the corpus)."""
    from pathlib import Path

    from m3g_lite.text import WordVectors

    vocab = (Path(__file__).resolve().parents[1] / "m3g_lite/corpus/vocabulary.txt").read_text().split()
    table = WordVectors.load()
    missing = [w for w in vocab if w not in table]
    assert vocab and not missing, f"words without a vector: {missing[:10]} (rerun scripts/recipes/build_word_vectors.py)"


def test_every_beat_has_its_finger_flick_on_the_hands():
    """The hands' beat level (grammar.py): one hand_flick per beat, same frames, same side."""
    from m3g_lite.corpus import load_annotations

    notes = load_annotations("data_samples/annotations/2_awb_0_1_1.json")
    beats = sorted((a["start"], a["end"], a["side"]) for a in notes if a["label"] == "beat")
    flicks = [a for a in notes if a["label"] == "hand_flick"]
    assert beats and sorted((a["start"], a["end"], a["side"]) for a in flicks) == beats
    assert {(a["part"], a["level"]) for a in flicks} == {("hands", "beat")}
