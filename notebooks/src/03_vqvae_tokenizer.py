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
# # 03 · A motion tokenizer: the single-granular VQ-VAE
#
# **Learning goals**
# - assemble a VQ-VAE for motion from a temporal-convolution encoder, the quantizer of notebook 02
#   and a decoder, and follow the tensor shapes through it;
# - know the loss of the paper's Eq. 7: geodesic rotation loss, velocity and acceleration terms,
#   and the two VQ terms;
# - tokenize each body part with its own tokenizer, and measure the reconstruction per part
#   (JRMSE, with its units);
# - see the original and the reconstruction side by side.
#
# **Modules explained:** `m3g_lite.tcn` (encoders and decoders), `m3g_lite.tokenizer` (`VQVAE`),
# `m3g_lite.part_tokenizers` (`PartTokenizers`), `m3g_lite.quantize`, `m3g_lite.train` (`train`, `load_or_train`),
# `m3g_lite.metrics` (`jrmse`), `m3g_lite.experiments.ablate_tokenizer` (data and training helpers), `m3g_lite.slides`
# (renders for a slide).
#
# The single-granular VQ-VAE is the tokenizer of EMAGE and the baseline of the paper's Table 4:
# **one token per frame**. Notebook 04 replaces it with the multi-granular MGVQ-VAE.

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
from m3g_lite import approx  # "≈0.557": a number whose last digits depend on the CPU (m3g_lite.runtime)

m3g_lite.setup(seed=0, threads=2)

import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

DATA = Path("../data_samples")
CHECKPOINTS = Path("../checkpoints")

# %% [markdown]
# ## 1. From clips to training windows
#
# Tokenizers train on short windows: 64 frames (2.1 s), one every 20 frames, as EMAGE does. They
# need only the motion. `ablation.tokenizer_data` builds the windows of the train split and keeps
# the test clips whole for evaluation.

# %%
from m3g_lite.stage1 import tokenizer_data

data = tokenizer_data(DATA)
print(data.how)
print("training windows:", len(data.train), "| one window:", data.train[0]["features"].shape)

# %% [markdown]
# ## 2. The model, shape by shape
#
# One tokenizer per body part. For the upper body a frame is 13 joints x 6 Rot6D numbers = 78
# channels. The encoder (a temporal convolution network, TCN) maps every frame to a D-dimensional
# vector; the quantizer replaces each vector by its nearest code in a codebook of K entries; the
# decoder turns the codes back into 78 channels per frame.

# %%
from m3g_lite.part_tokenizers import part_config, vqvae_part_config
from m3g_lite.tokenizer import VQVAE

cfg = vqvae_part_config("upper")
model = VQVAE(cfg)
print(f"config: G={cfg.granularities}, D={cfg.latent_dim}, K={cfg.codebook_size}, hidden={cfg.hidden}, "
      f"decoder={cfg.decoder}, scaled={cfg.scaled}")
print("parameters:", sum(p.numel() for p in model.parameters()))
x = torch.randn(8, 64, cfg.in_dim)  # (B, T, C)
with torch.no_grad():
    out = model(x)
print("input     ", tuple(x.shape), "(B, T, C)")
print("latents   ", [tuple(f.shape) for f in out.latents], "(B, T, D): one vector per frame")
print("tokens    ", [tuple(q.shape) for q in out.indices], "(B, T) integers in [0, K)")
print("recon     ", tuple(out.recon.shape))

# %% [markdown]
# ## 3. The loss (Eq. 7)
#
# Rot6D channels are compared as rotations: both sides become matrices and the loss is the
# geodesic angle between them (radians). Velocity and acceleration (first and second differences
# in time) get L1 losses, so the reconstruction moves like the original, not only poses like it.
# Channels that are not rotations (the face's expressions, the lower body's translation and
# contacts) get an L1 loss too; the paper does not say, this is m3g_lite's choice. Then the VQ
# terms of notebook 02: codebook and commitment, weight 1 as in the paper.
#
# Two more of m3g_lite's choices show in the terms. Channels that never vary in training (88 of the
# face's 100 expression coefficients in the course corpus) are output as their training value and
# left out of every average, so they neither dilute the loss nor cost error. And the lower body's
# translation, which the tokenizer sees as per-frame velocity, gets a `path` term: the L1 of the
# velocity's running sum over the window, i.e. of the drift its errors add up to (weight 0.02:
# with 1 it drowned the lower body's rotations, measured).

