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
# # 01 · Motion as data
#
# **Learning goals**
# - read a BEAT2 motion file and know what every array in it means;
# - see why networks get rotations as Rot6D rather than axis-angle;
# - turn rotations into joint positions with forward kinematics, and split the body into the
#   four parts M3G tokenizes separately;
# - compute foot contacts, and put audio onsets, amplitude and words under the motion.
#
# **Modules explained:** `m3g_lite.motion` (the clip and its feature vector), `m3g_lite.rotations`,
# `m3g_lite.skeleton` (joints, parents, parts, forward kinematics), `m3g_lite.audio`,
# `m3g_lite.text`, `m3g_lite.data` (BEAT2 folders), `m3g_lite.viz` / `m3g_lite.render` / `m3g_lite.view3d` (pictures).
#
# The data are the course corpus in `data_samples/`: synthesized speech and procedurally generated
# gestures in exactly the BEAT2 layout (its card, `data_samples/README.md`, says how it was made).
# Everything here works unchanged on a real BEAT2 download.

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

import numpy as np
import matplotlib.pyplot as plt
from pathlib import Path

DATA = Path("../data_samples")

# %% [markdown]
# ## 1. A BEAT2 clip on disk
#
# A BEAT2 language folder holds `smplxflame_30/<id>.npz` (motion), `wave16k/<id>.wav` (speech at
# 16 kHz), `textgrid/<id>.TextGrid` (word timings) and `train_test_split.csv`. The id reads
# `{speaker}_{name}_{type}_{start}_{end}`. Let us open one motion file with plain NumPy first.

# %%
from m3g_lite.data import Beat2Folder

folder = Beat2Folder(DATA)
clip_id = folder.ids("test")[0]
paths = folder.paths(clip_id)
print("clip:", clip_id)
with np.load(paths.npz) as z:
    for key in z.files:
        print(f"{key:17s} {str(z[key].dtype):8s} {z[key].shape}")

# %% [markdown]
# - `poses` (T, 165): 55 joints x 3 numbers, each joint's rotation **relative to its parent**, as an
#   axis-angle vector (the direction is the axis, the length the angle in radians);
# - `trans` (T, 3): where the pelvis is, in metres, y up;
# - `expressions` (T, 100): FLAME face coefficients; `betas` (300,): body shape; 30 frames per second.
#
# `Motion.load` reads the same file, checks every field (shapes, finite values, the frame rate) and
# unpacks the joints. Bad files fail with a message naming the file, the field and what was expected:

# %%
from m3g_lite.motion import Motion

motion = Motion.load(paths.npz)
print(f"{len(motion)} frames, {motion.duration:.1f} s, poses {motion.poses.shape}")
try:
    Motion(np.zeros((10, 54, 3)), np.zeros((10, 100)), np.zeros((10, 3)))
except m3g_lite.DataError as e:
    print("DataError:", e)

# %% [markdown]
# ## 2. Axis-angle or Rot6D?
#
# Axis-angle is compact but not continuous: turning a joint steadily about one axis, the vector
# grows to length π and then **jumps** to the opposite side (a rotation by π + ε is a rotation by
# π − ε about the reversed axis). A network that must output that jump has to learn a
# discontinuous function. Zhou et al. (CVPR 2019) showed that any representation in fewer than 5
# dimensions has such jumps, and proposed 6 numbers: two rows of the rotation matrix, turned back
# into a matrix by Gram-Schmidt. M3G feeds all 55 joints to its tokenizer as Rot6D.
#
# m3g_lite stores the first two **rows** (the convention of pytorch3d and EMAGE's evaluators).

# %%
from m3g_lite import rotations as R

angle = np.linspace(0, 2 * np.pi, 200)
axis = np.array([0.0, 0.6, 0.8])
aa = R.matrix_to_axis_angle(R.axis_angle_to_matrix(angle[:, None] * axis))  # what a file would store
d6 = R.axis_angle_to_rot6d(angle[:, None] * axis)

fig, axes = plt.subplots(1, 2, figsize=(9, 3), sharex=True)
axes[0].plot(angle, aa)
axes[0].set(title="axis-angle (3 numbers)", xlabel="true rotation angle (rad)", ylabel="value")
axes[1].plot(angle, d6)
axes[1].set(title="Rot6D (6 numbers)", xlabel="true rotation angle (rad)")
plt.tight_layout()
plt.show()
jump_aa = np.abs(np.diff(aa, axis=0)).max()
jump_6d = np.abs(np.diff(d6, axis=0)).max()
print(f"largest step between neighbouring samples: axis-angle {jump_aa:.3f}, Rot6D {jump_6d:.3f}")

