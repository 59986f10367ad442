# ---
# jupyter:
#   jupytext:
#     formats: ipynb,src//py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python (m3g_lite)
#     language: python
#     name: m3g_lite
# ---

# %% [markdown]
# # 01b · The course corpus and its gesture grammar
#
# **Learning goals**
# - know what the course corpus in `data_samples/` is, and how it differs from real motion capture;
# - see the gesture durations it was built from, and how they line up with M3G's granularities
#   (1, 2, 4, 8, 16 frames per token);
# - read one clip's gesture annotations under its motion speed and audio onsets;
# - see that the corpus is one-to-many: the same sentence, another seed, other gestures.
#
# **Modules explained:** `m3g_lite.corpus` (the generator: `grammar`, `styles`, `build`, `stats`),
# with `m3g_lite.data`, `m3g_lite.viz` and `m3g_lite.render` for the pictures.
#
# BEAT2 may not be redistributed, so the course makes its own paired corpus: speech from the
# offline synthesizer flite, and full-body motion from a procedural *gesture grammar*. Every
# gesture the grammar places is written down with its body part, start and end frame. Real data
# never tells you how long its gestures are; this corpus does, which lets the later notebooks
# check what each granularity of the tokenizer captures.

# %%
# Colab only: fetch the course (code and data) and install what Colab lacks. Anywhere else this does nothing.
import sys
if "google.colab" in sys.modules:
    import os, subprocess
    course = os.environ.get("M3G_COLAB_DIR", "/content/m3g_lite")
    if not os.path.isdir(course):
        subprocess.run(["git", "clone", "--depth=1", "https://github.com/your_github_user/m3g_lite", course], check=True)
    sys.path.insert(0, course)
    import m3g_lite.course.colab
    m3g_lite.course.colab.prepare(course)

# %%
import m3g_lite

m3g_lite.setup(seed=0, threads=2)

import json
from collections import Counter
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from m3g_lite.corpus import PRIMITIVES, SPEAKERS, load_annotations
from m3g_lite.data import Beat2Folder

DATA = Path("../data_samples")
folder = Beat2Folder(DATA)

# %% [markdown]
# ## 1. What is in the folder
#
# The same layout as a BEAT2 language folder, plus `annotations/<id>.json` (the gestures) and
# `speakers.json` (the four speakers' styles). `python -m m3g_lite info data_samples` prints the
# same summary from a terminal.

# %%
from m3g_lite.data import summarize

s = summarize(DATA)
print(f"{s['clips']} clips, {s['frames']} frames ({s['frames'] / 30 / 60:.2f} min), speakers {s['speakers']}")
for name, split in s["splits"].items():
    print(f"  {name:5s} {split['clips']:2d} clips, {split['frames']:5d} frames")
print("problems found:", len(s["problems"]))

# %% [markdown]
# ## 2. The grammar
#
# Four levels of primitives, each with its range of durations in frames (30 fps):
# **beats** (4-8 frames: a forearm stroke or a nod on a stressed syllable), **word gestures**
# (12-24: pointing on "you", a hand to the chest on "I", a head shake on "no"), **phrase
# gestures** (24-64: spreading the arms, circling, holding) and **posture** changes (2-6 s:
# weight shifts, posture shifts, breathing).

# %%
by_level = {}
for p in PRIMITIVES.values():
    by_level.setdefault(p.level, []).append(p)
for level, prims in by_level.items():
    lo = min(p.frames[0] for p in prims)
    hi = max(p.frames[1] for p in prims)
    print(f"{level:8s} {lo:3d}-{hi:3d} frames: {', '.join(p.label for p in prims)}")

# %% [markdown]
# Each speaker has a style of their own: a voice, an amplitude, a tempo, a lead hand, how often
# they gesture, their favourite gestures and a rest posture. The speaker id is the first field of
# every clip id, and later becomes the predictor's speaker embedding.

# %%
for st in SPEAKERS:
    fav = ", ".join(name for name, _ in st.favourites)
    print(f"speaker {st.id} ({st.name}, voice {st.voice}): {st.handedness}-handed, amplitude {st.amplitude}, "
          f"tempo {st.tempo}, rest '{st.rest}', favourites: {fav}")