# %%
batch = {"features": torch.from_numpy(np.stack([data.train[i]["features"] for i in range(16)]))}
from m3g_lite.part_tokenizers import PartTokenizers

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # statistics are fitted below; this is only a look at the terms
    fresh = PartTokenizers(vqvae_part_config, parts=["upper"])
    fresh.fit_stats([c.motion.to_features() for c in data.train.clips])
    terms = fresh.loss(batch).terms
print({k: round(float(v), 4) for k, v in terms.items() if k.split("/")[1] in ("rec", "vel", "acc", "other", "path", "vq")})

# %% [markdown]
# ## 4. A short training run, live
#
# A few dozen steps of the upper-body tokenizer, to watch the loss fall. (`m3g_lite.train.train` is
# the one training loop of the course; under tests it prints nothing but its result.)

# %%
from m3g_lite.stage1 import train_tokenizers
from m3g_lite.train import TrainConfig

live, result = train_tokenizers(data, "vqvae", 1, ("upper",), TrainConfig(steps=60, batch_size=16, log_every=20))
for h in result.history:
    print(f"step {h['step']:3d}  loss {approx(h['loss'], '.3f')}  geodesic {approx(h['upper/rec'], '.3f')} rad  "
          f"usage {approx(h['upper/usage'], '.2f')}")
# What holds on every CPU: the loss falls at every log, to well under half its first value.
losses = [h["loss"] for h in result.history]
print("the loss falls at every log:", all(a > b for a, b in zip(losses, losses[1:])),
      "| last below half the first:", losses[-1] < losses[0] / 2)
assert all(a > b for a, b in zip(losses, losses[1:])) and losses[-1] < losses[0] / 2

# %% [markdown]
# Read the columns separately. The geodesic term falls steadily: the reconstructed rotations get
# closer. The usage column is the share of the K codes this batch used, and it *falls* in these
# first steps: the codebook starts on k-means of the first batch's latents, the encoder then moves
# away from where they were, and most codes stop winning vectors. The dead-code reset keeps
# re-seeding a code on a current latent whenever its running count of wins (an average with decay
# 0.99) drops below one per batch: measured on this run, without the reset usage falls to 1 % by
# step 40 and 237 of the 256 codes are dead at step 60; with it, 2 are. Both cures are named
# deviations from the paper's plain VQ (`TokenizerConfig(codebook_init=..., reset_dead_codes=...)`),
# notebook 02's answers to its collapse. The next cell prints the usage of the shipped tokenizer
# after 1500 steps. A useful tokenizer needs thousands of steps. The course ships one trained
# on the whole corpus for 1500 steps (the command is in `scripts/recipes/train_checkpoints.sh`), and
# `load_or_train` loads it when it matches the model's configuration, or trains it otherwise.

# %%
from m3g_lite.stage1 import load_or_train_tokenizers

vq_tok = load_or_train_tokenizers(CHECKPOINTS / "tokenizer_vqvae.pt", data, variant="vqvae")
print("parts:", vq_tok.parts)
from m3g_lite.checkpoint import load_checkpoint

last = load_checkpoint(CHECKPOINTS / "tokenizer_vqvae.pt").history[-1]
print("codebook use in the last training batches:",
      {p: f"{last[p + '/usage']:.1%} of {vq_tok[p].config.codebook_size}" for p in vq_tok.parts})

# %% [markdown]
# ## 5. Reconstruction error per part
#
# JRMSE as m3g_lite defines it (`m3g_lite.metrics`): the mean squared error of the parts' Rot6D
# numbers (the face adds its expressions; "global" is the translation in m²), printed in the
# paper's table scaling. The paper does not say how its JRMSE is normalised, so compare our
# numbers with each other, not with the paper's. The mean joint angle in degrees is easier to
# picture.