# %% [markdown]
# *Takeaway:* at angle π the axis-angle curves jump (a step over 1.5 where neighbouring samples are
# 0.03 rad apart), while Rot6D moves smoothly all the way round.

# %% [markdown]
# ## 3. Forward kinematics and the skeleton
#
# Rotations are local, so to know where the wrist is we walk the tree from the pelvis:
# `G_j = G_parent · R_j` and `p_j = p_parent + G_parent · (rest_j − rest_parent)`. m3g_lite uses
# a rest skeleton of its own (human proportions in metres, T-pose, y up, facing +z, the
# character's left = +x) because the SMPL-X body model is licensed. Bone lengths are close to
# SMPL-X's, rotations exact; `skeleton.rest_joints_from_smplx(model_file, betas)` swaps in a real
# body if you have the model.

# %%
from m3g_lite import skeleton as S

joints = motion.joints()  # (T, 55, 3) metres
lengths = S.bone_lengths(joints)
print("joints:", joints.shape, "| bone length spread over the clip (m):", float(np.ptp(lengths, axis=0).max().round(9)))
for part, idx in S.PARTS.items():
    print(f"{part:6s} {len(idx):2d} joints: {', '.join(S.JOINT_NAMES[j] for j in idx[:4])}{', ...' if len(idx) > 4 else ''}")

# %% [markdown]
# The bone lengths never change: FK only rotates bones. The four parts are the ones EMAGE splits
# and M3G follows; each later gets a tokenizer of its own (the eyes belong to none).

# %%
from m3g_lite.viz import skeleton_frames_matplotlib

fig = skeleton_frames_matplotlib(motion, frames=np.linspace(0, len(motion) - 1, 5).astype(int))
plt.show()

# %% [markdown]
# *Takeaway:* five moments of the clip, bones coloured by part: the arms move most, the legs
# barely (a speaker standing), and the hands change shape with the gestures.

# %% [markdown]
# ## 4. The feature vector of the paper
#
# M3G's input per frame is `55 × 6 + 100 + 4 + 3 = 437` numbers: Rot6D of every joint, the
# expressions, four foot-contact labels and the translation. The parts take slices of it:
# upper 13 × 6 = 78, hands 30 × 6 = 180, lower 9 × 6 + 3 + 4 = 61 and face 6 + 100 = 106.
# Which part carries the translation is a choice the paper leaves open; m3g_lite gives it,
# with the contacts, to the lower body, as EMAGE does.

# %%
features = motion.to_features()
parts = motion.parts()
print("features", features.shape, {name: x.shape[1] for name, x in parts.items()})
back = Motion.from_features(features)
err = np.abs(R.axis_angle_to_matrix(back.poses) - R.axis_angle_to_matrix(motion.poses)).max()
print(f"round trip through features: largest rotation-matrix entry error {err:.0e} (float32 rounding)")

# %% [markdown]
# ## 5. Foot contacts
#
# A foot is in contact where its ankle or toe joint moves less than 1 cm to the next frame (at
# 30 fps, EMAGE's threshold). The labels are derived from FK, so they are only as good as the skeleton:
# with m3g_lite's bones they match SMPL-X's to a few millimetres of motion.
#
# **Exercise 3 · Predict · How often is a foot planted?** This speaker stands and talks. In what
# percentage of the frames is the left ankle planted? Write your number into `my_prediction` before
# you run the cell after the next one.

# %%
from m3g_lite.course import predict

predict.ask("contact", "the percentage of this clip's frames in which the left ankle is planted", lo=0, hi=100)
my_prediction = None  # your number, before you run the next cell

# %%
contacts = motion.foot_contacts()
t = np.arange(len(motion)) / motion.fps
fig, ax = plt.subplots(figsize=(9, 2.2))
for k, name in enumerate(["L ankle", "R ankle", "L foot", "R foot"]):
    ax.fill_between(t, k, k + 0.8 * contacts[:, k], step="post", label=name)
ax.set(yticks=np.arange(4) + 0.4, yticklabels=["L ankle", "R ankle", "L foot", "R foot"], xlabel="time (s)",
       title="foot contact (filled = planted)")
plt.tight_layout()
plt.show()
print("fraction of frames in contact per joint:", contacts.mean(0).round(3))
predict.reveal("contact", my_prediction, measured=round(100 * float(contacts[:, 0].mean()), 1))

