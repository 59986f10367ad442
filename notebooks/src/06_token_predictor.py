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
# # 06 · From speech to tokens: the multi-granular token predictor
#
# **Learning goals**
# - assemble the predictor of the paper (Eq. 8-17) module by module and follow the shapes: fusion,
#   speaker embedding, body hints, TCAT, the per-part latents, the two multi-granular views, the
#   full-body latent and the coarse-to-fine token heads;
# - know its two losses, the latent MSE (Eq. 14) and the token cross-entropy (Eq. 17), and train it
#   briefly, live;
# - measure the shipped model: token accuracy per part and granularity against a baseline that
#   knows no audio;
# - generate full-body motion for held-out speech, window by window, and check it: seams, energy,
#   root drift over a minute;
# - stream it: audio in 100 ms chunks, motion out 0.43 s behind the speech, and measure what that costs.
#
# **Modules explained:** `m3g_lite.predictor` (`TokenPredictor`), `m3g_lite.bundle` (`M3G`), `m3g_lite.attention`
# (`SAN`, `TCAT`), `m3g_lite.fusion`, `m3g_lite.stage2` (data, training, token accuracy),
# `m3g_lite.generate` (windowed generation, `python -m m3g_lite generate`), `m3g_lite.stream` and
# `m3g_lite.experiments.stream_quality` (streaming, `generate --stream`), `m3g_lite.predictor_map` (the map).
#
# Stage 2 of M3G: the tokenizers of notebooks 03-04 are frozen; the predictor learns to produce
# their tokens from speech.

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

DATA, CHECKPOINTS, RESULTS = Path("../data_samples"), Path("../checkpoints"), Path("../results")

# %% [markdown]
# ## 1. Data: windows with speech, words, speaker and the tokenizer's tokens
#
# The predictor trains on the same 64-frame windows as the tokenizers, now with the audio features,
# each frame's word index and the speaker id. The audio has five columns per frame: onset and
# amplitude (Eq. 8's rhythmic features, all the paper's predictor reads) and three band energies
# (low, middle and high mel bands, read only by the `band-audio` deviation of section 6). Its
# targets are the frozen MGVQ-VAE's tokens (and codes) of the window's motion, for every part and
# granularity.

# %%
from m3g_lite.stage1 import tokenizers_from_checkpoint
from m3g_lite.stage2 import predictor_data

data = predictor_data(DATA)
tokenizers = tokenizers_from_checkpoint(CHECKPOINTS / "tokenizer_mgvqvae.pt")
item = data.train[0]
print(data.how, "| speakers", data.speakers)
print("training windows:", len(data.train), "| held-out windows:", len(data.val))
print({k: (v.shape if hasattr(v, "shape") else v) for k, v in item.items()})

# %% [markdown]
# ## 2. The predictor, equation by equation
#
# We run one batch of 4 windows through a fresh `TokenPredictor`, calling its parts in the order of
# its `forward`. Sizes: d = h = 64, G = 4 granularities, K = 256 codes, D = 64 code width. Every
# width is m3g_lite's choice (the paper gives none).

# %%
from m3g_lite.bundle import M3G
from m3g_lite.predictor import PredictorConfig, mean_views
from m3g_lite.train import collate

torch.manual_seed(0)
model = M3G(tokenizers, PredictorConfig(speakers=data.speakers)).fit_stats(data.train)
P = model.predictor
batch = collate([data.train[i] for i in range(4)])
x = model.inputs(batch)  # normalised audio, word vectors, speaker rows, masked hints
print("inputs: audio", tuple(x["audio"].shape), "words", tuple(x["words"].shape),
      "speaker", tuple(x["speaker"].shape), "hints", tuple(x["hints"].shape))
print("known (seed) frames per window:", int(x["hints"][0, :, -1].sum()), "of", x["hints"].shape[1])

# %% [markdown]
# **Eq. 8-9.** Two fusions (face, body) of rhythm and words; the face latent adds the speaker
# embedding; the body latent starts from the *hints*, the first 8 frames of the motion
# (ground truth in training, the previous window's motion in generation) and zeros after, read by
# a self-attentive network (SAN), then attends to the fused speech with a temporal cross-attention
# block (TCAT). Positions are sinusoidal encodings of the frame time.

# %%
from m3g_lite.attention import sinusoidal

with torch.no_grad():
    pos = sinusoidal(torch.arange(64), 64)[None]                       # (1, T, h) p_t
    p_f = P.speaker(x["speaker"])[:, None].expand(-1, 64, -1)        # (B, T, d) speaker embedding
    face = P.fusion_face(x["audio"], x["words"])                      # Eq. 8
    body = P.fusion_body(x["audio"], x["words"])
    h_face = P.face_in(torch.cat([face.fused, p_f], -1))              # Eq. 9
    h_hints = P.san(P.hint_in(x["hints"]) + pos)
    h_body = h_hints + P.body_tcat(h_hints + pos, P.body_in(torch.cat([body.fused, p_f], -1)) + pos)
    h = {"face": h_face, **{p: P.part_proj[p](h_body) for p in ("upper", "hands", "lower")}}  # Eq. 10
for name, t in (("f_face", face.fused), ("alpha_face", face.alpha), ("h_face", h_face), ("h_hints", h_hints),
                ("h_body", h_body), ("h_upper", h["upper"])):
    print(f"{name:>10}", tuple(t.shape))

# %% [markdown]
# **Eq. 11-12: two multi-granular views per part.** Mean pooling over 2^i frames, and a TCN with
# the same layer pattern and strides as the tokenizer's encoder (so it can extract "similar
# information as the MGVQ-VAE encoder").

# %%
with torch.no_grad():
    H_mean = mean_views(h["upper"], 4)                                # Eq. 11
    H_tcn = P.branches["upper"].tcn(h["upper"])                       # Eq. 12
print("H_mean (upper):", [tuple(v.shape) for v in H_mean])
print("H_tcn  (upper):", [tuple(v.shape) for v in H_tcn])

# %% [markdown]
# **Eq. 13-15.** The G series of each view are concatenated into one sequence (each token carries
# the time of its centre frame and a granularity embedding), a TCAT lets the mean view attend to
# the TCN view, and a linear head gives the *reconstruction latent*, trained with an MSE to the
# tokenizer's codes (Eq. 14). For body parts, a second TCAT attends to the **full-body latent**,
# the sum of the three body parts' TCN views (Eq. 15), so the hands can follow the arms.
#
# **Eq. 16-17.** Token scores, coarse to fine: the coarsest series is predicted alone; every
# finer one adds the coarser prediction, mapped from its K probabilities to h channels by a
# learned matrix and repeated twice in time (how the paper adds a K-way prediction to an h-wide
# series of another length is not written; this is m3g_lite's reading). Cross-entropy against the
# tokenizer's tokens.

# %%
with torch.no_grad():
    out = model(batch)
    toks, codes = model.targets(batch["features"])
print("logits (upper):", [tuple(t.shape) for t in out.logits["upper"]], "(B, N_i, K)")
print("latents (upper):", [tuple(t.shape) for t in out.latents["upper"]], "vs codes", [tuple(c.shape) for c in codes["upper"]])
print("targets (upper):", [tuple(t.shape) for t in toks["upper"]])
print("parameters:", sum(p.numel() for p in P.parameters()),
      "| per part branch:", sum(p.numel() for p in P.branches["upper"].parameters()))
loss = model.loss(batch)
print(f"untrained loss {loss.total:.2f} (ln 256 = {np.log(256):.2f} per series, x 4 parts, plus the MSE terms)")

