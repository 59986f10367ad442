"""Bad input, verb by verb: each row is (verb and arguments, expected exit code, a fragment of the message).

A bad value ends as one line on stderr naming the flag or the file, what was expected and what was given,
with exit code 2, before any work starts; nothing on disk is touched. Adding a verb means adding rows.
``{tmp}`` in a row is a fresh folder, ``{file}`` an existing file in it, ``{wav}`` / ``{npz}`` corpus files,
``{empty}`` a valid npz of 0 frames, ``{nodata}`` an empty folder, ``{fifo}`` a named pipe, ``{mdfolder}`` /
``{jdir}`` folders named like a file (``dir.md``, ``dir.jsonl``), ``{binary}`` / ``{lists}`` a .jsonl of bytes
and one of JSON lists, ``{evil}`` a .pt and ``{pickle}`` a pickle whose loading would run code (it would
create a file in ``{tmp}``, which the rows check is not there), ``{headerwav}`` a wav whose header says 1 s
of its 17.5 s, ``{onewav}`` a wav of one sample, ``{far}`` a clip that rises 300 m above its floor.

The machine's own failures (a full disk, a folder this user cannot write to, a second writer, a killed
save) have their own tables and tests further down (MACHINE_ROWS).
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
    # issue 32: every output flag is checked where it is parsed (before the notebooks, the training)
    ("student-edition -o {file}", 2, "--output: {file} is a file: expected a folder to write into"),
    ("student-edition -o {tmp}/student --guide {mdfolder}", 2, "--guide: {mdfolder} is a folder: expected a file"),
    ("student-edition -o {tmp}/student --guide {npz}", 2, "--guide: expected a .md path"),
    ("ablate-tokenizer --data {data} --results {binary}", 2, "binary.jsonl: field 'file': expected a results file of "
     "JSON lines, one object per line (.jsonl), got bytes that are not text (UTF-8)"),
    ("ablate-tokenizer --data {data} --results {jdir}", 2, "--results: {jdir} is a folder: expected a file name"),
    ("ablate-tokenizer --data {data} --results {lists}", 2, "lists.jsonl: field 'line 1': expected a results file "
     "of JSON lines, one object per line (.jsonl), got a JSON list"),
    ("ablate-tokenizer --data {data} --results {file}", 2, "--results: expected a .jsonl path"),
    ("ablate-tokenizer --data {data} --save-dir {file}", 2, "--save-dir: {file} is a file: expected a folder"),
    ("ablate-predictor --data {data} --results {lists}", 2, "got a JSON list"),
    ("ablate-predictor --data {data} --save-dir {file}", 2, "--save-dir: {file} is a file: expected a folder"),
    ("sweep-health --save-dir {nodata} --data {data} --results {binary}", 2, "bytes that are not text"),
    ("make-samples {file}", 2, "OUT_DIR: {file} is a file: expected a folder to write into"),
    ("make-samples {file}/corpus", 2, "{file} is a file, expected a folder on the way"),
    ("generate {wav} -o {file}/g.npz", 2, "{file} is a file, expected a folder on the way"),
    ("generate {wav} -o {tmp}/g.npz --bvh {file}/x.bvh", 2, "--bvh: {file}/x.bvh: {file} is a file, expected a folder"),
    # no silent wrong result
    ("evaluate --data {data} --baseline {tmp}/typo.pt", 2, "--baseline: {tmp}/typo.pt: no such file"),
    ("generate {headerwav} -o {tmp}/g.npz", 2, "header.wav: field 'data': expected 32000 bytes of samples, as its "
     "header says, got 560000 bytes after it: the header was not updated"),
    ("slide {far} -o {tmp}/s.png", 2, "2_far_0_1_1.npz: field 'trans': expected a body within 10 m of its floor"),
    ("render {far} -o {tmp}/r.gif", 2, "2_far_0_1_1.npz: field 'trans': expected a body within 10 m of its floor"),
    ("generate {wav} -o {tmp}/g.npz --stream --transcript hello", 2, f"{WAV}: field '--stream'"),
    ("generate {wav} -o {tmp}/g.npz --speaker 99", 2, "predictor_m3g.pt: field 'speaker': expected one of the "
     "speakers this model was trained on"),  # the file named, not "<in memory>"
    ("generate {onewav} -o {tmp}/g.npz --stream", 2, "one.wav: field 'audio': expected at least 8 frames"),
    # a file that holds Python objects: the project's own message, whole, never "weights_only=False"
    ("generate {wav} -o {tmp}/g.npz --checkpoint {evil}", 2, "evil.pt: field 'file': expected a torch checkpoint "
     "of tensors and plain values (m3g_lite.checkpoint.save_checkpoint), got a file that holds Python objects; refused"),
    ("train-predictor --data {data} --tokenizer {evil} -o {tmp}/m.pt", 2, "holds Python objects; refused"),
    ("evaluate --data {data} --checkpoint {evil}", 2, "holds Python objects; refused"),
    ("evaluate --data {data} --baseline {evil}", 2, "holds Python objects; refused"),
    ("export {npz} -o {tmp}/x.bvh --rest-joints {pickle}", 2, "evil.pkl: field 'file': expected a .npy of (55, 3) "
     "joint positions in metres (np.save), got a file that holds Python objects; refused"),
    ("export {npz} -o {tmp}/x.bvh --rest-joints {file}", 2, "existing.txt: field 'file': expected a .npy of (55, 3) "
     "joint positions in metres (np.save), got a file starting b'keep m', neither a .npy nor an .npz (text?)"),
    ("export {npz} -o {tmp}/x.bvh --rest-joints {npz}", 2, "got an .npz archive of 7 arrays"),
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
            "fifo": str(tmp_path / "speech.wav"), **_more_inputs(tmp_path)}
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
    assert "weights_only" not in err and "unsafe" not in err and "allow_pickle" not in err  # never that advice
    assert sorted(p.name for p in tmp_path.iterdir()) == before and file.read_text() == "keep me\n"  # nothing written


class _RunsCode:
    """Unpickled, it would create ``marker`` (what a malicious file would do: run code when loaded)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _more_inputs(tmp: Path) -> dict:
    """The files of issue 32's rows (see the module docstring)."""
    import pickle
    import struct

    import soundfile as sf
    import torch

    from m3g_lite.motion import Motion

    (tmp / "dir.md").mkdir()
    (tmp / "dir.jsonl").mkdir()
    (tmp / "binary.jsonl").write_bytes(bytes(range(256)))
    (tmp / "lists.jsonl").write_text("[1, 2]\n")
    torch.save({"format": "m3g_lite.checkpoint", "step": _RunsCode(tmp / "RAN")}, tmp / "evil.pt")
    (tmp / "evil.pkl").write_bytes(pickle.dumps(_RunsCode(tmp / "RAN")))
    wav = bytearray(WAV.read_bytes())
    assert wav[36:40] == b"data"
    wav[40:44] = struct.pack("<I", 32000)  # the header says 1 s (16 kHz, 16 bit); 17.5 s follow
    (tmp / "header.wav").write_bytes(bytes(wav))
    sf.write(tmp / "one.wav", np.zeros(1), 16000)  # one sample
    clip = Motion.load(NPZ).slice(0, 30)
    clip.trans[:, 1] += np.linspace(0, 300, len(clip))  # rises 300 m: no camera on its floor frames it
    clip.save(tmp / "2_far_0_1_1.npz")
    return {"mdfolder": str(tmp / "dir.md"), "jdir": str(tmp / "dir.jsonl"), "binary": str(tmp / "binary.jsonl"),
            "lists": str(tmp / "lists.jsonl"), "evil": str(tmp / "evil.pt"), "pickle": str(tmp / "evil.pkl"),
            "headerwav": str(tmp / "header.wav"), "far": str(tmp / "2_far_0_1_1.npz"), "onewav": str(tmp / "one.wav")}


