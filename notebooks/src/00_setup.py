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
# # 00 · Setting up the course
#
# **Learning goals**
# - check that your environment has what every later notebook needs;
# - know the one setup call that opens every notebook, and why it fixes the thread count;
# - know how to fix what is missing.
#
# **Modules used:** `m3g_lite.doctor` (the checks), `m3g_lite.runtime` (the setup call).
#
# If you got here with `make lab`, everything below should say `OK`. Each check that fails
# prints the command that fixes it.

# %% [markdown]
# ## The setup call
#
# Every notebook starts with `m3g_lite.setup()`. It seeds Python, NumPy and torch, fixes torch's
# thread count, and picks headless rendering settings when it runs under the test suite.
# Why the thread count? On a CPU, torch splits sums across threads, and floating-point addition is
# not associative: with 1 thread and with 2 threads the same training run differs in the seventh
# digit, and after a thousand steps in the third. At a fixed thread count runs are bitwise
# reproducible, so the numbers printed in these notebooks are the numbers you will get.

# %%
import m3g_lite

rt = m3g_lite.setup(seed=0, threads=2)
print(rt)

# %% [markdown]
# ## The checks
#
# `run_checks()` looks at the Python version, the pinned packages, librosa's JIT cache (the first
# librosa call compiles code for ~30 s; `make lab` does it once and caches it under `.cache/`),
# ffmpeg (for MP4 files with sound), the course corpus in `data_samples/`, and 3D rendering.
#
# The rendering check runs VTK **in a separate process**: on a machine without OpenGL, VTK does
# not raise an error, it crashes the process. A crash in a child process is a message; a crash in
# this kernel would end the notebook.

# %%
from m3g_lite.doctor import report, run_checks

checks = run_checks()
print(report(checks))

# %% [markdown]
# ## What to do when a check fails
#
# | check | fix |
# |---|---|
# | python 3.11 | install Python 3.11; `make lab` builds `.venv` with it |
# | a package | `make lab` (installs `requirements.txt` with `constraints.txt` into `.venv`) |
# | JIT cache | `make lab` warms it; otherwise the first librosa call is slow, nothing more |
# | ffmpeg | `apt-get install ffmpeg`; GIF animations work without it |
# | corpus | use a clone of the course repository; `python -m m3g_lite make-samples` regenerates it |
# | 3D rendering | `apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri`; until then renders use matplotlib |
#
# The same checks run from a terminal: `python -m m3g_lite doctor`.

# %% [markdown]
# ## A first picture
#
# A quick end-to-end test of the plotting stack: the course's own rest skeleton (T-pose, y up,
# facing +z), drawn with matplotlib. Notebook 01 explains what you see.

# %%
import matplotlib.pyplot as plt
from m3g_lite.motion import Motion
from m3g_lite.viz import plot_pose

fig = plt.figure(figsize=(4, 4))
ax = fig.add_subplot(projection="3d")
plot_pose(ax, Motion.rest(1).joints()[0])
ax.set_title("m3g_lite's rest skeleton (55 joints)")
plt.show()

# %% [markdown]
# *Takeaway:* if you see an upright figure with arms out to the sides, plotting works and the
# library imports. The arms point sideways because SMPL-X's rest pose is a T-pose.
#
# ## Summary
# - `m3g_lite.setup()` opens every notebook: seeds, 2 threads, headless settings under tests.
# - `python -m m3g_lite doctor` (or this notebook) tells you what is missing and how to fix it.
#
# ## Exercises
# 1. Run `m3g_lite.setup(threads=1)` and then notebook 02's training cell: which printed digits change?
# 2. From a terminal, run `python -m m3g_lite doctor --json` and find the rendering check in its output.