# %% [markdown]
# ### The map: every block, its equation, its shapes, its owner
#
# Three objects with similar names hold the model. `M3G` is the bundle a checkpoint holds: it owns
# a frozen `PartTokenizers` (`M3G.tokenizers`: the four part tokenizers of notebooks 03-04, which turn
# the ground-truth motion into the tokens Q and codes F^ the predictor is trained toward) and the
# `TokenPredictor` (`M3G.predictor`: Eq. 8-10, shared by every part), which holds one `_PartBranch`
# per part (`M3G.predictor.branches[part]`: Eq. 11-16). `predictor_map.trace` runs one forward pass
# with a hook on each block and records what it received and returned, so the shapes below are
# measured on this batch (4 windows of 64 frames), not typed in.

# %%
from m3g_lite import predictor_map

traced = predictor_map.trace(model, batch)
print(len(traced), "blocks traced;", {o: sum(t.owner == o for t in traced) for o in predictor_map.OWNER_COLORS})
fig = predictor_map.draw(traced, title="M3G, traced on one batch: in / out shapes (batch x frames x width)")
plt.show()

# %% [markdown]
# *Takeaway:* the speech enters at the top twice (Eq. 8: one fusion for the face, one for the body);
# the body stream starts from the 8 seed frames (hints) and attends to the speech once (Eq. 9's
# TCAT), then splits into three parts (Eq. 10); from there every part runs the same branch: a
# multi-granular TCN view next to mean pooling (Eq. 11-12), a TCAT between them, a latent head
# trained toward the tokenizer's codes (Eq. 13-14), for body parts a second TCAT on the full-body
# latent (Eq. 15), and coarse-to-fine heads (Eq. 16), trained toward the tokenizer's tokens (Eq. 17,
# dashed). The 64 frames become 120 = 64 + 32 + 16 + 8 positions when the four series are
# concatenated.

# %% [markdown]
# ## 3. A short training run, live
#
# `stage2.train_predictor` fits the audio statistics, caches the tokenizer's tokens of every
# window (they never change: the tokenizer is frozen) and runs the course's training loop. Here
# 40 steps of 16 windows: enough to see both losses fall, far too few to predict anything.

# %%
from m3g_lite.stage2 import train_predictor
from m3g_lite.train import TrainConfig

live, res = train_predictor(data, tokenizers, cfg=TrainConfig(steps=40, batch_size=16, log_every=10, threads=2),
                            progress=False)
print(f"{'step':>5} {'loss':>7} {'upper/ce':>9} {'upper/mse':>10} {'upper/acc_0':>12}")
for r in res.history:
    print(f"{r['step']:>5} {r['loss']:>7.2f} {r['upper/ce']:>9.3f} {r['upper/mse']:>10.4f} {r['upper/acc_0']:>12.3f}")

# %% [markdown]
# Where a training step's time goes (batch 32 x 64 frames, milliseconds; timings vary between
# machines, so this cell's output is not compared by the tests):

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.stage2 import step_profile

prof = step_profile(live, collate([data.train[i] for i in range(32)]), repeats=2)
print(", ".join(f"{k} {v:.0f}" for k, v in prof.items()))

# %% [markdown]
# ## 4. The shipped model: token accuracy per part and granularity
#
# `checkpoints/predictor_m3g.pt` was trained 1000 steps, batch 32, on one CPU thread in about 11
# minutes (`scripts/recipes/train_predictor.sh`). An accuracy means little alone, so it comes with three
# baselines, all on the held-out windows and all leaving out the tokens of the 8 seeded frames
# (the predictor is given that motion, Eq. 9, so predicting it is no test):
#
# - the same model hearing **silence** (zero audio features, no words),
# - the same model hearing **mismatched** speech (the audio and words of a window of another clip),
# - the **majority** token: always the most frequent token of that part and series in training.
#
# Where the model's own-speech figure is above the silence and mismatched ones, the speech is what
# it uses; where they are equal, the accuracy comes from the seed frames and the speaker.
#
# **Exercise 3 · Predict · How often is a face token right?** The face's 8-frame tokens: 256 codes to
# choose from, after 1000 training steps on 500 windows. What accuracy (in %) will the model reach on
# held-out windows?

# %%
from m3g_lite.course import predict

predict.ask("face_acc", "the held-out accuracy, in %, of the face's 8-frame tokens with the clip's own speech",
            lo=0, hi=100)
my_prediction = None  # your number, before you run the next cell

# %%
from m3g_lite.stage2 import load_or_train_m3g, majority_accuracy, token_accuracy
from m3g_lite.tokenizer import token_sizes

m3g = load_or_train_m3g(CHECKPOINTS / "predictor_m3g.pt", CHECKPOINTS / "tokenizer_mgvqvae.pt", data)
acc = {speech: token_accuracy(m3g, data.val, speech=speech) for speech in ("own", "silence", "mismatched")}
acc["majority"] = majority_accuracy(m3g, data.train, data.val)
print("held-out token accuracy (seeded tokens left out):", "own speech / silence / mismatched speech / majority")
print(f"{'part':>6} | " + " | ".join(f"{m:>11}-frame tokens" for m in token_sizes(4)))
for p in m3g.config.predictor.parts:
    cells = [" / ".join(f"{acc[k][p][i]:.2f}" for k in acc) for i in range(4)]
    print(f"{p:>6} | " + " | ".join(f"{c:>23}" for c in cells))
for p in m3g.config.predictor.parts:
    gain = np.mean([acc["own"][p][i] - max(acc["silence"][p][i], acc["mismatched"][p][i]) for i in range(4)])
    print(f"{p:>6}: own speech minus the better of silence and mismatched, mean over series: {gain:+.3f}")
predict.reveal("face_acc", my_prediction, measured=round(100 * acc["own"]["face"][3], 1))

# %% [markdown]
# *Takeaway:* almost every model figure is above the majority one; the other two baselines say
# where that comes from. The face's tokens depend on *this* speech (own speech well above silence
# and mismatched speech, most clearly for the 8-frame series): the mouth follows the words. For the
# body, speech matters but not which speech: on silence the hands' fine series fall to about the
# majority figure, while another clip's speech gives almost the accuracy of the clip's own (the
# printed mean gains of hands and lower body are about zero, the upper body's small). So the body's
# tokens have learned *that* someone is speaking (and, from the seed frames, how this speaker
# moves), not *which* gesture this speech calls for; notebook 07's paired metrics show that the
# *timing* of the body's motion does follow the speech. Token accuracy is strict: a different but
# similar code counts as wrong.

# %% [markdown]
# ### 4b. Is the predictor under-trained? Learning curves to 4x the steps
#
# 1000 steps take about 8 minutes on one thread, so "train longer" is the first fix anyone suggests.
# `scripts/experiments/learning_curves.py` trains the shipped recipe (batch 32, seed 0, one thread, Adam at a
# constant rate) to 4000 steps, for G=4 (the shipped M3G's tokenizer) and G=1 (the single-granular
# baseline's), and at each marked step scores the model on the corpus's **validation** split (4 clips
# that neither training nor the test tables use). Each line has the validation loss, token accuracy
# per series next to the majority token's, and, from motion generated for the validation clips at 3
# seeds, face MSE, FGD and Sync gap. The run takes about an hour of one core, so the notebook loads
# `results/predictor_learning_curves.jsonl`. Two ways to line the models up: at equal steps (top) and
# at equal training wall-clock (bottom; G=1 has one series to predict per part, so its steps are
# cheaper). Face MSE is drawn only for the points decoded with the expected codes of section 5a,
# without its channel gains (fitted once a training has ended, they are not part of a curve).