def test_textgrid_without_a_words_tier_is_named_not_guessed(tmp_path, capsys):
    """Several tiers and none called "words": an error naming them (the first tier could be phones)."""
    import soundfile as sf

    from m3g_lite.textgrid import write_textgrid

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
    from m3g_lite.textgrid import check_duration, read_textgrid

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


# ---- issue 32: the machine's own failures -------------------------------------------------------------------
#
# Each case: exit code 2, one line naming the user's file and the problem, the earlier files as they were,
# no temporary file left. A full disk is a small tmpfs filled to the brim where this test runs as root and
# may mount one, elsewhere a folder whose renames raise ENOSPC (every save of m3g_lite ends in os.replace); a
# read-only folder is one the test makes unwritable, and for root (whom the kernel lets write anywhere) one
# that os.access and open refuse as the kernel would refuse anyone else.

def _mount_tmpfs(folder: Path, size: str) -> bool:
    import os
    import subprocess

    if os.geteuid() != 0:
        return False
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                              capture_output=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


def _fill(folder: Path) -> None:
    """Write a filler file until the device refuses: no room left for anything that follows."""
    f = open(folder / "filler", "wb")
    try:
        while True:
            f.write(b"\0" * 4096)
            f.flush()
    except OSError:
        pass
    try:
        f.close()
    except OSError:
        pass