# %% [markdown]
# *Takeaway:* the feet are planted almost all the time; the gaps are the few steps and weight
# shifts of the speaker. (Real BEAT2 speakers: 86% of frames in contact.)

# %% [markdown]
# ## 6. Audio and words under the motion
#
# M3G listens to two audio features per motion frame (Eq. 8's rhythmic features): the **onset
# strength** (how suddenly the sound changes: syllables, stressed beats) and the **amplitude**.
# `audio.frame_features` computes both with librosa and returns exactly one row per 30 fps frame.
# The transcript comes from the TextGrid's word tier.

# %%
from m3g_lite import audio, textgrid

samples, sr = audio.load_audio(paths.wav)
feats = audio.frame_features(samples, sr=sr)
tiers = textgrid.read_textgrid(paths.textgrid)
words = [w for w in tiers["words"] if w[2].strip()]
print(f"audio {len(samples) / sr:.2f} s at {sr} Hz -> features {feats.shape}; motion {len(motion)} frames")
print("tiers:", list(tiers), "| first words:", " ".join(w[2] for w in words[:8]))

# %%
from m3g_lite.viz import plot_speed_audio

fig = plot_speed_audio(motion.slice(0, 300), audio=(samples[: 10 * sr], sr), words=[w for w in words if w[0] < 10])
plt.show()

# %% [markdown]
# *Takeaway:* the wrist speeds up and slows down with the syllables: motion beats (speed minima)
# tend to sit near audio onsets, and bigger movements come with stressed words. That co-timing is
# what the token predictor must learn, and what the BC metric (notebook 07) measures.

# %% [markdown]
# ## 7. The clip in 3D
#
# The skeleton rendered with pyvista (offscreen, through EGL) or, where VTK cannot render, with
# matplotlib. The animation plays with the audio.

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.render import show_animation

show_animation(motion.slice(0, 150), audio=paths.wav, every=2)

# %% [markdown]
# ## 8. Scrub through it yourself
#
# The frame scrubber: drag the slider (or press play) to step through the clip; the cursor on the
# waveform marks the current frame. (Widgets need a live kernel: in a static page you see nothing.)

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.widgets import scrubber

scrubber(motion.slice(0, 150), audio=paths.wav)

# %% [markdown]
# ## 9. Turn it around
#
# A rendered frame hides what is behind the body: is the left hand in front of the chest or beside
# it? `view3d.show_pose` puts one pose in a 3D view you can turn. In JupyterLab (`make lab`) it is
# live: drag to orbit, scroll to zoom (pyvista's trame backend, chosen by the setup call: the scene
# stays in the kernel, which renders each view and sends it to the page). Under the tests and on the
# course site, where no kernel answers, the same call shows a picture of the same scene.

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.view3d import show_pose

show_pose(motion, frame=90)

# %% [markdown]
# *Takeaway:* frame 90 from the front, as the animation shows it. Drag it to the side (in
# JupyterLab) and the depth that a single camera flattens comes back: how far the hands are in front
# of the torso is exactly what the hands' 180 feature channels have to encode.