# %%
from m3g_lite.experiments.learning_curves import best_step, plot_curves
from m3g_lite.experiments import learning_curves

curves = learning_curves.load(RESULTS / "predictor_learning_curves.jsonl")
for g, rows in curves.items():
    print(f"G={g}: lowest validation loss at step {best_step(rows)}; lowest face MSE at step "
          f"{best_step([r for r in rows if r.get('face_readout') == 'expected'], 'face_mse')}")
    print(f"  {'step':>5} {'train s':>8} {'val loss':>9} {'face MSE':>9} {'FGD':>7} {'Sync gap':>9} "
          f"{'upper acc - majority (mean over series)':>40}")
    for r in rows:
        lift = np.mean(np.array(r["token_accuracy"]["upper"]) - np.array(r["majority_accuracy"]["upper"]))
        face = f"{r['face_mse'] * 1e3:9.3f}" if r.get("face_readout") == "expected" else f"{'(tokens)':>9}"
        print(f"  {r['step']:5d} {r['train_seconds']:8.0f} {r['val_loss']:9.2f} {face} {r['fgd'] * 1e3:7.3f} "
              f"{r['sync_gap']:9.3f} {lift:40.3f}")
    print(f"  references: face MSE floor {rows[-1]['face_mse_floor'] * 1e3:.3f}, ground-truth Sync gap "
          f"{rows[-1]['sync_gap_ground_truth']:.3f} (face MSE and FGD x1e-3)")
fig, axes = plt.subplots(2, 4, figsize=(13, 5.4))
plot_curves(curves, "step", axes[0])
plot_curves(curves, "train_seconds", axes[1])
plt.show()

# %% [markdown]
# *Takeaway:* the predictor is not under-trained; at 1000 steps it is already past its best on
# validation. Both models' validation loss is lowest at step 500 and climbs after it: G=4's from
# 12.03 to 20.45 at 4000 steps, G=1's from 19.43 to 35.82. (The two losses are not comparable with
# each other: G=4 averages four series' cross-entropies.) The face MSE follows: G=4's is lowest at
# 1000 steps (3.549) and back near the floor (4.067 against 4.313) at 4000. G=4's upper-body token
# accuracy over the majority token peaks at 1000 steps (0.071) and falls after; G=1's stays within
# 0.022-0.031 from step 500 on. With 27 training clips (about 6 minutes of motion), longer training
# memorises them. The Sync gap rises to step 2000 for both and falls
# after, and the FGD column (4 validation clips: as noisy as notebook 07 section 4b shows a 4-clip
# FGD to be) has no trend that survives its noise. At equal wall-clock, G=1 takes about a third of
# the time per step (737 s against 1873 s for 4000 steps in this session's runs) and reaches its lowest
# validation loss in 89 s. A caveat for the bottom row: G=4's points up to step 1000 come from an
# earlier run on a busier machine (250 steps in 496 s there), its later points from this session's
# run (1500 steps in 822 s). That is why its curve steps back at 1500. So the fix the curves
# suggest is more data or stronger regularisation, not more steps. The shipped 1000 steps stay: the
# face MSE is lowest there for G=4, and moving to 500 would trade it for the validation loss.


# %% [markdown]
# ## 5. Generation from held-out speech
#
# `generate.generate_motion` cuts the audio into 64-frame windows that overlap by 8 frames; each
# window's 8 seed frames are the previous window's motion there. Each window's tokens are decoded
# and neighbouring windows are cross-faded over the 8 frames they share. (A first version decoded
# all windows' tokens as one series, so the decoder never saw a boundary; the motion still jumped
# where one window's tokens gave way to the next, because two windows disagree. The docstring of
# `m3g_lite/generate.py` has the measurements; the cross-fade removed the jump for the checkpoint
# of that time. The minute below measures it for this one.)
# How tokens are read from the scores is open in the paper. On the val split, measured when the
# policy was chosen (the comment at `DEFAULT_TEMPERATURE`), the most likely token everywhere gave a
# speaker far calmer than the data, and sampling every series made the one-token-per-frame series
# flicker. The default samples the 2-, 4- and 8-frame series at temperature 0.8 and takes the most
# likely 1-frame token. The decoded
# motion is then blurred along time over about one frame (`decode_sigma`, m3g_lite's deviation,
# not the paper's: `m3g_lite/smoothing.py`; notebook 07, section 5b, shows why and how its width is
# fitted); `decode_sigma=0` decodes as the paper does. Here a held-out clip of speaker 2, with its
# TextGrid, and the wrist's speed and jerkiness (mean acceleration) for three ways of choosing
# tokens, and the default tokens decoded the paper's way.

# %%
from m3g_lite.data import Beat2Folder
from m3g_lite.generate import drift, generate_motion
from m3g_lite.inputs import speech_inputs
from m3g_lite.skeleton import JOINT_NAMES
from m3g_lite.smoothing import DECODE_SIGMA
from m3g_lite.viz import joint_speed

clip = next(c for c in data.test if c.speaker == 2)
paths = Beat2Folder(DATA).paths(clip.id)
inputs = speech_inputs(paths.wav, textgrid=paths.textgrid)
gen = generate_motion(m3g, inputs.audio, inputs.words, speaker=clip.speaker, seed=0)
print(f"{clip.id}: {len(gen.motion)} frames from {gen.windows} windows; mode {inputs.mode}")
wrist = JOINT_NAMES.index("right_wrist")
v_gen, v_gt = joint_speed(gen.motion.joints()), joint_speed(clip.motion.joints())
print(f"right-wrist speed: generated {v_gen[:, wrist].mean():.2f} m/s, ground truth {v_gt[:, wrist].mean():.2f} m/s")
def wrist_acc(motion):
    j = motion.joints()[:, wrist]
    return np.linalg.norm(np.diff(j, 2, axis=0), axis=1).mean() * 30 ** 2  # m/s^2


print(f"  ground truth: wrist speed {v_gt[:, wrist].mean():.2f} m/s, acceleration {wrist_acc(clip.motion):.1f} m/s^2")
for label, sigma in (("tokenizer reconstruction, paper's decoding", 0.0),
                     (f"tokenizer reconstruction, low-pass {DECODE_SIGMA}", DECODE_SIGMA)):
    recon = m3g.tokenizers.reconstruct(clip.motion, sigma=sigma)
    print(f"  {label:>44}: wrist speed {joint_speed(recon.joints())[:, wrist].mean():.2f} m/s, "
          f"acceleration {wrist_acc(recon):.1f} m/s^2")
for label, t, fine, sigma in (("argmax everywhere", 0.0, False, DECODE_SIGMA),
                              ("default (0.8, finest argmax)", 0.8, False, DECODE_SIGMA),
                              ("every series sampled at 0.8", 0.8, True, DECODE_SIGMA),
                              ("default tokens, paper's decoding", 0.8, False, 0.0)):
    g = generate_motion(m3g, inputs.audio, inputs.words, speaker=clip.speaker, temperature=t, seed=0,
                        sample_finest=fine, decode_sigma=sigma)
    print(f"  {label:>44}: wrist speed {joint_speed(g.motion.joints())[:, wrist].mean():.2f} m/s, "
          f"acceleration {wrist_acc(g.motion):.1f} m/s^2")