@pytest.fixture(params=["tmpfs", "patched"])
def full_disk(request, tmp_path, monkeypatch):
    """(folder, how): a folder on a full device, holding keep.txt and an earlier old.npz."""
    import errno
    import os
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    if request.param == "tmpfs":
        if not _mount_tmpfs(disk, "1m"):
            pytest.skip("a tmpfs needs root and a mount this machine allows (the 'patched' case runs instead)")
        request.addfinalizer(lambda: subprocess.run(["umount", "-l", str(disk)], capture_output=True))
    (disk / "keep.txt").write_text("keep me\n")
    (disk / "old.npz").write_bytes(b"PK\x03\x04 an earlier file")
    if request.param == "tmpfs":
        _fill(disk)
    else:
        real = os.replace

        def replace(src, dst, *a, **k):
            if disk.resolve() in Path(dst).resolve().parents:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real(src, dst, *a, **k)
        monkeypatch.setattr(os, "replace", replace)
    return disk


SLICE = DATA / "slice"
FULL_DISK_ROWS = [
    # (arguments, the file the one line names); {disk} is the full folder, {tmp} one with room
    ("generate {wav} -o {disk}/g.npz", "{disk}/g.npz"),
    ("generate {wav} -o {disk}/old.npz", "{disk}/old.npz"),  # overwriting: the old file stays as it was
    ("generate {wav} -o {disk}/g.npz --stream", "{disk}/g.npz"),
    ("export {npz} -o {disk}/x.bvh", "{disk}/x.bvh"),
    ("train-tokenizer --data {slice} --parts upper --steps 1 --threads 1 -o {disk}/t.pt", "{disk}/t.pt"),
    ("make-samples {disk}/corpus --minutes 0.2 --speakers 1 --quiet", "{disk}/corpus/"),
]


@pytest.mark.parametrize("args, named", FULL_DISK_ROWS, ids=[r[0].split()[0] + " " + r[1] for r in FULL_DISK_ROWS])
def test_a_full_disk_ends_in_one_line(args, named, full_disk, tmp_path, capsys):
    disk = full_disk
    if args.startswith("make-samples"):
        from m3g_lite.corpus.build import require_flite

        try:
            require_flite()
        except Exception:
            pytest.skip("make-samples needs flite")
    fill = {"disk": str(disk), "tmp": str(tmp_path), "wav": str(WAV), "npz": str(NPZ), "slice": str(SLICE)}
    before = sorted(p.name for p in disk.iterdir() if p.name != "corpus")
    old = (disk / "old.npz").read_bytes()
    code = main(args.format(**fill).split())
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith(f"error: {named.format(**fill)}"), err
    assert "expected room on the device to write it" in err and "ENOSPC" in err, err
    assert (disk / "keep.txt").read_text() == "keep me\n" and (disk / "old.npz").read_bytes() == old
    assert sorted(p.name for p in disk.iterdir() if p.name != "corpus") == before  # no temporary file left
    assert not list(disk.rglob(".*.tmp*")) and not list(disk.rglob(".*lock"))