# %% [markdown]
# ## 3. Gesture durations against the granularities
#
# All annotations of the corpus, their durations on a log-2 axis. M3G's tokenizer sees motion at
# granularities of 2^i frames: 1, 2, 4, 8 (and 16 with five granularities). If gestures of a
# given length are best captured by tokens of a similar length, the histogram says which
# granularity should matter for which kind of gesture.
#
# **Exercise 3 · Predict · How long is a beat?** A beat is the small up-down flick of a hand on a
# stressed syllable. How many frames (at 30 fps) does the median beat of the corpus last? Write your
# number into `my_prediction` before you run the cell after the next one.

# %%
from m3g_lite.course import predict

predict.ask("beat", "the median duration, in frames at 30 fps, of the corpus's beat gestures", lo=1, hi=128)
my_prediction = None  # your number, before you run the next cell

# %%
# hand_* records are the finger companions of arm gestures and beats (same span): count each gesture once
events = [a for clip_id in folder.ids() for a in load_annotations(DATA / "annotations" / f"{clip_id}.json")
          if not a["label"].startswith("hand_")]
durations = {lvl: np.array([e["end"] - e["start"] for e in events if e["level"] == lvl]) for lvl in by_level}

fig, ax = plt.subplots(figsize=(9, 3.2))
bins = 2.0 ** np.arange(0, 8.01, 0.25)
for lvl, d in durations.items():
    ax.hist(d, bins=bins, alpha=0.7, label=f"{lvl} ({len(d)})")
for g in range(5):
    ax.axvline(2 ** g, color="k", lw=0.8, ls=":")
    ax.text(2 ** g, ax.get_ylim()[1] * 0.92, f" {2 ** g}", fontsize=8)
ax.set_xscale("log", base=2)
ax.set(xlabel="gesture duration (frames, log 2 scale); dotted: granularities 1-16", ylabel="annotations",
       title="How long the corpus's gestures last")
ax.legend(fontsize="small")
plt.tight_layout()
plt.show()
for lvl, d in durations.items():
    print(f"{lvl:8s} n={len(d):4d}  median {np.median(d):5.1f} frames  range {d.min()}-{d.max()}")
predict.reveal("beat", my_prediction, measured=float(np.median(durations["beat"])))

# %% [markdown]
# *Takeaway:* the levels occupy separate octaves (medians printed above). Beats sit between
# granularities 4 and 8; word gestures around 16; phrase gestures between 32 and 64 and posture
# changes beyond 64, both longer than any token of the paper's best setting (4 granularities:
# at most 8 frames per token), so those are carried by sequences of tokens. No gesture is as
# short as 1 or 2 frames: those granularities carry pose detail, not whole gestures.

# %% [markdown]
# ## 4. One clip, its gestures, its speech
#
# The annotations drawn as bars under the motion speed, the audio with its onsets, and the words.

# %%
clip_id = folder.ids("test")[1]
clip = folder.load(clip_id)
notes = load_annotations(DATA / "annotations" / f"{clip_id}.json")
window = 6 * 30  # the first 6 s: longer windows crowd the labels
shown = [a for a in notes if a["start"] < window]
paths = folder.paths(clip_id)
from m3g_lite import audio
from m3g_lite.viz import plot_speed_audio

samples, sr = audio.load_audio(paths.wav)
fig = plot_speed_audio(clip.motion.slice(0, window), audio=(samples[: 6 * sr], sr),
                       words=[w for w in clip.word_intervals if w[2].strip() and w[0] < 6], annotations=shown)
plt.show()
print(f"{clip_id}: {len(notes)} annotated primitives; in the first 6 s:",
      dict(Counter(a["level"] for a in shown)))

# %% [markdown]
# *Takeaway:* wrist-speed peaks line up with the annotated strokes, beats sit on audio onsets,
# and word gestures start on their trigger words. Between phrases the hands come to rest and the
# speed drops to almost zero: that is one way this corpus is calmer than BEAT2 (below).

# %% [markdown]
# ## 5. The clip in 3D, with its voice

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.render import show_animation

show_animation(clip.motion.slice(0, 240), audio=paths.wav, every=2)

# %% [markdown]
# ## 6. The speakers differ measurably
#
# Style is not only a label: the speakers' wrist speeds and gesture counts differ, which is what
# a speaker embedding will have to capture.

# %%
from m3g_lite.viz import joint_speed
from m3g_lite.skeleton import JOINT_NAMES

