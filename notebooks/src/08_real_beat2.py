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
# # 08 · The same commands on the real BEAT2, on a GPU
#
# **Learning goals**
# - point every verb of the course at a downloaded BEAT2 folder: check it, train the tokenizers and
#   the predictor on speaker 2 (the paper's setting), evaluate, generate;
# - know what changes on a GPU and with several GPUs (`torchrun`), and which numbers become
#   comparable with the paper's.
#
# **Modules explained:** none new: `m3g_lite.data` (`Beat2Folder`), the verbs of
# `python -m m3g_lite` (`info`, `train-tokenizer`, `train-predictor`, `evaluate`, `generate`), and
# `m3g_lite.train`'s device and DistributedDataParallel support.
#
# BEAT2 is licensed and is not in this repository. Download it yourself (the PantoMatrix project's
# page, `beat_english_v2.0.0`), then set `M3G_BEAT2` to that folder, the one holding
# `smplxflame_30/`, `wave16k/`, `textgrid/` and `train_test_split.csv`. **Every cell below skips
# itself with a message when BEAT2 is absent**, so this notebook runs (and passes the tests) on
# any machine.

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

import os
import shlex
import subprocess
import sys
from pathlib import Path

HAVE = bool(os.environ.get("M3G_BEAT2")) and (Path(os.environ["M3G_BEAT2"]) / "smplxflame_30").is_dir()
BEAT2 = Path(os.environ["M3G_BEAT2"]) if HAVE else Path("$M3G_BEAT2")  # the placeholder shows in skipped commands
OUT = Path("../runs/beat2")  # gitignored: checkpoints and results of your own runs
SPEAKER = "2"  # the paper trains and tests on BEAT2-Standard speaker 2 (85 / 7.5 / 7.5 % split)


def run(cmd: str, long: bool = False) -> None:
    """Run a course verb, or say why not. ``long``: print the command only (run it in a terminal)."""
    if not HAVE:
        print(f"skipped (no BEAT2: set M3G_BEAT2 to your beat_english_v2.0.0 folder): {cmd}")
        return
    if long:
        print("run in a terminal (hours on a GPU):\n  " + cmd)
        return
    print("$ " + cmd)
    subprocess.run([sys.executable, "-m", "m3g_lite", *shlex.split(cmd)], check=True)


# %%
# NBVAL_IGNORE_OUTPUT
import torch

print("BEAT2 folder:", BEAT2 if HAVE else "not found")
print("CUDA available:", torch.cuda.is_available(), "| GPUs:", torch.cuda.device_count())

# %% [markdown]
# ## 1. Check the download
#
# `info` summarises a BEAT2-layout folder and lists problems without stopping at the first (a
# missing wav, a TextGrid of the wrong length, motion at another frame rate).

# %%
run(f"info {BEAT2}")

# %% [markdown]
# ## 2. Stage 1: the tokenizers, on speaker 2
#
# The same verb as notebook 03/04 used on the corpus, with `--speakers 2` and `--device cuda`
# (the default `auto` picks the GPU when there is one). The shipped small widths are for laptops;
# on a GPU, widen them by editing `part_config` in `m3g_lite/tokenizer.py` (hidden 40 -> 256 and
# latent 64 -> 256 bring it to EMAGE's size) and train longer. BEAT2 speaker 2 is about an
# hour of motion, 70 times the corpus.
#
# Training time: **not measured by this project** (no GPU was available to it). For orientation,
# EMAGE reports about 8 hours on one RTX 3090 for its whole pipeline (Liu et al., CVPR 2024); our
# CPU figures (README, "Shipped checkpoints") scale with the number of windows.

# %%
run(f"train-tokenizer --data {BEAT2} --speakers {SPEAKER} --variant mgvqvae --granularities 4 "
    f"--steps 50000 --batch-size 64 --device auto -o {OUT}/tokenizer_mgvqvae.pt", long=True)
run(f"train-tokenizer --data {BEAT2} --speakers {SPEAKER} --variant vqvae "
    f"--steps 50000 --batch-size 64 --device auto -o {OUT}/tokenizer_vqvae.pt", long=True)

# %% [markdown]
# ## 3. Stage 2: the predictor
#
# Training reads windows with their audio features and TextGrid words; BEAT2's vocabulary is much
# larger than the corpus's, and words missing from the shipped GloVe subset become "unknown" (zero
# vectors). For full coverage rebuild the table from BEAT2's own `weights/vocab.pkl` with
# `m3g_lite.text.WordVectors.from_beat2_vocab` (notebook 01's section on words).

# %%
run(f"train-predictor --data {BEAT2} --speakers {SPEAKER} --tokenizer {OUT}/tokenizer_mgvqvae.pt "
    f"--steps 50000 --batch-size 64 --device auto -o {OUT}/predictor_m3g.pt", long=True)
