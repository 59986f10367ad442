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
# # 07 · Evaluation: the paper's metrics, its tables in miniature, and what they do not say
#
# **Learning goals**
# - compute the five metrics of the paper's Table 1 (FGD, BC, Diversity, face MSE, LVD), know each
#   one's unit and how the paper scales it, and see each on a picture;
# - test whether generated motion follows *its own* speech with paired metrics, which the five
#   cannot do;
# - read a comparison table whose baselines (ground truth, the tokenizer's reconstruction, random
#   tokens, mismatched audio, a single-granular model) say what each number means;
# - tell whether a table can resolve a difference at all: a 4-clip FGD against 63 new clips, the
#   spread over training seeds, and the smallest difference each column can detect;
# - read the paper's Table 3 ablations in miniature, with p-values, and say plainly what reproduces
#   on our data and what does not.
#
# **Modules explained:** `m3g_lite.metrics` (`fgd`, `beat_consistency`, `diversity`, `face_mse`,
# `face_lvd`), `m3g_lite.feature_net` (FGD's network), `m3g_lite.pairing` (paired metrics),
# `m3g_lite.smoothing` (the low-pass after the decoder) and `m3g_lite.smoothing_fit` (its width),
# `m3g_lite.evaluate` (the tables), `m3g_lite.heldout` (a held-out set with power, the table over training seeds),
# `m3g_lite.experiments.ablate_predictor` (Tables 3 and 2 for generation).
#
# The runs behind the tables take hours on a 2-core CPU (the ablation alone about 11 minutes of one
# core per trained model), so the notebook loads their results (`results/evaluation.json` and
# `results/predictor_ablation.jsonl`, written by `scripts/experiments/evaluate_all.sh`, which resumes where it
# stopped; `results/evaluation_heldout.json`, written by `scripts/experiments/heldout_evaluation.py`) and reruns a
# small piece live.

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

import dataclasses
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from m3g_lite import metrics as M
from m3g_lite.data import Beat2Folder

DATA, CHECKPOINTS, RESULTS = Path("../data_samples"), Path("../checkpoints"), Path("../results")
folder = Beat2Folder(DATA)
test = folder.clips("test")
print("test clips:", [c.id for c in test], "|", sum(len(c) for c in test) / 30, "s")

# %% [markdown]
# ## 1. FGD: distance between feature distributions
#
# FGD fits a Gaussian to feature vectors of real motion and one to generated motion and takes
# the Frechet distance `|mu1 - mu2|^2 + Tr(S1 + S2 - 2 (S1 S2)^(1/2))`. The features come from an
# auto-encoder trained on real motion; m3g_lite trains its own on the corpus
# (`m3g_lite/feature_net.py`, 94 s on one core), because EMAGE's is trained on BEAT2 and not ours to
# ship. **An FGD is comparable only with FGDs from the same network**: ours are not comparable
# with the paper's 4.784.
#
# The matrix square root: `S1 S2` is not symmetric, and `scipy.linalg.sqrtm` on it returns small
# imaginary parts that implementations drop by hand. m3g_lite takes `Tr((A S2 A)^(1/2))` with
# `A = S1^(1/2)` instead: the same trace, of a symmetric matrix, from two `eigh` calls. Against scipy:

# %%
import scipy.linalg

from m3g_lite.evaluate import format_metric, random_tokens_motion  # format_metric: value, unit, both scalings
from m3g_lite.feature_net import shipped_feature_net
from m3g_lite.generate import generate_motion
from m3g_lite.stage2 import m3g_from_checkpoint

net = shipped_feature_net()
m3g = m3g_from_checkpoint(CHECKPOINTS / "predictor_m3g.pt")
real = [c.motion for c in test]
f_real = net.features(real)
print("feature vectors:", f_real.shape, "(one per 8 frames, F = 64)")
rng = np.random.default_rng(0)
a, b = rng.normal(size=(300, 64)), rng.normal(0.2, 1.1, size=(300, 64))
S1, S2 = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
fd_scipy = (((a.mean(0) - b.mean(0)) ** 2).sum() + np.trace(S1 + S2 - 2 * scipy.linalg.sqrtm(S1 @ S2).real))
print(f"Frechet distance: m3g_lite {M.frechet_distance(a, b, eps=0):.6f}, scipy sqrtm {fd_scipy:.6f}")

# %%
from m3g_lite.evaluate import generate_for
from m3g_lite.text import WordVectors

from m3g_lite.floors import training_mean
from m3g_lite.motion import Motion
from m3g_lite.smoothing import DECODE_SIGMA  # the low-pass after the decoder, section 5b

vocab = WordVectors.load()
# The floor of every table: the training-mean pose and face, held still at each clip's start (a statue).
statue = training_mean([Motion.load(folder.paths(i).npz) for i in folder.ids("train")])
sets = {"ground truth": real,
        "reconstruction": [m3g.tokenizers.reconstruct(m, sigma=DECODE_SIGMA) for m in real],  # decoded as M3G is
        "M3G": [generate_for(m3g, c, vocab, seed=0) for c in test],
        "random tokens": [random_tokens_motion(m3g, c, seed=0) for c in test],
        "training mean pose": [statue(m) for m in real]}
feats = {k: net.features(v) for k, v in sets.items()}
for k, v in sets.items():
    print(f"{k:>15}: {format_metric('FGD', M.fgd(real, v))}")

# %%
# the features on their first two principal axes (of the real ones)
mu = f_real.mean(0)
_, _, Vt = np.linalg.svd(f_real - mu, full_matrices=False)
proj = {k: (f - mu) @ Vt[:2].T for k, f in feats.items()}
everything = np.concatenate(list(proj.values()))
centre = np.median(everything, axis=0)
spread = 1.4826 * np.median(np.abs(everything - centre), axis=0)  # robust std (MAD)
lo, hi = centre - 8 * spread, centre + 8 * spread
outside = int(((everything < lo) | (everything > hi)).any(1).sum())
fig, ax = plt.subplots(figsize=(6, 4.2))
for (k, p), c in zip(proj.items(), ("k", "C0", "C1", "C3", "C2")):
    ax.scatter(p[:, 0], p[:, 1], s=8, alpha=0.5, color=c, label=k)
ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]),
       xlabel="PC 1 of real features", ylabel="PC 2", title="FGD's feature space: one dot per 8 frames")
ax.legend(fontsize=8, markerscale=2)
plt.tight_layout()
plt.show()
print(f"{outside} of {len(everything)} dots lie outside the axes (more than 8 robust standard deviations out)")

# %% [markdown]
# *Takeaway:* the real motion (black) and its reconstruction (blue) spread over the whole plane;
# M3G's features (orange) spread less and pile up in a dense clump, the picture of less varied
# motion; random tokens (red) form one tight blob near the centre; the statue's features (green)
# are one point repeated, outside these axes (the count of dots outside is printed). FGD compares
# the clouds' means and covariances, and the printed values rank the sets the same way:
# reconstruction, M3G, random tokens, training mean pose.

# %% [markdown]
# ## 2. BC: do motion beats fall on audio onsets?
#
# Motion beats are the moments a joint stops: local minima of its speed over +-3 frames (with root
# rotation, translation and jaw zeroed, speed divided by the joint's mean training speed and above
# 0.1). Audio beats are librosa onsets. For each onset (except the first and last 2 s) the score
# is `exp(-d^2 / (2 * 0.3^2))`, d the seconds to the nearest motion beat; averaged over onsets and
# the 13 upper-body joints.

# %%
from m3g_lite.audio import load_audio, onset_times
from m3g_lite.skeleton import JOINT_NAMES, PARTS

clip = test[1]
wav = folder.paths(clip.id).wav
onsets = onset_times(load_audio(wav).samples)
beats = M.motion_beats(clip.motion)
wrist = JOINT_NAMES.index("right_wrist")
upper = list(PARTS["upper"])
from m3g_lite.feature_net import bc_joints

speed = np.linalg.norm(np.diff(bc_joints(clip.motion), axis=0), axis=-1)[:, wrist] * 30
fig, ax = plt.subplots(figsize=(9, 2.6))
t = np.arange(len(speed)) / 30
ax.plot(t, speed, lw=0.8, label="right-wrist speed")
wb = beats[upper.index(wrist)]
ax.plot(wb, np.interp(wb, t, speed), "v", color="C3", ms=5, label="motion beats")
for o in onsets:
    ax.axvline(o, color="0.75", lw=0.5, zorder=-1)
ax.set(xlim=(2, 12), xlabel="time (s)", ylabel="m/s", title=f"{clip.id}: grey lines are audio onsets")
ax.legend(loc="upper right", fontsize=8)
plt.tight_layout()
plt.show()
print(f"BC of {clip.id}: {format_metric('BC', M.beat_consistency(clip.motion, wav))}")
print(f"{len(onsets)} onsets ({len(onsets) / (len(clip) / 30):.1f} per s), right-wrist beats {len(wb)}")

# %% [markdown]
# *Takeaway:* onsets come about five times a second (every syllable, printed above), a joint's
# motion beats one or two times a second, so with a Gaussian of 0.3 s most onsets are near *some*
# beat. That makes BC forgiving.
#
# **Is BC measuring alignment at all?** Shift the audio against the motion: if motion beats follow
# the speech, BC should peak at zero shift. Over all 8 held-out clips of the corpus (test and val):