# %%
fig, ax = plt.subplots(figsize=(9, 2.6))
tt = np.arange(len(v_gt)) / 30
ax.plot(tt, v_gt[:, wrist], lw=0.8, label="ground truth")
ax.plot(tt, v_gen[:, wrist], lw=0.8, label="generated")
for k in range(1, gen.windows):
    ax.axvspan(k * 56 / 30, (k * 56 + 8) / 30, color="0.85", zorder=-1)
ax.set(xlabel="time (s)", ylabel="m/s", title="right-wrist speed; grey: the 8 frames where two windows cross-fade")
ax.legend(loc="upper right", fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* with the default way of choosing tokens the generated wrist moves as fast as the
# ground truth's on average on this clip (0.39 m/s both). The other two policies barely change the
# speed here: argmax everywhere gives 0.38 m/s, sampling every series 0.41 m/s. What sampling every
# series does change is the acceleration: 10.4 m/s^2, against the default's 7.3 and the data's 4.6.
# On this clip it is jittery rather than livelier. Whether the default's bursts come at the right
# moments is a question about the *pairing* of motion and speech, which a speed or a curve by eye
# cannot settle:
# that needs a paired measure (synchrony of joint speed with the speech's onsets), notebook 07's
# section 5. Jerkiness is read from the accelerations. Decoded as the paper does, the tokenizer's own
# reconstruction of this clip already has about twice the ground truth's wrist acceleration, and
# the default tokens more still (the last line); the low-pass removes most of that: the
# reconstruction comes close to the data, and generated motion keeps an excess that the predictor's
# token choices add on this clip (over all test clips and seeds notebook 07, section 5b, measures
# both and fits the filter's width).

# %% [markdown]
# **Seams and drift, measured over a minute.** A minute of held-out speech (the test clips of every
# speaker, one after another, generated as speaker 1 from audio alone): the mean joint speed in
# the cross-fade frames against all frames, and the root's horizontal drift.

# %%
minute = np.concatenate([c.audio for c in data.test])
minute = np.concatenate([minute] * int(np.ceil(1800 / len(minute))))[:1800]  # exactly 60 s
long = generate_motion(m3g, minute, None, speaker=1, seed=0)
speed = joint_speed(long.motion.joints()).mean(1)  # (T,) mean over joints
fade = np.concatenate([np.arange(k * 56, k * 56 + 8) for k in range(1, long.windows)])
print(f"{long.windows} windows: mean joint speed in cross-fade frames {speed[fade].mean():.3f} m/s, "
      f"in all frames {speed.mean():.3f} m/s (ratio {speed[fade].mean() / speed.mean():.2f})")
d = drift(long.motion)
print(f"root drift over 60 s: {d['end_m']:.2f} m at the end, at most {d['max_m']:.2f} m from the start")

# %% [markdown]
# *Takeaway:* read the ratio: near 1, the seams between windows are invisible in the speed; well
# above 1, the body speeds up where one window gives way to the next, a visible hitch every 1.9 s.
# With this checkpoint the cross-fade frames are somewhat faster than the rest (about a fifth, read
# the ratio): neighbouring windows disagree a little more than the 8-frame cross-fade can hide, a
# defect of this model that the course still has to fix. The drift is the root's distance from
# where it started; the speakers of the corpus sway but do not walk.

# %% [markdown]
# And the whole body, generated next to the ground truth, with the speech (in the MP4 the
# `generate` command writes; the GIF here is silent):

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.render import show_animation

show_animation([clip.motion.slice(0, 240), gen.motion.slice(0, 240)], labels=["ground truth", "M3G (ours)"], every=3)

# %% [markdown]
# The same from a terminal, for any wav (any sample rate), with an optional transcript that is
# aligned offline, or a TextGrid:
#
# ```
# python -m m3g_lite generate my_speech.wav --transcript "what I said" --speaker 2 -o out.npz --video out.mp4
# ```
#
# `out.npz` has BEAT2's keys and shapes, so the SMPL-X Blender add-on opens it.

# %% [markdown]
# ## 5a. The face: why it sat at the floor, and the read-out the paper leaves open
#
# The corpus drives the mouth from the speech (expression 0 is the amplitude times how open the
# phone is; `m3g_lite/corpus/face.py`), so the face is the one stream the speech determines. Yet with
# its tokens decoded like the body's, the generated face scored at the training-mean face (the
# floor), while a ridge regression from the same two audio columns over +-6 frames
# (`m3g_lite/ridge.py`, a closed-form learned floor) scored well below it. The diagnosis, hypothesis by
# hypothesis:
#
# - *Does the face hear the audio?* Section 4 says yes: its tokens are right far more often with the
#   clip's own speech than with silence or another clip's speech.
# - *Where does the error go?* Below, per channel. The mouth opening (expression 0) is followed
#   closely. The loss is in the channels the speech does **not** determine: the slow idle variation
#   (expressions 8-11) and the brows. There, one chosen token puts a value unrelated to the truth, which
#   costs up to twice the channel's variance; the floor and the ridge predict the mean and pay once.
# - *The fix*: decode each face token as its **expected code**, the probability-weighted mean of the
#   codebook under the predicted distribution (`MGVQVAE.decode_expected`). In a channel the speech
#   determines, that is the predicted value; in one it does not, it is the conditional mean. The paper
#   does not say how tokens become motion at inference; this is m3g_lite's choice for the face
#   (`m3g_lite.generate.FACE_READOUT`), the body keeps its chosen tokens (a mean pose would be a statue).
#   The price: the face loses its sampled variation (blinks, idle drift) in exchange for a lower error.
# - *And per channel gains* (`m3g_lite.face_readout`, also m3g_lite's choice): one face token codes
#   the mouth and the brows together, so the expected code that gets the mouth right still carries
#   some brow and blink from the training windows that shared it. Each channel of the read-out is
#   shrunk towards the training face by a gain in [0, 1], the least-squares slope of the truth on the
#   prediction over the training windows (`fit_face_readout`, run by `train_predictor` after training
#   and stored in the checkpoint). A channel the prediction follows keeps gain 1; one it does not
#   follow goes to its mean. It changes no token and no body column.

# %%
from m3g_lite.evaluate import generate_for
from m3g_lite.face_readout import without_gains
from m3g_lite.floors import ridge_from_audio, training_mean
from m3g_lite.metrics import channel_errors, face_mse
from m3g_lite.text import WordVectors

vocab = WordVectors.load()
test = data.test
ridge = ridge_from_audio(data.train.clips, audio_dim=m3g.config.predictor.audio_dim)
mean_face = training_mean([c.motion for c in data.train.clips])
faces = {"training-mean face (floor)": [mean_face(c.motion) for c in test],
         "ridge from audio": [ridge(c) for c in test],
         "M3G, the face's tokens decoded": [generate_for(m3g, c, vocab, 0, face_readout="tokens") for c in test],
         "M3G, expected codes": [generate_for(without_gains(m3g), c, vocab, 0) for c in test],
         "M3G, + channel gains (default)": [generate_for(m3g, c, vocab, 0) for c in test]}
gt_expr = np.concatenate([c.motion.expressions for c in test])  # (T, 100)


def channel_err(motions, channels):
    """Mean squared error of expressions ``channels`` over every test frame (x1e-3)."""
    pred = np.concatenate([m.expressions for m in motions])
    return float(((pred[:, channels] - gt_expr[:, channels]) ** 2).mean()) / 1e-3


print(f"{len(test)} test clips, {len(gt_expr)} frames; face MSE and two groups of channels (x1e-3)")
print(f"{'':32s} {'face MSE':>9s} {'mouth (e0)':>11s} {'idle (e8-e11)':>14s}")
face_scores = {}
for name, motions in faces.items():
    face_scores[name] = np.average([face_mse(c.motion, m) for c, m in zip(test, motions)],
                                   weights=[len(c) for c in test]) / 1e-3
    print(f"{name:32s} {face_scores[name]:9.3f} {channel_err(motions, [0]):11.2f} {channel_err(motions, [8, 9, 10, 11]):14.2f}")
floor_face = face_scores["training-mean face (floor)"]
for name in ("M3G, expected codes", "M3G, + channel gains (default)"):
    print(f"{name}: x{face_scores[name] / floor_face:.2f} of the floor, "
          f"below the ridge: {face_scores[name] < face_scores['ridge from audio']}")

# %% [markdown]
# *Takeaway:* read the columns separately. With its tokens decoded, M3G follows the mouth better than
# the floor by a wide margin, and gives it all back in the idle channels, where a chosen token is a
# guess: its face MSE lands at the floor. The expected codes keep the mouth and pay the floor's price in
# the idle channels, so the face's error falls below the floor's and the ridge's. The ridge row is the
# check that matters: a linear model of the same audio, 27 numbers per output channel, is the bar a
# 1.6 M-parameter predictor must clear on the stream the speech determines. The expected codes clear
# it on face MSE. On the mouth alone the ridge is still closer. The channel gains lower the face MSE
# once more; the table below says where.
#
# The corpus gives the first twelve expression coefficients roles (`m3g_lite/corpus/face.py`): 0-2
# and 5 follow the phones and the loudness, 3-4 the brows, 6 the blinks, 7 the smile, 8-11 a slow
# idle drift. Per channel, over the same test frames (x1e-3; `channel_errors`):

# %%
rows = {"floor": faces["training-mean face (floor)"], "ridge": faces["ridge from audio"],
        "expected": faces["M3G, expected codes"], "+ gains": faces["M3G, + channel gains (default)"]}
ce = channel_errors([c.motion for c in test], rows)
roles = ["mouth open", "lip round", "lip spread", "brows up", "brows frown", "lips press", "blink", "smile",
         "idle", "idle", "idle", "idle"]
print(f"{'channel':>22s} " + " ".join(f"{r:>9s}" for r in rows) + "   gain")
gains = m3g.face_gain[6:18].tolist()  # the model-side face: jaw Rot6D (6), then the 100 expressions
for i, role in enumerate(roles):
    j = 3 + i  # metric side: jaw axis-angle (3), then the expressions
    print(f"{f'expr {i} ({role})':>22s} " + " ".join(f"{ce.errors[r][j] / 1e-3:9.2f}" for r in rows)
          + f"   {gains[i]:.2f}")
worse = [i for i in range(12) if ce.errors["expected"][3 + i] > ce.errors["floor"][3 + i]]
print("channels where the plain expected code is worse than the floor:", worse)
print("of those, where the gains bring it to the floor or below:",
      [i for i in worse if ce.errors["+ gains"][3 + i] <= ce.errors["floor"][3 + i] * 1.001])

# %% [markdown]
# *Takeaway:* the speech-driven channels are where M3G earns its score: the mouth opening and the lip
# spread fall far below the floor, and so does the smile, which the speaker embedding carries (each
# speaker has a resting smile), where the ridge, which knows no speaker, stays at the floor. The
# plain expected code is worse than the floor in six channels (the list above). The gains bring
# three of them back to the floor: the brows, the blinks, and the pressed lips (driven by the phones
# M, B and P, which the model does not pick up). In the other three, idle channels, the gain is near 1:
# on the training windows the model *does* follow them, because it has learnt those clips' idle
# drift, which does not carry over to new clips. That is the price of fitting the gains on windows the
# model has seen (m3g_lite's choice: no data is set aside for it), and it errs on the side of
# changing less. Notebook 07 (section 4b) measures the gains over three training seeds on 63 new clips.

# %% [markdown]
# Three more hypotheses about the face's path, measured on the shipped model
# (`m3g_lite.experiments.face_path.face_path`, 64 random training windows for the probe's fit and 64 windows of
# the held-out test clips, `data.val`, for everything else):
#
# - *Does Eq. 8 shut the audio out of the face?* Its fusion weight alpha is the share of the audio
#   features in each fused channel (1 - alpha weighs the words).
# - *Do the fused features carry the mouth?* A ridge probe from the face's fused features to
#   expression 0, fitted on training windows and scored on held-out windows (R^2), next to the same
#   probe from the raw audio columns of the same frame.
# - *Does one loss term drown the other?* The norm of the gradient that the face's classification
#   term (w_cls x CE, Eq. 17) and its latent term (w_latent x MSE, Eq. 14) each send to the face's
#   fusion module.

# %%
from m3g_lite.experiments.face_path import face_path

fp = face_path(m3g, data.train, data.val)
print(f"Eq. 8 audio weight alpha: face {fp.alpha_face:.2f}, body {fp.alpha_body:.2f}")
print(f"probe R^2 of expression 0 on held-out windows: from the face's fused features {fp.probe_r2:.2f}, "
      f"from the raw audio columns {fp.probe_r2_audio:.2f}")
print(f"gradient into the face's fusion: CE term {fp.grad_ce:.3f}, latent-MSE term {fp.grad_mse:.4f} "
      f"(CE x{fp.grad_ce / fp.grad_mse:.0f})")

# %% [markdown]
# *Takeaway:* none of the three is the fault. The face stream leans slightly *towards* the audio
# (alpha above one half, and above the body's). Its fused features predict the mouth better than the
# raw audio does, so the speech reaches the face branch. The classification term sends it far more
# gradient than the latent term, so the latent MSE does not drown it. What was left is the read-out
# above: a chosen face token is a guess in the channels the speech does not determine.

# %% [markdown]
# ## 5b. Streaming: motion while the speech is still arriving
#
# Everything above reads the whole recording before the first frame comes out. A talking avatar or a
# video call cannot wait for the end of the sentence: each frame has to come out a bounded time after
# the speech it belongs to was heard. The paper has no streaming mode. `m3g_lite.stream` is
# m3g_lite's, built from the same trained model, and each choice in it is named where it is made.
#
# Audio arrives in chunks (here 100 ms). One **step** makes the next 8 frames (one token of the
# coarsest series) from a short window of 32 frames:
#
# ```
# frames   s ........ s+8 ........ s+16 ............................ s+32
# window   | seed (8) |   new (8)  |          context (16)           |
# audio    |  heard   |   heard    | heard for A frames, then silence |
# ```
#
# - the **seed** is the 8 frames already shown: the predictor's seed frames of Eq. 9, as offline;
# - the **new** frames come out, cross-faded with what the step before predicted for them;
# - the **context** is predicted provisionally. Only its first A frames (the *lookahead*) have been
#   heard yet; the rest is silence, as at the end of a recording offline.
#
# So the first new frame of a step waits for 8 + A frames of audio after its own start, plus the
# 32 ms that the audio features' analysis windows reach ahead: with A = 4, **(8 + 4) / 30 s + 0.032 s
# = 0.432 s**. That is the *algorithmic latency*, fixed by the design. The wait for a chunk to
# arrive (up to 100 ms) and the compute come on top of it. The features arrive with the audio too.
# The only difference from offline's is the onset's 80 dB floor, which is measured from the loudest
# sound heard *so far* (`StreamFeatures`; tests/test_stream.py shows the features are bit for bit
# offline's when the floor is known ahead). Here the held-out clip of section 5 goes through it,
# 100 ms at a time, from audio alone: live speech comes without its words.

# %%
from m3g_lite.audio import SAMPLE_RATE, load_audio
from m3g_lite.stream import CHUNK_S, Streamer

samples = load_audio(paths.wav).samples
streamer = Streamer(m3g, speaker=clip.speaker, seed=0)  # lookahead 4 frames (StreamConfig)
chunk = int(CHUNK_S * SAMPLE_RATE)
released = []
for a in range(0, len(samples), chunk):
    new = streamer.push(samples[a:a + chunk])  # the frames this chunk made final, or None
    released.append(0 if new is None else len(new))
streamer.finish()
live = streamer.motion()
print(f"{len(samples) / SAMPLE_RATE:.1f} s of speech in {len(released)} chunks of {CHUNK_S * 1000:.0f} ms -> "
      f"{len(live)} frames in {streamer.k} steps")
print(f"chunks that released frames: {sum(n > 0 for n in released)} of {len(released)}; "
      f"frames released at a time: {sorted(set(n for n in released if n))}")
lat = streamer.measured_latency_s()  # per frame: audio heard when it came out, minus the frame's own time
print(f"algorithmic latency {streamer.latency_s:.3f} s; measured per frame, with the chunks' own wait: "
      f"{lat[16:].min():.3f} to {lat[16:].max():.3f} s (the first 16 frames, once, up to {lat[:16].max():.3f} s)")
offline = generate_motion(m3g, inputs.audio, None, speaker=clip.speaker, seed=0)  # the same clip, offline, audio only

# %% [markdown]
# And what it costs to compute, per chunk (a timing, so it changes from run to run). The course runs on 2
# threads. `generate --stream` uses 1 thread, which runs one short window faster
# (`python -m m3g_lite bench stream` measures both, idle and with one core taken):

# %%
# NBVAL_IGNORE_OUTPUT
ms = np.array(streamer.compute_ms)
print(f"compute per 100 ms chunk: median {np.median(ms):.1f} ms, 95th percentile {np.percentile(ms, 95):.1f} ms, "
      f"max {ms.max():.1f} ms; per step {np.median(streamer.steps_ms):.1f} ms ({torch.get_num_threads()} threads)")

# %%
fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 3.2), gridspec_kw={"width_ratios": [1, 2]}, layout="constrained")
tt = np.arange(len(lat)) / 30
a0.plot(tt, lat, lw=0.8)
a0.axhline(streamer.latency_s, color="k", ls="--", lw=0.8, label=f"algorithmic {streamer.latency_s:.3f} s")
a0.set(xlabel="frame time (s)", ylabel="s", title="how long each frame waited for audio", xlim=(0, 6))
a0.legend(fontsize=8)
v_live, v_off, v_true = (joint_speed(m.joints())[:, wrist] for m in (live, offline.motion, clip.motion))
a1.plot(tt[:len(v_true)], v_true, lw=0.8, label="ground truth")
a1.plot(tt[:len(v_off)], v_off, lw=0.8, label="offline (audio only)")
a1.plot(tt[:len(v_live)], v_live, lw=0.8, label="streamed, lookahead 4")
a1.set(xlabel="time (s)", ylabel="m/s", title="right-wrist speed")
a1.legend(loc="upper right", fontsize=8)
plt.show()
print(f"right-wrist speed: ground truth {v_true.mean():.2f}, offline {v_off.mean():.2f}, streamed {v_live.mean():.2f} m/s")

