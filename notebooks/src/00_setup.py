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
# **Modules used:** `m3g_lite.course.doctor` (the checks), `m3g_lite.runtime` (the setup call).
#
# If you got here with `make lab` or `python -m m3g_lite lab`, the course's checks below all say `OK`.
# Each check that fails prints the command that fixes it on your system (Linux, macOS or Windows).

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
# The doctor runs two kinds of check.
#
# - **The course's checks**: the Python version (3.11, 3.12 or 3.13), the pinned packages, and the
#   course corpus in `data_samples/`. The set-up guarantees them: every course environment passes
#   them, on any machine. The first cell prints only their verdicts, text that is the same
#   everywhere; `python -m m3g_lite doctor` prints the versions themselves.
# - **The machine's checks**: librosa's JIT cache (the first librosa call compiles code for ~30 s;
#   `make lab` or `python -m m3g_lite doctor --warm` does it once and keeps it under `.cache/`),
#   ffmpeg (for MP4 files with sound), the speech tools flite and espeak-ng (only to regenerate the
#   corpus), the test tools pytest and nbval (only to run the tests), and 3D rendering. They depend
#   on what this machine has installed, not on the course, and the course runs without each of
#   them: slower the first time, GIFs instead of MP4s, the committed corpus, no tests, matplotlib
#   instead of VTK. The second cell prints them. Its stored output is from whichever machine ran
#   this notebook last, so the tests do not compare it (the cell's `NBVAL_IGNORE_OUTPUT` line says
#   why); yours shows your machine.
#
# The rendering check runs VTK **in a separate process**: on a machine without OpenGL, VTK does
# not raise an error, it crashes the process. A crash in a child process is a message; a crash in
# this kernel would end the notebook.

# %%
from m3g_lite.course.doctor import report, run_checks

checks = run_checks()
# The course's checks only (part="course"): each passing one prints its verdict, never a version,
# a path or the state of a cache, so this output is the same on every course environment.
print(report(checks, part="course"))

# %%
# NBVAL_IGNORE_OUTPUT
# (what this machine has installed, not the course: a cache, system tools, OpenGL)
print(report(checks, part="machine"))

# %% [markdown]
# ## What to do when a check fails
#
# | check | fix |
# |---|---|
# | python | install Python 3.11, 3.12 or 3.13; `make lab` builds `.venv` with it (without make: the README's "Set-up without make") |
# | a package | `make lab` (installs `requirements.txt` with `constraints.txt` into `.venv`); without make: `python -m pip install -e ".[course]" -c constraints.txt` |
# | corpus | use a clone of the course repository; `python -m m3g_lite make-samples` regenerates it |
# | JIT cache | `python -m m3g_lite doctor --warm` (or `make lab`) warms it; otherwise the first librosa call is slow, nothing more |
# | ffmpeg | Debian/Ubuntu `apt-get install ffmpeg`, macOS `brew install ffmpeg`; on Windows imageio-ffmpeg's bundled binary is enough (or `winget install ffmpeg`); GIF animations work without it |
# | speech tools | only to regenerate the corpus and for the tests that do: `apt-get install flite espeak-ng` / `brew install flite espeak-ng` |
# | test tools | only to run the tests: `make test` installs them; without make: `python -m pip install -e ".[course,test]" -c constraints.txt` |
# | 3D rendering | Linux: `apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri`; macOS and Windows: VTK uses the system's OpenGL; until it works, renders use matplotlib |
#
# The same checks run from a terminal: `python -m m3g_lite doctor`. Its exit code is 1 only when a
# course check fails.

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