# %%
from m3g_lite import pairing as P

clips8 = test + folder.clips("val")
shifts = np.array([-1.0, -0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5, 1.0])
curve = np.mean([P.bc_shift_curve(c.motion, folder.paths(c.id).wav, shifts) for c in clips8], axis=0)  # (L,)
for d, v in zip(shifts, curve):
    print(f"audio shifted {d:+.2f} s: BC {v:.3f}")

# %% [markdown]
# BC is highest within 0.1 s of zero shift and drops by about a tenth a second away: it does see
# the corpus's alignment, weakly. The test suite checks the same with shuffled audio
# (`tests/test_metrics.py`).
#
# **What BC rewards besides alignment.** Jitter creates many tiny speed minima, each a "beat".
#
# **Exercise 3 · Predict · What does noise do to BC?** Add Gaussian noise of 0.02 rad to every joint
# angle of this clip: the motion gets visibly worse. What will its BC be (the clean clip's is printed
# above)? Write your number into `my_prediction` before you run the cell after the next one.

# %%
from m3g_lite.course import predict

predict.ask("bc_noise", "the BC of this ground-truth clip with 0.02 rad of noise on every joint angle", lo=0, hi=1)
my_prediction = None  # your number, before you run the next cell

# %%
noisy = dataclasses.replace(clip.motion, poses=clip.motion.poses
                            + np.random.default_rng(0).normal(0, 0.02, clip.motion.poses.shape))
print(f"ground truth     : BC {M.beat_consistency(clip.motion, wav):.3f}")
print(f"+ 0.02 rad noise : BC {M.beat_consistency(noisy, wav):.3f}  (the motion got worse, BC went up)")
predict.reveal("bc_noise", my_prediction, measured=round(M.beat_consistency(noisy, wav), 3))

# %% [markdown]
# *Takeaway:* a higher BC is not always better. Jerky motion (random tokens, or our sampled
# generations, notebook 06) has more beats and so a *higher* BC than the ground truth. Read BC
# next to the ground truth's value and next to a measure of smoothness, never alone.
#
# **A BC that jitter cannot raise.** Jitter raises BC against *any* audio: against the same speech
# shifted by a few seconds it scores just as high. So subtract that chance level: `P.bc_excess` is BC
# against the clip's own audio minus its mean BC against the audio shifted by 2 to 4 s (either way,
# in steps of 0.25 s). Motion whose beats sit on its own onsets keeps a positive excess; beats that
# are everywhere do not. The same clip, with growing noise:

# %%
for sd in (0.0, 0.002, 0.005, 0.02):
    m = clip.motion if sd == 0 else dataclasses.replace(
        clip.motion, poses=clip.motion.poses + np.random.default_rng(0).normal(0, sd, clip.motion.poses.shape))
    print(f"noise {sd:<5} rad: BC {M.beat_consistency(m, wav):.3f}, BC excess {P.bc_excess(m, wav):+.3f}")

# %% [markdown]
# *Takeaway:* noise pushes BC up towards 0.9 and the excess down to about zero: the excess keeps
# only the part of BC that needs the beats on the clip's own onsets. Tables from section 4 on carry
# both: BC for comparison with the paper, BC excess (a paired column) for what it means.

# %% [markdown]
# ## 3. Diversity and the face metrics
#
# **Diversity (L1div)**: root-relative joint positions, mean over frames of the L1 distance to the
# clip's mean pose (metres, summed over 55 joints x 3 axes). A statue scores 0.
# **Face MSE and LVD** are, in the paper, errors of FLAME mesh vertices (x1e-8 and x1e-5); without
# the licensed FLAME model m3g_lite computes them on the jaw rotation and the 100 expression
# coefficients, so the values are not comparable with the paper's: the course prints them x1e-3.

# %%
for k, v in sets.items():
    print(f"{k:>15}: {format_metric('Diversity', M.diversity(v))}")
for k in ("training mean pose", "reconstruction", "M3G", "random tokens"):
    print(f"{k:>15}: {format_metric('MSE', M.face_mse(real, sets[k]))}; "
          f"{format_metric('LVD', M.face_lvd(real, sets[k]))}")

# %% [markdown]
# *Takeaway:* read the face columns against the statue (the training-mean pose and face, which never
# moves). The reconstruction is far below it (MSE 1.775, LVD 1.717 against the statue's 4.584 and
# 2.179): the face tokenizer follows the face. M3G is below it too, on both columns: face MSE 3.639,
# 0.79x the statue's, and LVD 1.960 (how well the frame-to-frame changes match), because generation
# reads the face out as each token's expected code, shrunk channel by channel towards the training
# face where the prediction does not follow it (notebook 06, section 5a). Its MSE is still about
# twice the reconstruction's: that distance is the predictor's. Random tokens are above the statue on
# both. Diversity: the reconstruction moves a little less than the ground truth (5.65 m against
# 6.19 m), M3G clearly less (4.03 m, a calmer speaker), and random tokens, decoded from uniformly
# random codes of a codebook that now uses its codes, about as much as the data, a little less
# (5.87 m against 6.19 m), not more.

# %% [markdown]
# ## 4. The comparison table (the paper's Table 1, in miniature)
#
# From `results/evaluation.json` (`python -m m3g_lite evaluate --data data_samples --seeds 5
# --json`): every row scored the same way on the 4 test clips, mean ± std over 5 generation seeds,
# `*` where Welch's t-test against the M3G row gives p < 0.05.

# %%
from m3g_lite.evaluate import format_table, summarize

ev = json.loads((RESULTS / "evaluation.json").read_text())
print(ev["held_out"], "|", ev["seeds"], "seeds")
print(format_table(ev["summary"]))

# %% [markdown]
# How to read it, row by row against the ground truth:
# - **reconstruction** is the ceiling of any predictor with this tokenizer (perfect tokens).
# - **M3G unfiltered** is M3G's tokens (the same seeds, so the same tokens) decoded as the paper
#   decodes them; every other decoded row, M3G's included, goes through a low-pass after the decoder
#   (m3g_lite's deviation, section 5b). The pair shows what the filter alone changes.
# - **training mean pose** (a statue: the average training pose and face, held still) is the floor:
#   a model that does not beat it on a column has learned nothing that column can see. Its BC and
#   Diversity are 0 by construction (no motion, no beats).
# - **random tokens** (the tokenizer's decoder fed uniformly random codes) is a second floor, for the
#   predictor: jerky motion, hence its high BC.
# - **ridge from audio** is the learned floor: a ridge regression from the two audio columns the
#   predictor reads (onset and amplitude, +-6 frames) to the pose and face, fitted on the training
#   clips, deterministic (`m3g_lite/ridge.py`). It is what a linear model of the same audio gets. The
#   last line, **M3G vs ridge**, flags each column where M3G does not beat it. Here that is BC only
#   (the ridge's 8.531 is nearer the ground truth's 6.824 than M3G's 8.679). M3G beats it on FGD
#   (0.782 against 10.427: the ridge's motion is almost as far from the data's as the statue's),
#   Diversity, and the face: MSE 3.639 against 3.795, LVD 1.960 against 2.147. Each of these face
#   values is one number that does not change with the seed, so no test can be run on the 4 % margin
#   in MSE (section 4b tests it over training seeds).
# - **mismatched audio** (M3G driven by another clip's speech) against M3G: none of the body's metrics
#   looks at the *pairing* of motion and speech (FGD and Diversity compare distributions by definition;
#   BC is dominated by jitter, section 2), so similar scores here do not show that the body ignores the
#   speech. Deciding that needs a paired metric: section 5. The face columns do compare each frame with
#   the clip's own face, and there the mismatched row is worse than the statue (MSE 4.786, LVD 2.564):
#   the face follows the speech that drives it.
# - **single-granular** (the same predictor on the one-token-per-frame VQ-VAE, EMAGE's design)
#   against **M3G argmax** (the only fair partner: the single-granular model's one series is
#   argmaxed by the default policy).
#
# The next cell prints the claims of the paper's Table 1 that this table can test, computed from
# the loaded numbers.

# %%
from m3g_lite.evaluate import HIGHER_IS_BETTER

by = {e["method"]: e for e in ev["summary"]}


def better(a, b, m):
    va, vb = by[a][m]["mean"], by[b][m]["mean"]
    return (va > vb) if HIGHER_IS_BETTER[m] else (va < vb)


for m in ("FGD", "Diversity", "MSE", "LVD"):
    for ours in ("M3G", "M3G argmax"):
        if ours in by and "single-granular" in by:
            verdict = "better" if better(ours, "single-granular", m) else "worse"
            print(f"{m:>9}: {ours:<10} is {verdict} than single-granular "
                  f"({by[ours][m]['mean']:.4g} vs {by['single-granular'][m]['mean']:.4g})")