# %% [markdown]
# *Takeaway:* left, each frame's wait is a saw-tooth: a step releases 8 frames at once, so the first of them has
# waited the longest, and the 100 ms chunks add their own steps. Its top sits at the algorithmic latency plus
# part of a chunk, never above 0.5 s after the start-up. Right, the streamed wrist moves in bursts too, but
# more slowly than the offline one (the printed means): streaming makes a calmer speaker, which the table
# below measures on every clip. One clip and one seed cannot say whether it follows the speech as well;
# the table can.
#
# **Streaming against offline, on every test clip and 5 seeds** (`python scripts/experiments/stream_quality.py` wrote
# `results/stream_quality.jsonl`, in about 5 minutes). Every row generates from audio alone, seeded by the clip's
# first frames. The columns that can see what streaming might break are the paired Sync gap (does each motion
# follow *its own* speech more than the others'? notebook 07, section 5) and Accel and Jerk (the ground truth's
# = 1: does stepping every 8 frames add jitter?). The floors: the ground truth, and offline generation driven by
# *another* clip's speech, whose Sync gap is what motion unrelated to its speech gets.

# %%
from m3g_lite.fileio import read_jsonl
from m3g_lite.experiments.stream_quality import RESULTS, paired_difference
from m3g_lite.experiments import stream_quality

