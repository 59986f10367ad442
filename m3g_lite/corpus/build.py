"""Writing the corpus: ``python -m m3g_lite make-samples OUT_DIR [--seed N] [--minutes M]``.

The output is a BEAT2-layout folder (BEAT2 dataset page) that every loader of
the course reads like the real dataset, plus what BEAT2 cannot give:

    smplxflame_30/<id>.npz      motion, exact BEAT2 keys, dtypes and shapes
    wave16k/<id>.wav            16 kHz mono speech (flite)
    textgrid/<id>.TextGrid      "words" and "phones" tiers (flite's own timings)
    annotations/<id>.json       every gesture primitive: label, part, start, end (grammar.py)
    train_test_split.csv        id,type with type in train / val / test
    speakers.json               the speaker styles (styles.py)
    slice/                      one few-second clip in the same layout, for tests and quick cells

Clip ids follow BEAT2: ``{speaker}_{name}_0_{n}_{n}``; as in BEAT2's speaker-2
split, recording 1 of every speaker is test, recording 2 is val, the rest
train. Every clip draws its text and motion from its own random streams
(``animate.clip_rngs(seed, speaker, n)``), so one clip regenerates alone, byte
for byte, and :func:`regenerate_motion` rebuilds a clip's motion from its
files alone (speech, TextGrid, annotation header) to prove it.

Every file is written atomically (temporary file, then rename).
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import time
from pathlib import Path

import numpy as np

from ..bounds import MINUTES
from ..errors import DataError
from ..fileio import atomic_write
from .animate import animate, clip_rngs
from .grammar import write_annotations
from .speech import SAMPLE_RATE, Speech, Word, require_flite, synthesize_script, _require_voice
from .styles import SPEAKERS, SpeakerStyle, speaker_by_id
from .transcripts import Sentence, parse_sentence, random_sentence

__all__ = ["make_samples", "make_clip", "make_slice", "regenerate_motion", "speech_from_files", "clip_id", "SUBDIRS", "SLICE_SENTENCES", "SLICE_SPEAKER", "SLICE_NUMBER"]

SUBDIRS = {"smplxflame_30": ".npz", "wave16k": ".wav", "textgrid": ".TextGrid", "annotations": ".json"}
_TOP_FILES = ("train_test_split.csv", "speakers.json")
SLICE_SENTENCES = ("Look at *this*!", "No, that is not what I meant, you see?")
SLICE_SPEAKER, SLICE_NUMBER = 2, 99
_WORDS_PER_SECOND = 2.25  # flite's pace, for drawing about enough sentences for a clip


def clip_id(style: SpeakerStyle, number: int) -> str:
    """BEAT2-style id: ``{speaker}_{name}_0_{n}_{n}``."""
    return f"{style.id}_{style.name}_0_{number}_{number}"


def _split(number: int) -> str:
    return "test" if number == 1 else "val" if number == 2 else "train"


def _script_for(rng, seconds: float) -> list[Sentence]:
    out, recent, est = [], [], 0.0
    while est < seconds:
        k, s = random_sentence(rng, avoid=set(recent[-6:]))
        recent.append(k)
        out.append(s)
        est += len(s.words) / _WORDS_PER_SECOND + s.pause_after + 0.35
    return out


def make_clip(out_dir, style: SpeakerStyle, number: int, seed: int = 0, sentences=None,
              seconds: float = 20.0) -> dict:
    """Synthesize, animate and write one clip into the BEAT2 folder ``out_dir``.

    ``sentences``: the transcript as strings (``*word*`` = emphasis) or :class:`Sentence`
    objects; by default about ``seconds`` of sentences drawn from the grammar.
    Returns {"id", "frames", "seconds", "split", "primitives"}.
    """
    out_dir = Path(out_dir)
    text_rng, schedule_rng, motion_rng = clip_rngs(seed, style.id, number)
    if sentences is None:
        script = _script_for(text_rng, seconds)
    else:
        items = [sentences] if isinstance(sentences, (str, Sentence)) else list(sentences)
        if not items:
            raise DataError(None, "transcript", "at least one sentence", "an empty transcript")
        script = [s if isinstance(s, Sentence) else parse_sentence(s, pause_after=0.5) for s in items]
    # silence before and after: drawn for grammar clips; fixed for a given text, so the same
    # sentences always give the same audio (one speech, many performances: change the seed)
    lead_in, tail = ((round(float(text_rng.uniform(0.3, 0.6)), 3) for _ in range(2)) if sentences is None
                     else (0.4, 0.4))
    speech = synthesize_script(script, style, lead_in=lead_in, tail=tail)
    motion, events = animate(speech, style, schedule_rng, motion_rng)
    cid = clip_id(style, number)
    _write_clip(out_dir, cid, speech, motion, events, {
        "speaker": style.id, "speaker_name": style.name, "voice": style.voice, "seed": int(seed), "number": int(number),
        "target_seconds": None if sentences is not None else float(seconds),
        "split": _split(number), "transcript": [s.text for s in script],
        "sentences": [[s, e, k] for s, e, k in speech.sentences],
        "emphasis": [i for i, w in enumerate(speech.words) if w.emphasis],
    })
    return {"id": cid, "frames": len(motion), "seconds": speech.duration, "split": _split(number),
            "primitives": len(events)}


def _write_clip(out_dir: Path, cid: str, speech: Speech, motion, events, meta: dict) -> None:
    from ..audio import write_wav
    from ..textgrid import write_textgrid

    motion.save(out_dir / "smplxflame_30" / f"{cid}.npz")
    write_wav(out_dir / "wave16k" / f"{cid}.wav", speech.samples, SAMPLE_RATE)
    write_textgrid(out_dir / "textgrid" / f"{cid}.TextGrid", speech.tiers(), xmax=speech.duration)
    write_annotations(out_dir / "annotations" / f"{cid}.json", cid, events, len(motion), meta)


def speech_from_files(wav_path, textgrid_path, annotation_path) -> tuple[Speech, dict]:
    """Rebuild a clip's :class:`Speech` from its files (what :func:`regenerate_motion` animates)."""
    import soundfile as sf

    from ..textgrid import read_textgrid

    samples, sr = sf.read(str(wav_path), dtype="int16")
    if sr != SAMPLE_RATE:
        raise DataError(wav_path, "sample rate", f"{SAMPLE_RATE} Hz", f"{sr} Hz")
    tiers = read_textgrid(textgrid_path)
    meta = json.loads(Path(annotation_path).read_text())
    phones = [(s, e, lab) for s, e, lab in tiers["phones"]]
    sentences = [tuple(x) for x in meta["sentences"]]
    emphasis = set(meta["emphasis"])
    words = []
    for s, e, text in (iv for iv in tiers["words"] if iv[2]):
        inside = [(ps, lab) for ps, pe, lab in phones if s <= ps < e and lab]
        vowels = [(ps, lab) for ps, lab in inside if lab[-1].isdigit()]
        stressed = [ps for ps, lab in vowels if lab.endswith("1")] or [ps for ps, _ in vowels] or [s]
        sentence = next(k for k, (a, b, _) in enumerate(sentences) if a - 1e-6 <= s <= b + 1e-6)
        words.append(Word(text, s, e, stressed[0], len(words) in emphasis, sentence))
    return Speech(samples, words, phones, sentences), meta


