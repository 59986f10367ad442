"""The gesture grammar: primitives of known duration, scheduled from the speech.

M3G's premise (paper, Introduction and Fig. 1) is that gestures come in
different *granularities* -- a beat lasts a few frames, a pointing gesture
about half a second, a two-handed "everything" gesture a phrase -- and that a
tokenizer should see all of them. Real corpora cannot say which frames form
which gesture. This grammar can: every movement of the synthetic speakers is
one of the primitives below, placed by rules on the speech, and written to the
clip's annotation file with its label, body part, start and end frame.

=============  =====  =======  =========  ===========================================
primitive      part   level    frames     placed on
=============  =====  =======  =========  ===========================================
beat           upper  beat     4-8        stressed syllables of content words
head_nod       upper  beat     4-8        emphasised words, some beats
blink          face   beat     4-8        every 2-6 s and at phrase ends
point          upper  word     12-24      you, your, there, this, that, here, ...
self           upper  word     12-24      I, me, my, we, us, our, ...
head_shake     upper  word     12-24      no, not, never, nobody, nothing, ...
palm_up        upper  word     12-24      what, why, how, maybe, who, where
size           upper  word     12-24      big, huge, small, tiny, little, ...
fist_beat      upper  word     12-24      must, very, always, really, need, ...
brow_raise     face   word     12-24      emphasised words
frown          face   word     12-24      negations
step           lower  word     20-30      a few per minute, in pauses
spread         upper  phrase   24-64      all, every, everything, whole, world, ...
circle         upper  phrase   24-64      around, again, over, keep, going, ...
sweep          upper  phrase   24-64      first, then, finally, from, side, ...
hold           upper  phrase   24-64      any other phrase (hands held up, presenting)
shrug          upper  phrase   24-64      the last phrase of a question
head_turn      upper  phrase   24-64      now and then: addressing another listener
question_brows face   phrase   24-64      the end of a question
smile          face   phrase   24-64      positive words and some sentence starts
posture_shift  upper  posture  60-180     every few seconds (speaker's period)
weight_shift   lower  posture  60-180     every few seconds
breath         upper  posture  90-150     back to back, the whole clip
=============  =====  =======  =========  ===========================================

Every arm gesture also gets a ``hands`` annotation, ``hand_<shape>`` (point,
fist, open, pinch, relaxed), over the same frames: the finger pose it uses; and
every beat a ``hand_flick`` (level beat) on its side, because the fingers open a
little on the hit (``gestures.arm_channels``). The hands so have three levels:
beat, word, phrase.

Frames are at 30 fps; ``end`` is exclusive (the primitive covers frames
``start .. end-1``, so ``end - start`` is its duration).
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..fileio import atomic_write
from .styles import SpeakerStyle
from .transcripts import FUNCTION_WORDS

__all__ = ["Primitive", "PRIMITIVES", "Event", "schedule", "phrases", "write_annotations", "load_annotations",
           "LEVELS", "HAND_SHAPE_OF"]

FPS = 30
LEVELS = ("beat", "word", "phrase", "posture")


@dataclasses.dataclass(frozen=True)
class Primitive:
    label: str
    part: str                 # upper / hands / lower / face (EMAGE's parts, as M3G)
    level: str                # beat / word / phrase / posture
    frames: tuple[int, int]   # duration range, inclusive
    triggers: frozenset = frozenset()


def _p(label, part, level, frames, triggers=""):
    return Primitive(label, part, level, frames, frozenset(triggers.split()))


PRIMITIVES: dict[str, Primitive] = {p.label: p for p in (
    _p("beat", "upper", "beat", (4, 8)),
    _p("head_nod", "upper", "beat", (4, 8)),
    _p("blink", "face", "beat", (4, 8)),
    _p("point", "upper", "word", (12, 24), "you your yourself there those this that here these"),
    _p("self", "upper", "word", (12, 24), "i me my myself we us our ourselves i'm"),
    _p("head_shake", "upper", "word", (12, 24), "no not never nobody nothing cannot can't don't"),
    _p("palm_up", "upper", "word", (12, 24), "what why how maybe who where"),
    _p("size", "upper", "word", (12, 24), "big huge large bigger much small tiny little bit"),
    _p("fist_beat", "upper", "word", (12, 24), "must very always really need important truth"),
    _p("brow_raise", "face", "word", (12, 24)),
    _p("frown", "face", "word", (12, 24), "no not never nobody nothing cannot wrong breaks"),
    _p("step", "lower", "word", (20, 30)),
    _p("spread", "upper", "phrase", (24, 64), "all every everything everyone whole world together connected"),
    _p("circle", "upper", "phrase", (24, 64), "around again over keep going turned round"),
    _p("sweep", "upper", "phrase", (24, 64), "first then finally from side other step"),
    _p("hold", "upper", "phrase", (24, 64)),
    _p("shrug", "upper", "phrase", (24, 64)),
    _p("head_turn", "upper", "phrase", (24, 64)),
    _p("question_brows", "face", "phrase", (24, 64)),
    _p("smile", "face", "phrase", (24, 64), "love like enjoy good beautiful amazing fun better special"),
    _p("posture_shift", "upper", "posture", (60, 180)),
    _p("weight_shift", "lower", "posture", (60, 180)),
    _p("breath", "upper", "posture", (90, 150)),
)}

# The hand shape each arm gesture uses (hands.py); "style" = the speaker's own relaxed shape.
HAND_SHAPE_OF = {"point": "point", "self": "open", "palm_up": "open", "fist_beat": "fist", "spread": "open",
                 "circle": "relaxed", "sweep": "open", "hold": "style", "shrug": "open"}
_SIZE_SMALL = frozenset("small tiny little bit".split())


@dataclasses.dataclass
class Event:
    """One scheduled primitive. ``apex``: the frame of its stroke (the beat's hit, the point's reach)."""

    label: str
    part: str
    level: str
    side: str          # "left", "right", "both" or "" (head, face, torso)
    start: int
    end: int           # exclusive
    apex: int
    word: str = ""     # the word that triggered it
    amp: float = 1.0
    variant: str = ""  # e.g. "you"/"there"/"this" for point, "small" for size, the hand shape
    value: float = 0.0  # a primitive-specific number (new weight, turn direction, ...)

    def annotation(self) -> dict:
        return {"label": self.label, "part": self.part, "level": self.level, "side": self.side,
                "start": self.start, "end": self.end, "word": self.word}


# ----------------------------------------------------------------------------- helpers
def _frame(t: float) -> int:
    return int(round(t * FPS))


def _duration(rng, prim: Primitive, style: SpeakerStyle, lo=None, hi=None) -> int:
    a, b = prim.frames
    lo, hi = a if lo is None else lo, b if hi is None else hi
    d = rng.uniform(lo, hi) * style.tempo
    return int(np.clip(round(d), a, b))


def phrases(words, max_gap: float = 0.12) -> list[tuple[int, int]]:
    """Word index ranges [first, last] of the phrases: runs of words without a pause or sentence break."""
    out, first = [], 0
    for i in range(1, len(words) + 1):
        if i == len(words) or words[i].sentence != words[i - 1].sentence or words[i].start - words[i - 1].end > max_gap:
            out.append((first, i - 1))
            first = i
    return out


class _Tracks:
    """Occupied frame spans per track (left arm, right arm, head, ...), to avoid clashes."""

    def __init__(self):
        self.spans: dict[str, list[tuple[int, int]]] = {}

    def free(self, track: str, s: int, e: int, slack: int = 0) -> bool:
        return all(e - slack <= a or s + slack >= b for a, b in self.spans.get(track, []))

    def take(self, track: str, s: int, e: int) -> None:
        self.spans.setdefault(track, []).append((s, e))


def _arms(side: str) -> list[str]:
    return ["left", "right"] if side == "both" else [side]


# ----------------------------------------------------------------------------- the schedule
def schedule(words, sentences, style: SpeakerStyle, rng: np.random.Generator, n_frames: int) -> list[Event]:
    """All primitives of one clip, sorted by start frame.

    ``words``: ``speech.Word`` list; ``sentences``: [(start_s, end_s, kind)].
    Every event lies inside [0, n_frames).
    """
    ev: list[Event] = []
    tracks = _Tracks()
    lead = "left" if style.handedness == "left" else "right"

    def pick_side() -> str:
        if style.handedness == "both":
            return "left" if rng.random() < 0.5 else "right"
        return lead if rng.random() < style.lead_share else ("left" if lead == "right" else "right")

    def add(label, side, start, dur, apex, **kw) -> Event | None:
        prim = PRIMITIVES[label]
        start = int(np.clip(start, 0, n_frames - dur))
        if dur > n_frames:
            return None
        e = Event(label, prim.part, prim.level, side, start, start + dur, int(np.clip(apex, start, start + dur - 1)), **kw)
        ev.append(e)
        return e

    phr = phrases(words)
    last_end = {"left": -99, "right": -99}
    p_both = 0.75 if style.handedness == "both" else 0.45
    # 1. phrase gestures of the arms. Phrases closer than 0.45 s form one *gesture unit* (the hands
    #    stay up from its first word to its last); a unit is tiled with phrase gestures of 24-64
    #    frames that overlap by up to 8 frames, so one flows into the next.
    units = []
    for first, last in phr:
        if units and words[first].start - words[units[-1][1]].end < 0.45:
            units[-1] = (units[-1][0], last)
        else:
            units.append((first, last))
    for first, last in units:
        ps, pe = _frame(words[first].start) - 6, _frame(words[last].end) + 6
        if pe - ps < 20 or rng.random() > min(0.95, 0.85 * style.gesture_rate):
            continue
        n_seg = int(np.ceil((pe - ps) / 56))
        seg = (pe - ps) / n_seg
        for k in range(n_seg):
            s0 = int(ps + k * seg)
            dur = int(np.clip(round(seg) + 4, 24, 64))
            inside = [i for i in range(first, last + 1) if s0 <= _frame(words[i].stress) < s0 + dur]
            said = {words[i].text for i in inside}
            weights = {"hold": 1.0, "spread": 0.0, "circle": 0.0, "sweep": 0.0, "shrug": 0.0}
            for label in ("spread", "circle", "sweep"):
                if said & PRIMITIVES[label].triggers:
                    weights[label] = 4.0
            ends_question = any((i + 1 >= len(words) or words[i + 1].sentence != words[i].sentence)
                                and sentences[words[i].sentence][2] == "question" for i in inside)
            if ends_question:
                weights["shrug"] = 3.0
            labels = list(weights)
            p = np.array([weights[k2] * style.favourite(k2) for k2 in labels])
            label = labels[rng.choice(len(labels), p=p / p.sum())]
            if label == "shrug":  # the shrug sits on the end of the question
                dur = _duration(rng, PRIMITIVES["shrug"], style, 24, 40)
                s0 = max(s0, _frame(words[inside[-1]].end) + 6 - dur)
            two = label in ("spread", "shrug") or (label == "hold" and rng.random() < p_both)
            side = "both" if two else pick_side()
            # co-articulation: a phrase gesture may overlap the previous one on its arm(s) by 8 frames at most
            s0 = max([s0] + [last_end[a] - 8 for a in _arms(side)])
            trig = next((words[i].text for i in inside if words[i].text in PRIMITIVES[label].triggers), "")
            shape = HAND_SHAPE_OF[label]
            e = add(label, side, s0, dur, s0 + dur // 3, word=trig, amp=style.amplitude * rng.uniform(0.8, 1.15),
                    variant=style.hand_shape if shape == "style" else shape, value=float(rng.uniform(-1, 1)))
            if e is None:
                continue
            arms_used = _arms(side)
            other = {"left": "right", "right": "left"}[side] if side in ("left", "right") else None
            if other is not None and rng.random() < 0.75 and last_end[other] - 8 <= e.start:
                # the other hand comes along, half as far: a hold of its own, annotated as such
                c = add("hold", other, e.start, dur, e.apex, word=trig, amp=0.5 * style.amplitude,
                        variant=style.hand_shape, value=float(rng.uniform(-1, 1)))
                if c is not None:
                    arms_used = ["left", "right"]
            for arm in arms_used:
                tracks.take("phrase_" + arm, e.start, e.end)
                last_end[arm] = e.end

    # 2. word gestures of the arms and head, anchored on the stressed syllable
    for i, w in enumerate(words):
        for label in ("point", "self", "head_shake", "palm_up", "size", "fist_beat"):
            prim = PRIMITIVES[label]
            if w.text not in prim.triggers:
                continue
            p = 0.6 * style.gesture_rate * style.favourite(label) * (1.4 if w.emphasis else 1.0)
            if rng.random() > min(0.95, p):
                continue
            dur = _duration(rng, prim, style, 13, 22)
            apex = _frame(w.stress) - 1  # strokes lead the stressed vowel a little
            start = apex - int(round(0.45 * dur))
            if label == "head_shake":
                side, track_names = "", ["head"]
            elif label == "size":
                side = "both"
            elif label == "palm_up":
                side = "both" if rng.random() < 0.35 else pick_side()
            else:
                side = pick_side()
            if label != "head_shake":
                track_names = ["word_" + a for a in _arms(side)]
            if not all(tracks.free(t, start, start + dur, slack=4) for t in track_names):
                continue
            variant = {"point": {"you": "you", "your": "you", "yourself": "you", "there": "there",
                                 "those": "there"}.get(w.text, "this"),
                       "size": "small" if w.text in _SIZE_SMALL else "big"}.get(label, "")
            e = add(label, side, start, dur, apex, word=w.text, amp=style.amplitude * rng.uniform(0.85, 1.15),
                    variant=variant, value=float(rng.uniform(-1, 1)))
            if e is not None:
                for t in track_names:
                    tracks.take(t, e.start, e.end)
            break  # one word gesture per word

    # 3. beats on stressed syllables, and head nods
    last_beat = {"left": -99, "right": -99}
    for w in words:
        if w.text in FUNCTION_WORDS and not w.emphasis:
            continue
        p = 0.95 if w.emphasis else style.beat_rate * 0.85
        if rng.random() > p:
            continue
        c = _frame(w.stress)
        dur = _duration(rng, PRIMITIVES["beat"], style)
        start = c - dur // 2
        active = [a for a in ("left", "right") if not tracks.free("phrase_" + a, c, c + 1)]
        if active and rng.random() < 0.8:
            side = "both" if len(active) == 2 and rng.random() < 0.4 else active[int(rng.integers(len(active)))]
        else:
            side = "both" if rng.random() < (0.45 if style.handedness == "both" else 0.2) else pick_side()
        arms_ok = [a for a in _arms(side) if tracks.free("word_" + a, c - 5, c + 5) and c - last_beat[a] >= 8]
        if arms_ok:
            side = "both" if len(arms_ok) == 2 else arms_ok[0]
            amp = style.amplitude * rng.uniform(0.8, 1.2) * (1.5 if w.emphasis else 1.0)
            add("beat", side, start, dur, c, word=w.text, amp=amp)
            for a in arms_ok:
                last_beat[a] = c
        if rng.random() < style.nod_rate * (1.0 if w.emphasis else 0.3) and tracks.free("head", c - 6, c + 6):
            d = _duration(rng, PRIMITIVES["head_nod"], style)
            e = add("head_nod", "", c - d // 2, d, c, word=w.text, amp=rng.uniform(0.8, 1.2))
            tracks.take("head", e.start, e.end)

    # 4. the face: brows, frowns, question brows, smiles, blinks
    for w in words:
        c = _frame(w.stress)
        if w.emphasis and rng.random() < min(0.95, 0.75 * style.brow_activity):
            d = _duration(rng, PRIMITIVES["brow_raise"], style)
            add("brow_raise", "", c - d // 3, d, c, word=w.text, amp=style.brow_activity * rng.uniform(0.8, 1.2))
        if w.text in PRIMITIVES["frown"].triggers and rng.random() < 0.5:
            d = _duration(rng, PRIMITIVES["frown"], style)
            add("frown", "", c - d // 3, d, c, word=w.text, amp=rng.uniform(0.7, 1.1))
    for si, (s, e, kind) in enumerate(sentences):
        if kind == "question":
            d = _duration(rng, PRIMITIVES["question_brows"], style, 30, 56)
            end = _frame(e) + 8
            add("question_brows", "", end - d, d, end - d // 3, amp=style.brow_activity * rng.uniform(0.8, 1.2))
        said = {w.text for w in words if w.sentence == si}
        if said & PRIMITIVES["smile"].triggers and rng.random() < 0.7 or rng.random() < 0.1 + style.smile * 0.3:
            d = _duration(rng, PRIMITIVES["smile"], style, 40, 64)
            add("smile", "", _frame(s) + int(rng.integers(0, 10)), d, _frame(s) + d // 2, amp=rng.uniform(0.6, 1.0))
    t = int(rng.integers(20, 60))
    ends = {_frame(words[b].end) for _, b in phr}
    while t < n_frames - 8:
        d = int(rng.integers(4, 9))
        add("blink", "", t, d, t + d // 2)
        nxt = t + int(rng.uniform(60, 180))
        near_end = [f for f in ends if t + 30 < f < nxt and rng.random() < 0.35]
        t = min(near_end) if near_end else nxt

    # 5. head turns toward other listeners
    for first, last in phr:
        if rng.random() < 0.22:
            s = _frame(words[first].start) - 4
            d = _duration(rng, PRIMITIVES["head_turn"], style, 30, 64)
            if tracks.free("head", s, s + d):
                e = add("head_turn", "", s, d, s + d // 2, value=float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.0)))
                tracks.take("head", e.start, e.end)

    # 6. posture: breaths back to back, posture and weight shifts every few seconds, steps in pauses
    t = 0
    while t < n_frames - 60:
        d = min(int(rng.integers(90, 151)), n_frames - t)
        if d < 90:
            break
        add("breath", "", t, d, t + d // 3, amp=rng.uniform(0.8, 1.2))
        t += d
    for label in ("posture_shift", "weight_shift"):
        t = int(rng.uniform(0.3, 1.0) * FPS * style.posture_period_s[0])
        while True:
            d = _duration(rng, PRIMITIVES[label], style, 60, 150)
            if t + d > n_frames:
                break
            add(label, "", t, d, t + d // 2, value=float(rng.uniform(-1, 1)))
            t += d + int(FPS * rng.uniform(*style.posture_period_s))
    n_steps = rng.poisson(style.step_rate * n_frames / FPS / 60)
    gaps = [(_frame(a.end), _frame(b.start)) for a, b in zip(words[:-1], words[1:]) if b.start - a.end > 0.25]
    rng.shuffle(gaps)
    side = "left" if rng.random() < 0.5 else "right"
    placed = []
    for g0, g1 in gaps:
        if len(placed) >= n_steps:
            break
        d = _duration(rng, PRIMITIVES["step"], style)
        s = int((g0 + g1) / 2 - d / 2)
        if s < 20 or s + d > n_frames - 20 or any(abs(s - q) < 60 for q in placed):
            continue
        add("step", side, s, d, s + d // 2, value=float(rng.uniform(-1, 1)))
        placed.append(s)
        side = "left" if side == "right" else "right"

    # hand-shape companions of the arm gestures
    for e in list(ev):
        if e.label == "size":
            shape = "pinch" if e.variant == "small" else "open"
        elif e.label in HAND_SHAPE_OF:
            shape = e.variant if e.label == "hold" else HAND_SHAPE_OF[e.label]
        else:
            continue
        ev.append(Event(f"hand_{shape}", "hands", e.level, e.side, e.start, e.end, e.apex, word=e.word))
    # the beats' finger flick (the fingers open a little on the hit): the hands' beat level. An annotation of
    # motion arm_channels already makes, so adding it changed no frame of the corpus.
    for e in [e for e in ev if e.label == "beat"]:
        ev.append(Event("hand_flick", "hands", "beat", e.side, e.start, e.end, e.apex, word=e.word))
    ev.sort(key=lambda e: (e.start, e.label, e.side))
    return ev


# ----------------------------------------------------------------------------- annotation files
def write_annotations(path, clip_id: str, events: list[Event], n_frames: int, meta: dict) -> Path:
    """Write ``annotations/<id>.json``: clip facts, the script, and one line per primitive."""
    head = {"id": clip_id, "fps": FPS, "n_frames": n_frames, **meta}
    lines = ["{"]
    for k, v in head.items():
        lines.append(f"  {json.dumps(k)}: {json.dumps(v, sort_keys=True)},")
    lines.append('  "gestures": [')
    rows = [json.dumps(e.annotation()) for e in events]
    lines += ["    " + r + ("," if i < len(rows) - 1 else "") for i, r in enumerate(rows)]
    lines += ["  ]", "}"]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return Path(path)


def load_annotations(path) -> list[dict]:
    """The primitives of one clip: [{label, part, start, end, level, side, word}], frames at 30 fps.

    ``end`` is exclusive. Raises DataError for a missing or malformed file.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "file", "an m3g_lite annotation .json (data_samples/annotations/<id>.json)", "no such file")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DataError(path, "file", "valid JSON", str(e)) from None
    if not isinstance(data, dict) or not isinstance(data.get("gestures"), list):
        raise DataError(path, "gestures", "a list of primitives", type(data.get("gestures") if isinstance(data, dict) else data).__name__)
    out = []
    for k, g in enumerate(data["gestures"]):
        missing = [key for key in ("label", "part", "start", "end") if key not in g]
        if missing:
            raise DataError(path, f"gestures[{k}]", "label, part, start and end", f"missing {missing}")
        if not (isinstance(g["start"], int) and isinstance(g["end"], int) and 0 <= g["start"] < g["end"]):
            raise DataError(path, f"gestures[{k}]", "integer frames 0 <= start < end", f"{g['start']}, {g['end']}")
        out.append(dict(g))
    return out