# %% [markdown]
# ## Summary
# - A BEAT2 clip is local joint rotations (axis-angle), translation, expressions and body shape at
#   30 fps; `Motion` loads, checks and saves it with the exact keys and dtypes.
# - Rot6D is continuous where axis-angle jumps: networks read and write Rot6D.
# - Forward kinematics gives positions; bone lengths stay fixed; the body splits into upper,
#   hands, lower and face.
# - Foot contacts come from FK; audio onsets, amplitude and words align frame by frame.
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
# 1. **Build · Rot6D by hand.** Write `my_rot6d_to_matrix(d6)`: six numbers per rotation in, the
#    rotation matrix that `rotations.rot6d_to_matrix` would give out, also for six numbers that are
#    not two orthonormal rows (a network's raw output). Section 2 says which two rows they are.
# 2. **Build · Foot contacts.** Write `my_foot_contacts(joints, threshold)`: joint positions in, one
#    0/1 label per frame for each of the four foot joints, as section 5 defines a planted foot.
# 3. **Predict · How often is a foot planted?** In section 5, before the contact plot.
# 4. **Investigate · Repair a broken export.** `outcomes.broken_clip()` is one of the corpus's test clips
#    as a careless export left it: two things are wrong with it, and nothing says which. Find them with
#    what this notebook measures (durations, forward kinematics, speeds, contacts) and return the
#    repaired clip. The check compares it with the original, joint by joint.
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** Rotate the right elbow (joint 19) by 0.5 rad about x and then by 0.5 rad about z by
#   multiplying matrices, and compare with *adding* the two axis-angle vectors
#   (`rotations.geodesic_distance`). Why do the corpus generator's docs insist on composing, never adding?
# - **Q2.** With a contact threshold of 0.5 cm or 2 cm instead of 1 cm, how does the fraction of planted
#   frames change? Which threshold would you trust for a speaker who sways?
# - **Q3.** The paper's feature vector carries both the rotations and the foot contacts, although the
#   contacts follow from the rotations. Why might a generator still want them?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** Two rotations compose by multiplying their matrices, R_z R_x; adding axis-angle vectors is a
# different rotation whenever the axes differ (rotations do not commute, vector sums do). For two
# 0.5 rad turns about perpendicular axes the two results differ by 0.12 rad (7 degrees), and the
# error grows with the angles. The generator layers many small rotations (rest posture, gesture,
# beat, sway) on each joint, so adding them would bend joints in directions no motion asked for.
#
# **Q2.** A lower threshold marks fewer frames as planted (the feet of a standing speaker still drift by
# millimetres), a higher one marks more, including slow slides. For a speaker who sways the 2 cm
# threshold calls a sliding foot planted; 1 cm (EMAGE's) separates a planted foot from a shifting one
# at 30 fps, and 0.5 cm flickers on mocap noise. Look at the contact plot at each threshold: the right
# one gives long runs with clean gaps where the speaker steps.
#
# **Q3.** The contacts follow from the *true* rotations, but a generator outputs approximate ones: a
#    foot that should be planted slides a little. Predicting the contact as its own channel gives a
#    clean 0/1 signal that is easy to learn and that a post-process can enforce (pin the foot where the
#    contact says so, the usual cure for foot skating); and as a loss target it makes planted feet
#    matter, which a mean rotation error over 55 joints barely notices.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Rot6D by hand.**

# %%
from m3g_lite.course import checks

# SOLUTION: return the rotation matrices whose first two rows the six numbers give, made orthonormal as the library does
def my_rot6d_to_matrix(d6):
    """(..., 6) numpy -> (..., 3, 3): the 6 numbers are the first two rows of the matrix."""
    d6 = np.asarray(d6, dtype=np.float64)
    r1 = d6[..., :3] / np.linalg.norm(d6[..., :3], axis=-1, keepdims=True)
    b = d6[..., 3:] - (r1 * d6[..., 3:]).sum(-1, keepdims=True) * r1  # Gram-Schmidt
    r2 = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.stack([r1, r2, np.cross(r1, r2)], axis=-2)  # rows
# END SOLUTION

checks.rot6d_to_matrix(my_rot6d_to_matrix)

# %% [markdown]
# **Exercise 2 · Build · Foot contacts.**

# %%
from m3g_lite.course import checks

# SOLUTION: return a (T, 4) array of 0/1 labels, 1 where that foot joint is planted (section 5's definition)
def my_foot_contacts(joints, threshold=0.01):
    """(T, 55, 3) metres -> (T, 4) float32 in {0, 1} (L ankle, R ankle, L foot, R foot)."""
    feet = joints[:, [7, 8, 10, 11]]  # (T, 4, 3)
    step = np.linalg.norm(feet[1:] - feet[:-1], axis=-1)  # (T-1, 4) metres per frame
    contact = (step < threshold).astype(np.float32)
    return np.concatenate([contact, contact[-1:]], axis=0)
# END SOLUTION

checks.foot_contacts(my_foot_contacts)

# %% [markdown]
# **Exercise 4 · Investigate · Repair a broken export.** Start by measuring the broken clip as sections
# 1-5 measured a good one; the check's hints point at the measurement that shows what is wrong.

# %%
import dataclasses

from m3g_lite.course import outcomes

broken = outcomes.broken_clip()
print(f"{len(broken)} frames ({broken.duration:.1f} s); pelvis path {np.ptp(broken.trans, axis=0).round(2)} (trans units)")


# SOLUTION: return a Motion that is the original clip: measure the broken one until you know what the export did
def my_repair(broken):
    """A Motion with two defects -> the clip as it was recorded."""
    # The speech lasts half as long as the motion, and every frame equals the next: each frame was written
    # twice. The pelvis travels metres where a speaker standing and talking moves centimetres: trans is in cm.
    return dataclasses.replace(broken, poses=broken.poses[::2], expressions=broken.expressions[::2],
                               trans=broken.trans[::2] / 100.0)
# END SOLUTION

outcomes.clip_repaired(my_repair(broken))