wrists = [JOINT_NAMES.index("left_wrist"), JOINT_NAMES.index("right_wrist")]
rows = []
for sp in folder.speakers():
    ids = [i for i in folder.ids("train") if i.startswith(f"{sp}_")]
    speeds = np.concatenate([joint_speed(folder.load(i).motion.joints())[:, wrists] for i in ids])
    n_prims = sum(len(load_annotations(DATA / "annotations" / f"{i}.json")) for i in ids)
    frames = len(speeds)
    rows.append((sp, speeds[:, 0].mean(), speeds[:, 1].mean(), n_prims / (frames / 30 / 60)))
    print(f"speaker {sp}: mean wrist speed L {rows[-1][1]:.3f} m/s, R {rows[-1][2]:.3f} m/s, "
          f"{rows[-1][3]:.0f} primitives per minute")

# %% [markdown]
# ## 7. One sentence, many performances
#
# The generator draws each performance from random streams seeded by (seed, speaker, clip). The
# same sentence with another seed gives the same speech but other gestures: speech-to-gesture is
# one-to-many, which is why the later predictor cannot simply regress one "right" motion.

# %%
import tempfile
from m3g_lite.corpus import make_clip, speaker_by_id
from m3g_lite.motion import Motion

sentence = "I think *you* should look at this one, not that one."
wrist_height = []
with tempfile.TemporaryDirectory() as tmp:
    for seed in (1, 2):
        out = Path(tmp) / f"seed{seed}"
        info = make_clip(out, speaker_by_id(2), number=90, seed=seed, sentences=[sentence])
        m = Motion.load(out / "smplxflame_30" / f"{info['id']}.npz")
        j = m.joints()
        floor = j[:, [JOINT_NAMES.index("left_foot"), JOINT_NAMES.index("right_foot")], 1].min()
        wrist_height.append(j[:, JOINT_NAMES.index("right_wrist"), 1] - floor)
        same_audio = (out / "wave16k" / f"{info['id']}.wav").read_bytes()
        wrist_height[-1] = (wrist_height[-1], same_audio)

(h1, a1), (h2, a2) = wrist_height
fig, ax = plt.subplots(figsize=(9, 2.6))
t = np.arange(len(h1)) / 30
ax.plot(t, h1, label="seed 1")
ax.plot(t, h2, label="seed 2")
ax.set(xlabel="time (s)", ylabel="right wrist above toes (m)", title=f"'{sentence.replace('*', '')}'")
ax.legend()
plt.tight_layout()
plt.show()
print("same audio bytes:", a1 == a2, "| frames:", len(h1), len(h2),
      f"| mean |height difference| {np.abs(h1 - h2).mean():.3f} m")

# %% [markdown]
# *Takeaway:* the two performances share the speech (identical audio) and the timing anchors
# (strokes near the same words), but the gestures differ in which ones are chosen and in their
# size: the wrist heights above differ by the printed mean amount.

# %% [markdown]
# ## 8. How it compares with real BEAT2 motion
#
# `corpus.stats` measures the same quantities the project measured on one real BEAT2 clip (`BEAT2_REFERENCE`).

# %%
from m3g_lite.corpus import BEAT2_REFERENCE, corpus_stats

ours = corpus_stats([folder.load(i).motion for i in folder.ids("train")[:8]])
for key, ref in BEAT2_REFERENCE.items():
    if key in ours:
        print(f"{key:28s} ours {float(ours[key]):8.3f}   BEAT2 {float(ref):8.3f}")

