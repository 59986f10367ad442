"""Tests of m3g_lite.textgrid and m3g_lite.text: TextGrids, words per frame, word vectors, vocab.pkl."""
from __future__ import annotations

import os
import pickle
import sys
import types

import numpy as np
import pytest

from m3g_lite import text, textgrid
from m3g_lite.errors import DataError
from m3g_lite.text import WordVectors

TIERS = {
    "words": [(0.0, 0.35, ""), (0.35, 0.6, "hello"), (0.6, 0.62, ""), (0.62, 1.1, "world"),
              (1.1, 1.5, "")],
    "phones": [(0.0, 0.35, ""), (0.35, 0.41, "HH"), (0.41, 0.5, "AH0"), (0.5, 0.6, "L OW1"),
               (0.6, 1.5, 'say "hi"')],
}

SHORT = '''File type = "ooTextFile"
Object class = "TextGrid"

0
1.5
<exists>
2
"IntervalTier"
"words"
0
1.5
3
0
0.4
""
0.4
1.0
"yes"
1.0
1.5
""
"TextTier"
"beats"
0
1.5
2
0.25
"b1"
0.75
"b2"
'''


def assert_tiers_close(a, b):
    assert list(a) == list(b)
    for name in a:
        assert len(a[name]) == len(b[name])
        for (s1, e1, t1), (s2, e2, t2) in zip(a[name], b[name]):
            assert abs(s1 - s2) < 1e-6 and abs(e1 - e2) < 1e-6 and t1 == t2


def test_round_trip(tmp_path):
    path = textgrid.write_textgrid(tmp_path / "a.TextGrid", TIERS)
    assert_tiers_close(textgrid.read_textgrid(path), TIERS)
    body = path.read_text()
    assert body.startswith('File type = "ooTextFile"') and "intervals [1]:" in body  # long format
    assert '"say ""hi"""' in body                                                  # Praat's quote escape


def test_short_format_and_points(tmp_path):
    path = tmp_path / "short.TextGrid"
    path.write_text(SHORT)
    tiers = textgrid.read_textgrid(path)
    assert tiers["words"] == [(0.0, 0.4, ""), (0.4, 1.0, "yes"), (1.0, 1.5, "")]
    assert tiers["beats"] == [(0.25, 0.25, "b1"), (0.75, 0.75, "b2")]
    again = textgrid.read_textgrid(textgrid.write_textgrid(tmp_path / "long.TextGrid", tiers))
    assert_tiers_close(again, tiers)  # the point tier stays a point tier


def test_legacy_short_header(tmp_path):
    """Older Praat versions wrote the short format with the header 'File type = "ooTextFile short"'."""
    path = tmp_path / "legacy.TextGrid"
    lines = SHORT.splitlines()
    assert lines[0] == 'File type = "ooTextFile"'
    path.write_text("\n".join(['File type = "ooTextFile short"', *lines[1:]]) + "\n")
    (tmp_path / "short.TextGrid").write_text(SHORT)
    assert textgrid.read_textgrid(path) == textgrid.read_textgrid(tmp_path / "short.TextGrid")


def test_utf16_file(tmp_path):
    path = tmp_path / "u16.TextGrid"
    path.write_bytes(SHORT.replace('"yes"', '"café"').encode("utf-16"))  # Praat's non-ASCII encoding
    assert textgrid.read_textgrid(path)["words"][1][2] == "café"


def test_writer_fills_gaps(tmp_path):
    tiers = textgrid.read_textgrid(textgrid.write_textgrid(tmp_path / "g.TextGrid", {"words": [(0.5, 1.0, "hi")]},
                                                   xmax=2.0))
    assert tiers["words"] == [(0.0, 0.5, ""), (0.5, 1.0, "hi"), (1.0, 2.0, "")]


def _long(intervals_block, n=2, header='File type = "ooTextFile"\nObject class = "TextGrid"\n'):
    return (header + f'\nxmin = 0\nxmax = 1\ntiers? <exists>\nsize = 1\nitem []:\n  item [1]:\n'
            f'    class = "IntervalTier"\n    name = "words"\n    xmin = 0\n    xmax = 1\n'
            f'    intervals: size = {n}\n' + intervals_block)