def regenerate_motion(folder, cid: str):
    """The motion of clip ``cid`` recomputed from its wav, TextGrid and annotation header."""
    folder = Path(folder)
    speech, meta = speech_from_files(folder / "wave16k" / f"{cid}.wav", folder / "textgrid" / f"{cid}.TextGrid",
                                     folder / "annotations" / f"{cid}.json")
    style = speaker_by_id(meta["speaker"])
    _, schedule_rng, motion_rng = clip_rngs(meta["seed"], style.id, meta["number"])
    return animate(speech, style, schedule_rng, motion_rng)


def _check_out_dir(out_dir: Path, overwrite: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise DataError(out_dir, "OUT_DIR", "a folder (or a path that does not exist yet)", "a file")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        held = sorted(p.name for p in out_dir.iterdir())[:5]
        raise DataError(out_dir, "OUT_DIR", "an empty or new folder (pass --overwrite / overwrite=True to "
                        "write over an existing corpus)", f"a folder holding {held}")


def _remove_stale(out_dir: Path, keep: set[str]) -> None:
    """With overwrite: delete corpus files (in the corpus sub-folders) that this run did not write."""
    for sub, ext in SUBDIRS.items():
        d = out_dir / sub
        if d.is_dir():
            for p in d.iterdir():
                if p.is_file() and p.suffix == ext and p.stem not in keep:
                    p.unlink()


def _write_split(out_dir: Path, rows: list[tuple[str, str]]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["id", "type"])
    w.writerows(sorted(rows))
    with atomic_write(out_dir / "train_test_split.csv", "w") as f:
        f.write(buf.getvalue())


def _write_speakers(out_dir: Path, styles) -> None:
    with atomic_write(out_dir / "speakers.json", "w") as f:
        f.write(json.dumps([dataclasses.asdict(s) for s in styles], indent=1) + "\n")


def make_slice(out_dir, seed: int = 0) -> dict:
    """The few-second slice: one clip (speaker 2, recording 99) of :data:`SLICE_SENTENCES`."""
    out_dir = Path(out_dir)
    style = speaker_by_id(SLICE_SPEAKER)
    info = make_clip(out_dir, style, SLICE_NUMBER, seed=seed, sentences=list(SLICE_SENTENCES))
    _write_split(out_dir, [(info["id"], "train")])
    _write_speakers(out_dir, [style])
    return info


def make_samples(out_dir, seed: int = 0, minutes: float = 8.5, overwrite: bool = False, speakers=None,
                 clip_seconds: tuple[float, float] = (16.0, 24.0), with_slice: bool = True,
                 progress=None) -> dict:
    """Generate the whole corpus into ``out_dir``; returns a summary.

    ``minutes``: total speech-and-motion duration (shared evenly by the speakers);
    ``speakers``: ids to include (default all of :data:`styles.SPEAKERS`);
    ``clip_seconds``: the range clip lengths are drawn from; ``progress``: a callable
    given one line per clip. Refuses a folder that holds files unless ``overwrite``;
    with it, replaces the corpus files and leaves other files (a README) alone.
    """
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    MINUTES.check("make_samples: minutes", minutes)  # as --minutes: finite (inf never ends), > 0, <= 600
    styles = [speaker_by_id(s) for s in speakers] if speakers else list(SPEAKERS)
    require_flite()
    for s in styles:
        _require_voice(s.voice)
    _check_out_dir(out_dir, overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_speakers(out_dir, styles)
    per_speaker = minutes * 60.0 / len(styles)
    rows, infos = [], []
    for style in styles:
        done, number = 0.0, 1
        length_rng = np.random.default_rng([int(seed), style.id, 0])  # clip lengths, apart from the clips' own streams
        while done < per_speaker - 4.0 or number == 1:
            target = round(min(float(length_rng.uniform(*clip_seconds)), max(per_speaker - done, 8.0)), 3)
            info = make_clip(out_dir, style, number, seed=seed, seconds=target)
            rows.append((info["id"], info["split"]))
            infos.append(info)
            # The split file after every clip (atomically): a run stopped half-way leaves a folder that
            # lists the clips it finished and opens as a corpus, not clips that no split file names.
            _write_split(out_dir, rows)
            done += info["seconds"]
            number += 1
            if progress:
                progress(f"{info['id']}: {info['seconds']:.1f} s, {info['primitives']} primitives ({info['split']})")
    if overwrite:
        _remove_stale(out_dir, {i for i, _ in rows})
    if with_slice:
        s = make_slice(out_dir / "slice", seed=seed)
        if progress:
            progress(f"slice/{s['id']}: {s['seconds']:.1f} s")
    splits: dict[str, dict] = {}
    for info in infos:
        d = splits.setdefault(info["split"], {"clips": 0, "seconds": 0.0})
        d["clips"] += 1
        d["seconds"] = round(d["seconds"] + info["seconds"], 3)
    size = sum(p.stat().st_size for p in out_dir.rglob("*") if p.is_file())
    return {"out_dir": str(out_dir), "clips": len(infos), "minutes": round(sum(i["seconds"] for i in infos) / 60, 3),
            "speakers": [f"{s.id}_{s.name}" for s in styles], "splits": splits, "bytes": size,
            "seconds_taken": round(time.perf_counter() - t0, 1)}


# ----------------------------------------------------------------------------- command line