# %%
from m3g_lite.experiments.ablate_tokenizer import evaluate_tokenizers
from m3g_lite.metrics import format_jrmse

scores = evaluate_tokenizers(vq_tok, data.eval_motions)
for part, s in scores.items():
    angle = "" if part == "global" else f"   mean joint angle {s['angle_deg']:.2f} deg"
    print(f"{format_jrmse(part, s['jrmse']):45s}{angle}")

# %% [markdown]
# ### The floors: what a tokenizer has to beat
#
# An error means little alone. The same held-out clips, "reconstructed" without any tokenizer
# (`m3g_lite.floors`): the **training mean** (the average training pose and face, held still), the
# clip's **own mean** (an oracle: it has seen the clip), **no translation** (the clip exactly, but
# standing still where it starts: the floor of the "global" column) and a **k-means codebook of
# single frames** with the same K = 256 (notebook 02's quantizer, with no network and no time
# context). The "floor check" row flags a column whose model is within 20 % of a constant: such a
# column cannot rank tokenizers.

# %%
from m3g_lite.experiments import ablate_tokenizer
from m3g_lite.floors import floor_table

floors = floor_table(data)
rows = [{"variant": "vqvae", "granularities": 1, "part": p, "seed": 0, "jrmse": s["jrmse"]} for p, s in scores.items()]
print(ablate_tokenizer.format_summary(ablate_tokenizer.summarize(rows), floors))

# %% [markdown]
# *Takeaway:* read every column against the rows under it. Every column of the VQ-VAE is well below
# the training mean (the face by about a third, the arms and hands by 5-6x): it follows the motion,
# not the average pose, so every column can rank tokenizers (no "cannot rank" flag). None is below
# the k-means codebook, which spends a whole token of 256 on every single frame: the VQ-VAE comes
# within a few percent of it on the upper body and hands and stays several times above it on the
# face and lower body, whose small motions its convolutions smooth away.

# %% [markdown]
# ## 6. Original and reconstruction, side by side
#
# One held-out clip through the tokenizer: every frame becomes one token per part, and the
# decoder rebuilds the motion from the tokens alone.
#
# **Exercise 3 · Predict · How far off is the wrist?** The upper body's JRMSE above is an error of
# Rot6D numbers, hard to feel. In centimetres: how far from the original will the reconstructed right
# wrist be, on average?

# %%
from m3g_lite.course import predict

predict.ask("wrist", "the mean distance, in cm, between the original and the reconstructed right wrist "
            "over 6 s of a held-out clip", lo=0, hi=50)
my_prediction = None  # your number, before you run the next cell

# %%
clip = data.eval_motions[0].slice(0, 180)
recon = vq_tok.reconstruct(clip)
from m3g_lite.render import render_side_by_side

still = render_side_by_side([clip.slice(60, 61), recon.slice(60, 61)], labels=["original", "VQ-VAE"])[0]
plt.figure(figsize=(7, 3))
plt.imshow(still)
plt.axis("off")
plt.title("frame 60 of a held-out clip")
plt.show()
from m3g_lite.skeleton import JOINT_NAMES

wrist = JOINT_NAMES.index("right_wrist")
gap = np.linalg.norm(clip.joints()[:, wrist] - recon.joints()[:, wrist], axis=-1)
print(f"right wrist position error: mean {gap.mean() * 100:.1f} cm, max {gap.max() * 100:.1f} cm")
predict.reveal("wrist", my_prediction, measured=round(gap.mean() * 100, 1))

# %% [markdown]
# *Takeaway:* the reconstruction keeps the posture and the large arm movements; the printed wrist
# error says how far off the hands are on average and at worst.

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.render import show_animation

show_animation([clip, recon], labels=["original", "VQ-VAE"], every=2)