def _iv(k, a, b, t=""):
    return f'    intervals [{k}]:\n      xmin = {a}\n      xmax = {b}\n      text = "{t}"\n'


BAD = {
    "empty": ("", "file"),
    "header": ("hello world\n1 2 3\n", "header"),
    "no_tiers": ('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\ntiers? <absent>\n',
                 "tiers"),
    "zero_tiers": ('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\n'
                   "tiers? <exists>\nsize = 0\n", "tiers"),
    "non_numeric": (_long(_iv(1, 0, "abc") + _iv(2, 0.5, 1)), "tier 'words' interval [1] xmax"),
    "end_before_start": (_long(_iv(1, 0, 0.5) + _iv(2, 0.9, 0.7)), "tier 'words' interval [2]"),
    "overlap": (_long(_iv(1, 0, 0.6) + _iv(2, 0.5, 1)), "tier 'words' interval [2]"),
    "unordered": (_long(_iv(1, 0.5, 1) + _iv(2, 0, 0.5)), "tier 'words' interval [2]"),
    "truncated": (_long(_iv(1, 0, 0.5)), "tier 'words' interval [2] xmin"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_textgrids_name_file_and_field(tmp_path, case):
    content, field = BAD[case]
    path = tmp_path / f"{case}.TextGrid"
    path.write_text(content)
    with pytest.raises(DataError) as e:
        textgrid.read_textgrid(path)
    assert str(path) in str(e.value)
    assert e.value.field == field and f"field '{field}'" in str(e.value)


def test_missing_textgrid(tmp_path):
    with pytest.raises(DataError, match="field 'file'") as e:
        textgrid.read_textgrid(tmp_path / "none.TextGrid")
    assert "none.TextGrid" in str(e.value)


def test_check_duration():
    assert textgrid.check_duration(TIERS, 1.5 + 0.02, "x.TextGrid") == pytest.approx(-0.02)
    textgrid.check_duration(TIERS, 1.5 - 0.03, "x.TextGrid")
    for audio_s in (1.5 + 0.05, 1.5 - 0.05):
        with pytest.raises(DataError, match="x.TextGrid: field 'xmax'"):
            textgrid.check_duration(TIERS, audio_s, "x.TextGrid")


def test_words_per_frame():
    words = text.words_per_frame(TIERS, 45)  # 1.5 s at 30 fps
    # frame t is sampled at (t + 0.5) / 30 s
    assert words[:10] == [""] * 10                      # centres up to 0.3167 s
    assert words[10:18] == ["hello"] * 8                # 0.35 .. 0.5833 s
    assert words[18] == ""                              # 0.6167 s: inside the 20 ms pause
    assert words[19:33] == ["world"] * 14               # 0.65 .. 1.0833 s
    assert words[33:] == [""] * 12
    assert text.words_per_frame(TIERS["words"], 60)[-15:] == [""] * 15  # past the grid: silence
    assert text.words_per_frame(TIERS, 3, tier="phones") == ["", "", ""]


def test_word_indices_per_frame():
    vocab = WordVectors(["hello", "world"], np.eye(2, 3, dtype=np.float32))
    idx = text.word_indices_per_frame(TIERS, 45, vocab)
    assert idx.dtype == np.int64 and idx.shape == (45,)
    assert set(idx[10:18]) == {2} and set(idx[19:33]) == {3} and idx[0] == text.SILENCE
    assert vocab.index("Hello,") == 2 and vocab.index("nope") == text.UNKNOWN and vocab.index("") == 0


@pytest.fixture(scope="module")
def glove():
    return WordVectors.load()


def test_shipped_vectors(glove):
    assert glove.dim == 50 and len(glove) >= 6000
    assert "you" in glove and "the" in glove and "don't" in glove
    assert text.WORD_VECTORS_PATH.stat().st_size < 1_000_000
    out = glove.lookup(["the", "", "zzqxq", "you", "zzqxq"])
    assert out.vectors.shape == (5, 50) and out.vectors.dtype == np.float32
    assert np.abs(out.vectors[0]).sum() > 0
    assert not out.vectors[1].any() and not out.vectors[2].any()  # silence and unknown: zeros
    assert out.unknown == {"zzqxq": 2}
    assert out.indices.tolist()[1:3] == [text.SILENCE, text.UNKNOWN]
    np.testing.assert_array_equal(glove.weights[out.indices], out.vectors)


def test_similar_words_are_closer(glove):
    assert glove.similarity("good", "great") > glove.similarity("good", "table")
    assert glove.similarity("man", "woman") > glove.similarity("man", "table")
    assert glove.similarity("do", "don't") > glove.similarity("do", "table")


def test_frame_word_embeddings(glove):
    c = text.frame_word_embeddings(TIERS, 45, glove)
    assert c.shape == (45, 50) and c.dtype == np.float32
    np.testing.assert_allclose(c[12], glove.embed(["hello"])[0])
    assert not c[:10].any() and not c[33:].any()


# -- BEAT2 vocab.pkl ---------------------------------------------------------------------------
class Vocab:  # mimics BEAT2's class; pickled under a module name m3g_lite does not have
    pass


@pytest.mark.parametrize("protocol", [0, 2, 4, 5])
def test_beat2_vocab_pickle(tmp_path, monkeypatch, protocol):
    v = Vocab()
    v.name = "beat_english"
    v.word2index = {"<pad>": 0, "hello": 1, "world": 2}
    v.index2word = {0: "<pad>", 1: "hello", 2: "world"}
    v.word_embedding_weights = np.arange(9 * 300, dtype=np.float32).reshape(3 * 3, 300)[:3] / 100
    path = tmp_path / "vocab.pkl"
    with monkeypatch.context() as m:  # pretend to be BEAT2's dataloaders.build_vocab module
        pkg, mod = types.ModuleType("dataloaders"), types.ModuleType("dataloaders.build_vocab")
        mod.Vocab = Vocab
        m.setitem(sys.modules, "dataloaders", pkg)
        m.setitem(sys.modules, "dataloaders.build_vocab", mod)
        m.setattr(Vocab, "__module__", "dataloaders.build_vocab")
        path.write_bytes(pickle.dumps(v, protocol=protocol))
    assert b"dataloaders" in path.read_bytes()
    with pytest.warns(UserWarning, match="pickle"):
        wv = WordVectors.from_beat2_vocab(path)
    assert wv.dim == 300 and len(wv) == 3
    assert wv.index("hello") == 3  # BEAT2 row 1, shifted by m3g_lite's two reserved indices
    np.testing.assert_allclose(wv.embed(["world"])[0], v.word_embedding_weights[2])


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch pwned_by_pickle",))


def test_beat2_vocab_refuses_code(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "vocab.pkl"
    path.write_bytes(pickle.dumps(_Evil()))
    with pytest.warns(UserWarning), pytest.raises(DataError, match="system, refused") as e:
        WordVectors.from_beat2_vocab(path)
    assert str(path) in str(e.value) and e.value.field == "pickle"
    assert not (tmp_path / "pwned_by_pickle").exists()


def test_beat2_vocab_from_numpy1(tmp_path, monkeypatch):
    # BEAT2's file predates numpy 2, whose arrays pickle as numpy.core.*, not numpy._core.*
    v = Vocab()
    v.word2index, v.index2word = {"hi": 0}, ["hi"]  # a list index2word is accepted too
    v.word_embedding_weights = np.ones((1, 300), np.float64)
    with monkeypatch.context() as m:
        mod = types.ModuleType("vocab_utils")
        mod.Vocab = Vocab
        m.setitem(sys.modules, "vocab_utils", mod)
        m.setattr(Vocab, "__module__", "vocab_utils")
        raw = pickle.dumps(v, protocol=2)  # protocol 2 names globals as "module\nname\n" text
    raw = raw.replace(b"numpy._core.multiarray\n", b"numpy.core.multiarray\n")
    assert b"numpy.core.multiarray" in raw
    path = tmp_path / "vocab.pkl"
    path.write_bytes(raw)
    with pytest.warns(UserWarning):
        wv = WordVectors.from_beat2_vocab(path)
    np.testing.assert_array_equal(wv.embed(["hi"]), np.ones((1, 300), np.float32))