# %% [markdown]
# ### 4b. The same table with power: 63 new clips, three trained models per row
#
# The table above rests on 4 test clips (69 s) and one trained model per row. Two things can go
# wrong with that, and both did. FGD is a distance between two Gaussians fitted to the clips' window
# features, so on 4 clips it is estimated from few windows of few speakers. And the training seed
# moves a trained model as much as many design switches do (section 7). So
# `scripts/experiments/heldout_evaluation.py` scores every row again on a second corpus made by the same
# generator at seed 1 (`m3g_lite.heldout`: 16 minutes, 63 clips, text, timing and motion that no
# checkpoint has seen; it takes about 10 s to make and is cached, never committed). The predictors are
# trained at seeds 0 (the shipped checkpoints), 1 and 2 (`scripts/experiments/train_seeds.sh`, the same recipe),
# and each generates at 5 seeds. A row's ± and Welch's `*` are now over its **training** seeds (the
# 5 generation seeds of each are averaged first); rows that do not depend on a trained predictor run
# once (n=1). The script takes about 14 minutes of one core; the notebook loads what it wrote.

# %%
hv = json.loads((RESULTS / "evaluation_heldout.json").read_text())
hs = hv["heldout"]
print(f"held-out set: {hs['clips']} clips, {hs['seconds']:.0f} s, corpus generator seed {hs['generator_seed']}; "
      f"training seeds {hv['training_seeds']} x {hv['gen_seeds']} generation seeds")
print(format_table(hv["summary"]))

# %% [markdown]
# Each column's **smallest detectable difference** says what three training seeds can resolve: the
# difference from M3G that Welch's test would find 80 % of the time at p < 0.05, from the two rows'
# seed spreads (`m3g_lite.seedstats.detectable_difference`). A difference smaller than that is not
# evidence either way. The next cell prints it for the comparisons the paper's Table 1 makes, with the
# verdicts computed from the loaded numbers.

# %%
hb = {e["method"]: e for e in hv["summary"]}
scale = {"FGD": 1e3, "MSE": 1e3, "LVD": 1e3}
for m in ("FGD", "Diversity", "MSE", "LVD", "Sync gap"):
    a, b = hb["M3G"][m], hb["single-granular"][m]
    k = scale.get(m, 1.0)
    verdict = "lower" if a["mean"] < b["mean"] else "higher"
    print(f"{m:>9}: M3G {a['mean'] * k:.3f} vs single-granular {b['mean'] * k:.3f} ({verdict}; "
          f"p = {b['p_vs_M3G']:.2g}, detectable {b['detectable'] * k:.3f})" + ("  x1e-3" if m in scale else ""))
per = hv["per_training_seed"]
print("FGD per training seed (x1e-3), M3G | single-granular:",
      [f"{per['M3G'][s]['FGD'] * 1e3:.3f} | {per['single-granular'][s]['FGD'] * 1e3:.3f}" for s in sorted(per["M3G"])])
small = hv["fgd_on_4_clips"]
q = {n: [f"{v * 1e3:.3f}" for v in qs] for n, qs in small["quantiles"].items()}
print(f"FGD on {small['k']} random clips of the {hs['clips']} ({small['draws']} draws, the shipped pair): "
      f"M3G lower in {small['first_lower']:.0%} of them; 5/50/95 % quantiles (x1e-3): {q}")

# %% [markdown]
# **The FGD gap of section 4 was the 4 clips.** On the 63 clips M3G's FGD is *lower* than the
# single-granular model's at every training seed. The mean difference is below what three seeds
# can detect, so the honest reading is "no worse", not "better". The last line shows why 4 clips
# misled. Drawn at random from the 63, 4 clips rank the shipped pair the other way round about 3 times
# in 10, and the single-granular model's FGD on 4 clips spans a 5-95 % range of about 50x. The 0.078 of
# section 4 sits in its lucky tail, and M3G's 0.782 beyond its unlucky end. This is a property of
# the metric, not of either model: FGD fits a mean and a covariance to the window features, and a
# few windows of a few speakers pin neither down.
#
# The tokenizer sets a ceiling on FGD: the `reconstruction` row (the MGVQ-VAE's own round trip, the
# best any predictor on it could do) scores about what M3G's argmax does. The next cell prints both
# tokenizers' round trips, with and without the low-pass.

# %%
for r in hv["tokenizer_ceiling"]:
    print(f"{r['tokenizer']:<15} reconstruction, low-pass sigma {r['decode_sigma']:g}: FGD {r['FGD'] * 1e3:.3f} x1e-3, "
          f"face MSE {r['MSE'] * 1e3:.3f} x1e-3, Accel {r['Accel']:.2f}")

# %% [markdown]
# Both tokenizers' round trips have about the same FGD, so the single-granular model's far higher
# FGD is its predictor's, not its tokenizer's. The low-pass costs the round trip a little FGD and
# takes out most of its excess acceleration (Accel, section 5b). The face tells the other story: the
# VQ-VAE's round trip loses almost twice as much of the face as the MGVQ-VAE's.
#
# What in a round trip does FGD's feature network react to? It reads the Rot6D of all 55 joints
# (`m3g_lite.feature_net`), so each part can be tested alone: the held-out clips with *one* part
# replaced by its reconstruction and everything else left true (`m3g_lite.experiments.heldout_evaluation.fgd_by_part`,
# decoded as the paper does), next to the whole round trip and to the true clips low-passed as
# generation decodes (what smoothing alone costs).

# %%
for name, parts in hv["fgd_by_part"].items():
    print(f"{name:<15} FGD x1e-3: " + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in parts.items()))
for name, parts in hv["fgd_by_part"].items():
    single = {k: v for k, v in parts.items() if k.endswith(" only")}
    top = max(single, key=single.get)
    print(f"{name}: the largest single part is '{top}', {single[top] / parts['every part']:.0%} of the whole "
          f"round trip's FGD; low-passing the truth alone costs {parts['ground truth low-passed'] / parts['every part']:.1%}")

# %% [markdown]
# *Takeaway:* the distance lives in the hands. Their 30 joints are 180 of the feature network's 330
# input channels, and the hands' round trip alone accounts for most of either tokenizer's FGD; the
# upper body, the legs and the jaw add little, and the low-pass almost nothing. The parts do not add
# up to the whole (FGD is a distance between Gaussians, not a sum), but the ranking is clear. It is
# also where the two tokenizers differ: the MGVQ-VAE's hands cost more FGD than the VQ-VAE's, the
# same hands whose capacity notebook 04 studies. So a better FGD for M3G starts at the hands'
# tokenizer, not at the predictor.
#
# The paired columns and the face, on the same set and seeds: is the face below its floors, and does
# every trained M3G follow its speech at least as much as the data does (its Sync gap against the
# ground truth's, per training seed)?

# %%
from m3g_lite.evaluate import PAIRED

print(format_table(hv["summary"], metrics=PAIRED))
floor, ridge = hb["training mean pose"]["MSE"]["mean"], hb["ridge from audio"]["MSE"]["mean"]
for s in sorted(per["M3G"]):
    mse = per["M3G"][s]["MSE"]
    print(f"training seed {s}: face MSE {mse * 1e3:.3f} x1e-3 = {1 - mse / floor:.1%} below the statue's "
          f"{floor * 1e3:.3f}, {'below' if mse < ridge else 'not below'} the ridge's {ridge * 1e3:.3f}; "
          f"Sync gap {hv['sync_gap_vs_truth'][s]:.2f}x the ground truth's")
for s, v in hv["face_gain_effect"].items():  # the face read-out's channel gains (notebook 06, section 5a)
    print(f"training seed {s}, generation seed 0: face MSE {v['gains'] * 1e3:.3f} with the channel gains, "
          f"{v['plain'] * 1e3:.3f} without ({1 - v['plain'] / floor:.1%} below the statue)")

# %% [markdown]
# **Takeaway.** At every training seed the face is below the ridge from audio and more than 20 %
# below the statue (the lines above), with the channel gains of notebook 06 (section 5a) fitted on
# each model's training windows. Without them (the plain expected code, last lines) it sits at about
# 20 %, on the line rather than past it. Every trained M3G
# follows its speech more than the data does (Sync gap 1.47-1.60x the ground truth's), and
# mismatched audio takes the gap to about zero (`*`). The ridge from audio still has the higher
# Sync, Sync gap and BC excess, so the `M3G vs ridge` line flags them. Part of that is the column:
# a linear function of the onset envelope moves exactly when the speech is loud, which the data
# itself does not do (its Sync gap, 0.072, is half the ridge's 0.151). A Sync above the data's is
# not more natural motion. BC excess is the one paired column where M3G also falls short of the data
# (0.009 against 0.062): its stops land on its own onsets hardly more often than chance.

# %% [markdown]
# ## 5. Does the motion follow *its own* speech? Paired metrics
#
# FGD and Diversity compare two sets of motion as distributions: shuffle the audio among the clips
# and they cannot change. BC is raised by jitter (section 2). None of the five columns can say
# whether a motion belongs to its audio. A **paired** metric compares each motion with its own
# audio *and* with other audio (`m3g_lite.pairing`; the paper has none, these are m3g_lite's):
#
# - the **speed envelope**: per frame, the mean speed of the joints that gesture (shoulders,
#   elbows, wrists, fingers, head; root motion removed);
# - the **onset envelope**: per frame, the audio's onset strength (what the predictor reads);
# - **synchrony**: their Pearson correlation, as a function of the lag (positive lag: the motion
#   comes after the sound). At lag 0, against every circular shift of the audio by 2 s or more, it
#   gives a permutation p-value per clip; against the other clips' audio, a retrieval test and
#   the **gap** matched minus mismatched.
#
# First one clip and its envelopes, then the lag curves over the 4 test clips, for the ground
# truth, M3G (3 generation seeds) and M3G driven by another clip's speech.