# %% [markdown]
# ### For a slide
#
# The notebook's renders keep a wide margin so that any raised hand stays in frame; on a projector
# that leaves a small figure. `m3g_lite.slides` fits the camera to the clips shown (their whole
# extent over every frame fills 85 % of the frame), puts the panels side by side at 1280 x 720 under
# labels in a band of their own, and writes a PNG (`save_slide`) or a GIF / MP4
# (`save_slide_animation`). From a terminal: `python -m m3g_lite slide A.npz B.npz -o slide.png
# --labels "original" "VQ-VAE" --frame 60`.

# %%
import io
import tempfile
import PIL.Image
from IPython.display import Image as ShowImage
from m3g_lite.slides import save_slide

with tempfile.TemporaryDirectory() as tmp:
    png = save_slide([clip, recon], Path(tmp) / "slide.png", labels=["original", "VQ-VAE"], frame=60)
    picture = png.read_bytes()
slide = np.asarray(PIL.Image.open(io.BytesIO(picture)).convert("RGB"))
print("slide (width, height):", slide.shape[1::-1])


def skeleton_share(img):
    """Share of the image's height between the highest and lowest pixel of a body-part colour."""
    rgb = img.astype(int)
    rows = np.flatnonzero(((rgb.max(-1) - rgb.min(-1)) > 60).any(1))  # saturated: not floor, background, text
    return (rows.max() - rows.min() + 1) / len(rgb)


print(f"skeleton height: {skeleton_share(slide):.0%} of the slide, {skeleton_share(still):.0%} of the notebook render")
shown = io.BytesIO()  # shown at half size, so the stored notebook stays small; the file itself is 1280 x 720
PIL.Image.fromarray(slide).resize((640, 360), PIL.Image.LANCZOS).save(shown, format="PNG", optimize=True)
ShowImage(data=shown.getvalue())

# %% [markdown]
# *Takeaway:* the same frame 60 as above; the printed shares say how much more of the frame's
# height the figure takes on the slide than in the notebook render, and the labels now read from the
# back of a room; the camera is the same for both panels, so the two
# skeletons compare at one scale.

# %% [markdown]
# ## 7. What the tokens look like
#
# The upper body's token series for the same clip: one integer per frame. Runs of the same token
# are held poses; fast changes are movement.

# %%
tokens = vq_tok.encode_motion(clip)["upper"][0].numpy()
fig, ax = plt.subplots(figsize=(9, 2.2))
ax.scatter(np.arange(len(tokens)) / 30, tokens, s=4)
ax.set(xlabel="time (s)", ylabel="token id", title="upper-body tokens, one per frame")
plt.tight_layout()
plt.show()
changes = int((np.diff(tokens) != 0).sum())
print(f"{len(tokens)} tokens, {len(set(tokens.tolist()))} distinct, the token changes {changes} times "
      f"({changes / (len(tokens) / 30):.1f} per second)")