# %% [markdown]
# *Reading the table:* the fastest strokes come close to real ones (the p95 and p99 rows), but the
# median wrist speed is far lower
# (our speakers rest their hands between phrases), motion beats come more often (every beat
# primitive adds a speed minimum), and the lower body is far calmer (our speakers stand; BEAT2's
# walk a little). The dataset card, `data_samples/README.md`, lists every difference. Treat
# results on this corpus as a teaching laboratory, not as a BEAT2 benchmark.
#
# ## Summary
# - `data_samples/` is a BEAT2-layout corpus of synthesized speech and grammar-generated gestures,
#   4 speakers, about 8.5 minutes, with every gesture annotated.
# - Gesture levels occupy separate octaves of duration: beats 4-8 frames, word gestures 12-24,
#   phrase gestures 24-64, posture changes 60+ frames.
# - Speakers differ measurably; one sentence has many performances.
# - Regenerate it with `python -m m3g_lite make-samples data_samples --seed 0 --overwrite`.
#
# ## Exercises
#
# Every exercise is checked, and each takes under 2 minutes on 2 cores. Three kinds:
# - **Build**: write a piece of the pipeline from its description. `m3g_lite.course.checks` runs it on fresh
#   inputs against the library and, when it is wrong, prints a hint for the slip it sees.
# - **Predict**: inside the lesson, write a number down before a cell measures it; `m3g_lite.course.predict`
#   sets it beside the measurement (`predict.summary()` lists yours).
# - **Investigate**: reach a goal by experiment. `m3g_lite.course.outcomes` measures what you made and, when
#   the goal is missed, says what its numbers point at.
#
# 1. **Build · Which granularity for which gesture?** Write `my_granularity_of(duration_frames, sizes)`:
#    the token size whose length is closest to a gesture's duration, on the log-2 axis of section 3 (the
#    smaller size on a tie). Then apply it to every annotation: which granularity would you expect
#    notebook 04 to need most for beats, and which for phrase gestures?
# 2. **Build · How much of a clip does each level fill?** Write `my_gesture_share(annotations, level,
#    n_frames)`: the fraction of a clip's frames covered by at least one gesture of that level
#    (annotations overlap: a frame covered twice counts once).
# 3. **Predict · How long is a beat?** In section 3, before the duration histogram.
# 4. **Investigate · A speaker of your own.** Design a `SpeakerStyle` (start from
#    `dataclasses.replace(speaker_by_id(2), ...)`) whose left wrist moves at least 1.35x as fast as
#    speaker 2's and at least 1.3x as fast as its own right wrist: a lively, left-handed speaker. The
#    check has the generator perform two sentences with your speaker and with speaker 2, and measures.
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** Our corpus's lower body barely moves. What does that predict for the lower-body
#   tokenizer's reconstruction error compared with BEAT2's, and why would that flatter it?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** A part that barely moves has little variance, so any tokenizer, even one that outputs the
# mean pose, gets a small lower-body error on it. On BEAT2 speakers shift their weight and step, so
# the same tokenizer would score worse there. The small number flatters it because it measures the
# corpus's stillness, not the tokenizer's skill: read it against its floor (the mean pose, the
# no-op), as notebook 03's tables do.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Which granularity for which gesture?**

# %%
from m3g_lite.course import checks

# SOLUTION: return the element of sizes nearest to the duration on a log-2 axis (the smaller one on a tie)
def my_granularity_of(duration_frames, sizes=(1, 2, 4, 8, 16)):
    """The token size closest to a gesture's duration in log 2 (the smaller one on a tie)."""
    distance = np.abs(np.log2(duration_frames) - np.log2(np.asarray(sizes, dtype=float)))
    return sizes[int(np.argmin(distance))]
# END SOLUTION

checks.granularity_of(my_granularity_of)

# %% [markdown]
# **Exercise 2 · Build · How much of a clip does each level fill?**

# %%
from m3g_lite.course import checks

# SOLUTION: return the fraction (0..1) of the n_frames frames that lie inside at least one gesture of the level
def my_gesture_share(annotations, level, n_frames):
    """Fraction of the clip's frames inside at least one gesture of ``level``."""
    covered = np.zeros(n_frames, dtype=bool)
    for a in annotations:
        if a["level"] == level:
            covered[a["start"]:a["end"]] = True
    return covered.mean()
# END SOLUTION

checks.gesture_share(my_gesture_share)

# %% [markdown]
# **Exercise 4 · Investigate · A speaker of your own.** Section 6 measured the speakers' wrist speeds;
# `SpeakerStyle`'s field comments (`m3g_lite/corpus/styles.py`) say what each field does.

# %%
import dataclasses

from m3g_lite.course import outcomes
from m3g_lite.corpus import speaker_by_id


# SOLUTION: return a SpeakerStyle whose left wrist is lively and leads; try fields and measure with the check
def my_speaker():
    """-> a SpeakerStyle: a lively, left-handed speaker."""
    # Handedness alone moves the left wrist to about 1.26x speaker 2's; a larger excursion on top of it
    # (amplitude) makes it fast enough.
    return dataclasses.replace(speaker_by_id(2), handedness="left", amplitude=2.0 * speaker_by_id(2).amplitude)
# END SOLUTION

outcomes.own_speaker(my_speaker())
