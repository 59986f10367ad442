"""The BEAT2-layout folder reader, clip alignment, windows and the info verb."""
import json
import warnings

import numpy as np
import pytest

from m3g_lite import DataError, load_clip
from m3g_lite.audio import write_wav
from m3g_lite.cli import main
from m3g_lite.data import Beat2Folder, FeatureStats, Windows, speaker_of, summarize
from m3g_lite.motion import Motion
from m3g_lite.textgrid import write_textgrid

SR = 16000


def make_clip(root, clip_id, seconds=3.0, audio_seconds=None, tg_seconds=None, seed=0):
    """Write one recording in the BEAT2 layout: motion, a tone burst wav, a two-word TextGrid."""
    rng = np.random.default_rng(seed)
    T = int(round(seconds * 30))
    m = Motion(rng.normal(0, 0.1, (T, 55, 3)), rng.normal(0, 0.1, (T, 100)), np.zeros((T, 3)))
    m.save(root / "smplxflame_30" / f"{clip_id}.npz")
    a = audio_seconds if audio_seconds is not None else seconds
    t = np.arange(int(a * SR)) / SR
    write_wav(root / "wave16k" / f"{clip_id}.wav", 0.3 * np.sin(2 * np.pi * 220 * t) * (np.sin(2 * np.pi * 2 * t) > 0))
    g = tg_seconds if tg_seconds is not None else a
    write_textgrid(root / "textgrid" / f"{clip_id}.TextGrid",
                   {"words": [(0.0, 0.5, ""), (0.5, 1.0, "hello"), (1.0, 1.5, "there"), (1.5, g, "")]}, xmax=g)
    return m


@pytest.fixture
def folder(tmp_path):
    for i, kind in [(1, "train"), (2, "train"), (3, "val"), (4, "test")]:
        make_clip(tmp_path, f"{i % 2 + 1}_demo_0_{i}_{i}", seconds=3 + i * 0.5, seed=i)
    (tmp_path / "train_test_split.csv").write_text(
        "id,type\n2_demo_0_1_1,train\n1_demo_0_2_2,train\n2_demo_0_3_3,val\n1_demo_0_4_4,test\n")
    return tmp_path


def test_load_clip_aligns_streams(folder):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        clip = load_clip(folder / "smplxflame_30/2_demo_0_1_1.npz", folder / "wave16k/2_demo_0_1_1.wav",
                         folder / "textgrid/2_demo_0_1_1.TextGrid")
    T = len(clip.motion)
    assert T == 105 and clip.audio.shape == (T, 5) and len(clip.words) == T
    assert clip.words[15:30] == ["hello"] * 15 and clip.words[0] == "" and clip.speaker == 2


def test_small_mismatch_crops_large_one_refuses(tmp_path):
    make_clip(tmp_path, "1_a_0_1_1", seconds=3.0, audio_seconds=3.5)
    with pytest.warns(UserWarning, match="cropping"):
        clip = load_clip(tmp_path / "smplxflame_30/1_a_0_1_1.npz", tmp_path / "wave16k/1_a_0_1_1.wav")
    assert len(clip.motion) == len(clip.audio) == 90
    make_clip(tmp_path, "1_b_0_1_1", seconds=3.0, audio_seconds=8.0)
    with pytest.raises(DataError, match=r"1_b_0_1_1.wav: field 'duration'"):
        load_clip(tmp_path / "smplxflame_30/1_b_0_1_1.npz", tmp_path / "wave16k/1_b_0_1_1.wav")


@pytest.mark.parametrize("tg_seconds", [4.0, 2.0])
def test_textgrid_longer_or_shorter_than_audio_is_an_error(tmp_path, tg_seconds):
    make_clip(tmp_path, "1_c_0_1_1", seconds=3.0, tg_seconds=tg_seconds)
    with pytest.raises(DataError, match="1_c_0_1_1.TextGrid"):
        load_clip(tmp_path / "smplxflame_30/1_c_0_1_1.npz", tmp_path / "wave16k/1_c_0_1_1.wav",
                  tmp_path / "textgrid/1_c_0_1_1.TextGrid")


def test_folder_splits_speakers_and_windows(folder):
    f = Beat2Folder(folder)
    assert f.ids("train") == ["1_demo_0_2_2", "2_demo_0_1_1"] and f.ids("test") == ["1_demo_0_4_4"]
    assert f.speakers() == [1, 2]
    clips = f.clips("train")
    assert [c.split for c in clips] == ["train", "train"]
    w = Windows(clips, length=64, stride=20)
    # 120 and 105 frames -> floor((T - 64) / 20) + 1 windows each
    assert len(w) == (120 - 64) // 20 + 1 + (105 - 64) // 20 + 1
    item = w[0]
    assert item["features"].shape == (64, 437) and item["audio"].shape == (64, 5)
    # any start, stride or not; out of range is an error naming the clip
    np.testing.assert_array_equal(w.item_at(0, 20)["features"], w[1]["features"])
    assert w.item_at(0, 7)["start"] == 7
    with pytest.raises(IndexError, match=clips[0].id):
        w.item_at(0, 120 - 63)
    stats = FeatureStats.from_arrays([c.motion.to_features() for c in clips])
    normed = Windows(clips, stats=stats)[0]["features"]
    assert np.isfinite(normed).all() and stats.std.min() > 0


def test_feature_stats_save_load(tmp_path):
    s = FeatureStats.from_arrays([np.random.default_rng(0).normal(size=(50, 4))])
    s.save(tmp_path / "stats.npz")
    back = FeatureStats.load(tmp_path / "stats.npz")
    np.testing.assert_array_equal(back.mean, s.mean)
    x = np.ones((3, 4))
    np.testing.assert_allclose(s.denormalize(s.normalize(x)), x, atol=1e-6)


def test_summarize_reports_problems(folder):
    (folder / "wave16k/1_demo_0_4_4.wav").unlink()
    (folder / "train_test_split.csv").write_text((folder / "train_test_split.csv").read_text() + "2_demo_0_9_9,test\n")
    s = summarize(folder)
    assert s["clips"] == 4 and s["speakers"] == [1, 2] and set(s["splits"]) == {"train", "val", "test"}
    text = "\n".join(s["problems"])
    assert "no wave16k/1_demo_0_4_4.wav" in text and "2_demo_0_9_9" in text


def test_bad_split_file_and_ids(tmp_path, folder):
    (folder / "train_test_split.csv").write_text("name,kind\nx,train\n")
    with pytest.raises(DataError, match="columns id,type"):
        Beat2Folder(folder)
    (folder / "train_test_split.csv").write_text("id,type\n2_demo_0_1_1,training\n")
    with pytest.raises(DataError, match="line 2"):
        Beat2Folder(folder)
    with pytest.raises(DataError, match="no such folder"):
        Beat2Folder(tmp_path / "absent")
    with pytest.raises(DataError, match="speaker"):
        speaker_of("scott_0_1_1")


def test_info_verb_json_and_text(folder, capsys):
    assert main(["info", str(folder), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["clips"] == 4 and out["problems"] == []
    assert main(["info", str(folder / "smplxflame_30/2_demo_0_1_1.npz")]) == 0
    text = capsys.readouterr().out
    assert "frames: 105" in text and "speaker: 2" in text
    assert main(["info", str(folder / "smplxflame_30/missing.npz")]) == 1
    assert "no such file" in capsys.readouterr().out