# %%
own = [P.onset_envelope(c.audio) for c in test]  # (T,) per clip, from the predictor's own audio features
moving = {"ground truth": [real],
          "M3G": [[generate_for(m3g, c, vocab, seed=s) for c in test] for s in range(3)],
          "mismatched audio": [[generate_for(m3g, c, vocab, seed=s, driver=test[(k + 1) % len(test)])
                                for k, c in enumerate(test)] for s in range(3)]}
speeds = {k: [[P.speed_envelope(m) for m in run] for run in runs] for k, runs in moving.items()}
lags = np.arange(-30, 31, 2)  # frames: +-1 s
curves = {k: np.mean([P.lagged_correlation(sp, o, lags) for run in runs for sp, o in zip(run, own)], axis=0)
          for k, runs in speeds.items()}

fig, axes = plt.subplots(1, 2, figsize=(10, 2.8), gridspec_kw={"width_ratios": [1.6, 1]})
k0 = 1
t0 = np.arange(len(own[k0])) / 30
z = lambda x: (x - x.mean()) / x.std()  # noqa: E731 (standardised, to draw on one axis)
axes[0].plot(t0, z(own[k0]), color="0.6", lw=0.8, label="onset envelope")
axes[0].plot(t0, z(speeds["ground truth"][0][k0]), color="k", lw=1, label="speed, ground truth")
axes[0].plot(t0, z(speeds["M3G"][0][k0]), color="C1", lw=1, label="speed, M3G")
axes[0].set(xlim=(2, 10), xlabel="time (s)", ylabel="standardised", title=f"{test[k0].id}: speech and motion")
axes[0].legend(fontsize=7, loc="upper right")
for (k, c), col in zip(curves.items(), ("k", "C1", "C3")):
    axes[1].plot(lags / 30, c, color=col, label=k)
axes[1].axvline(0, color="0.8", lw=0.8, zorder=-1)
axes[1].set(xlabel="lag (s): motion after sound", ylabel="correlation", title="synchrony by lag (mean of clips)")
axes[1].legend(fontsize=7)
plt.tight_layout()
plt.show()
for k, c in curves.items():
    print(f"{k:>16}: correlation at lag 0 {c[lags == 0][0]:.3f}, highest {c.max():.3f} at {lags[c.argmax()] / 30:+.2f} s")

# %% [markdown]
# *Takeaway:* read the printed lines with the right panel. Ground truth and M3G both peak near lag
# 0 (within a tenth of a second, the printed positions); M3G driven by another clip's speech has no
# peak: its motion follows the other clip, not this one. The left panel shows where the correlation
# comes from: bursts of speed during bursts of onsets, quiet during pauses.
#
# Is a lag-0 correlation of about 0.15 more than chance? Two tests. Per clip, against every
# circular shift of its own audio by at least 2 s (the p-value and the null's 95th percentile);
# and across clips, every motion against every clip's audio: is its own audio ranked first?

# %%
for k in ("ground truth", "M3G"):
    run0 = speeds[k][0]
    tests = [P.shift_test(sp, o) for sp, o in zip(run0, own)]
    print(f"{k:>12} (seed 0), per clip: " + "; ".join(f"r {t.r:.3f} (p {t.p:.3f}, null 95% {t.percentile95:.3f})"
                                                    for t in tests))
S = {k: P.synchrony_matrix(speeds[k][0], own) for k in ("ground truth", "M3G", "mismatched audio")}
fig, axes = plt.subplots(1, 4, figsize=(11, 2.7), gridspec_kw={"width_ratios": [1, 1, 1, 1.5]})
for ax, (k, m) in zip(axes, S.items()):
    im = ax.imshow(m, vmin=-0.3, vmax=0.3, cmap="RdBu_r")
    ax.set(title=k, xlabel="audio of clip", ylabel="motion of clip", xticks=range(4), yticks=range(4))
    R = P.retrieval(m)
    print(f"{k:>16}: own audio ranked {R.ranks.tolist()} (chance top-1 {R.chance_top1:.2f}), "
          f"gap matched - mismatched per clip {np.round(P.matched_gap(m), 3).tolist()}")
fig.colorbar(im, ax=axes[2], fraction=0.046)
# BC's view of the same question: BC against the clip's own audio shifted in time (section 2 did it for
# the ground truth): motion that follows its speech should score highest at zero shift.
shifts_s = np.round(np.arange(-2, 2.01, 0.25), 2)
bc_curves = {k: np.mean([P.bc_shift_curve(m, folder.paths(c.id).wav, shifts_s) for m, c in zip(moving[k][0], test)], axis=0)
             for k in ("ground truth", "M3G")}
for k, c in bc_curves.items():
    axes[3].plot(shifts_s, c, marker=".", label=k, color="k" if k == "ground truth" else "C1")
    print(f"BC shift curve, {k}: highest at {shifts_s[c.argmax()]:+.2f} s ({c.max():.3f}; at 0 s {c[shifts_s == 0][0]:.3f})")
axes[3].set(xlabel="audio shifted by (s)", ylabel="BC", title="BC against shifted audio")
axes[3].legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* the diagonals of the first two matrices (each motion with its own audio) are the red
# ones; the mismatched model's red cells sit next to the diagonal, on the audio that drove it. The
# retrieval lines say how often the own audio ranks first. Both BC shift curves are highest at zero
# shift (the printed lines), so the position of the peak tells the two apart no better than it tells
# whether either follows its speech. What matters is how far the peak rises above the shifted values.
# M3G's motion has a beat near almost every onset whatever the shift, so its curve is high (0.867 at
# 0 s against the ground truth's 0.682) and nearly flat. Its rise over the audio shifted by 2-4 s is
# its BC excess in the next table: 0.015, against the ground truth's 0.062. BC's peak alone cannot tell
# how well M3G's motion is paired.
#
# Over all clips and the 5 generation seeds of the evaluation, the paired columns of
# `results/evaluation.json` (same rows as the table of section 4), and the test of each row's gap
# over clips x seeds (one-sided t-test, gap > 0):

# %%
from m3g_lite.evaluate import PAIRED, paired_gap_test

print(format_table(ev["summary"], metrics=PAIRED))
for method in ("ground truth", "reconstruction", "M3G", "M3G argmax", "single-granular", "mismatched audio"):
    g = paired_gap_test(ev["results"], method)
    print(f"{method:>16}: gap {g['mean']:+.3f}, positive in {g['positive']} of {g['n']} (clip, seed) pairs, p = {g['p']:.2g}")
gt_gap = paired_gap_test(ev["results"], "ground truth")["mean"]
m3g_gap = paired_gap_test(ev["results"], "M3G")["mean"]
print(f"M3G's gap / the ground truth's: {m3g_gap / gt_gap:.2f}")

# %% [markdown]
# *Takeaway:* M3G's motion follows its own speech. Its matched-minus-mismatched gap is positive in
# every (clip, seed) pair (20 of 20, p = 1.1e-07). On average it is larger than the ground truth's
# (the printed ratio, 1.41), but this test cannot show that the model tracks the onsets more tightly
# than the corpus's own motion. Its 20 pairs are 4 clips x 5 generation seeds, and against the ground
# truth the unit is the clip: 4 of them, too few for a test of which gap is larger (the seed-0 gaps
# printed above are larger on three clips and smaller on the second, 0.065 against 0.106). What the
# test shows is that each follows its speech (gap > 0), not which follows it more: that needs more
# test clips. The mismatched row's gap is about zero (-0.008): that motion follows the speech that
# drove it, not the clip it is scored against. The single-granular model follows its speech too,
# with a smaller gap (0.087).
#
# The learned floor follows the speech at least as much. The `M3G vs ridge` line flags Sync, Sync gap
# and BC excess: the ridge from audio scores 0.181, 0.140 and 0.136 against M3G's 0.158, 0.133 and
# 0.015. The ridge's BC excess is twice the data's. A linear map of the onsets and amplitude moves with
# them, but its motion is nothing like the data's (FGD 10.4 in section 4, next to the statue's 11.0).
# The paired columns reward following the speech and do not ask for realistic motion, so read them
# next to FGD. M3G beats the ridge on Accel (1.242 against 1.618, closer to the data's 1).
#
# BC excess (BC over its chance level against shifted audio, section 2) tells the finer story. The
# ground truth's beats keep the largest excess, the reconstruction and M3G argmax most of it;
# sampled M3G keeps about a quarter of the ground truth's, more than M3G driven by *another* clip's
# audio (compare the two rows and the `*`) but not by much: its speed rises and falls with the
# speech in the large (Sync), while many of its stops are placed wherever. The single-granular
# model's excess is negative. The Accel column has a row of its own to explain: decoded as the
# paper decodes, M3G's gesturing joints accelerate more than twice as much as the data's, and so
# does the tokenizer's reconstruction decoded that way (notebook 04, "How smooth is a
# reconstruction?"). The next section finds where that comes from and what removes it.