run(f"train-predictor --data {BEAT2} --speakers {SPEAKER} --tokenizer {OUT}/tokenizer_vqvae.pt "
    f"--steps 50000 --batch-size 64 --device auto -o {OUT}/predictor_vqvae.pt", long=True)

# %% [markdown]
# **Several GPUs.** The training verbs run unchanged under `torchrun`: each process takes its shard
# of every batch, DistributedDataParallel averages the gradients (nccl on GPUs, gloo on CPUs), and
# rank 0 writes the checkpoint. `tests/test_distributed.py` checks, with 2 CPU processes, that the
# replicas stay identical and match one process on the same batches.

# %%
run(f"train-predictor --data {BEAT2} --speakers {SPEAKER} --tokenizer {OUT}/tokenizer_mgvqvae.pt --steps 50000 "
    f"--batch-size 64 -o {OUT}/predictor_m3g.pt   # prefixed by: torchrun --nproc_per_node 4 -m m3g_lite",
    long=True)

# %% [markdown]
# ## 4. Evaluate and generate
#
# `evaluate` scores the test split of speaker 2 with the baselines of notebook 07. Its FGD uses
# m3g_lite's feature network: train it on BEAT2 first (`train-feature-net`) for numbers that mean
# something on BEAT2, and remember they are still not EMAGE's FGD (a different network).

# %%
run(f"train-feature-net --data {BEAT2} --steps 20000 -o {OUT}/feature_net.pt", long=True)
run(f"evaluate --data {BEAT2} --speakers {SPEAKER} --checkpoint {OUT}/predictor_m3g.pt "
    f"--baseline {OUT}/predictor_vqvae.pt --seeds 5", long=True)
wav = next((BEAT2 / "wave16k").glob("2_scott_0_1_1.wav"), None) if HAVE else None
run(f"generate {wav} --textgrid {BEAT2 / 'textgrid' / '2_scott_0_1_1.TextGrid' if HAVE else ''} "
    f"--checkpoint {OUT}/predictor_m3g.pt --speaker 2 -o {OUT}/2_scott_0_1_1_generated.npz "
    f"--video {OUT}/2_scott_0_1_1_generated.mp4", long=True)

# %% [markdown]
# ## 5. Which numbers are then comparable with the paper's
#
# | metric | comparable with the paper's Table 1? |
# |---|---|
# | BC | yes in definition and units (BEAT / EMAGE evaluation), if computed on speaker 2's test split; our joint-speed normalisation comes from our feature-net checkpoint's training data, so train it on BEAT2 |
# | Diversity | yes in definition (L1 distance to the mean pose of root-relative joints); our skeleton is m3g_lite's own unless you pass real SMPL-X joints (`skeleton.rest_joints_from_smplx`) |
# | FGD | **no**: only with EMAGE's evaluation network, which m3g_lite does not ship or load |
# | face MSE, LVD | **no**: the paper's are on FLAME mesh vertices; ours on jaw + expression parameters |
# | JRMSE (Tables 2, 4) | units yes (Rot6D MSE, x1e-2 / x1e-3), normalisation is our reading (`m3g_lite/metrics.py`) |
#
# ## Summary
# - Every verb takes `--data` (any BEAT2-layout folder), `--speakers`, and `--device`.
# - More GPUs: prefix the verb with `torchrun --nproc_per_node N -m m3g_lite`.
# - With BEAT2, BC and Diversity become comparable with the paper; FGD and the face metrics do not.
#
# ## Exercises
# 1. *(Conceptual)* Our corpus gives 500 training windows; speaker 2 of BEAT2 about 35,000 at
#    stride 20. Which of the shipped widths would you raise first, and what would you watch to
#    know the tokenizer is big enough (notebook 02's perplexity, notebook 04's per-granularity use)?
# 2. *(Conceptual)* Why hold out whole recordings (BEAT2's split) rather than the last 20 % of each
#    clip, as the verbs do for a folder without a split file?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# 1. The tokenizer's widths first (hidden 40 and latent 64, against EMAGE's 256): 70 times more windows
#    carry far more distinct poses than 256 codes of width 64 behind 40-wide convolutions can represent.
#    Watch each series' perplexity and the share of live codes (notebook 02: perplexity far below the
#    live codes, or usage falling, means the codebook is the limit), each granularity's input
#    dependence and freeze ratio (notebook 04: a dead series), and held-out reconstruction error against
#    its floors as the width grows: stop where it no longer falls.
# 2. The last 20 % of a recording shares its speaker's state, topic, microphone and room with the first
#    80 %, and neighbouring frames are strongly correlated, so a model can score well there by having
#    seen nearly the same motion and audio. Whole held-out recordings test what the course claims: new
#    speech content, a new take. The verbs fall back to tails only when a folder has no split file.