def test_a_full_disk_under_the_second_file_says_which_was_written(full_disk, tmp_path, capsys):
    """generate -o (room) --bvh (no room): the npz is written and the one line says so."""
    code = main(["generate", str(WAV), "-o", str(tmp_path / "g.npz"), "--bvh", str(full_disk / "g.bvh")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"error: {full_disk / 'g.bvh'}: field 'file': expected room on the device"), err
    assert err.rstrip().endswith(f"written before it: {tmp_path / 'g.npz'}"), err
    assert (tmp_path / "g.npz").is_file() and not (full_disk / "g.bvh").exists()
    assert not list(full_disk.glob(".*"))


def test_appending_results_to_a_full_disk_is_named(full_disk):
    """The results file of a sweep (append_jsonl): the rows already in it stay."""
    import os

    from m3g_lite.errors import DataError
    from m3g_lite.fileio import append_jsonl

    results = full_disk / "keep.txt"  # any file of that device: its earlier line stays
    if not os.path.ismount(full_disk):  # the patched device refuses renames only: an append needs the real one
        pytest.skip("an append to a full device needs the tmpfs")
    with pytest.raises(DataError, match=r"keep\.txt: field 'file': expected room on the device to write it"):
        append_jsonl(results, [{"x": "y" * 100_000}])
    assert results.read_text().startswith("keep me\n")


@pytest.fixture
def read_only(tmp_path, monkeypatch):
    """A folder this user cannot write in (holding keep.txt) and a file this user cannot read (noread.wav).
    For root the kernel allows both, so os.access and open are made to answer as it would for anyone else."""
    import builtins
    import errno
    import os

    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "keep.txt").write_text("keep me\n")
    noread = tmp_path / "noread.wav"
    noread.write_bytes(WAV.read_bytes())
    noread.chmod(0)
    folder.chmod(0o555)
    if os.geteuid() == 0:
        def denied(p, write: bool) -> bool:
            p = Path(p).resolve()
            return (write and (p == folder or folder in p.parents)) or p == noread.resolve()
        real_access, real_open = os.access, builtins.open

        def access(p, mode, *a, **k):
            if denied(p, bool(mode & os.W_OK)) and mode & (os.W_OK | os.R_OK):
                return False
            return real_access(p, mode, *a, **k)

        def opener(p, mode="r", *a, **k):
            if isinstance(p, (str, os.PathLike)) and denied(p, any(c in mode for c in "wax+")):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(p))
            return real_open(p, mode, *a, **k)
        monkeypatch.setattr(os, "access", access)
        monkeypatch.setattr(builtins, "open", opener)
    yield folder, noread
    folder.chmod(0o755)
    noread.chmod(0o644)


READ_ONLY_ROWS = [
    # (arguments, fragment of the one line); {ro} a folder this user cannot write in, {noread} an unreadable wav
    ("generate {noread} -o {tmp}/g.npz", "argument wav: {noread}: cannot read it (permission denied)"),
    ("student-edition -o {ro}/student --guide {tmp}/guide.md", "--output: {ro}/student: cannot write in {ro} "
     "(not a writable folder: permission denied)"),
    ("student-edition -o {tmp}/student --guide {ro}/guide.md", "--guide: {ro}/guide.md: cannot write in {ro}"),
    ("make-samples {ro}/corpus", "OUT_DIR: {ro}/corpus: cannot write in {ro}"),
    ("make-samples {ro}", "OUT_DIR: {ro}: cannot write in it"),
    ("ablate-tokenizer --data {data} --results {ro}/r.jsonl", "--results: {ro}/r.jsonl: cannot write in {ro}"),
    ("ablate-tokenizer --data {data} --save-dir {ro}/sweep", "--save-dir: {ro}/sweep: cannot write in {ro}"),
    ("train-tokenizer --data {data} -o {ro}/t.pt", "--output: {ro}/t.pt: cannot write in {ro}"),
    ("generate {wav} -o {tmp}/g.npz --bvh {ro}/g.bvh", "--bvh: {ro}/g.bvh: cannot write in {ro}"),
]


@pytest.mark.parametrize("args, fragment", READ_ONLY_ROWS, ids=[r[0] for r in READ_ONLY_ROWS])
def test_no_permission_is_one_clear_line_before_any_work(args, fragment, read_only, tmp_path, capsys):
    folder, noread = read_only
    fill = {"ro": str(folder), "noread": str(noread), "tmp": str(tmp_path), "wav": str(WAV), "data": str(DATA)}
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(SystemExit) as e:  # the parser's refusal: before any work
        main(args.format(**fill).split())
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and fragment.format(**fill) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before and (folder / "keep.txt").read_text() == "keep me\n"
    assert sorted(p.name for p in folder.iterdir()) == ["keep.txt"]


def test_an_unreadable_wav_is_named_by_the_library_too(read_only):
    """Past the command line (a notebook's load_audio): the one error, not a PermissionError traceback."""
    from m3g_lite.audio import load_audio
    from m3g_lite.errors import DataError

    _, noread = read_only
    with pytest.raises(DataError, match=r"noread\.wav: field 'file': expected a place this user can read and "
                                        r"write, got permission denied \(EACCES\)"):
        load_audio(noread)