# %% [markdown]
# ## 5b. Motion as smooth as the data: a low-pass after the decoder
#
# The Accel column has two M3G rows. `M3G unfiltered` is M3G's tokens decoded as the paper decodes
# them; `M3G` is the same tokens (same seeds) through one more step, a Gaussian blur along time of
# the decoders' output (`m3g_lite/smoothing.py`, m3g_lite's deviation, not the paper's). Why a
# filter, and why this width? Start with the diagnosis: where, in frequency, does the excess
# acceleration sit? The power spectrum of the gesturing joints' velocity, averaged over the test
# clips, for the data, the tokenizer's reconstruction decoded as the paper does, and the same
# reconstruction filtered:

# %%
from scipy.signal import welch

from m3g_lite import pairing as P
from m3g_lite.pairing import bandwidth_hz


def velocity_spectrum(motions):
    """Mean Welch power spectrum (64-frame segments) of the gesturing joints' velocity: (F,) Hz, (F,) power."""
    out = []
    for m in motions:
        v = np.diff(m.joints()[:, list(P.SYNC_JOINTS)] - m.joints()[:, :1], axis=0) * m.fps  # (T-1, J, 3)
        f, pw = welch(v.reshape(len(v), -1), fs=m.fps, nperseg=64, axis=0)
        out.append(pw.sum(1))
    return f, np.mean(out, axis=0)


recon = {0.0: [m3g.tokenizers.reconstruct(m) for m in real], DECODE_SIGMA: sets["reconstruction"]}
curves = {"ground truth": real, "reconstruction, decoded as the paper does": recon[0.0],
          f"reconstruction, low-passed (sigma {DECODE_SIGMA} frames)": recon[DECODE_SIGMA]}
fig, ax = plt.subplots(figsize=(7, 3.2))
for (label, ms), c in zip(curves.items(), ("k", "C3", "C0")):
    f, pw = velocity_spectrum(ms)
    bw = np.mean([bandwidth_hz(m) for m in ms])
    ax.semilogy(f, pw, color=c, label=f"{label}: 95 % below {bw:.1f} Hz")
    ax.axvline(bw, color=c, lw=0.8, ls=":")
    print(f"{label:>48}: 95 % of the velocity power below {bw:.2f} Hz")
ax.set(xlabel="frequency (Hz)", ylabel="velocity power (m^2/s^2 per Hz)",
       title="gesturing joints' velocity spectrum, 4 test clips")
ax.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* the data's velocity has almost all its power below about 6 Hz, the pace of gesture
# (a beat lasts 4-8 frames, a word gesture 12-24). The reconstruction follows the data's curve
# there and then flattens out, 10-50 times above it from about 9 Hz to 15 Hz (the Nyquist frequency
# at 30 fps): a frame-to-frame flicker the data does not have, and most of the excess acceleration,
# since acceleration weighs power by frequency squared. The low-passed reconstruction keeps the
# data's peak below 2 Hz and drops the flicker, at a price: from about 3 Hz up it runs below the
# data's curve, so it also damps some of the data's own faster motion (the printed bandwidths).
#
# **The width is fitted, not tuned.** `fit_generation_sigma` lets the model generate for *training*
# clips (every third: 9 clips, every speaker), filters at each width of a grid (the same seed draws
# the same tokens at every width), and keeps the width whose bandwidth is nearest the training
# motion's own. It never sees the test clips or any column of the tables. The filter is applied to
# generated motion, so it is fitted on generated motion; the same fit on the tokenizer's
# reconstructions alone (`fit_reconstruction_sigma`) is printed below it. (That one was this
# project's first choice; with its width the generated wrists still accelerated 1.46-1.51x the data's,
# at the edge of what the course asks for, and the reason was the predictor's own flicker, which the
# two fits' difference measures.)

# %%
from m3g_lite.smoothing_fit import FIT_CLIPS, fit_generation_sigma, fit_reconstruction_sigma

fit_clips = folder.clips("train")[FIT_CLIPS]
fits = {"generation": fit_generation_sigma(m3g, fit_clips, vocab),
        "reconstruction": fit_reconstruction_sigma(m3g.tokenizers, [c.motion for c in fit_clips])}
print(f"{len(fit_clips)} training clips: 95 % of the velocity power below {fits['generation'].data_hz:.2f} Hz")
print(f"{'sigma (frames)':>24}: " + "  ".join(f"{g:5.3f}" for g in fits["generation"].grid))
for name, f in fits.items():
    print(f"{name + ', Hz':>24}: " + "  ".join(f"{h:5.2f}" for h in f.filtered_hz) + f"  -> sigma {f.sigma}")
print(f"generate's default DECODE_SIGMA = {DECODE_SIGMA}: the generation fit: {fits['generation'].sigma == DECODE_SIGMA}")

# %% [markdown]
# What the filter does to the issue that started this: the speed and acceleration of the wrists,
# and the acceleration and jerk of all the gesturing joints, over the ground truth's (1 = the data),
# for the reconstruction and for M3G at three generation seeds, each decoded both ways. The same
# seed chooses the same tokens either way (the filter comes after them), so each pair differs only
# by the filter. Also the reconstruction error, and the paired Sync column of section 5.

# %%
from m3g_lite.metrics import jrmse

gens = {sig: [[generate_for(m3g, c, vocab, seed=s, decode_sigma=sig) for c in test] for s in range(3)]
        for sig in (0.0, DECODE_SIGMA)}
onsets = [P.onset_envelope(c.audio, n_frames=len(c)) for c in test]
print(f"{'':>26} {'wrist speed':>11} {'wrist accel':>11} {'accel':>6} {'jerk':>6} {'upper JRMSE':>11} {'Sync':>6}")
for sig in (0.0, DECODE_SIGMA):
    name = "paper's decoding" if sig == 0 else f"low-pass {sig}"
    w, a = P.relative_smoothness(recon[sig], real, P.WRIST_JOINTS), P.relative_smoothness(recon[sig], real)
    err = np.mean([jrmse(g, r, "upper") for g, r in zip(real, recon[sig])])
    sync = np.mean([P.lagged_correlation(P.speed_envelope(m), o, [0])[0] for m, o in zip(recon[sig], onsets)])
    print(f"{'reconstruction, ' + name:>26} {w['speed']:11.2f} {w['accel']:11.2f} {a['accel']:6.2f} {a['jerk']:6.2f} "
          f"{err:11.2e} {sync:6.3f}")
for sig in (0.0, DECODE_SIGMA):
    name = "paper's decoding" if sig == 0 else f"low-pass {sig}"
    per = [(P.relative_smoothness(g, real, P.WRIST_JOINTS), P.relative_smoothness(g, real),
            np.mean([P.lagged_correlation(P.speed_envelope(m), o, [0])[0] for m, o in zip(g, onsets)]))
           for g in gens[sig]]
    ms = lambda xs: f"{np.mean(xs):.2f}±{np.std(xs):.2f}"  # noqa: E731
    print(f"{'M3G, ' + name:>26} {ms([w['speed'] for w, _, _ in per]):>11} {ms([w['accel'] for w, _, _ in per]):>11} "
          f"{np.mean([a['accel'] for _, a, _ in per]):6.2f} {np.mean([a['jerk'] for _, a, _ in per]):6.2f} "
          f"{'':>11} {np.mean([y for _, _, y in per]):6.3f}")
w = [P.relative_smoothness(g, real, P.WRIST_JOINTS) for g in gens[DECODE_SIGMA]]
for k in ("speed", "accel"):
    lo_, hi_ = min(x[k] for x in w), max(x[k] for x in w)
    print(f"M3G's wrist {k} over the ground truth's, every seed within 0.7-1.5x: {0.7 <= lo_ and hi_ <= 1.5} "
          f"({lo_:.2f}-{hi_:.2f})")

# %% [markdown]
# *Takeaway:* read the printed table pairwise, the same tokens decoded both ways. The low-pass
# takes the reconstruction from about twice the data's acceleration to close to the data's, and its
# jerk from almost four times to about 1.3x, while its upper-body error goes *down* a little and its
# Sync up: what it removes was flicker, not pose. For M3G it brings the wrists' acceleration from
# about 2.4x to about 1.3x the data's in every seed (the two check lines: the speed and acceleration
# the course asks for, 0.7-1.5x), with Sync unchanged. The price is in the speed: generated wrists
# move about 0.84x as fast as the data's, down from about 1.03x, because a blur over about one frame
# also takes a little of the data's own faster motion (the figure: the low-passed curve sits below
# the data's from about 3 Hz up). In the tables of sections 4 and 5, compare `M3G` with
# `M3G unfiltered`. The filter raises BC excess (0.015 against 0.008) and brings Accel towards 1
# (1.242 against 2.266), both with a `*`, and moves FGD and Diversity within their seed noise; the
# field's BC falls a little (fewer flicker beats). On the face it raises both columns a little: LVD
# 1.960 against 1.931 and MSE 3.639 against 3.629. Those face `*`s are not findings: the expected-code
# face is the same at every generation seed (± 0.000), so Welch's test there has no seed noise to
# measure.
# The filter is off for the ablation of section 7, whose rows decode as the paper does.

# %% [markdown]
# ## 6. One small evaluation, live
#
# The same code on two test clips, with one seed (about 10 s):

# %%
from m3g_lite.evaluate import evaluate_methods

