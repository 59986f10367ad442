"""Bad input, verb by verb: each row is (verb and arguments, expected exit code, a fragment of the message).

A bad value ends as one line on stderr naming the flag or the file, what was expected and what was given,
with exit code 2, before any work starts; nothing on disk is touched. Adding a verb means adding rows.
``{tmp}`` in a row is a fresh folder, ``{file}`` an existing file in it, ``{wav}`` / ``{npz}`` corpus files,
``{empty}`` a valid npz of 0 frames, ``{nodata}`` an empty folder, ``{fifo}`` a named pipe.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from m3g_lite.cli import main

ROOT = Path(__file__).resolve().parent.parent
WAV = ROOT / "data_samples" / "wave16k" / "1_kal_0_1_1.wav"
NPZ = ROOT / "data_samples" / "smplxflame_30" / "1_kal_0_1_1.npz"
DATA = ROOT / "data_samples"

ROWS = [
    # (arguments, exit code, fragment of the one-line message)
    ("train-tokenizer --data {data} --threads 0 -o {tmp}/t.pt", 2, "--threads: expected a whole number >= 1"),
    ("train-tokenizer --data {data} --steps -3 -o {tmp}/t.pt", 2, "--steps: expected a whole number >= 1, got -3"),
    ("train-tokenizer --data {data} --batch-size 0 -o {tmp}/t.pt", 2, "--batch-size: expected a whole number >= 1"),
    ("train-tokenizer --data {data} --granularities 0 -o {tmp}/t.pt", 2, "--granularities: expected a whole number >= 1"),
    ("train-tokenizer --data {data} --granularities 12 -o {tmp}/t.pt", 2, "and <= 7, got 12"),
    ("train-tokenizer --data {data} --seed 99999999999999999999 -o {tmp}/t.pt", 2, "--seed: expected a whole number"),
    ("train-tokenizer --data {data} --device tpu -o {tmp}/t.pt", 2, "--device: expected auto, cpu, cuda or cuda:N"),
    ("train-tokenizer --data {data} --device cuda:7 -o {tmp}/t.pt", 2, "CUDA device"),
    ("train-tokenizer --data {tmp}/missing -o {tmp}/t.pt", 2, "--data: " + "{tmp}/missing: no such folder"),
    ("train-tokenizer --data {file} -o {tmp}/t.pt", 2, "a file, expected a folder"),
    ("train-tokenizer --data {data} -o {tmp}", 2, "is a folder: expected a file name to write"),
    ("train-predictor --data {data} --tokenizer {tmp}/none.pt -o {tmp}/m.pt", 2, "--tokenizer: {tmp}/none.pt: no such file"),
    ("train-predictor --data {data} --threads two -o {tmp}/m.pt", 2, "expected a whole number >= 1 and <= 256, got 'two'"),
    ("train-feature-net --data {data}", 2, "-o/--output"),  # never a silent overwrite of the shipped network
    ("ablate-tokenizer --data {data} --seeds 0", 2, "--seeds: expected a whole number >= 1, got 0"),
    ("ablate-tokenizer --data {data} --granularities 2 9", 2, "--granularities: expected a whole number >= 1 and <= 7"),
    ("ablate-predictor --data {data} --gen-seeds 0", 2, "--gen-seeds: expected a whole number >= 1"),
    ("evaluate --data {data} --seeds 0", 2, "--seeds: expected a whole number >= 1, got 0"),
    ("evaluate --data {data} --checkpoint {tmp}/none.pt", 2, "no such file"),
    ("generate {wav} -o {tmp}/g.npz --temperature -1", 2, "--temperature: expected a finite number >= 0 and <= 10"),
    ("generate {wav} -o {tmp}/g.npz --temperature nan", 2, "got nan"),
    ("generate {wav} -o {tmp}/g.npz --temperature inf", 2, "got inf"),
    ("generate {wav} -o {tmp}/g.npz --temperature 1e6", 2, "got 1e6"),
    ("generate {wav} -o {tmp}/g.npz --decode-sigma -0.5", 2, "--decode-sigma: expected a finite number >= 0"),
    ("generate {wav} -o {tmp}/g.npy", 2, "expected a .npz path"),
    ("generate {wav} -o {tmp}/g.npz --video {tmp}/g.avi", 2, "--video: expected a .mp4 or .gif path"),
    ("generate {tmp}/none.wav -o {tmp}/g.npz", 2, "no such file"),
    ("generate {tmp} -o {tmp}/g.npz", 2, "a folder, expected a file"),
    ("generate {wav} -o {tmp}/g.npz --speaker -1", 2, "--speaker: expected a whole number >= 0"),
    ("render {npz} -o {tmp}/r.gif --every 0", 2, "--every: expected a whole number >= 1, got 0"),
    ("render {npz} -o {tmp}/r.gif --seconds -1", 2, "--seconds: expected a finite number > 0"),
    ("render {npz} -o {tmp}/r.avi", 2, "expected a .gif or .mp4 path"),
    ("render {npz} -o {tmp}/r.gif --audio {tmp}/none.wav", 2, "--audio: {tmp}/none.wav: no such file"),
    ("make-samples {tmp}/corpus --minutes inf", 2, "--minutes: expected a finite number > 0 and <= 600, got inf"),
    ("make-samples {tmp}/corpus --minutes nan", 2, "got nan"),
    ("make-samples {tmp}/corpus --minutes 0", 2, "got 0"),
    ("site -o {file}", 2, "is a file: expected a folder to write into"),
    ("student-edition --source {tmp}/missing", 2, "--source: {tmp}/missing: no such folder"),
    ("sweep-health --save-dir {tmp}/missing --data {data} --results {tmp}/h.jsonl", 2, "no such folder"),
    # found by the library, not the parser: the same one line (m3g_lite.errors.DataError), exit code 2
    ("train-tokenizer --data {data} --speakers 99 --steps 1 -o {tmp}/t.pt", 2,
     "expected at least one clip of speakers [99], got none"),
    ("train-predictor --data {data} --speakers 99 --steps 1 -o {tmp}/m.pt", 2,
     "expected at least one training clip of speakers [99], got none"),
    ("generate {file} -o {tmp}/g.npz", 2, "existing.txt"),
    ("generate {fifo} -o {tmp}/g.npz", 2, "not a regular file (a pipe or a device), expected a file"),
    ("render {empty} -o {tmp}/r.gif", 2, "field 'poses': expected at least one frame to render, got 0 frames"),
    ("slide {npz} -o {tmp}/s.png --labels a b", 2, "--labels: expected one label per clip (1), got 2"),
    ("slide {npz} -o {tmp}/s.png --frame 99999", 2, "field 'poses': expected at least 100000 frames for --frame 99999"),
    ("slide {npz} -o {tmp}/s.png --size 100 96", 2, "--size: expected a multiple of 16 pixels, got '100'"),
    ("slide {npz} -o {tmp}/s.jpg", 2, "expected a .png or .gif or .mp4 path"),
    ("slide {empty} -o {tmp}/s.png", 2, "field 'poses': expected at least one frame to render, got 0 frames"),
    ("render {npz} -o {tmp}/r.gif --seconds 0.01", 2, "got 0 frames in its first 0.01 s"),
    ("make-samples {tmp}/corpus --speakers 42", 2, "--speakers: invalid choice: 42 (choose from 1, 2, 3, 4)"),
    ("train-tokenizer --data {nodata} --steps 1 -o {tmp}/t.pt", 2, "expected a folder of motion .npz files"),
    ("train-predictor --data {nodata} --steps 1 -o {tmp}/m.pt", 2, "expected a folder of motion .npz files"),
]


def test_a_clip_without_frames_is_a_problem_not_a_nan(tmp_path, capsys):
    """info on a valid npz of 0 frames: a named problem and exit code 1, as text and as JSON (no NaN)."""
    import json

    from m3g_lite.motion import Motion

    path = Motion.rest(0).save(tmp_path / "2_empty_0_1_1.npz")
    assert main(["info", str(path)]) == 1
    assert "expected at least one frame, got 0 frames" in capsys.readouterr().out
    assert main(["info", str(path), "--json"]) == 1
    summary = json.loads(capsys.readouterr().out)  # strict JSON: NaN would not parse back as a number
    assert summary["frames"] == 0 and "foot_contact" not in summary and len(summary["problems"]) == 1
    empty = tmp_path / "folder"
    empty.mkdir()
    codes = [main(["info", str(empty)]), main(["info", str(empty), "--json"])]
    assert codes == [1, 1]  # the same verdict either way


@pytest.mark.parametrize("row", ROWS, ids=[r[0].split()[0] + ": " + r[2][:40] for r in ROWS])
def test_bad_input_is_one_clear_line(row, tmp_path, capsys):
    args, code, fragment = row
    import os

    from m3g_lite.motion import Motion

    file = tmp_path / "existing.txt"
    file.write_text("keep me\n")
    (tmp_path / "nodata").mkdir()
    os.mkfifo(tmp_path / "speech.wav")
    fill = {"tmp": str(tmp_path), "file": str(file), "wav": str(WAV), "npz": str(NPZ), "data": str(DATA),
            "empty": str(Motion.rest(0).save(tmp_path / "2_empty_0_1_1.npz")), "nodata": str(tmp_path / "nodata"),
            "fifo": str(tmp_path / "speech.wav")}
    argv = args.format(**fill).split()
    before = sorted(p.name for p in tmp_path.iterdir())
    try:
        got = main(argv)
    except SystemExit as e:  # refused by the parser
        got = e.code
    err = capsys.readouterr().err
    assert got == code, err
    assert fragment.format(**fill) in err, err
    assert err.count("\n") == 1 and err.startswith("error: "), f"not one line: {err!r}"
    assert sorted(p.name for p in tmp_path.iterdir()) == before and file.read_text() == "keep me\n"  # nothing written


def test_textgrid_without_a_words_tier_is_named_not_guessed(tmp_path, capsys):
    """Several tiers and none called "words": an error naming them (the first tier could be phones)."""
    import soundfile as sf

    from m3g_lite.text import write_textgrid

    end = sf.info(str(WAV)).duration  # the TextGrid must cover the audio, or that error comes first
    tg = write_textgrid(tmp_path / "x.TextGrid", {"phones": [(0.0, 0.5, "HH")], "notes": [(0.0, 0.5, "x")]}, xmax=end)
    code = main(["generate", str(WAV), "-o", str(tmp_path / "g.npz"), "--textgrid", str(tg)])
    err = capsys.readouterr().err
    assert code == 2 and "expected a tier named 'words' (or a single tier), got tiers ['phones', 'notes']" in err
    assert not (tmp_path / "g.npz").exists()


def test_split_file_saved_by_a_spreadsheet_is_read(tmp_path):
    """A UTF-8 byte-order mark before the header (Excel's "CSV UTF-8") is not a broken header."""
    import shutil

    from m3g_lite.data import Beat2Folder

    folder = tmp_path / "beat2"
    shutil.copytree(DATA / "slice", folder)
    text = (folder / "train_test_split.csv").read_text()
    (folder / "train_test_split.csv").write_bytes("\ufeff".encode() + text.encode())
    assert Beat2Folder(folder).split_of == Beat2Folder(DATA / "slice").split_of


def test_a_wav_cut_short_is_named_not_shortened(tmp_path, capsys):
    """A copy that stopped early: the header says 17.5 s, the file holds about a third. Not 6 s of motion."""
    cut = tmp_path / "cut.wav"
    cut.write_bytes(WAV.read_bytes()[:200_000])
    code = main(["generate", str(cut), "-o", str(tmp_path / "g.npz")])
    err = capsys.readouterr().err
    assert code == 2 and "field 'data'" in err and "the file is cut short" in err and err.count("\n") == 1
    assert not (tmp_path / "g.npz").exists()


def test_interrupted_training_is_one_line_and_resumes(tmp_path, capsys, monkeypatch):
    """Ctrl-C during training: the checkpoint is saved, one line says so, exit code 130; the next run
    resumes and its summary counts only the steps it ran."""
    from m3g_lite import train as T

    real = T.epoch_batches

    def interrupt_after(n):
        def batches(*a, **k):
            for i, b in enumerate(real(*a, **k)):
                if i == n:
                    raise KeyboardInterrupt
                yield b
        return batches

    out = tmp_path / "tok.pt"
    args = ["train-tokenizer", "--data", str(DATA / "slice"), "--parts", "upper", "--steps", "6", "--threads", "1",
            "-o", str(out)]
    monkeypatch.setattr(T, "epoch_batches", interrupt_after(4))
    assert main(args) == 130
    err = capsys.readouterr()
    assert "interrupted at step 4: saved" in err.out and err.err.count("\n") == 1 and "Traceback" not in err.err
    monkeypatch.setattr(T, "epoch_batches", real)
    assert main(args) == 0
    assert "to step 6 (2 steps this run)" in capsys.readouterr().out


def test_writes_name_the_users_path_not_a_temporary_one(tmp_path):
    """A folder where a file should go, or a folder that cannot be created: the error names the target."""
    from m3g_lite.errors import DataError
    from m3g_lite.fileio import atomic_write

    (tmp_path / "out.npz").mkdir()
    with pytest.raises(DataError, match=r"out\.npz.*expected a file name to write, got a folder"):
        with atomic_write(tmp_path / "out.npz") as f:
            f.write(b"x")
    blocker = tmp_path / "file"
    blocker.write_text("keep me\n")
    with pytest.raises(DataError, match=r"file/sub/x\.pt.*a place this user can write to") as e:
        with atomic_write(blocker / "sub" / "x.pt") as f:
            f.write(b"x")
    assert ".tmp" not in str(e.value) and blocker.read_text() == "keep me\n"


def test_a_tokenizer_of_some_parts_is_refused_by_train_predictor(tmp_path, capsys):
    tok = tmp_path / "upper.pt"
    assert main(["train-tokenizer", "--data", str(DATA / "slice"), "--parts", "upper", "--steps", "1", "--threads", "1",
                 "--json", "-o", str(tok)]) == 0
    capsys.readouterr()
    code = main(["train-predictor", "--data", str(DATA / "slice"), "--tokenizer", str(tok), "-o", str(tmp_path / "m.pt")])
    err = capsys.readouterr().err
    assert code == 2 and "upper.pt: field 'parts': expected tokenizers of every body part" in err and "['upper']" in err
    assert not (tmp_path / "m.pt").exists()


# The library refuses the values the command line refuses, in the same words (m3g_lite.bounds).
LIBRARY_CASES = [
    # (the call, the fragment of its message, the command line's row of the same value)
    ("TrainConfig(steps=-3)", "TrainConfig.steps: expected a whole number >= 0, got -3"),
    ("TrainConfig(batch_size=0)", "TrainConfig.batch_size: expected a whole number >= 1, got 0"),
    ("TrainConfig(threads=0)", "TrainConfig.threads: expected a whole number >= 1 and <= 256, got 0"),
    ("TrainConfig(seed=10**20)", "TrainConfig.seed: expected a whole number >= 0 and <= 9223372036854775807"),
    ("TrainConfig(steps=2.5)", "TrainConfig.steps: expected a whole number >= 0, got 2.5"),
    ("TrainConfig(lr=float('nan'))", "TrainConfig.lr: expected a finite number > 0 and <= 1, got nan"),
    ("TokenizerConfig(granularities=12)", "TokenizerConfig.granularities: expected a whole number >= 1 and <= 7, got 12"),
    ("make_samples('unused', minutes=float('inf'))", "minutes: expected a finite number > 0 and <= 600, got inf"),
    ("make_samples('unused', speakers=[42])", "speakers: expected one of the synthetic speakers 1 (kal)"),
    ("render_frames(Motion.rest(3), every=0)", "render_frames: every: expected a whole number >= 1, got 0"),
]


@pytest.mark.parametrize("call, fragment", LIBRARY_CASES, ids=[c[0] for c in LIBRARY_CASES])
def test_the_library_refuses_what_the_command_line_refuses(call, fragment, tmp_path, monkeypatch):
    from m3g_lite.corpus import make_samples
    from m3g_lite.motion import Motion
    from m3g_lite.render import render_frames
    from m3g_lite.tokenizer import TokenizerConfig
    from m3g_lite.train import TrainConfig

    names = {"make_samples": make_samples, "Motion": Motion, "render_frames": render_frames,
             "TokenizerConfig": TokenizerConfig, "TrainConfig": TrainConfig}  # what the calls above may use
    monkeypatch.chdir(tmp_path)  # make_samples must refuse before it writes anything
    with pytest.raises(ValueError) as e:
        eval(call, names)
    assert fragment in str(e.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("flag, bad", [("--temperature", "nan"), ("--temperature", "-1"), ("--decode-sigma", "99")])
def test_generate_motion_refuses_what_generate_refuses(flag, bad, tmp_path, capsys):
    """The same value given to the verb and to the function: the same 'expected ..., got ...'."""
    from m3g_lite.generate import DEFAULT_CHECKPOINT, generate_motion
    from m3g_lite.stage2 import m3g_from_checkpoint

    with pytest.raises(SystemExit):
        main(["generate", str(WAV), "-o", str(tmp_path / "g.npz"), flag, bad])
    cli = capsys.readouterr().err
    model = m3g_from_checkpoint(DEFAULT_CHECKPOINT)
    with pytest.raises(ValueError) as e:
        generate_motion(model, np.zeros((64, model.config.predictor.audio_dim), np.float32),
                        **{flag[2:].replace("-", "_"): float(bad)})
    expected = str(e.value).split(": ", 2)[-1].split(", got")[0]
    assert expected.startswith("expected a finite number") and expected in cli


def test_a_checkpoint_of_another_config_names_the_fields_that_differ(tmp_path, capsys):
    """Not both configs in full (2.7 KB): the one leaf that differs, or the part one side lacks."""
    out = tmp_path / "t.pt"
    base = ["train-tokenizer", "--data", str(DATA / "slice"), "--steps", "1", "--threads", "1", "-o", str(out)]
    assert main(base + ["--parts", "upper", "--granularities", "2"]) == 0
    capsys.readouterr()
    assert main(base + ["--parts", "upper", "--granularities", "3"]) == 2
    err = capsys.readouterr().err
    assert ("field 'config': expected parts.upper.granularities=3 (the model's config), "
            "got parts.upper.granularities=2 (the checkpoint's)") in err and len(err) < 300
    assert main(base + ["--parts", "upper", "hands", "--granularities", "2"]) == 2
    err = capsys.readouterr().err
    assert "expected parts.hands present (the model's config), got parts.hands absent" in err and len(err) < 300


def test_a_textgrid_is_as_long_as_its_header_says(tmp_path):
    """Praat's xmax, not the last interval's end: a grid whose words stop at 1 s in 3 s of audio fits 3 s."""
    from m3g_lite.errors import DataError
    from m3g_lite.text import check_duration, read_textgrid

    tg = tmp_path / "x.TextGrid"
    tg.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 3\ntiers? <exists>\n'
                  'size = 1\nitem []:\n    item [1]:\n        class = "IntervalTier"\n        name = "words"\n'
                  '        xmin = 0\n        xmax = 3\n        intervals: size = 1\n        intervals [1]:\n'
                  '            xmin = 0\n            xmax = 1\n            text = "hello"\n')
    grid = read_textgrid(tg)
    assert grid == {"words": [(0.0, 1.0, "hello")]} and grid.xmax == 3.0
    assert check_duration(grid, 3.0, tg) == 0.0
    with pytest.raises(DataError, match=r"x\.TextGrid: field 'xmax': expected within .* of the audio duration 1\.000"):
        check_duration(grid, 1.0, tg)


def test_one_bad_file_does_not_hide_the_others(tmp_path, capsys):
    """info FOLDER with a pickled-object npz and a text file named .npz: each is a named problem, the good clip
    is still summarised, and no message suggests loading unsafely."""
    import shutil

    folder = tmp_path / "beat2"
    shutil.copytree(DATA / "slice", folder)
    good = next((folder / "smplxflame_30").glob("*.npz"))
    arrays = dict(np.load(good))
    arrays["poses"] = np.array([{"a": 1}], dtype=object)
    np.savez(folder / "smplxflame_30" / "bad_obj.npz", **arrays)
    (folder / "smplxflame_30" / "bad_txt.npz").write_text("hello")
    with open(folder / "train_test_split.csv", "a") as f:
        f.write("bad_obj,train\nbad_txt,train\n")
    main(["info", str(folder)])
    out = capsys.readouterr().out
    assert "clips: 1" in out and f"frames: {len(np.load(good)['poses'])}" in out
    assert "bad_obj.npz: field 'poses': expected an array of numbers or text, got pickled Python objects" in out
    assert "bad_txt.npz: field 'file': expected a BEAT2 .npz archive" in out
    assert "allow_pickle" not in out and "unsafe" not in out