def test_the_machines_failure_past_every_helper_is_one_line(tmp_path, capsys, monkeypatch):
    """An OSError no helper turned into a DataError (here: raised inside a verb) still ends as one line naming
    the user's file, for a temporary name the file it stands for, and exit code 2; any other error keeps
    its traceback."""
    import errno

    from m3g_lite.cli import data as verbs

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / ".r.tmp.ab12cd34.gif"))  # atomic_path's
    monkeypatch.setattr(verbs, "_render", full)
    assert main(["render", str(NPZ), "-o", str(tmp_path / "r.gif")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {tmp_path / 'r.gif'}: field 'file': expected room on the device to write it, got no " \
                  "space left on the device (ENOSPC: the disk is full)\n"
    monkeypatch.setattr(verbs, "_render", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["render", str(NPZ), "-o", str(tmp_path / "r.gif")])


def test_a_second_training_into_one_checkpoint_is_refused(tmp_path, capsys):
    """Two train-tokenizer runs into the same -o at once: the second gets one line naming the file and the
    process that writes it, before it loads anything; nothing of the first's is touched."""
    import subprocess
    import sys

    out = tmp_path / "t.pt"
    hold = ("import sys, time\nfrom m3g_lite.fileio import writer_lock\nwith writer_lock(sys.argv[1]):\n"
            "    print('held', flush=True)\n    time.sleep(120)\n")
    holder = subprocess.Popen([sys.executable, "-c", hold, str(out)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "held"
        code = main(["train-tokenizer", "--data", str(SLICE), "--parts", "upper", "--steps", "1", "--threads", "1",
                     "-o", str(out)])
        err = capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"error: {out}: field 'file': expected no other process writing it (one writer at a "
                          f"time), got process {holder.pid} writes it now"), err
    assert not out.exists()


def test_a_killed_save_leaves_nothing_behind_at_the_next(tmp_path, capsys):
    """SIGKILL during a save leaves its temporary file (no except ran): the next run into the same
    checkpoint removes it. A file of another name that looks alike is left alone."""
    import os
    import tempfile

    out = tmp_path / "t.pt"
    fd, stale = tempfile.mkstemp(dir=tmp_path, prefix=".t.pt.", suffix=".pt.tmp")  # atomic_write's very name
    os.write(fd, b"half a checkpoint")
    os.close(fd)
    other = tmp_path / ".u.pt.abcdefgh.pt.tmp"
    other.write_text("another file's")
    assert main(["train-tokenizer", "--data", str(SLICE), "--parts", "upper", "--steps", "1", "--threads", "1",
                 "--json", "-o", str(out)]) == 0
    capsys.readouterr()
    assert out.is_file() and not Path(stale).exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".u.pt.abcdefgh.pt.tmp", "t.pt"]  # no lock file left


def test_a_resume_with_another_tokenizer_is_refused(tmp_path, capsys):
    """train-predictor --tokenizer OTHER -o existing.pt: the flag would be silently ignored (a resume keeps
    the checkpoint's tokenizer); refused, naming the first weight that differs, the checkpoint untouched."""
    import torch

    from m3g_lite.paths import CHECKPOINTS

    shipped = CHECKPOINTS / "tokenizer_mgvqvae.pt"
    raw = torch.load(shipped, weights_only=True)
    raw["model_state"]["data"]["float32"][0] += 1.0  # the same architecture, other weights
    other = tmp_path / "other.pt"
    torch.save(raw, other)
    out = tmp_path / "m.pt"
    base = ["train-predictor", "--data", str(SLICE), "--steps", "1", "--threads", "1", "--json", "-o", str(out)]
    assert main(base + ["--tokenizer", str(shipped)]) == 0
    capsys.readouterr()
    before = out.read_bytes()
    code = main(base[:-3] + ["--steps", "2", "--json", "-o", str(out), "--tokenizer", str(other)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"{out}: field 'tokenizers." in err and f"expected the weights of the tokenizer {other}" in err, err
    assert out.read_bytes() == before


def _notebook(text: str) -> dict:
    cells = [{"cell_type": "markdown", "metadata": {}, "source": ["# Lesson\n", "\n", f"Goals: add ({text}).\n"]},
             {"cell_type": "code", "execution_count": 1, "metadata": {}, "outputs": [],
              "source": ["# SOLUTION: add a and b\n", "def add(a, b):\n", "    return a + b\n", "# END SOLUTION\n"]}]
    return {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}


def test_student_edition_never_overwrites_a_students_notebook(tmp_path, capsys):
    """Edit a notebook of the student edition, run student-edition again: refused, naming the notebook, nothing
    written (the guide neither); --force overwrites it. A notebook the tool never wrote is never removed."""
    import json

    src, out, guide = tmp_path / "notebooks", tmp_path / "student", tmp_path / "guide.md"
    src.mkdir()
    (src / "lesson.ipynb").write_text(json.dumps(_notebook("v1")))
    args = ["student-edition", "--source", str(src), "-o", str(out), "--guide", str(guide)]
    assert main(args) == 0
    capsys.readouterr()
    mine = out / "lesson.ipynb"
    assert mine.is_file() and (out / ".student-edition.json").is_file()
    (out / "notes.ipynb").write_text("a student's own notebook")
    (src / "lesson.ipynb").write_text(json.dumps(_notebook("v2")))  # the instructor changes it: no edit yet
    assert main(args) == 0 and "v2" in mine.read_text()  # what the tool wrote is rewritten
    capsys.readouterr()
    work = mine.read_text().replace("raise NotImplementedError", "return a + b  #")  # the student's answer
    mine.write_text(work)
    guide_before = guide.read_text()
    (src / "lesson.ipynb").write_text(json.dumps(_notebook("v3")))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {mine}: field 'file': expected a student notebook as "
                                                   "student-edition last wrote it"), err
    assert "--force" in err and mine.read_text() == work and guide.read_text() == guide_before
    assert main(args + ["--force"]) == 0 and "v3" in mine.read_text()
    assert (out / "notes.ipynb").read_text() == "a student's own notebook"
    (src / "lesson.ipynb").unlink()
    (src / "other.ipynb").write_text(json.dumps(_notebook("v4")))
    assert main(args) == 0  # lesson's edition goes (the tool wrote it, unchanged); the student's own stays
    assert not mine.exists() and (out / "notes.ipynb").exists()


def test_json_output_is_strict_json(capsys):
    """evaluate --json with one seed: the std over seeds is undefined, and says so as null, not NaN."""
    import json

    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    assert main(["evaluate", "--data", str(DATA), "--seeds", "1", "--methods", "ground truth", "--speakers", "1",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out, parse_constant=refuse)  # NaN or Infinity would be refused
    means = [v["mean"] for row in out["summary"] for v in row.values() if isinstance(v, dict) and "mean" in v]
    assert None in means  # the sync gap of the ground truth against itself: undefined, said as null


def test_strict_json_writes_null_for_undefined():
    from m3g_lite.fileio import strict_json

    assert strict_json({"a": float("nan"), "b": [float("inf"), 1.5], "c": np.float32("nan"),
                        "d": np.arange(2)}) == '{"a": null, "b": [null, 1.5], "c": null, "d": [0, 1]}'


def test_a_results_file_cut_by_a_kill_resumes_and_appends_on_a_new_line(tmp_path):
    """The last row cut short by a kill is skipped (its run is done again), and the next append starts on a
    line of its own instead of gluing onto it."""
    from m3g_lite.fileio import append_jsonl, read_jsonl

    path = tmp_path / "r.jsonl"
    path.write_text('{"run": 1}\n{"run": 2, "jrm')
    assert read_jsonl(path) == [{"run": 1}]
    append_jsonl(path, [{"run": 2}])
    assert read_jsonl(path) == [{"run": 1}, {"run": 2}]


def test_info_on_a_pipe_says_what_it_is(tmp_path, capsys):
    """``info`` of a named pipe: neither a clip nor a folder, said as such (it used to say "no such folder")."""
    import os

    os.mkfifo(tmp_path / "p.wav")
    assert main(["info", str(tmp_path / "p.wav")]) == 1
    out = capsys.readouterr().out
    assert (f"{tmp_path / 'p.wav'}: field 'path': expected a clip (.npz) or a BEAT2-layout folder, got not a "
            "regular file (a pipe or a device)") in out, out


@pytest.mark.parametrize("stream", [False, True])
def test_a_silent_recording_gets_its_note_streamed_or_not(stream, tmp_path, capsys):
    import soundfile as sf

    sf.write(tmp_path / "quiet.wav", np.zeros(16000), 16000)  # 1 s of silence
    assert main(["generate", str(tmp_path / "quiet.wav"), "-o", str(tmp_path / "g.npz")]
                + (["--stream"] if stream else [])) == 0
    out = capsys.readouterr().out
    assert "note: the audio is silent: the speaker will stand nearly still" in out, out