two = test[:2]
rows = evaluate_methods(two, [folder.paths(c.id).wav for c in two], m3g, seeds=1,
                        methods=("ground truth", "reconstruction", "M3G", "random tokens"), vocab=vocab)
print(format_table(summarize(rows)))

# %% [markdown]
# ## 7. Ablations (the paper's Table 3, and Table 2's generation half, in miniature)
#
# `python -m m3g_lite ablate-predictor --data data_samples --results results/predictor_ablation.jsonl`
# (`m3g_lite/experiments/ablate_predictor.py`) trains one predictor per row and training seed, 1000 steps
# each like the shipped model, and lets each trained model generate at 5 generation seeds.
# Three kinds of row:
#
# - **Table 3's predictor switches**, on the shipped tokenizer: `full`, and each of `no-text`,
#   `no-tcn-view`, `no-full-body`, `no-separate-latents` turned off;
# - **four deviations of m3g_lite's** (notebook 06, section 6), also on the shipped tokenizer:
#   `frame-audio` adds each frame's fused audio to the body stream (Eq. 9 lets the body hear the
#   speech only through one cross-attention whose queries carry nothing but their position),
#   `seed-dropout` trains 30 % of the windows without their seed frames (generation's first window
#   has no real seed), `generated-seeds` gives 30 % of the windows the seed the model itself
#   generates (as every generated window after the first gets), `band-audio` adds three band
#   energies of the speech to onset and amplitude. Do they make the body follow the speech better?
#   The paired columns say;
# - **tokenizer rows**: the full predictor on another tokenizer of notebook 04's sweep:
#   `no-transtcn` is Table 3's "w/o TransTCN" (the paper's largest effect), `G=1` .. `G=5` Table 2's
#   generation metrics per number of granularities. These tokenizers are all sweep seed 0, and so is
#   `G=4`: compare `no-transtcn` and the other `G=` rows with `G=4` (one change each), and `G=4`
#   with `full` (whose tokenizer is sweep seed 1) to see what the tokenizer's seed alone does.
#
# The trained rows were run before the face's read-out changed (notebook 06, section 5a). Their
# face columns (MSE, LVD) decode the face's chosen tokens, the old read-out. So their face MSE sits
# near the training-mean floor (4.27-4.75 against 4.584) and above the ridge (3.795), and their LVD
# is above both (2.39-3.21 against 2.179 and 2.147). Those two columns say nothing about today's
# read-out, and the readings below draw no conclusion from them. Their body columns are today's token
# choice. FGD is the exception: its features include the jaw, a face channel (see the check after the
# table).
#
# The unit of each test is the trained model: a row's generation seeds are averaged first, and `n`
# counts training seeds. `*`: Welch's p < 0.05 against `full`. The whole table is about 8 hours of
# one core; rows fill in over sessions, and the first line printed says which are still to run.

# %%
from m3g_lite.evaluate import PAIRED
from m3g_lite.experiments.ablate_predictor import ROWS, baseline_rows
from m3g_lite.experiments import ablate_predictor

ab_rows = ablate_predictor.load(RESULTS / "predictor_ablation.jsonl")
# The floors under the trained rows (deterministic, computed here in seconds): ground truth, the ridge from
# audio and the training mean; the table's last line flags each column where `full` does not beat the ridge.
ab = ablate_predictor.summarize(ab_rows, baselines=baseline_rows(DATA))
ab["summary"].sort(key=lambda e: ROWS.index(e["ablation"]) if e["ablation"] in ROWS else len(ROWS))
print(f"{len(ab_rows)} runs; steps {sorted({r['steps'] for r in ab_rows})}; generation seeds per model "
      f"{sorted({r['gen_seed'] for r in ab_rows})[-1] + 1}; rows not yet run: {[r for r in ROWS if r not in {e['ablation'] for e in ab['summary']}]}")
print(format_table(ab["summary"], key="ablation"))
print(format_table(ab["summary"], key="ablation", metrics=PAIRED))
acc = {}
for r in ab_rows:
    if r["gen_seed"] == 0:  # one accuracy per trained model
        acc.setdefault(r["ablation"], []).append(np.mean([np.mean(v[:3]) for v in r["token_accuracy"].values()]))
print("held-out token accuracy (seeded tokens left out; mean of parts, series 1-4 frames):")
print("  " + ", ".join(f"{k} {np.mean(v):.3f}" for k, v in acc.items()))

# %% [markdown]
# Two checks on the table itself. `full` at training seed 0 is trained exactly like the shipped
# checkpoint (same seed, steps, batch and thread count), and the ablation decodes as the paper does
# (no low-pass: the rows ran before section 5b's filter existed, and it would move every row's Accel
# alike), so its body columns must equal section 4's `M3G unfiltered` row, apart from the face's
# read-out (the note above); and why 1000 steps: the same full model after 300 steps
# (`results/predictor_ablation_300steps.jsonl`, one training seed).

# %%
shipped = {e["method"]: e for e in ev["summary"]}["M3G unfiltered"]
full0 = [r for r in ab_rows if r["ablation"] == "full" and r["seed"] == 0]
if full0:
    same = all(abs(np.mean([r[m] for r in full0]) - shipped[m]["mean"]) < 1e-9 for m in ("FGD", "Sync", "Accel"))
    print(f"full, training seed 0 == the shipped model's unfiltered evaluation (FGD, Sync, Accel over 5 seeds): {same}")
short = ablate_predictor.load(RESULTS / "predictor_ablation_300steps.jsonl")
for label, rs in (("300 steps", short), ("1000 steps", full0)):
    if rs:
        print(f"full after {label:>10}: " + ", ".join(f"{m} {np.mean([r[m] for r in rs]):+.3f}" for m in PAIRED))
print("Sync gap per training seed (mean of its 5 generation seeds):")
for name in dict.fromkeys(r["ablation"] for r in ab_rows):
    per = {}
    for r in ab_rows:
        if r["ablation"] == name:
            per.setdefault(r["seed"], []).append(r["Sync gap"])
    print(f"  {name:>14}: " + ", ".join(f"seed {k} {np.mean(v):+.3f}" for k, v in sorted(per.items())))

# %% [markdown]
# *Takeaway:* the check prints False. The ablation no longer reproduces the shipped model bit for bit,
# because the shipped evaluation now reads the face out as expected codes with channel gains and the
# ablation's runs read the face's tokens. FGD's features include the jaw, so FGD differs in the third
# digit (0.764 against 0.760 in the two results files), and Sync and Accel differ in the eighth decimal. The paired columns
# printed for `full` after 1000 steps equal section 5's `M3G unfiltered` row to every printed digit
# (Sync 0.157, gap 0.133, BC excess 0.008, Accel 2.266). At 300 steps the model has
# not yet learnt to follow the speech (its synchrony and gap are near zero, the statue's level):
# a 300-step ablation would compare rows whose paired columns are all at their floor. The per-seed
# lines show how much one row moves between two trained models: read every difference between rows
# against that.
#
# The significance lines, computed from the table: for each row and column with p < 0.05 against
# `full`, which way it goes (for Accel, closer to the data's 1 is better), and the matched-minus-
# mismatched gap test of every row over clips x generation seeds x training seeds. BC is left out
# of the lines: it rewards jitter (section 2), so "higher" is not "better" there.

# %%
from m3g_lite.experiments.ablate_predictor import significant_differences

sig = significant_differences(ab["summary"])  # BC left out: jitter raises it (section 2)
print("\n".join(sig) if sig else "no row differs significantly from the full model on any column")
afull = next(e for e in ab["summary"] if e["ablation"] == "full")
print(f"smallest difference from full that a row with full's spread could show ({afull['n']} training seeds each, "
      "80 % power; FGD x1e-3):", {m: float(f"{afull[m]['detectable'] * scale.get(m, 1.0):.2g}")
                                  for m in ("FGD", "Diversity", "Sync gap", "Accel")})
print()
for t in sorted(ab["gap_tests"], key=lambda t: ROWS.index(t["method"])):
    print(f"{t['method']:>20}: matched - mismatched {t['mean']:+.3f}, {t['positive']}/{t['n']} positive, "
          f"p = {t['p']:.2g}")

# %% [markdown]
# ### 7b. The ablation again, on the 63 held-out clips and with today's read-out
#
# The table above has the two weaknesses section 4b found in section 4's: 4 test clips, and a face
# read-out that is no longer the one generation uses. So every row is trained again with the same
# recipe and scored on all 63 clips of section 4b's held-out corpus, with today's read-out (the
# face's expected codes and channel gains); each trained model is kept (`.cache/ablation_heldout/`),
# so a later change to the read-out re-scores the table in minutes instead of retraining it. Two rows
# are new: `chosen-coarse` and `chosen-coarse+ss` are notebook 06's section 7 question (does the
# finer head do better seeing the token chosen above it, teacher-forced, with or without scheduled
# sampling?), now over training seeds instead of one. The run is the last command of
# `scripts/experiments/evaluate_all.sh`, about 15 minutes of one core per model, and resumes where it stopped;
# the cell prints how far it has got. The floors (ground truth, ridge, statue) are section 4b's rows,
# computed on the same clips. The last line says the smallest difference from `full` that a row with
# `full`'s seed spread could show (80 % power at 5 %; none while `full` has a single seed).

