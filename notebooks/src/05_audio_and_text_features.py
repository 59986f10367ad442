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
# # 05 · What the predictor hears and reads: audio and text features, and their fusion
#
# **Learning goals**
# - compute the two rhythmic audio features of M3G (onset strength and amplitude) with librosa,
#   one value per 30 fps motion frame, and know why each is pooled the way it is;
# - put word embeddings on the same timeline, from a TextGrid or from a plain transcript aligned
#   offline;
# - understand the fusion of Eq. 8, `f = alpha * r + (1 - alpha) * c`, and read the weights
#   `alpha` of a trained model over an utterance: where does it listen to the rhythm, where to
#   the words?
#
# **Modules explained:** `m3g_lite.audio` (`frame_features`), `m3g_lite.text` (TextGrids, word
# vectors), `m3g_lite.align` (pocketsphinx alignment), `m3g_lite.fusion` (Eq. 8),
# `m3g_lite.generate` (`speech_inputs`, and the `alpha` a generation returns).
#
# Paper: "Audio and Context Feature Fusion" (Eq. 8). Notebook 06 builds the rest of the predictor.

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

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

DATA = Path("../data_samples")
CHECKPOINTS = Path("../checkpoints")
CLIP = "3_rms_0_1_1"  # a held-out (test split) clip of the corpus

# %% [markdown]
# ## 1. Onset strength and amplitude, frame by frame
#
# The paper follows GestureDiffuCLIP: a gesture's beat tends to fall on an acoustic *onset*
# (the start of a syllable, a stress), and its size follows loudness. `audio.frame_features`
# computes, on a fine 10 ms grid with librosa,
#
# - **onset strength**: spectral flux of the log-mel spectrogram (how much new energy appears),
#   pooled over each 33 ms motion frame by its **maximum** (an onset is a peak; an average would
#   blur it);
# - **amplitude**: RMS of the waveform, pooled as the root of the mean power.
#
# The result has exactly one row per motion frame, so audio and motion line up index by index.

# %%
from m3g_lite import audio
from m3g_lite.data import Beat2Folder

folder = Beat2Folder(DATA)
clip = folder.load(CLIP)
samples, sr = audio.load_audio(folder.paths(CLIP).wav)
feats = audio.frame_features(samples, sr=sr)  # (T, 2)
print("clip", CLIP, "| split", clip.split, "| speaker", clip.speaker)
print(f"{len(samples)} samples at {sr} Hz = {len(samples) / sr:.2f} s -> features {feats.shape} (T, 2); "
      f"motion {len(clip.motion)} frames")
print(f"onset strength: min {feats[:, 0].min():.2f}, median {np.median(feats[:, 0]):.2f}, max {feats[:, 0].max():.2f}")
print(f"amplitude (RMS): min {feats[:, 1].min():.4f}, median {np.median(feats[:, 1]):.4f}, max {feats[:, 1].max():.4f}")

# %%
t = np.arange(len(feats)) / 30
mel = audio.mel_spectrogram(samples, sr)
fig, axes = plt.subplots(3, 1, figsize=(9, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1, 1]})
axes[0].imshow(mel, aspect="auto", origin="lower", extent=[0, len(samples) / sr, 0, mel.shape[0]], cmap="magma")
axes[0].set(ylabel="mel band", title=f"{CLIP}: log-mel spectrogram and the two per-frame features")
axes[1].plot(t, feats[:, 0], lw=0.8, color="C1")
axes[1].set(ylabel="onset")
axes[2].plot(t, feats[:, 1], lw=0.8, color="C0")
axes[2].set(ylabel="amplitude", xlabel="time (s)")
for w0, w1, w in clip.word_intervals[:60]:
    if w.strip():
        axes[2].axvspan(w0, w1, color="0.9", zorder=-1)