rows = read_jsonl(Path("..") / RESULTS)
print(stream_quality.format_summary(stream_quality.summarize(rows)))
print()
for m in ("stream A=0", "stream A=4", "stream A=8", "stream A=4, floor known"):
    d, f = paired_difference(rows, m), paired_difference(rows, m, base="offline, other speech")
    print(f"{m:>24}: Sync gap {d['mean']:+.3f} against offline ({d['above']}/{d['n']} clip x seed pairs above, "
          f"p = {d['p']:.3f}); {f['mean']:+.3f} against the floor (p = {f['p']:.3f})")

# %% [markdown]
# *Takeaway:* with 4 frames of lookahead (0.43 s of latency) the streamed motion still follows its own
# speech. Its Sync gap (0.108 ± 0.026 over seeds) is well above the floor, motion driven by other speech
# (0.026; paired over the 20 clip x seed pairs, p = 0.002). It is not measurably below offline
# generation's (0.128; 9 of 20 pairs above offline, p = 0.21). Five seeds of four clips cannot tell the
# two apart, which is not the same as showing they are equal. Without lookahead (A = 0) the gap falls to
# the floor (p = 0.35 against it): each step hears the frames it emits, but not what comes just after
# them (question Q4). A = 8 gives 0.115, for 0.13 s more latency (0.565 s, over a 0.5 s budget).
# The streamed motion is calmer than offline's: Diversity 2.1 against 2.9, and acceleration 0.88 and jerk
# 1.13 of the ground truth's, against 1.06 and 1.31. Diversity and acceleration rise with the lookahead
# (A = 0, 4, 8: 1.1, 2.1, 2.4 and 0.74, 0.88, 0.94), as one would expect if the silence at the end of
# every window holds each step back. Knowing the loudness floor ahead changes nothing measurable (0.101
# against 0.108): the one way the live features differ from offline's does not matter here. (A first
# version predicted only 8 frames past the new ones. Its jerk piled up at every step boundary, 1.43 of
# the ground truth's; `StreamConfig` has the measurements that set the 16.)
#
# ## 6. The ablation switches (the paper's Table 3)
#
# Each switch of `PredictorConfig` removes exactly the piece it names, which the tests check
# parameter by parameter: `separate_body_latents=False` (one projection for upper, hands and
# lower instead of Eq. 10's three), `use_text=False` (alpha = 1: audio only), `use_tcn_view=False`
# (the mean view stands in for Eq. 12's TCN), `use_full_body=False` (no Eq. 15). `python -m m3g_lite
# train-predictor --ablation no-text ...` trains one; notebook 07 compares them.
#
# Four more switches are **m3g_lite's deviations**, not the paper's, off in the shipped model
# (`stage2.DEVIATIONS`): the body hears the speech only through one cross-attention whose queries,
# after the 8 seed frames, carry nothing but their position (Eq. 9), while the face reads the fused
# audio frame by frame. `frame-audio` (`body_audio="attention+frame"`) adds each frame's fused audio
# to `h_body` too; `seed-dropout` (`seed_dropout=0.3`) trains 30 % of the windows without their seed
# frames, so the model cannot lean on the seed alone (generation's first window has no real seed).
# `generated-seeds` (`generated_seeds=0.3`) gives 30 % of the windows the seed generation would give
# them: the model generates the window 56 frames earlier (without gradient, sampled as generation
# samples), and that window's last 8 decoded frames become this window's seed, so training meets
# the model's own motion as the seed, as every generated window after the first does.
# `band-audio` (`audio_dim=5`) lets both streams read the three band energies next to onset and
# amplitude: more of the speech than its rhythm. Notebook 07's ablation table says whether any of
# them makes the body follow the speech better.