# %%
hab_path = RESULTS / "predictor_ablation_heldout.jsonl"
hab_rows = ablate_predictor.load(hab_path) if hab_path.exists() else []
once = [r for r in (json.loads(line) for line in (RESULTS / "evaluation_heldout.jsonl").read_text().splitlines())
        if r["train_seed"] is None and r["method"] in ("ground truth", "ridge from audio", "training mean pose")
        and r.get("seed", 0) == 0]
hab = ablate_predictor.summarize(hab_rows, baselines=[{**r, "ablation": r["method"], "seed": 0, "gen_seed": 0} for r in once])
hab["summary"].sort(key=lambda e: ROWS.index(e["ablation"]) if e["ablation"] in ROWS else len(ROWS))
seeds_done = {}
for r in hab_rows:
    seeds_done.setdefault(r["ablation"], set()).add(r["seed"])
print(f"{len(hab_rows)} runs on {sorted({r['test_set'] for r in hab_rows}) or 'nothing yet'}")
print("training seeds per row:", {k: sorted(v) for k, v in seeds_done.items()})
print("rows not yet run:", [r for r in ROWS if r not in seeds_done])
print(format_table(hab["summary"], key="ablation"))
print(format_table(hab["summary"], key="ablation", metrics=PAIRED))
sig = significant_differences(hab["summary"])
print("\n".join(sig) if sig else "no row differs significantly from the full model on any column")
hfull = next((e for e in hab["summary"] if e["ablation"] == "full"), None)
if hfull is not None:
    print(f"smallest difference from full that another row with full's spread could show ({hfull['n']} training "
          "seeds each; FGD and MSE x1e-3):",
          {m: None if hfull[m].get("detectable") is None else float(f"{hfull[m]['detectable'] * scale.get(m, 1.0):.2g}")
           for m in ("FGD", "MSE", "Sync gap")})

# %% [markdown]
# *Takeaway:* every predictor row now has three trained models, each generating at 5 seeds on the
# 63 held-out clips (the first lines say so; the tokenizer rows `no-transtcn` and `G=1`..`G=5` need
# the sweep's tokenizers, which this checkout does not keep, so section 7's table is their only
# one). The table holds 90 Welch tests (10 rows x 9 columns) at p < 0.05, so about four or five `*`
# are expected by chance; it marks six (the printed lines list five: BC is left out, jitter raises
# it), and none would pass a Bonferroni bar (0.05 / 90). Read them as leads, with the last line's
# smallest detectable differences beside them:
#
# - **The full-body latent (Eq. 15) is the one switch that moves a paired column:** without it the
#   motion follows its speech about 40 % less (Sync gap 0.066 against `full`'s 0.113, p = 0.005; the
#   ground truth's is 0.072). That is the direction of the paper's Table 3. The 4-clip table could
#   not show it: there its seeds spread from about zero to `full`'s level.
# - **The face does not tell the rows apart:** every row's face MSE is within 0.03 of `full`'s (3.51-3.54
#   x1e-3, under the 0.029 the test can detect), all about 21 % below the statue (4.461) and below
#   the ridge (3.689).
# - **No listening deviation earns its place:** `frame-audio` has the lowest mean FGD but with a spread
#   that hides it, and it is significantly jerkier (Accel 2.87 against 2.45); `band-audio`'s FGD
#   spreads widest (training seed 2 at 0.80, the others 0.23-0.32). `seed-dropout` lowers FGD (0.198 against 0.279,
#   p = 0.011) at no significant cost elsewhere. It is one test of 90, and the 4-clip table showed
#   no such gain, so it is a lead to re-test with more trained models, not a default.
# - **Without separate body latents** the motion is jerkier (Accel 2.71, p = 0.045), as on the 4 clips.
# - **Every trained row follows its speech:** each row's mean Sync gap is at least the ground truth's
#   0.072, except `no-full-body` (0.066); `full`'s is 1.57 times the data's. No row beats the ridge from
#   audio on a paired column (the `full vs ridge` line; ridge Sync gap 0.151).
#
# The two readings of Eq. 16's coarse input are notebook 06's section 7 question, answered there from
# these rows.

