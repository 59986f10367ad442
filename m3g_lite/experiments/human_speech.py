"""Does generated motion follow *human* speech? (issue 30, deliverable 5: speech from a real person)

The corpus is text-to-speech (flite). A real person reading aloud lies beside the checkout, in
``../shared/real_speech/ljspeech/`` (``M3G_REAL_SPEECH`` or ``--speech`` to point elsewhere): 24 consecutive
sentences of the LJ Speech dataset (Keith Ito and Linda Johnson, 2017; public domain), LJ001-0009 ..
LJ001-0032, one reader, 22.05 kHz (a rate the corpus never has; resampled to 16 kHz on loading, as every
input is). Nothing of it is committed.

The utterances are joined, in file order, into recordings of at least 20 s; the first 5 are the test set.
For each recording the shipped M3G generates motion from the audio alone (no transcripts come with these
files) at 5 generation seeds, and the shift test of :mod:`m3g_lite.pairing` runs per recording: the lag-0
correlation of the gesturing joints' speed with the onset envelope, against every circular shift of the
audio by >= 2 s. A recording passes when its synchrony is above the 95th percentile of its shifted
controls. The must-show (issue 30): at least 4 of the 5 pass.

So that the reader sees the test can fail, the same test runs on a control that must not pass: each
recording's audio against the motion generated from *the next* recording (cyclically), cut to the shorter.

``python scripts/experiments/human_speech.py [--speech DIR] [--seeds 5] [--out results/human_speech.json]`` runs :func:`run`
and writes ``results/human_speech.json``.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import pairing as P
from ..audio import SAMPLE_RATE, load_audio
from ..motion import FPS
from ..paths import ROOT

ENV = "M3G_REAL_SPEECH"
DEFAULT_SPEECH = ROOT.parent / "shared" / "real_speech" / "ljspeech"
CORPUS = ("LJ Speech 1.1 (Keith Ito and Linda Johnson, 2017; public domain): 24 consecutive sentences of one "
          "reader, LJ001-0009 .. LJ001-0032, 22.05 kHz, from coqui-ai/TTS tests/data/ljspeech/wavs (dbf1a08a)")
MIN_SECONDS = 20.0
# Consecutive sentences of a read chapter are joined with 0.3 s of digital silence: about the pause a reader
# leaves between sentences (the utterances keep their own leading and trailing quiet as well), short enough
# that the join is not a long still stretch the shift test would reward any motion for being slow in.
PAUSE_S = 0.3
N_RECORDINGS = 5  # the must-show's "5 recordings"; the greedy rule below makes 7 of the 171 s, the first 5 count
MUST_PASS = 4
SEEDS = 5


class Recording(NamedTuple):
    utterances: tuple[str, ...]  # file stems, in order
    samples: np.ndarray          # (N,) float32 at SAMPLE_RATE


def speech_folder(path=None) -> Path:
    """The LJ Speech folder: ``path``, else $M3G_REAL_SPEECH, else ``../shared/real_speech/ljspeech``."""
    return Path(path or os.environ.get(ENV) or DEFAULT_SPEECH)


def utterances(folder) -> list[Path]:
    return sorted(Path(folder).glob("LJ*.wav"))


def recordings(folder, n: int = N_RECORDINGS, min_seconds: float = MIN_SECONDS,
               pause_s: float = PAUSE_S) -> list[Recording]:
    """The first ``n`` recordings of >= ``min_seconds``: consecutive utterances (file order) taken greedily until
    the joined length reaches ``min_seconds``, ``pause_s`` of silence between two. Too few is an error."""
    pause = np.zeros(int(round(pause_s * SAMPLE_RATE)), np.float32)
    out, names, parts = [], [], []
    for wav in utterances(folder):
        if parts:
            parts.append(pause)
        parts.append(load_audio(wav).samples)
        names.append(wav.stem)
        if sum(map(len, parts)) >= min_seconds * SAMPLE_RATE:
            out.append(Recording(tuple(names), np.concatenate(parts)))
            names, parts = [], []
            if len(out) == n:
                return out
    raise ValueError(f"{folder}: its utterances make {len(out)} recordings of >= {min_seconds:g} s, not {n}")


def seed_shift_test(speeds: list[np.ndarray], onset: np.ndarray) -> dict:
    """The shift test of one recording over generation seeds: the statistic is the synchrony averaged over the
    seeds (one per seed: :func:`m3g_lite.pairing.shift_test`), its null the same average at each circular shift
    of the audio (every seed's motion shifted against the same audio), so a recording gets one pass or fail."""
    tests = [P.shift_test(s, onset) for s in speeds]
    r, null = float(np.mean([t.r for t in tests])), np.mean([t.null for t in tests], axis=0)
    p95 = float(np.percentile(null, 95))
    return {"synchrony": round(r, 4), "shifted_p95": round(p95, 4),
            "p": round(float((1 + (null >= r).sum()) / (1 + null.size)), 4), "passes": bool(r > p95),
            "seeds_above_p95": sum(t.r > t.percentile95 for t in tests),
            "per_seed": [round(t.r, 4) for t in tests]}


def run(folder=None, seeds: int = SEEDS, model=None, log=print, audio_map=None) -> dict:
    """Every figure of results/human_speech.json (see the module docstring).

    ``audio_map``, a diagnostic: a function (T, C) frame features -> (T, C) applied to each recording's features
    before the model hears them (scripts/experiments/reship_diagnosis.py --matched: the voice's levels remapped
    onto the corpus's). The motion is still tested against the recording's own onset envelope."""
    from ..generate import DEFAULT_CHECKPOINT, DEFAULT_TEMPERATURE, generate_motion
    from ..inputs import speech_inputs
    from ..paths import portable
    from ..stage2 import m3g_from_checkpoint

    folder = speech_folder(folder)
    model = model or m3g_from_checkpoint(DEFAULT_CHECKPOINT)
    recs = recordings(folder)
    onsets, speeds = [], []  # per recording: (T,) onsets; per seed (T,) joint speed of the motion generated
    for rec in recs:
        inputs = speech_inputs((rec.samples, SAMPLE_RATE))  # audio only: these files have no transcripts
        onsets.append(P.onset_envelope(inputs.audio))
        heard = inputs.audio if audio_map is None else audio_map(inputs.audio)
        speeds.append([P.speed_envelope(generate_motion(model, heard, seed=s).motion) for s in range(seeds)])
    rows, control = [], []
    for i, rec in enumerate(recs):
        own = {"utterances": f"{rec.utterances[0]}..{rec.utterances[-1]}", "n_utterances": len(rec.utterances),
               "seconds": round(len(onsets[i]) / FPS, 2), **seed_shift_test(speeds[i], onsets[i])}
        j = (i + 1) % len(recs)  # the control: this recording's audio, the next recording's motion
        other = {"utterances": own["utterances"], "motion_from": f"recording {j + 1}",
                 "seconds": round(min(len(onsets[i]), len(speeds[j][0])) / FPS, 2),
                 **seed_shift_test(speeds[j], onsets[i])}
        rows.append(own)
        control.append(other)
        log(f"recording {i + 1} ({own['utterances']}, {own['seconds']:.1f} s): synchrony {own['synchrony']:+.3f}, "
            f"shifted p95 {own['shifted_p95']:.3f}, p = {own['p']:.3f}: {'pass' if own['passes'] else 'FAIL'};  "
            f"control (motion of recording {j + 1}): {other['synchrony']:+.3f} vs {other['shifted_p95']:.3f}: "
            f"{'pass' if other['passes'] else 'fail'}")
    used = {u for rec in recs for u in rec.utterances}
    digest = hashlib.sha256(b"".join(w.read_bytes() for w in utterances(folder) if w.stem in used)).hexdigest()
    passed, control_passed = sum(r["passes"] for r in rows), sum(r["passes"] for r in control)
    return {
        "corpus": CORPUS, "speech": os.path.relpath(folder.resolve(), ROOT), "sha256_of_used_wavs": digest,
        "unused_utterances": [w.stem for w in utterances(folder) if w.stem not in used],
        "joined": f"consecutive utterances in file order, greedily until >= {MIN_SECONDS:g} s, "
                  f"{PAUSE_S:g} s of silence between; the first {N_RECORDINGS}",
        "checkpoint": portable(DEFAULT_CHECKPOINT), "mode": "audio only", "seeds": seeds,
        "generation": f"generate_motion's defaults: temperature {DEFAULT_TEMPERATURE:g}, the finest series "
                      f"argmaxed, the training mean pose as seed, the first speaker; generation seeds 0 .. {seeds - 1}",
        "test": f"lag-0 correlation of the gesturing joints' speed with the onset envelope, averaged over the "
                f"{seeds} seeds, against the same average under every circular shift of the audio by >= "
                f"{P.MIN_SHIFT_S:g} s (m3g_lite.pairing.shift_test); pass: above the shifts' 95th percentile",
        "recordings": rows,
        "must_show": {"rule": f">= {MUST_PASS} of {N_RECORDINGS} recordings pass", "passed": passed,
                      "holds": passed >= MUST_PASS},
        "control_mismatched_motion": {"recordings": control, "passed": control_passed,
                                      "holds": control_passed >= MUST_PASS},
    }