# %%
from m3g_lite.stage2 import ABLATIONS, DEVIATIONS, ablation_config
from m3g_lite.predictor import TokenPredictor

for name in (*ABLATIONS, *DEVIATIONS):
    torch.manual_seed(0)
    n = sum(p.numel() for p in TokenPredictor(ablation_config(name, speakers=data.speakers)).parameters())
    print(f"{name:>20}: {n:>9,} parameters")

# %% [markdown]
# ## 7. What the finer head sees: the coarser scores, or the token chosen there
#
# Eq. 16 feeds each finer head "up(q_{i+1})", the coarser series' prediction, and leaves open in
# what form. The shipped model reads it as the coarser head's softmax scores (`coarse_input="soft"`),
# but generation then *samples* the coarse tokens, so the fine head never sees what was chosen above
# it: training and generation condition on different things. The alternative, `"chosen"`, gives
# the finer head the code row of the token chosen above it: the true token in training (teacher
# forcing), the sampled one in generation, coarse to fine. Teacher forcing has its own gap, exposure
# bias: in training the finer head only ever sees correct coarse tokens, in generation it sees the
# model's own, mistakes included. Scheduled sampling narrows it (`chosen-coarse+ss`: in training a
# quarter of the coarse tokens the finer heads see are the model's own samples, drawn as generation
# draws them; a constant rate, m3g_lite's untuned choice).
#
# Both are rows of the generation ablation (`m3g_lite.stage2.DEVIATIONS`: `chosen-coarse`,
# `chosen-coarse+ss`), trained like the shipped model at several training seeds and scored on the
# 63 clips of notebook 07's held-out corpus (section 7b there), next to `full` trained the same way.
# The cell reads what the run has finished; `n` is the number of training seeds, and `*` Welch's
# p < 0.05 against `full` over them. The token accuracies are on this notebook's held-out windows.

# %%
from m3g_lite.evaluate import METRICS, PAIRED, format_table
from m3g_lite.experiments import ablate_predictor

RESULTS = Path("../results")
readings = ("full", "chosen-coarse", "chosen-coarse+ss")
held_rows = RESULTS / "predictor_ablation_heldout.jsonl"
cr = [r for r in (ablate_predictor.load(held_rows) if held_rows.exists() else []) if r["ablation"] in readings]
print("training seeds finished:", {n: sorted({r["seed"] for r in cr if r["ablation"] == n}) for n in readings})
if {r["ablation"] for r in cr} == set(readings):
    both = ablate_predictor.summarize(cr)["summary"]
    both.sort(key=lambda e: readings.index(e["ablation"]))
    print(format_table(both, key="ablation", metrics=METRICS))
    print(format_table(both, key="ablation", metrics=PAIRED))
    print("held-out token accuracy, mean over parts and series (seeded tokens left out), per training seed:")
    for n in readings:
        accs = {r["seed"]: np.mean([np.mean(v) for v in r["token_accuracy"].values()]) for r in cr if r["ablation"] == n}
        print(f"  {n:>17}: " + ", ".join(f"seed {k} {v:.3f}" for k, v in sorted(accs.items())))
else:
    print("the three readings are not all in the results yet: bash scripts/experiments/evaluate_all.sh runs them")

# %% [markdown]
# *Takeaway:* a null result, measured over three training seeds per reading on 63 new clips:
# neither chosen reading differs from the soft one beyond seed noise on any column (no `*`). As
# sizes, the chosen readings follow the speech a little more (Sync gap 0.130 and 0.126 against 0.113,
# below the 0.024 that three seeds can detect; notebook 07, section 7b), have a little lower FGD, and
# are jerkier (Accel 2.75 and 2.68 against 2.45, decoded as the paper does, without the low-pass of
# section 5); their token accuracies are the soft model's (0.20-0.22). Exposure bias would show as
# the teacher-forced reading (`chosen-coarse`) falling behind the one trained on its own samples
# (`chosen-coarse+ss`) once they generate; the two are within noise of each other on every column.
# So the incoherence of the soft reading is not what holds the motion back here, and the shipped
# model keeps it; `train-predictor --ablation chosen-coarse` trains the other.

# %% [markdown]
# ## 8. Take it to Blender
#
# Generated motion leaves the course in two formats. The BEAT2 npz keeps the SMPL-X parameters, and
# opening it needs the SMPL-X Blender add-on and a licensed model file. The BVH needs neither: every
# animation tool reads it. It holds the 55 joints under their parents on m3g_lite's rest skeleton, Y up,
# metres, 30 fps. Each joint has three rotation channels, Euler angles in degrees in the order Z X Y:
# R = Rz Rx Ry, the order the channels list. The conversion from axis-angle is exact, and Euler
# angles lose nothing, even at gimbal lock (`m3g_lite/bvh.py`).
#
#     python -m m3g_lite generate speech.wav -o out.npz --bvh out.bvh
#     python -m m3g_lite export CLIP.npz -o out.bvh        # any clip: ground truth, reconstruction, generated
#
# In Blender, use File > Import > Motion Capture (.bvh) with the defaults. The importer turns the file's
# Y-up into Blender's Z-up. `tests/test_bvh.py` opens a generated clip with that importer, headless,
# and checks every joint against `forward_kinematics`: all within 1 mm. Below, section 5's generation
# as BVH (the start of the file), and one frame of it that Blender rendered headless from such a file
# (`scripts/experiments/blender_still.py`: the same clip and seed, the frame where the right wrist is highest).

# %%
from IPython.display import Image

from m3g_lite.bvh import bvh_text
from m3g_lite.paths import NOTEBOOKS

lines = bvh_text(gen.motion).splitlines()
print("\n".join(lines[:5]) + "\n  ...")
print(next(line for line in lines if line.startswith("Frames")), "|", next(line for line in lines if line.startswith("Frame Time")))
print(sum(line.strip().startswith(("ROOT", "JOINT")) for line in lines), "joints;",
      sum(line.strip() == "End Site" for line in lines), "end sites")
Image(filename=str(NOTEBOOKS / "figures" / "06_blender_still.png"), width=300)

# %% [markdown]
# **Takeaway.** Blender's own importer, which m3g_lite did not write, reads the motion back where the
# course's forward kinematics puts it. What it shows is m3g_lite's skeleton, spheres and rods. For a
# body with skin, open the npz with the SMPL-X add-on instead.