# %% [markdown]
# *Takeaway:* with one token per frame the series changes many times a second: each token
# describes a pose, not a gesture. A gesture of 20 frames is a sentence of about 20 tokens the
# predictor must get right one by one. Notebook 04's multi-granular tokens give longer gestures
# their own, coarser tokens.
#
# ## Summary
# - A motion VQ-VAE is TCN encoder -> shared codebook -> decoder; EMAGE's (the baseline) keeps one
#   token per frame.
# - Eq. 7's loss compares rotations geodesically and adds velocity, acceleration and VQ terms.
# - Each body part has its own tokenizer; JRMSE per part is printed with its unit and the paper's
#   scaling (comparable within this course only).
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
# 1. **Build · The geodesic loss.** Write `my_geodesic(pred6d, target6d)`: the mean angle, in radians,
#    of the rotation that takes each predicted joint rotation to its target (Eq. 7's L_rec), for any
#    number of leading dimensions and joints, and with a gradient that never becomes nan, not even for
#    identical rotations. Why could it?
# 2. **Build · The velocity term.** Write `my_velocity_loss(pred, target)`: Eq. 7's L_vel for
#    (B, T, C) sequences, the L1 distance between how fast the two change from frame to frame.
# 3. **Predict · How far off is the wrist?** In section 6, before the side-by-side render.
# 4. **Investigate · Beat doing nothing.** Section 4's live run (60 steps) reconstructs the held-out
#    clips *worse* than the training mean held still (section 5's floor): the check below measures it.
#    Train an upper-body VQ-VAE, in under 2 minutes, whose held-out upper-body JRMSE is at most half
#    the floor's. What did you have to change, and what does the loss curve say about why?
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** Why does each body part get its own codebook, instead of one tokenizer for the whole body?
# - **Q2.** Retrain the live run with `vqvae_part_config("upper", w_vel=0, w_acc=0)`: what does the
#   reconstruction lose, and where would you see it (a number, a plot)?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** Parts move largely independently: the hands gesture while the legs stand. One codebook for the
#    whole body would need a code for every combination of part states (with K states per part, K^4
#    combinations), so K codes would cover only a few common whole-body poses. Per part, each
#    codebook covers one part's states and the predictor combines them; the parts also have very
#    different channel counts and scales (78, 180, 61, 106), which one encoder would weigh unevenly.
#
# **Q2.** The rotation term scores each frame alone, so without the velocity and acceleration terms
#    nothing asks consecutive frames to change as the original does. What to expect, and to let the
#    students measure: poses still roughly right, but more frame-to-frame jitter (a token boundary
#    becomes a jump) and fast small movements smoothed away. The place to see it is the joint
#    accelerations over the ground truth's (`pairing.relative_smoothness`, notebook 07) or a plot of
#    the wrist's speed, rather than the JRMSE, which scores poses frame by frame.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · The geodesic loss.**

# %%
from m3g_lite.course import checks

# SOLUTION: return the mean angle (radians) between the predicted and target rotations, finite in value and gradient everywhere
from m3g_lite.rotations import rot6d_to_matrix


def my_geodesic(pred6d, target6d, eps=1e-7):
    """(..., 6 J) -> () mean angle in radians between the rotations."""
    R1 = rot6d_to_matrix(pred6d.reshape(*pred6d.shape[:-1], -1, 6))
    R2 = rot6d_to_matrix(target6d.reshape(*target6d.shape[:-1], -1, 6))
    cos = ((R1 * R2).sum(dim=(-1, -2)) - 1) / 2  # trace(R1 R2^T) = sum of the elementwise product
    return torch.acos(cos.clamp(-1 + eps, 1 - eps)).mean()
# END SOLUTION

checks.geodesic_loss(my_geodesic)

# %% [markdown]
# **Exercise 2 · Build · The velocity term.**

# %%
from m3g_lite.course import checks

# SOLUTION: return Eq. 7's L_vel, a scalar: how far the two sequences' frame-to-frame changes differ (L1)
import torch.nn.functional as F


def my_velocity_loss(pred, target):
    """(B, T, C) -> () Eq. 7's L_vel: L1 between first temporal differences."""
    return F.l1_loss(pred[:, 1:] - pred[:, :-1], target[:, 1:] - target[:, :-1])
# END SOLUTION

checks.velocity_loss(my_velocity_loss)

# %% [markdown]
# **Exercise 4 · Investigate · Beat doing nothing.** First the live run of section 4, measured against
# the floor.

# %%
from m3g_lite.course import outcomes

outcomes.beats_the_floor(live)


# %%
from m3g_lite.course import outcomes
# SOLUTION: return an upper-body PartTokenizers you trained (in under 2 minutes) to at most half the floor's JRMSE
def my_tokenizer():
    """-> PartTokenizers with the upper body, trained here."""
    # 60 steps of batch 16 stop while the codebook is still reorganising (the usage column of section 4);
    # 300 steps of batch 32 take about 20 s on one core and reach about x0.4 of the floor.
    tok, _ = train_tokenizers(data, "vqvae", 1, ("upper",), TrainConfig(steps=300, batch_size=32, log_every=300))
    return tok
# END SOLUTION

outcomes.beats_the_floor(my_tokenizer())