axes[0].set_xlim(0, 8)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* onset strength spikes where new energy enters the spectrogram (each syllable
# start), amplitude rises and falls with each word (grey bands) and drops to zero in the pauses.
# Two numbers per frame are all the rhythm the predictor gets; everything else it must learn
# from the words and from the motion it has already made.

# %% [markdown]
# ## 2. Why pool onsets by their maximum
#
# A motion frame covers 3.3 fine 10 ms frames. Averaging them would lower every sharp onset (a
# peak one fine frame wide is divided by about 3) and smear it; the maximum keeps the peak, in
# the frame where it happened. The numbers, on this clip:

# %%
import librosa

fine = librosa.onset.onset_strength(y=samples, sr=sr, hop_length=160, n_fft=512, n_mels=64)  # 10 ms grid
frame_of = (np.arange(len(fine)) * 160 * 30) // sr
keep = frame_of < len(feats)
mean_pooled = np.bincount(frame_of[keep], weights=fine[keep]) / np.bincount(frame_of[keep])
top = np.argsort(feats[:, 0])[-20:]  # the 20 strongest onset frames
print(f"20 strongest onsets: max-pooled mean {feats[top, 0].mean():.2f}, mean-pooled {mean_pooled[top].mean():.2f} "
      f"({mean_pooled[top].mean() / feats[top, 0].mean():.0%} of the peak)")

# %% [markdown]
# ## 3. Words on the timeline
#
# Each frame takes the word spoken at its centre (from the TextGrid's `words` tier), and each
# word its vector. The paper uses fastText; m3g_lite ships a 6,044-word subset of GloVe 6B
# 50-d (public domain, `m3g_lite/assets/README.md`): silence and unknown words get the zero
# vector, so they add no content rather than a made-up one.

# %%
from m3g_lite.text import WordVectors, words_per_frame

vectors = WordVectors.load()
words = words_per_frame(clip.word_intervals, len(feats))
look = vectors.lookup(words)
spoken = sum(1 for w in words if w)
print(f"word vectors: {len(vectors)} words x {vectors.dim} dims")
print(f"{spoken} of {len(words)} frames inside a word; unknown words: {dict(look.unknown) or 'none'}")
print("frames 60-75:", words[60:75])
for a, b in (("garden", "tree"), ("garden", "number"), ("small", "large")):
    print(f"cosine similarity {a!r} ~ {b!r}: {vectors.similarity(a, b):.2f}")

# %%
fig, ax = plt.subplots(figsize=(9, 2.6))
show = slice(0, 240)
ax.imshow(look.vectors[show].T, aspect="auto", cmap="coolwarm", vmin=-1.5, vmax=1.5,
          extent=[show.start / 30, show.stop / 30, 0, vectors.dim])
for w0, w1, w in clip.word_intervals:
    if w.strip() and w0 < show.stop / 30:
        ax.text((w0 + w1) / 2, vectors.dim + 2, w, ha="center", fontsize=7, rotation=60)
ax.set(xlabel="time (s)", ylabel="GloVe channel")
ax.set_title("content features c before any learned layer", pad=34)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* the content stream is piecewise constant: one 50-d vector held for the length of
# each word, zeros in pauses. It says *what* is said, and where word boundaries are; the rhythm
# inside a word comes only from the audio stream.

# %% [markdown]
# ## 4. Your own recording: a plain transcript, aligned offline
#
# Users rarely have a TextGrid. `m3g_lite.align.align_transcript` finds each word's timing with
# pocketsphinx (offline, its English model ships in the pip package) and checks the transcript
# against what the recogniser hears on its own: a wrong transcript is reported, and generation
# then falls back to audio only. Here, the clip's own words against its TextGrid, and a wrong
# transcript:

# %%
from m3g_lite.inputs import speech_inputs

transcript = " ".join(w for _, _, w in clip.word_intervals if w.strip())
aligned = speech_inputs(folder.paths(CLIP).wav, transcript=transcript)
truth = [iv for iv in clip.word_intervals if iv[2].strip()]
starts = np.array([abs(a[0] - b[0]) for a, b in zip(aligned.intervals, truth)])
print("mode:", aligned.mode, "|", aligned.notes[0])
print(f"word starts vs the TextGrid: median {np.median(starts) * 1000:.0f} ms, "
      f"{(starts <= 1 / 30).mean():.0%} within one frame")
wrong = speech_inputs(folder.paths(CLIP).wav, transcript="the quick brown fox jumps over the lazy dog " * 3)
print("wrong transcript -> mode:", wrong.mode, "|", wrong.notes[0])

# %% [markdown]
# ## 5. Fusion (Eq. 8): `alpha = softmax(MLP(r, c))`, `f = alpha r + (1 - alpha) c`
#
# Both streams first pass a small encoder (two 1-D convolutions, kernel 5: every frame sees
# +-4 frames) to width d = 64. Then the MLP reads both and gives **two logits per channel**, one
# for r and one for c; the softmax over that pair is `alpha` and `1 - alpha`. This is m3g_lite's
# reading of the paper, whose `alpha` is (T, d) and element-wise but whose softmax axis is not
# stated: a softmax over the pair is the only one that makes `alpha` and `1 - alpha` weights of
# the two sources. M3G has two such fusions, for the face and for the body.

# %%
from m3g_lite.fusion import AudioTextFusion

torch.manual_seed(0)
fusion = AudioTextFusion(audio_dim=2, word_dim=50, width=64)
with torch.no_grad():
    out = fusion(torch.from_numpy(feats)[None], torch.from_numpy(look.vectors)[None])
print("r", tuple(out.rhythm.shape), "c", tuple(out.content.shape), "alpha", tuple(out.alpha.shape),
      "f", tuple(out.fused.shape), "(B, T, d)")
print(f"untrained alpha: mean {out.alpha.mean():.3f}, std {out.alpha.std():.3f}  (about 0.5: no preference yet)")
print("Eq. 8 holds:", torch.allclose(out.fused, out.alpha * out.rhythm + (1 - out.alpha) * out.content))

# %% [markdown]
# ## 6. What a trained model listens to
#
# The shipped model (notebook 06 trains it; `scripts/recipes/train_predictor.sh` made it) returns the
# alpha of both streams when it generates. Averaged over the 64 channels, alpha per frame says
# how much of the fused feature comes from the audio at that instant.
#
# **Exercise 3 · Predict · How much does the body listen to the audio?** Averaged over the clip and
# the 64 channels, what will the body stream's alpha be (0: only the words, 1: only the audio)?
# Write your number into `my_prediction` before you run the cell after the next one.

# %%
from m3g_lite.course import predict

predict.ask("alpha_body", "the body stream's mean alpha over this clip (0: only words, 1: only audio)", lo=0, hi=1)
my_prediction = None  # your number, before you run the next cell

# %%
from m3g_lite.generate import generate_motion
from m3g_lite.stage2 import m3g_from_checkpoint

model = m3g_from_checkpoint(CHECKPOINTS / "predictor_m3g.pt")
inputs = speech_inputs(folder.paths(CLIP).wav, textgrid=folder.paths(CLIP).textgrid)
gen = generate_motion(model, inputs.audio, inputs.words, speaker=clip.speaker)
a_face, a_body = gen.alpha_face.mean(1), gen.alpha_body.mean(1)  # (T,) each
in_word = np.array([bool(w) for w in words])
print(f"{'stream':>6} {'alpha in words':>15} {'alpha in pauses':>16} {'channels mostly audio':>22}")
for name, a, full in (("face", a_face, gen.alpha_face), ("body", a_body, gen.alpha_body)):
    print(f"{name:>6} {a[in_word].mean():>15.3f} {a[~in_word].mean():>16.3f} {(full.mean(0) > 0.5).mean():>22.0%}")
for name, a in (("face", a_face), ("body", a_body)):
    lean = "the audio" if a.mean() > 0.5 else "the words"
    more = "inside words" if a[in_word].mean() > a[~in_word].mean() else "in pauses"
    print(f"-> the {name} stream leans to {lean} (mean alpha {a.mean():.2f}) and listens to the audio more {more}")
predict.reveal("alpha_body", my_prediction, measured=round(float(a_body.mean()), 3))

# %%
fig, axes = plt.subplots(3, 1, figsize=(9, 5.2), sharex=True, gridspec_kw={"height_ratios": [1, 1, 2]})
axes[0].plot(t, feats[:, 1], lw=0.8)
axes[0].set(ylabel="amplitude", title="where the trained model listens to the audio (alpha) and to the words (1 - alpha)")
for w0, w1, w in clip.word_intervals:
    if w.strip():
        axes[0].axvspan(w0, w1, color="0.9", zorder=-1)
axes[1].plot(t, a_body, label="body", lw=1)
axes[1].plot(t, a_face, label="face", lw=1)
axes[1].set(ylabel="mean alpha")
axes[1].legend(loc="upper right", fontsize=8)
im = axes[2].imshow(gen.alpha_body.T, aspect="auto", cmap="viridis", vmin=0, vmax=1, extent=[0, t[-1], 0, 64])
axes[2].set(ylabel="body channel", xlabel="time (s)")
fig.colorbar(im, ax=axes[2], fraction=0.02, pad=0.01)
axes[0].set_xlim(0, 10)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* the two printed "->" lines are the reading of this model on this clip, computed
# above. The plots show how: the body's channels switch together at the edges of words (vertical
# bands in the heat map), while a few keep one preference throughout (horizontal stripes). With the
# shipped checkpoint both streams weigh the audio more in the pauses than while a word is spoken,
# the face (orange) far more sharply than the body. The face turns to the audio in the pauses (alpha
# 0.678 there, 0.458 inside words). The body only comes to an even mix there (0.502, against 0.421
# inside words), so on average it does not lean towards the audio even there: its mean alpha moves
# only a little around 0.45. (An earlier checkpoint, trained on another tokenizer, had the body the
# other way round: such readings belong to one trained model.) The model learned this on 27 synthetic
# clips, so treat it as how to read alpha, not as a finding about human speech. Question Q1 asks
# what a channel that stays near 1 means.

# %% [markdown]
# ## Summary
# - Rhythm: onset strength (max-pooled) and RMS amplitude, one row per motion frame.
# - Content: one word vector per frame (zeros in silence), from a TextGrid or from a transcript
#   aligned with pocketsphinx and checked against free recognition.
# - Fusion (Eq. 8) mixes the two per channel and per frame with weights `alpha`; M3G keeps a face
#   and a body stream with their own weights.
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
# 1. **Build · Pooling onto motion frames.** Write `pool_max(fine, frame_of, T)`: values on the 10 ms
#    grid in, one value per motion frame out, the largest of the fine values that fall in it
#    (section 2 says why the maximum), as column 0 of `audio.frame_features`.
# 2. **Build · One fusion step.** Write `fusion_step(r, c, logits)`: given the rhythm and content
#    features (T, d) and the MLP's two logits per channel (T, d, 2), return Eq. 8's fused feature and
#    the weight alpha on the rhythm, as `AudioTextFusion` computes them.
# 3. **Predict · How much does the body listen to the audio?** In section 6, before the alpha table.
# 4. **Investigate · Audio that starts late.** `outcomes.late_audio()` gives a corpus clip whose speech
#    starts an unknown 0.2-0.8 s late, as when a recording's audio and video drift apart. Using only
#    the clip's motion and the late audio, find the delay and return the speech moved back into place
#    (the same length). The check compares it with the original recording.
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** A channel whose alpha is near 1 in every frame: what does the model do with the words on
#   that channel? And what changes in the "w/o text" ablation (`use_text=False`)?
# - **Q2.** The content stream is constant within a word. Which gestures can it time, and which must
#   come from the audio?
# - **Q3.** After exercise 4: your delay estimate is off the true one by a frame or two even on a clip
#   whose motion was generated from its speech. Why would it be off on a real speaker, and in which
#   direction?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** f = alpha * r + (1 - alpha) * c, so on a channel with alpha near 1 the words contribute almost
#    nothing: that channel carries the rhythm, and the text encoder gets almost no gradient through it.
#    "w/o text" fixes alpha = 1 on every channel and every frame, so f = r everywhere and the text
#    encoder is unused; a learned alpha near 1 is a choice the model made for one channel, and it can
#    still use the words on the others.
#
# **Q2.** A stream that is constant within a word changes only at word boundaries, so it can place a
#    gesture at a word (a deictic at "there", an emblem for "two") and say which kind of gesture fits
#    the content. It cannot time anything inside a word: the stressed syllable, the beat's stroke
#    within a phrase, the pause before a word. That timing has to come from the audio's onsets and
#    amplitude.
#
# **Q3.** The estimate is the lag at which joint speed and onset strength correlate best, which is the
#    delay plus the lag the speaker's own motion has against the speech. Gesture strokes tend to start
#    slightly *before* the stressed syllable they go with (the gesture literature's anticipation,
#    e.g. McNeill 1992), so on a real speaker the motion leads its audio and the estimate is biased by
#    that lead, typically a few frames; speed also peaks between a stroke's start and end, not at the
#    onset. The estimate is a correlation peak, not a clock: good to a few frames, which is why the
#    check allows 3.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Pooling onto motion frames.**

# %%
from m3g_lite.course import checks

# SOLUTION: return (T,) values: for each motion frame the largest fine value whose frame_of is that frame
def pool_max(fine, frame_of, T):
    """fine (K,), frame_of (K,) non-decreasing motion frame of each fine frame -> (T,) maxima."""
    starts = np.searchsorted(frame_of, np.arange(T))
    return np.maximum.reduceat(fine, starts)
# END SOLUTION

checks.pool_max(pool_max)

# %% [markdown]
# **Exercise 2 · Build · One fusion step.**

# %%
from m3g_lite.course import checks

# SOLUTION: return (f, alpha): Eq. 8's fused (T, d) feature and the (T, d) weight on r, from the two logits per channel
def fusion_step(r, c, logits):
    """r, c (T, d); logits (T, d, 2) -> (f, alpha): Eq. 8."""
    alpha = logits.softmax(dim=-1)[..., 0]
    return alpha * r + (1 - alpha) * c, alpha
# END SOLUTION

checks.fusion_step(fusion_step)

# %% [markdown]
# **Exercise 4 · Investigate · Audio that starts late.** `m3g_lite.pairing` (notebook 07 teaches it)
# has the two envelopes: the joints' speed per frame, and the audio's onset strength per frame.

# %%
from m3g_lite.course import outcomes
from m3g_lite import pairing as P

case = outcomes.late_audio()
print(f"clip {case.clip_id}: {len(case.motion)} frames, {len(case.samples) / case.sr:.2f} s of late audio at {case.sr} Hz")


# SOLUTION: return the late samples moved back into place (same length), the delay found from the motion and the audio alone
def my_realign(case):
    """LateAudio -> (n,) samples aligned with case.motion."""
    # The lag at which joint speed follows onset strength best is the delay (the motion now comes
    # before its sound, so the lag is negative); move the samples that many frames earlier.
    lags = np.arange(-45, 46)
    onset = P.onset_envelope(case.samples, len(case.motion), sr=case.sr)
    r = P.lagged_correlation(P.speed_envelope(case.motion), onset, lags)
    n = int(round(-lags[np.argmax(r)] / 30 * case.sr))  # samples to move back
    return np.concatenate([case.samples[n:], np.zeros(n, np.float32)]) if n > 0 else case.samples
# END SOLUTION

outcomes.audio_realigned(case, my_realign(case))