# %% [markdown]
# ## 8. What reproduces, what does not, and why
#
# The paper reports M3G ahead of EMAGE on every metric, and each ablation hurting. On our corpus,
# read from the tables above (the printed verdicts, not this prose, are the evidence):
#
# - **M3G vs the single-granular model**: on the 4 test clips (section 4) the single-granular
#   model is ahead of M3G on FGD (0.078 against 0.782, ten times lower), Diversity (4.92 m against
#   4.08 m) and face LVD (1.860 against 1.960), and M3G is ahead on face MSE and on the paired
#   columns of section 5. On 63 new clips with three trained models per row (section 4b) the FGD
#   verdict turns round: M3G is lower at every training seed (0.233 against 0.579 on average),
#   though the difference is below what three seeds can detect, so M3G is "no worse", not "better".
#   Random sets of 4 of those clips rank the shipped pair the other way about 3 times in 10. The
#   4-clip FGD was the sample, not the model. Both tokenizers' round trips have about the same FGD, so
#   the single-granular model's excess is its predictor's. Diversity and LVD stay slightly ahead for the
#   single-granular model there (4.95 m against 4.78 m, not significant; LVD 1.871 against 1.974,
#   `*`), and its face MSE is worse (`*`). On the 63 clips the two have the same Sync gap (0.111),
#   against 0.072 for the data. So on our corpus, at our budget, the paper's Table 1 claim over the
#   single-granular model is not contradicted on FGD and not shown either; it is shown on face MSE.
# - **The floors**: with the face read out as expected codes and its channel gains (notebook 06,
#   section 5a), M3G's face is below both floors. Its MSE is 3.639 against the statue's 4.584 (0.79x)
#   and the ridge's 3.795, and its LVD is 1.960 against 2.179 and 2.147. On the 4 clips each value is a
#   single number that the generation seed does not change. On the 63 clips it holds at each of three
#   training seeds (section 4b: 20.6-21.0 % below the statue, below the ridge every time; without the
#   gains 19.7-20.2 %). The reconstruction is far below all of them (1.775, 1.717), so the rest of the
#   gap is the predictor's, not the tokenizer's. On the body, the ridge has FGD 10.4, next to the
#   statue's 11.0, and M3G is far below both.
# - **Audio dependence**: mismatched audio scores about like matched audio on FGD, BC and Diversity,
#   which cannot see the pairing. The face columns can, and there the mismatched face is worse than
#   the statue (MSE 4.786, LVD 2.564). The paired metrics of section 5 can too: they show M3G's motion
#   following its own speech (the gap test's line for M3G), where the mismatched row's gap is about
#   zero. Whether M3G follows it more tightly than the data does, the 4 test clips cannot say (one
#   clip of four goes the other way). BC excess adds a limit: sampled M3G's stops land on its own onsets more
#   often than on another clip's, but far less than the data's do (0.015 against 0.062). It follows
#   the speech's envelope more than its beats. A ridge regression from the same audio beats it on all
#   three paired speech columns (the `M3G vs ridge` line), as well as on BC.
# - **Smoothness**: decoded as the paper decodes, every row is about twice as jerky as the data, the
#   tokenizer's reconstruction included. The excess is a flicker above the data's frequencies; a
#   low-pass fitted to the training motion's bandwidth (section 5b, a named deviation) brings
#   generated motion to about 1.2-1.3x the data's acceleration without raising the reconstruction
#   error or changing Sync.
# - **Ablations** (section 7; 1000 steps, the training seeds each row has so far, 5 generation
#   seeds each): the significance lines are the evidence, and differences without a `*` are within
#   seed-to-seed noise. The face's two columns are the old read-out (the note before the table) and
#   are not read here. The other columns are 84 tests (14 rows x 6 columns) at p < 0.05, so about
#   four are expected by chance alone: a single `*` is a lead to re-test, not a finding. Six readings,
#   as of this execution (three training seeds for every row). (1) *Without
#   TransTCN* the predictor's motion follows its speech far less: its mean gap is the smallest of all
#   rows, a fifth of `G=4`'s (trained on a tokenizer of the same seed), each of its three seeds below
#   `G=4`'s lowest, and its gap test the weakest (about two thirds of the pairs positive, where every
#   other row has p < 1e-5), while its FGD is no worse: the paper's largest Table 3 effect shows up
#   here on a paired metric, not on FGD. The table's `*` against `full` does not mark it, because
#   `full`'s gap spreads widely over its seeds. (2) *No listening
#   deviation helps the paired columns*: none has a `*` on Sync, Sync gap or BC excess, and their mean
#   gaps sit within 0.004 of `full`'s. `frame-audio` lowers FGD and raises Diversity, both significantly, but makes the
#   motion significantly jerkier (the largest Accel of the four); `generated-seeds` lowers FGD
#   (p just under 0.05) at no cost on any other column, the one lead worth re-testing with more
#   trained models; `seed-dropout`'s FGD cost at two seeds is gone at three. None stays on. (3) *The
#   training seed matters as much as any switch*: `full`'s gap at training seed 0 (the shipped model)
#   is three times its gap at seed 1, with seed 2 in between, so a claim about "the model" needs
#   several trained models, which is why the unit of every test here is the trained model. (4)
#   *Table 3's other switches* (three training seeds each): without the text path or without separate
#   body latents the motion is significantly jerkier (Accel `*`); no switch changes FGD or a paired
#   column significantly. `no-full-body` has the smallest mean gap of the four, but its seeds spread
#   from about zero to `full`'s level, so it is not a test. The FGD leads that `no-text` and
#   `no-full-body` showed at one training seed did not survive two. Apart from TransTCN's effect on the
#   paired metric and the two Accel costs, the paper's Table 3 effects are not shown at this count of
#   trained models. (5) *Table 2's generation half* (the `G=` rows, three training seeds each):
#   every count's motion follows its speech (every gap test p < 1e-10). The two kinds of column disagree
#   about the number of granularities. On FGD one granularity (the single-granular tokenizer) is best,
#   the only `G=` row significantly below `full`, with significantly more Diversity too, and `G=4` has
#   the highest FGD of the `G=` rows. On the paired gap the order turns round:
#   one and two granularities have the smallest gaps, three, four and five the largest, about level
#   with each other. `G=2` is the jerkiest row of the table (Accel `*`), although it has the one significant
#   BC excess; `G=3` is significantly jerkier than `full` too. The paper's peak at G = 4 is not shown:
#   fewer granularities match the data's distribution better, more follow the speech better, at these
#   counts of trained models. (6) *The learned floor* (the `full vs ridge` line): `full` beats the
#   ridge from audio on FGD and Diversity but not on any paired column. No trained row reaches the
#   ridge's Sync (0.181; rows 0.057-0.129), Sync gap (0.140; the highest row, `G=5`, 0.112) or BC
#   excess (0.136; rows at most 0.016), nor its Accel (1.618; rows 2.29-3.94, decoded without the
#   low-pass). The line also flags BC, and it flags face MSE and LVD, which are the old read-out.
# - **BC** ranks jerky motion high; it cannot be read as "better" on its own.
#
# Why our numbers can differ from the paper's: 8.6 minutes of synthetic speech and motion instead
# of hours of motion capture; small models trained minutes on a CPU; our own FGD network; face
# metrics on parameters; few training seeds. What would settle it: the same commands on BEAT2 with a GPU
# (README, "Real BEAT2"), 5 seeds, and EMAGE's evaluation network.
#
# ## Summary
# - Five metrics, each with its unit and scaling printed: FGD (our network only), BC (rewards
#   jitter), Diversity, face MSE and LVD (parameters, not vertices).
# - Baselines turn numbers into meaning: the reconstruction is the ceiling; the training-mean pose
#   (a statue), random tokens and the ridge from audio (a linear model of the audio the predictor
#   reads, the learned floor) are the floors; mismatched audio means something only next to a paired
#   metric.
# - On the tables of sections 4 and 5, M3G's face, read out as expected codes, is below the statue and
#   the ridge (MSE 3.639 against 4.584 and 3.795). On those 4 clips its FGD is ten times the
#   single-granular model's (0.782 against 0.078), but that is the sample: on 63 new clips and three
#   training seeds (section 4b) M3G's FGD is the lower at every seed, and 4 random clips rank the two
#   the wrong way about 3 times in 10. An evaluation needs enough clips, and several trained models,
#   before its differences mean anything; each column's smallest detectable difference says how much.
#   The `M3G vs ridge` line marks M3G not better than the ridge on BC, Sync, Sync gap and BC excess.
# - Paired metrics (synchrony of joint speed with the speech's onsets, its shift test, retrieval and
#   the matched-minus-mismatched gap) see what the five cannot: whether a motion belongs to its audio.
# - Jerkiness has a frequency: the decoded motion's excess acceleration is a flicker above the data's
#   bandwidth, and a low-pass after the decoder whose width is fitted on training clips removes it
#   without changing a token (section 5b).
# - The tables load from scripts that can be rerun; every claim in this notebook is printed from
#   them.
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
# 1. **Build · Diversity by hand.** Write `my_diversity(motion)`: the L1 diversity of one clip in
#    metres as section 3 defines it (how far, on average, the body's joints are from the clip's mean
#    pose, with the root's own motion removed), as `metrics.diversity` computes it. What should a
#    clip that stands still score?
# 2. **Build · BC's score for one joint.** Write `beat_score(onsets, beats, sigma)`: section 2's score
#    of one joint's motion beats against the audio onsets (both in seconds).
# 3. **Predict · What does noise do to BC?** In section 2, before the noisy clip's BC.
# 4. **Investigate · As smooth as the data.** Section 5b blurs the decoded motion along time
#    (`decode_sigma`). Find the width at which the shipped model's generated wrists are as smooth as
#    the ground truth's: mean acceleration within 10 % of the data's over the test clips. The check
#    generates at your width and prints what it costs in speed and synchrony.
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** Why must FGD use the same feature network to compare two papers' numbers, and what would
#   you need to compare ours with the paper's?
# - **Q2.** Recompute the shift curve of section 2 with sigma 0.1 s instead of 0.3 s. What do you
#   expect for aligned against shifted audio, and for jittery motion's score?
# - **Q3.** The docstring of `m3g_lite/pairing.py` lists three attempts at a BC that jitter does not
#   raise, which failed before `bc_excess`, with their numbers. From the onset rate printed in section 2,
#   why could they not work? And can `bc_excess` be fooled: what does it assume about the audio's own
#   structure at 2-4 s?
# - **Q4.** After exercise 4: the width that makes the wrists as smooth as the data also leaves them
#   slower than the data's. Why does a blur that matches the data's smoothness still cost speed?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** FGD is a Frechet distance between Gaussians fitted to *features*, so its value depends on the
#    feature space: another network (other weights, another width, another training set) gives other
#    means, covariances and scales, and the numbers are not comparable even for the same motion. To
#    compare ours with the paper's you need its feature network (BEAT2's pretrained motion
#    autoencoder), the same test clips (BEAT2's split, the same speakers), the same motion
#    representation and frame rate, and the same window length.
#
# **Q2.** A narrower Gaussian rewards only beats very close to an onset, so aligned audio keeps more of
#    its score than shifted audio does: the separation should improve, at the price of a noisier score
#    (fewer onsets count). Jittery motion has a beat almost everywhere, so even a narrow window finds
#    one near most onsets: its score falls less than smooth motion's, and the narrow window does not
#    cure BC's bias for jitter; only a measure against shifted audio (the excess) does.
#
# **Q3.** Onsets come about five times a second (5.2 per s on the clip of section 2), and BC's
#    Gaussian is 0.3 s wide, so nearly every instant is near some onset: any filter or prominence rule
#    that still leaves a few beats per second scores high, aligned or not, and a reverse score (beats
#    near onsets) is high for the same reason.
#    `bc_excess` compares against the *same* audio shifted by 2-4 s, so it assumes the audio's onsets at
#    2-4 s shifts are unrelated to those at 0. Speech with a steady rhythm (a chant, a metronome, a
#    speaker who stresses every half second) breaks that: a motion that beats at the rhythm's period
#    scores as high against the shifted audio as against its own, so its excess says nothing.
#
# **Q4.** A Gaussian blur removes fast changes, but the generated motion's extra acceleration is not
#    only jitter on top of the right movement: part of the generated speed *is* those fast changes
#    (token jumps), so removing them removes speed too. The data's speed comes from slower, larger
#    movements that the model under-produces; no filter can add them. Smoothness and speed matching
#    the data at once would need the tokens themselves to change (notebook 06's exercise 4, and Q3 there).

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Diversity by hand.**

# %%
from m3g_lite.course import checks

# SOLUTION: return the clip's L1 diversity in metres, as metrics.diversity computes it
def my_diversity(motion):
    """L1div of one clip, metres."""
    j = motion.joints()
    j = j - j[:, :1]  # root-relative
    return np.abs(j - j.mean(axis=0)).sum(axis=(1, 2)).mean()
# END SOLUTION

checks.diversity(my_diversity)

# %% [markdown]
# **Exercise 2 · Build · BC's score for one joint.**

# %%
from m3g_lite.course import checks

# SOLUTION: return the mean, over the onsets, of the Gaussian score of the distance to the nearest beat
def beat_score(onsets, beats, sigma=0.3):
    """Mean over audio onsets of exp(-d^2 / (2 sigma^2)), d = seconds to the nearest motion beat."""
    d = np.abs(onsets[:, None] - beats[None]).min(axis=1)
    return np.exp(-d ** 2 / (2 * sigma ** 2)).mean()
# END SOLUTION

checks.beat_score(beat_score)

# %% [markdown]
# **Exercise 4 · Investigate · As smooth as the data.** The check generates all four test clips with
# the width you give it (about 10 s a call): measure a few widths with it, quietly.

# %%
from m3g_lite.course import outcomes


# SOLUTION: return the decode_sigma (frames) at which the generated wrist acceleration is within 10 % of the ground truth's
def my_sigma():
    """-> a filter width in frames, found by measuring."""
    # Acceleration falls as the Gaussian widens (section 5b's rows): widen it from the paper's decoding
    # (0) until the generated wrists are within 10 % of the data's, measuring each width with the check.
    for s in (0.0, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0):
        if outcomes.smooth_as_data(s, quiet=True):
            return s
    return None
# END SOLUTION

outcomes.smooth_as_data(my_sigma())