# %% [markdown]
# ## Summary
# - The predictor turns per-frame speech features into token scores for every part and
#   granularity; each block is one equation of the paper, and each open choice is commented where
#   it is made (`m3g_lite/predictor.py`).
# - It trains against the frozen tokenizer: cross-entropy on tokens, MSE on codes. What the finer
#   head sees of the coarser series is open in the paper; giving it the chosen token instead of the
#   soft scores changed no column beyond seed noise, with or without scheduled sampling (section 7,
#   two or three training seeds per reading on 63 new clips).
# - The face is read out as expected codes, not as chosen tokens, and each channel is then shrunk
#   towards the training face by a gain fitted on the training windows (section 5a; m3g_lite's
#   choices, the paper leaves the read-out open). This takes its MSE from the floor's level (4.610
#   against the training-mean face's 4.584) to 0.80x the floor with expected codes (3.686) and 0.79x
#   with the gains (3.639), below the ridge from audio (3.795). The price is the face's sampled
#   variation.
# - The decoded motion is low-passed over about one frame (m3g_lite's deviation; `decode_sigma=0`
#   decodes as the paper does): generated wrists then accelerate about 1.3x the data's instead of
#   about 2.4x (notebook 07, section 5b).
# - Generation runs window by window, each seeded by the last, neighbours cross-faded, for any
#   length; the seams still show as a speed-up in the cross-fade frames (the ratio of section 5).
#   The sampling temperature sets how lively the speaker is.
# - On our small synthetic corpus the model predicts most series' tokens better than their most
#   frequent token; the silence and mismatched-speech baselines say that the face's tokens follow
#   this speech and the body's mostly follow *that* someone speaks. Whether the body moves at the
#   right moments is for a paired metric: notebook 07, section 5.
# - Streaming (m3g_lite's, not the paper's) runs one 32-frame window per 8 frames with 4 frames of
#   lookahead: 0.43 s of algorithmic latency and a few tens of ms of compute per 100 ms chunk. What it
#   costs against offline generation is in section 5b's table.
# - Any motion leaves the course as BVH (`export`, `generate --bvh`), which Blender's own importer
#   reads within 1 mm of the course's forward kinematics (section 8).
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
# 1. **Build · Coarse to fine.** Write `coarse_upsample(probs, W, n_fine)`: the coarser series' token
#    probabilities (B, N, K) and a projection (K, h) in, the coarse input to the next finer series out,
#    one row per fine token (Eq. 16; a fine token covers half a coarse one), as `CoarseToFineHeads`
#    computes it. Then: what changes if you feed the coarser *argmax* as a one-hot instead?
# 2. **Build · The masked hints.** Write `hint_mask(body, known)`: the body features (B, T, C) with
#    every frame from `known` on hidden, plus one channel that says which frames are known (Eq. 9's
#    g_masked), as the predictor builds them.
# 3. **Predict · How often is a face token right?** In section 4, before the accuracy table.
# 4. **Investigate · A speaker as lively as the data.** On section 5's one clip the default
#    temperature's wrists move as fast as the ground truth's (0.39 m/s both); over all four test clips
#    they move about 0.84x as fast (notebook 07, section 5b). Find the sampling temperature at which
#    the shipped model's wrists move, on average over the test clips, within 5 % of the ground truth's
#    speed; the check generates at your temperature and also prints what it costs in acceleration.
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** Why are the seed frames masked after frame 8 during training, and what would go wrong at
#   generation time if the model saw the whole ground-truth window as hints?
# - **Q2.** Generate the held-out clip once as each of the four training speakers (`speaker=1..4`) and
#   compare the wrist speeds with each speaker's ground-truth style (notebook 01b, section 6). What would
#   show that the embedding p_f carries the style, and what would show it does not?
# - **Q3.** After exercise 4: the temperature that matches the data's speed makes the wrists jerkier
#   than the data's. Why do speed and jerkiness move together under temperature, and which knob of
#   generation could separate them (notebook 07, section 5b)?
# - **Q4.** Section 5b's table: at lookahead 0 the streamed motion follows its speech far less (its Sync
#   gap falls towards the floor), although each step hears all the frames it emits. What does a gesture
#   need from the speech *after* a frame, and why can the model not guess it?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** At generation the model knows only the first 8 frames of a window (the previous window's last
#    frames) and must produce the rest from the speech. Training must show it the same: hints for 8
#    frames, zeros after. With the whole ground-truth window as hints it would learn to copy the motion
#    it is given (the tokens are a function of the hints) and ignore the speech; at generation the
#    hints after frame 8 are zeros, an input it never saw, and it would produce the mean pose or noise
#    rather than gestures.
#
# **Q2.** The style is carried if the generated speeds *rank* the speakers as their ground truth does
#    (the speaker with the fastest wrists in 01b's table is also the fastest generated, from the same
#    audio) and the differences are larger than the spread over generation seeds; it is not if all four
#    come out alike within that spread. Compare at several seeds, on one clip's audio, so that only the
#    speaker id changes.
#
# **Q3.** A higher temperature picks less likely tokens more often, and in the 2-, 4- and 8-frame series
#    each unlikely pick is a jump to another pose for a few frames: more movement and more abrupt
#    movement at once, because the jumps are the movement. The low-pass after the decoder
#    (`decode_sigma`) acts on the other side: it removes fast changes more than slow ones, so as it
#    widens the acceleration falls faster than the speed (notebook 07, section 5b, measures both). The
#    two knobs together trade speed against jitter; whether one pair of values matches the data on both
#    is a measurement worth making in class (notebook 07's exercise 4 fits the filter alone).
#
# **Q4.** Without lookahead the step still hears its own 8 new frames, yet its motion follows the speech
#    much less. An onset is a *rise*, and a gesture's stroke lands on it: to place the stroke the model needs
#    the frames just after it, which at A = 0 are silence in the window. The coarse tokens span 8 frames, so
#    one token's choice needs the speech to its end and a little past it (the decoder's reach). The
#    lookahead buys that at 1/30 s of latency a frame; the table shows how much of the Sync gap comes back.
#    A longer window helps only with what the model can hear, which is why the context past the lookahead
#    is silence, not a guess.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Coarse to fine.**

# %%
from m3g_lite.course import checks

# SOLUTION: return (B, n_fine, h): every fine token gets the projected probabilities of the coarse token it lies in
def coarse_upsample(probs, W, n_fine):
    """probs (B, N, K), W (K, h) -> (B, n_fine, h): Eq. 16's coarse input to the finer series."""
    return (probs @ W).repeat_interleave(2, dim=1)[:, :n_fine]
# END SOLUTION

checks.coarse_upsample(coarse_upsample)

# %% [markdown]
# **Exercise 2 · Build · The masked hints.**

# %%
from m3g_lite.course import checks

# SOLUTION: return (B, T, C + 1): the features with frames from `known` on set to zero, and a last channel that is 1 where a frame is known
def hint_mask(body, known):
    """(B, T, C) -> (B, T, C + 1): Eq. 9's g_masked, frames >= known zeroed, plus the known channel."""
    mask = torch.zeros(*body.shape[:2], 1, dtype=body.dtype)
    mask[:, :known] = 1.0
    return torch.cat([body * mask, mask], dim=-1)
# END SOLUTION

checks.hint_mask(hint_mask)

# %% [markdown]
# **Exercise 4 · Investigate · A speaker as lively as the data.** The check generates all four test
# clips at the temperature you give it (about 10 s a call): measure a few temperatures with it, quietly.

# %%
from m3g_lite.course import outcomes


# SOLUTION: return the temperature (a number) at which the generated wrist speed is within 5 % of the ground truth's
def my_temperature():
    """-> a temperature, found by measuring."""
    # Speed rises with the temperature (section 5's rows): step it up from the default until the
    # generated wrists are within 5 % of the data's, measuring each value with the check itself.
    for t in (0.8, 1.0, 1.2, 1.3, 1.4, 1.6):
        if outcomes.lively_temperature(t, quiet=True):
            return t
    return None
# END SOLUTION

outcomes.lively_temperature(my_temperature())
