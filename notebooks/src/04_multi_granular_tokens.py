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
# # 04 · Multi-granular tokens: the MGVQ-VAE
#
# **Learning goals**
# - build the MGVQ-VAE of the paper (Eq. 2-7): G encoders, one token series per granularity
#   (1, 2, 4, 8 frames per token), one shared codebook, G TransTCN decoders whose outputs are summed;
#   first from scratch (two granularities, one class), then checked against the library's `MGVQVAE`;
# - diagnose a granularity that carries nothing (its latents do not depend on the input, its tokens
#   use one code, freezing it changes nothing), trace it to a reading of Eq. 6, and repair it;
# - measure what each granularity carries, broken down by the gesture levels the corpus annotates;
# - read the paper's reconstruction tables in miniature, with their floors, mean ± std over seeds,
#   Welch's t-test and an effect size, and say plainly what reproduces and what does not.
#
# **Modules explained:** `m3g_lite.tokenizer` (`MGVQVAE`), `m3g_lite.part_tokenizers` (`PartTokenizers`), `m3g_lite.tcn`
# (`ScaledConv1d`: Eq. 6 and its initialisation; `TransTCNDecoder`: Eq. 5), `m3g_lite.granularity`
# (input dependence, freezing a series, coarse-to-fine decoding), `m3g_lite.experiments.sweep_health` (the same
# measurements on every seed of the sweep), `m3g_lite.floors`,
# `m3g_lite.experiments.ablate_tokenizer` (the tables), `m3g_lite.explorer` (timelines and the explorer widget).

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
from m3g_lite import approx  # "≈0.04": a number whose last digits depend on the CPU (m3g_lite.runtime)

m3g_lite.setup(seed=0, threads=2)

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from m3g_lite.stage1 import load_or_train_tokenizers, tokenizer_data, tokenizers_from_checkpoint
from m3g_lite.stage1 import SHIPPED_VARIANT  # "mgvqvae": the variant the shipped checkpoint was trained as
from m3g_lite.corpus import load_annotations

DATA, CHECKPOINTS, RESULTS = Path("../data_samples"), Path("../checkpoints"), Path("../results")
data = tokenizer_data(DATA)
mg_tok = load_or_train_tokenizers(CHECKPOINTS / "tokenizer_mgvqvae.pt", data, variant=SHIPPED_VARIANT, granularities=4)
vq_tok = load_or_train_tokenizers(CHECKPOINTS / "tokenizer_vqvae.pt", data, variant="vqvae")
# The same model trained with the paper's recipe read literally (section 3): shipped for comparison.
literal_tok = tokenizers_from_checkpoint(CHECKPOINTS / "tokenizer_mgvqvae_literal.pt")

# %% [markdown]
# ## 1. G token series, one codebook
#
# Encoder i halves time i times, so series i has one token per 2^i frames. The paper writes
# `T / 2^i` with i from 1 to n in Eq. 2, but its size list is [1, 2, 4, 8]: m3g_lite counts from
# i = 0 (one token per frame first), so G = 4 means sizes 1, 2, 4, 8. All series are quantized
# against **one** codebook (Eq. 3): a code means the same thing at every granularity. A clip whose
# length is not a multiple of 8 is padded (repeating its last frame) and cropped back: a 70-frame
# clip gives ceil(70 / 2^i) tokens per series and comes back with 70 frames.

# %%
upper = mg_tok["upper"]
c = upper.config
print(f"G={c.granularities} sizes={c.sizes} D={c.latent_dim} K={c.codebook_size} scaled={c.scaled} decoder={c.decoder}")
clip = data.eval_motions[0]
short = clip.slice(0, 70)
tokens = mg_tok.encode_motion(short)
print("tokens per series (upper):", [len(t) for t in tokens["upper"]], "for", len(short), "frames")
print("reconstruction frames:", len(mg_tok.decode_tokens(tokens, start_trans=short.trans[0])))
print("one codebook for all series:", sum(1 for m in upper.modules() if type(m).__name__ == "VectorQuantizer"),
      "quantizer, codebook", tuple(upper.quantizer.codebook.shape))

# %% [markdown]
# ## 2. The decoders' outputs add up (Eq. 5)
#
# Each series has its own transposed-convolution decoder (TransTCN) with the receptive field of its
# encoder; the reconstruction is the **sum** of the G decoded series. So "decoding one granularity
# alone" is well defined: keep series i, give the others zero.

# %%
x = mg_tok.to_model("upper", torch.from_numpy(clip.to_features())[None])  # (1, T, 78)
with torch.no_grad():
    upper.eval()
    out = upper(x)
    alone = [upper.decode(out.indices, only=i) for i in range(c.granularities)]
print("sum of per-granularity outputs == reconstruction:",
      bool(torch.allclose(sum(out.per_granularity), out.recon, atol=1e-5)))
print("decode(only=i) == i-th summand:",
      all(torch.allclose(a, p, atol=1e-5) for a, p in zip(alone, out.per_granularity)))

# %% [markdown]
# ### Build it yourself: a small MGVQ-VAE from scratch
#
# Notebook 02 wrote the quantizer by hand before using the library's; here the same for the whole
# tokenizer, with two granularities. The encoders and decoders are notebook 03's TCN blocks; what is
# new is the multi-granular assembly, and it fits in one class: pad the clip to a multiple of the
# coarsest token, run G encoders, quantize **all** their latents against one codebook (Eq. 3-4),
# decode each series with its own decoder, add the G reconstructions (Eq. 5). Eq. 6's kernel scaling
# is off, as in the shipped recipe (section 3 says why).

# %%
import torch.nn.functional as F
from torch import nn
from m3g_lite.tcn import TCNEncoder, TransTCNDecoder  # notebook 03's building blocks
from m3g_lite.tokenizer import token_size  # 2^i: frames per token of series i


class TinyMGVQVAE(nn.Module):
    """Eq. 2-5 written out for G granularities: G encoders, ONE codebook, G decoders, a sum."""

    def __init__(self, in_dim: int, G: int = 2, hidden: int = 40, D: int = 64, K: int = 256):
        super().__init__()
        self.G, self.started = G, False
        # Eq. 2: encoder i halves time i times (one token per 2^i frames); Eq. 6 off, as in the shipped recipe
        self.encoders = nn.ModuleList(TCNEncoder(in_dim, hidden, D, i, scaled=False) for i in range(G))
        self.codebook = nn.Parameter(torch.empty(K, D).uniform_(-1 / K, 1 / K))  # Eq. 3: one Z for every series
        self.decoders = nn.ModuleList(TransTCNDecoder(D, hidden, in_dim, i, scaled=False) for i in range(G))

    def forward(self, x):                                   # x (B, T, C)
        T, m = x.shape[1], 2 ** (self.G - 1)
        x = torch.cat([x, x[:, -1:].expand(-1, -T % m, -1)], dim=1)  # pad to a multiple of 2^(G-1): repeat the last frame
        f = [enc(x)[:, : -(-T // token_size(i))] for i, enc in enumerate(self.encoders)]  # G x (B, N_i, D), N_i = ceil(T / 2^i)
        flat = torch.cat(f, dim=1)                          # (B, sum N_i, D): all series against one codebook
        if self.training and not self.started:              # start the codes on the data (notebook 02's cure for
            with torch.no_grad():                           # collapse; random codes all lose to one or two)
                pool = flat.reshape(-1, flat.shape[-1])
                self.codebook.copy_(pool[torch.randperm(len(pool))[: len(self.codebook)]])
            self.started = True
        d = (flat.detach()[..., None, :] - self.codebook).pow(2).sum(-1)  # (B, sum N_i, K) squared distances
        q = d.argmin(-1)                                    # (B, sum N_i) the tokens (Eq. 3)
        # (B, sum N_i, D) the lookup (Eq. 4). Not self.codebook[q]: on the CPU that indexing's backward adds
        # the gradients of repeated tokens in an order that varies run to run (measured here), embedding's does not
        zq = F.embedding(q, self.codebook)
        vq_loss = F.mse_loss(zq, flat.detach()) + F.mse_loss(flat, zq.detach())  # Eq. 7's codebook + commitment
        zq = flat + (zq - flat).detach()                    # straight-through: the decoders' gradient reaches f
        lengths = [fi.shape[1] for fi in f]
        per_g = [dec(z)[:, :T] for dec, z in zip(self.decoders, zq.split(lengths, dim=1))]  # G x (B, T, C)
        return sum(per_g), list(q.split(lengths, dim=1)), vq_loss, flat   # Eq. 5: the reconstructions add up


from m3g_lite.motion import part_features

windows = torch.from_numpy(np.stack([part_features(w["features"])["upper"] for w in data.train]))  # (N, 64, 78)
print("training windows (upper body):", tuple(windows.shape))

# %% [markdown]
# Train it on the corpus's upper body for 200 steps: L1 reconstruction plus Eq. 7's two VQ terms.
# Two of notebook 02's cures are needed even at this size. Without them, measured: with random codes,
# one or two codes win every token within 100 steps; started on the data, it still falls to 1-3 codes
# per series by step 100. So the codes start on the first batch's latents (inside `forward`), and a
# code that no token chose for 10 steps restarts on a random latent (the loop below). The library
# does both (`codebook_init`, `reset_dead_codes`).

# %%
torch.manual_seed(0)
tiny = TinyMGVQVAE(in_dim=78, G=2)
opt = torch.optim.Adam(tiny.parameters(), lr=2e-3)
wins = torch.zeros(len(tiny.codebook))  # (K,) how often each code won since the last reset
for step in range(201):
    x = windows[torch.randint(len(windows), (16,))]  # (16, 64, 78)
    recon, tokens, vq_loss, latents = tiny(x)
    loss = F.l1_loss(recon, x) + vq_loss
    opt.zero_grad()
    loss.backward()
    opt.step()
    with torch.no_grad():  # dead-code reset: a code no token chose in 10 steps restarts on a latent
        wins += torch.bincount(torch.cat(tokens, 1).flatten(), minlength=len(wins))
        if step % 10 == 9:
            dead = (wins == 0).nonzero().flatten()
            pool = latents.reshape(-1, latents.shape[-1])
            tiny.codebook[dead] = pool[torch.randint(len(pool), (len(dead),))]
            wins.zero_()
    if step % 100 == 0:  # coarse on purpose: the exact counts move with the CPU's arithmetic, the verdict does not
        alive = all(len(torch.unique(t)) >= 20 for t in tokens)
        print(f"step {step:3d}: loss {approx(loss.item(), '.2f')}, every series uses at least 20 codes in this batch: "
              f"{alive}")

# %% [markdown]
# Now the library's `MGVQVAE` with the same configuration (G = 2, the same widths, no coarse-to-fine
# dropout, which only acts in training), given the from-scratch model's weights. Its parameters
# have the same names, except that the codebook lives in its quantizer; the two buffers it reports
# missing are the quantizer's bookkeeping (win counts, "initialised"), which do not enter a forward
# pass in evaluation mode. Same weights, same held-out clip: the same tokens and the same motion?

# %%
from m3g_lite.tokenizer import MGVQVAE, TokenizerConfig

cfg = TokenizerConfig(in_dim=78, rot_slices=((0, 78),), granularities=2, codebook_init="first_batch",
                      reset_dead_codes=False, drop_fine=0.0)
lib = MGVQVAE(cfg)
state = {k: v for k, v in tiny.state_dict().items() if k != "codebook"}
state["quantizer.codebook"] = tiny.codebook.detach()
missing, unexpected = lib.load_state_dict(state, strict=False)
print("missing:", missing, "unexpected:", unexpected)
held_out = torch.from_numpy(part_features(data.eval_motions[0].slice(0, 70).to_features())["upper"]).float()[None]
tiny.eval()
lib.eval()
with torch.no_grad():
    mine, my_tokens, my_vq, _ = tiny(held_out)
    out = lib(held_out)
print("tokens per series:", [t.shape[1] for t in my_tokens], "for 70 frames")
print("same tokens:", all(torch.equal(a, b) for a, b in zip(my_tokens, out.indices)))
print(f"largest difference of the reconstructions: {(mine - out.recon).abs().max().item():.1e}")
print("same VQ loss:", bool(torch.allclose(my_vq, out.vq_loss)))

# %% [markdown]
# *Takeaway:* the library's tokenizer is this class plus what a real run needs: the loss of Eq. 7
# on rotations (geodesic) with velocity and acceleration terms, per-part normalisation, the two
# codebook cures, coarse-to-fine dropout, and checks on every shape. The multi-granular idea
# itself is the thirty lines above.

# %% [markdown]
# ## 3. A granularity that carries nothing, and why
#
# A multi-granular tokenizer only earns its granularities if every series carries information
# about the motion. Three measurements tell, each from `m3g_lite.granularity`:
#
# - **input dependence** of series i: how much its encoder output f_i changes from one window to
#   the next, relative to the part of f_i that is the same for every window (the biases). Near
#   0.01 or below, the series is a *position code*: whatever the motion, it says the same thing;
# - **perplexity** of its tokens on held-out clips (notebook 02): the number of codes it really uses;
# - **freezing** it: replace series i by its most frequent token and decode. That removes what the
#   series says about the clip but keeps its constant offset (which `decode(only=...)` would drop),
#   so the ratio of errors, frozen over real, is above x1 exactly when the series carried information.
#
# First the paper's recipe read literally: Eq. 6 divides every convolution's output by its kernel
# size, and the weights keep PyTorch's default initialisation (the paper says nothing else), a plain
# codebook started at random (the paper's VQ). This model was trained 1500 steps on the corpus,
# like the shipped one.
#
# **Exercise 3 · Predict · How many codes does a dead series use?** The literal reading's upper-body
# 8-frame series: what will its perplexity be on the held-out clips (1: one code for everything;
# 256: every code equally often)? Write your number into `my_prediction` before you run the cell
# after the next one.

# %%
from m3g_lite.course import predict

predict.ask("dead_series", "the perplexity of the literal reading's upper-body 8-frame token series on the "
            "held-out clips", lo=1, hi=256)
my_prediction = None  # your number, before you run the next cell

# %%
from m3g_lite.granularity import freeze_effect, part_input_dependence, series_usage
from m3g_lite.granularity_report import format_input_dependence

windows = torch.from_numpy(np.stack([data.train[i]["features"] for i in range(0, len(data.train), 8)]))  # (B, 64, 437)
print(f"{len(windows)} training windows of {windows.shape[1]} frames")
for name, tok in (("literal reading (paper recipe)", literal_tok), ("shipped MGVQ-VAE", mg_tok)):
    print(f"\n== {name}: trained 1500 steps")
    print(format_input_dependence({p: part_input_dependence(tok, p, windows) for p in ("upper", "hands")}))
    for p in ("upper", "hands"):
        print(f"  {p:5s} perplexity per series:", [round(s.perplexity, 1) for s in series_usage(tok, data.eval_motions, p)])
    report = freeze_effect(tok, data.eval_motions, ("upper", "hands"))
    for p in ("upper", "hands"):
        print(f"  {p:5s} JRMSE frozen / real, per series:", [f"x{r.ratio:.2f}" for r in report.rows if r.part == p])
predict.reveal("dead_series", my_prediction,
               measured=round(series_usage(literal_tok, data.eval_motions, "upper")[-1].perplexity, 2))

# %% [markdown]
# *Takeaway:* under the literal reading the 8-frame series of both parts is dead: its latent hardly
# changes with the input, its tokens sit on one or two codes, and freezing it leaves the error where it
# is (x1.00). Compare the shipped tokenizer's rows series by series: input dependence well above 0.01,
# several codes, and the freeze ratios say which series the reconstruction needs. Three changes
# separate the two models; the next cell shows why the first one matters.
#
# **Why the literal reading kills the coarse series.** A convolution divided by its kernel size can
# represent exactly what the plain one can; what the division changes is the parametrisation. With
# PyTorch's default weights, every convolution starts ks times smaller than it would without the
# division, so a path through the network starts smaller by the *product* of its kernel sizes.
# Encoder i stacks i extra kernel-4 halvings: its input-dependent part starts about 4^i times
# smaller, while its biases are untouched. Here is that at initialisation, before any training
# (the same random numbers for every row):

# %%
from m3g_lite.part_tokenizers import PartTokenizers, part_config

fresh = {}
for name, overrides in (("literal: Eq. 6 on PyTorch's weights", dict(scaled=True, scaled_init="pytorch")),
                        ("compensated: Eq. 6, weights x ks", dict(scaled=True, scaled_init="compensated")),
                        ("unscaled: no Eq. 6 (shipped)", dict(scaled=False))):
    torch.manual_seed(0)
    tok = PartTokenizers(lambda p: part_config(p, **overrides), parts=("upper",))
    tok.fit_stats([c.motion.to_features() for c in data.train.clips])
    fresh[name] = part_input_dependence(tok, "upper", windows)
print("input dependence of the upper body's series at initialisation (1, 2, 4, 8 frames per token)")
for name, dep in fresh.items():
    print(f"  {name:38s}", "  ".join(f"{d:.4f}" for d in dep))

# %% [markdown]
# *Takeaway:* the literal reading starts the 8-frame latent at about a ten-thousandth of input
# dependence: to the quantizer it is the same vector for every window, so it gets one code, and the
# straight-through gradient that reaches it has been divided by the decoder's kernel sizes on its
# way back. Commitment (weight 1) then holds it there.
#
# That explains how the literal recipe's coarse series *starts*; it is not the whole story of why it
# ends dead. The health table of section 5 ("Is it the recipe or the seed?") shows the literal start
# trained *with* the codebook cures and the dropout (`eq6-literal`) keeping nearly all its series
# alive, and the compensated start, which begins exactly as the unscaled network, losing the upper
# body's 4- and 8-frame series in every seed. So the start alone neither kills a series nor saves it;
# the codebook cures and the dropout below matter at least as much. What holds the compensated start
# back is its step size, not its start: section 5's "Recipes over five seeds" tests that.
#
# **The repair.** (1) *Eq. 6's start.* The compensated initialisation multiplies each scaled conv's
# starting weights by its kernel size (`TokenizerConfig(scaled=True, scaled_init="compensated")`,
# the variant `eq6-compensated` in the tables; `scaled_init="pytorch"` keeps the literal reading, the
# variant `eq6-literal`). The network then starts as the unscaled one (same numbers in the table
# above), and under Adam, whose steps do not depend on the gradient's scale, Eq. 6 changes one thing
# only: each conv moves by lr / ks per step. That keeps the paper's intent (every granularity's
# latents on one scale, for one codebook), but PyTorch's fan-in initialisation already gives that
# without any division, and the smaller steps cost reconstruction at our budget (section 5's recipe
# runs measure it, and that giving the steps back removes the cost). So the shipped tokenizer leaves
# Eq. 6 out (`scaled=False`, the paper's "Unscaled" row): a measured deviation, kept switchable. (2) *The codebook.* Notebook 02's cures, both named deviations
# from the paper: the codebook starts on k-means of the first batch's latents, and codes whose running count of
# wins drops below one per batch are re-seeded (`codebook_init="kmeans"`, `reset_dead_codes=True`).
# (3) *A reason to use the coarse series.* Eq. 5 only ever trains the sum of the G decoders, and the
# 1-frame series alone has enough capacity to reconstruct everything: left to itself, training lets
# the coarse series carry almost nothing. The shipped recipe decodes half of the training windows
# from the coarse series only, down to a random cut-off (`drop_fine=0.5`, m3g_lite's addition, like
# quantizer dropout in residual VQ; the variant `plain-sum` turns it off). Which part needs which is
# measured, not assumed: without the dropout the hands' coarse series carry nothing in every seed of
# the sweep (section 5's health table), while an upper body trained alone keeps all four alive
# without it. Exercise 4 asks you to find out which of these changes the upper body's coarse series
# need; its check trains 1500 steps, like the shipped tokenizer, and asks every series to pass both
# tests.

# %% [markdown]
# ## 4. Token timelines under the gestures
#
# One held-out clip of the corpus: the four upper-body token series of the shipped tokenizer, each
# token a bar of its length, coloured by token id, above the upper-body gestures the corpus annotated.

# %%
from m3g_lite.explorer import plot_token_timelines, token_change_rates

clip_id = data.eval_ids[1]
motion = data.eval_motions[1]
notes = load_annotations(DATA / "annotations" / f"{clip_id}.json")
seconds = 8
part_tokens = [t.numpy() for t in mg_tok.encode_motion(motion.slice(0, seconds * 30))["upper"]]
fig = plot_token_timelines(part_tokens, c.sizes, [a for a in notes if a["start"] < seconds * 30], "upper",
                           n_frames=seconds * 30, title=f"{clip_id}: upper-body tokens per granularity")
plt.show()
all_tokens = [t.numpy() for t in mg_tok.encode_motion(motion)["upper"]]
rates = token_change_rates(all_tokens, c.sizes)
print("token changes per second, sizes", c.sizes, ":", [round(r, 2) for r in rates])
print("max possible (a new token every token):", [round(30 / s, 2) for s in c.sizes])

# %% [markdown]
# *Takeaway:* read the printed rates against their maxima: a series whose tokens change far less often
# than they could is holding poses between gestures; every series, the 8-frame one included, now
# changes with the motion.

# %% [markdown]
# ## 5. What each granularity carries, by gesture level
#
# The corpus was built so this can be measured: every gesture has a known level, and the levels
# have known lengths (notebook 01b): **beats** 4-8 frames, **word** gestures 12-30, **phrase**
# gestures 27-64, **posture** shifts 60-168. If the paper's idea holds (coarse tokens for long
# gestures, fine tokens for short ones), freezing a coarse series should hurt phrase and posture
# frames most, freezing a fine one the beats. `carry_table` freezes each series in turn and reports
# the error ratio on the frames of each level, then gives the real tokens back from the coarsest
# series on. On a BEAT2 folder, which has no annotations, it reports the overall column only.
#
# **One level per frame.** Gestures nest: a beat falls inside a phrase gesture, and the upper body
# breathes (a posture-level primitive) through the whole clip. Counting a frame for every gesture
# covering it makes the long levels nearly the whole clip (the phrase level alone would hold most of
# a speaking clip's frames), so their columns would only repeat the overall one. Here each frame gets
# the level of the **shortest** gesture of the part covering it (`granularity.level_masks`; equal
# lengths go to the finer level). That is m3g_lite's choice, and not the only one: a frame's motion
# is also the sum of the longer gestures under it, and "the gesture that moves the part most there"
# would need each gesture's motion on its own, which annotations of a real corpus cannot give. The
# hands are annotated at three levels: the hand shape of each word and phrase gesture, and the finger
# flick of each beat (the fingers open a little on the hit; the corpus always made that motion, and
# now names it). The first lines printed below count the frames of each level.

# %%
from m3g_lite.granularity_report import carry_table

table = carry_table(mg_tok, DATA, parts=("upper", "hands"))
from m3g_lite.granularity_report import format_cumulative, format_freeze_effect

for p in ("upper", "hands"):
    fr = table.freeze.frames[p]
    shares = {c: fr[c] / fr["all"] for c in ("beat", "word", "phrase", "posture", "none")}
    print(f"{p:5s} frames per level: " + ", ".join(f"{c} {fr[c]} ({v:.0%})" for c, v in shares.items())
          + f"; largest level {max(v for c, v in shares.items() if c != 'none'):.0%} of the part's frames")
print(format_freeze_effect(table.freeze))
print(format_cumulative(table.cumulative))

# %%
from m3g_lite.explorer import plot_freeze_by_level

fig = plot_freeze_by_level(table.freeze, ("upper", "hands"))
plt.show()
for p in ("upper", "hands"):
    rows = [r for r in table.freeze.rows if r.part == p]
    for level in ("beat", "word", "phrase", "posture"):
        ratios = {r.frames_per_token: r.by_level.get(level) for r in rows}
        if all(v is not None and np.isfinite(v) for v in ratios.values()):
            top = max(ratios, key=ratios.get)
            print(f"{p:5s} {level:8s} frames: freezing the {top}-frame series hurts most (x{ratios[top]:.2f})")
# The hypothesis in one line per part: if coarse series serve long gestures, the ratio (freeze effect on
# long-gesture frames) / (freeze effect on short-gesture frames) should grow with the token size.
for p in ("upper", "hands"):
    prefs = [r.by_level["phrase"] / r.by_level["beat"] for r in table.freeze.rows if r.part == p]
    print(f"{p:5s} freeze effect on phrase / on beat frames, series of 1, 2, 4, 8 frames:",
          ", ".join(f"{v:.2f}" for v in prefs))

# %% [markdown]
# *Takeaway:* every series of both parts carries information: each freeze ratio is above x1.05, the
# 8-frame one included. With one level per frame the columns no longer repeat the overall one (the
# first two lines: the largest level, phrase, holds under half of each part's frames). Still, the
# series do not split the gesture levels between them the way the paper's picture suggests. For
# the upper body the 1-frame series matters most on **every** level, and freezing any series hurts
# phrase frames more than beat frames, most of all for the 1-frame series (the phrase/beat line
# falls, then rises again at 8 frames): long gestures are harder everywhere. For the hands the
# phrase/beat line rises with the token size (0.65 for the 1-frame series up to 0.96 for the
# 8-frame one): the fine series matter relatively more on the beats' finger flicks, the coarse ones
# relatively more on phrase frames, a preference in the paper's direction. The coarse-to-fine rows
# read the same from the other side: the 8-frame tokens alone take back a quarter of the upper
# body's frozen error, the finest series the last large step. One tokenizer on four clips is one
# sample; the next cell asks the same of five seeds on the large held-out set.

# %% [markdown]
# **Over five seeds and the large held-out set.** One tokenizer and four test clips cannot say
# whether a preference is the recipe's or the seed's. `scripts/experiments/level_seeds.py` scores the five
# seeds of the shipped recipe trained part by part (the runs of the frequency test below) on the
# 63-clip held-out corpus (`m3g_lite.heldout`, 956 s) and writes `results/level_seeds.jsonl`. For
# each pair of levels (short, long) and each seed, the *preference* of series i is its freeze ratio
# on the long level's frames over that on the short level's; the paper's picture predicts that it
# grows with the token size, so the statistic is the slope of log(preference) on log2(frames per
# token), tested against 0 over the seeds. These tests were chosen after the single-tokenizer table
# above was seen, three pairs for two parts and two recipes (the shipped one, on which they were
# first run, and the `tcn-decoder` recipe of the runs below): twelve tests, so a p-value counts as evidence
# here only below 0.05 / 12 (Bonferroni), and the frequency test below remains the prespecified one.

# %%
from m3g_lite.experiments.sweep_health import level_preference

lv_rows = [json.loads(line) for line in (RESULTS / "level_seeds.jsonl").read_text().splitlines() if line.strip()]
print(lv_rows[0]["test_set"], "| part by part")
for p in ("upper", "hands"):
    fr = next(r for r in lv_rows if r["part"] == p)["frames"]
    print(f"\n{p:5s} frames per level: " + ", ".join(f"{c} {fr[c] / fr['all']:.0%}" for c in
                                                   ("beat", "word", "phrase", "posture", "none")))
    for recipe, pair in ((r, pair) for r in ("shipped", "tcn-decoder")
                         for pair in (("beat", "phrase"), ("beat", "word"), ("word", "phrase"))):
        if not all(fr[c] for c in pair) or not any(r["recipe"] == recipe and r["part"] == p for r in lv_rows):
            continue
        t = level_preference(lv_rows, p, pair, recipe=recipe)
        mean_pref = np.mean(t.prefs, axis=0)
        verdict = ("coarser series favour the longer level" if t.mean > 0 else "coarser series favour the shorter level") \
            if t.p is not None and t.p < 0.05 / 12 else "no trend beyond the twelve-test threshold"
        print(f"  {recipe:11s} {pair[1]:6s}/{pair[0]:6s} preference by series (mean over seeds): "
              + ", ".join(f"{v:.2f}" for v in mean_pref)
              + f"; slope {t.mean:+.3f} ± {t.std:.3f}, > 0 in {t.rises}/{len(t.slopes)} seeds, p = {t.p:.2g}: {verdict}")

# %% [markdown]
# *Takeaway:* with one level per frame no level holds half of a part's frames (phrase frames are
# the largest share, about two fifths), and the hands have three levels. Over five seeds and 63
# clips the answer depends on the part and on the pair of levels. For the **hands** the paper's
# picture holds as a gradient in both recipes: the coarser the series, the more its freezing hurts
# phrase frames relative to word frames (slope positive in 5 of 5 seeds, below the twelve-test
# threshold in both recipes), and relative to beat frames (5 of 5 in both; below the threshold with
# the TCN decoders, just above it, p = 0.0047, with the shipped ones). For the **upper body** of the
# shipped recipe it does not: freezing any series hurts phrase frames more than beat frames, but the
# excess is largest for the 1-frame series and *shrinks* with the token size (slope negative in every
# seed; word/beat passes the threshold, phrase/beat misses it). With the TCN decoders the upper body
# comes closer to the picture: its coarse series favour phrase over word frames in every seed (below
# the threshold), while beat frames still pull the other way against word frames. So on this corpus the
# levels are not cleanly split between the series; what the upper body's coarse series carry shows up
# more clearly in frequency (next) than as a share of the annotated gestures.

# %% [markdown]
# ### The same question in frequency, without annotations
#
# The gesture levels answer only where a corpus has labels (BEAT2 has none), and they rest on a
# choice of which gesture names a frame. The decoder can answer on any clip: freeze series i, and the difference
# between the motion decoded from the real tokens and from the frozen ones is what series i
# contributes. Its power spectrum over time (`m3g_lite.spectrum.series_spectrum`: Welch's method over
# 8.5 s segments, the part's Rot6D channels, each segment's mean removed, since freezing also shifts
# the mean pose) says at which frequencies that contribution lives, and its **spectral centroid**
# (the power-weighted mean frequency) is one number per series. If coarse series carry slow motion,
# the centroid falls as the token covers more frames. The data's own spectrum is the reference.

# %%
from m3g_lite.spectrum import format_series_spectrum, series_spectrum

spectra = {p: series_spectrum(mg_tok, data.eval_motions, p) for p in ("upper", "hands", "lower")}
for p, sp in spectra.items():
    print(format_series_spectrum(sp))
fig, axes = plt.subplots(1, 3, figsize=(10, 2.8), sharey=True)
for ax, (p, sp) in zip(axes, spectra.items()):
    keep = (sp.freqs > 0) & (sp.freqs <= 6)
    for n, pw in zip(sp.frames_per_token, sp.power):
        ax.semilogy(sp.freqs[keep], pw[keep] / pw.sum(), label=f"{n}-frame series")
    ax.semilogy(sp.freqs[keep], sp.data_power[keep] / sp.data_power.sum(), "k--", lw=1, label="the data")
    ax.set(title=p, xlabel="Hz")
axes[0].set_ylabel("share of power per bin")
axes[0].legend(fontsize=7)
fig.tight_layout()
plt.show()
for p, sp in spectra.items():
    c = sp.centroids
    falls = all(a > b for a, b in zip(c, c[1:]))
    print(f"{p:5s} centroid by token size 1, 2, 4, 8: " + ", ".join(f"{v:.2f}" for v in c)
          + f" Hz; falls at every step: {falls}; finest above coarsest: {c[0] > c[-1]}")

# %% [markdown]
# *Takeaway:* in frequency the paper's picture shows up more clearly than in the gesture levels, but
# not as a clean ladder. In every part the 1-frame series' contribution has the flattest spectrum,
# close to the data's own, with the most power above 2 Hz, and the coarse series' spectra fall off
# faster. The lower body's centroids fall at every step of the token size; the upper body's 4- and
# 8-frame series and the hands' 1- and 2-frame series swap places (the printed lines). This is one
# tokenizer, one seed and four test clips; whether the fall with token size holds beyond this seed
# is a test over seeds, not a reading of one figure.

# %% [markdown]
# **The test over seeds, stated before its runs.** One prespecified statistic decides it
# (`m3g_lite.spectrum`'s docstring): per part and seed, the slope of log(centroid) on log2(frames
# per token) over the four series; the hypothesis "coarser series carry slower motion" predicts a
# negative slope; the test is Student's one-sample t-test of the seeds' slopes against 0, two-sided,
# at 5 %. `scripts/experiments/spectrum_seeds.py` trains the shipped recipe part by part (upper body, hands) at
# seeds 0-4 and writes each run's centroids to `results/spectrum_seeds.jsonl`; the cell prints the
# verdict the numbers give.

# %%
from m3g_lite.spectrum import centroid_slope_test

spec_path = RESULTS / "spectrum_seeds.jsonl"
spec_rows = [json.loads(line) for line in spec_path.read_text().splitlines() if line.strip()] if spec_path.exists() else []
for recipe, p in ((r, p) for r in ("shipped", "tcn-decoder") for p in ("upper", "hands")):
    rows_p = sorted((r for r in spec_rows if r["part"] == p and r["recipe"] == recipe), key=lambda r: r["seed"])
    if len(rows_p) < 2:
        print(f"{recipe} {p:5s}: {len(rows_p)} seed(s) run; the test needs at least 2 (python scripts/experiments/spectrum_seeds.py)")
        continue
    print(f"-- {recipe}" + (" (the shipped recipe: the test as prespecified)" if recipe == "shipped"
                            else " (run afterwards: issue 31's candidate recipe)"))
    t = centroid_slope_test(rows_p, p)
    for r, sl in zip(rows_p, t.slopes):
        print(f"{p:5s} seed {r['seed']}: centroids " + ", ".join(f"{c:.2f}" for c in r["centroid_hz"])
              + f" Hz, slope {sl:+.3f}")
    shown = t.p is not None and t.p < 0.05 and t.mean < 0
    print(f"{p:5s}: mean slope {t.mean:+.3f} ± {t.std:.3f} over {len(t.slopes)} seeds, negative in "
          f"{t.falls_per_seed}; t-test p = {t.p:.2g} -> "
          + ("coarser series carry slower motion (shown)" if shown else "not shown at 5 %"))

# %% [markdown]
# *Takeaway:* over five seeds the test decides what one figure could not: for both parts the slope
# is negative in every seed and its mean differs from 0 at 5 % (the printed lines), with the shipped
# recipe, on which the test was prespecified, and with the `tcn-decoder` recipe run afterwards (there
# the upper body's slopes barely vary from seed to seed). The centroid of what a series contributes
# falls by roughly a fifth each time its tokens double in length (a slope of -0.2 is a factor
# exp(-0.2), about 0.82, per doubling). So on this corpus the paper's picture holds in frequency, as
# a gradient: coarse series carry slower motion than fine ones. In the annotated gesture levels it
# shows up less cleanly (the five-seed level lines above): a phrase gesture of the upper body has fast
# parts too. These tokenizers were trained one part at a time; the shipped bundle trains the four
# parts together, and its own figure above reads the same way.

# %% [markdown]
# ### Is it the recipe or the seed?
#
# Everything above measures **one** trained tokenizer, and one training run is one seed. A series
# that is dead in one run may be alive in the next: the same recipe and the same data order, another
# random start. Before saying "the recipe kills the hands' 8-frame series" (or "every series carries
# information"), measure it on every run of the sweep (section 6 trains 5 seeds of this recipe and
# keeps each checkpoint). `m3g_lite.experiments.sweep_health.run` does that once per kept run, on the
# test clips and on the validation clips, and appends a row per run to
# `results/tokenizer_sweep_health.jsonl`; here are the sweep's rows, summarised over
# seeds, then the hands' series seed by seed with the two diagnostics of section 3. The sweep ran
# `tcn-decoder` at seeds 0-2; its seeds 3 and 4 were trained for this section with
# `python -m m3g_lite train-tokenizer --variant tcn-decoder --seed S --joint` (the sweep's run: its seed 0
# gives the sweep's seed-0 row to the last digit) and measured by `sweep-health` the same way.

# %%
from m3g_lite.experiments.sweep_health import ALIVE, healthy_seeds
from m3g_lite.experiments import sweep_health
from m3g_lite.checkpoint import load_checkpoint

health = [json.loads(line) for line in (RESULTS / "tokenizer_sweep_health.jsonl").read_text().splitlines() if line.strip()]
print(sweep_health.format_summary(sweep_health.summarize(health, "test")))  # every multi-granular variant the sweep has run
for variant in ("mgvqvae", "tcn-decoder"):
    print(f"\n{variant} (G=4), hands, per seed (test clips): freeze ratio / input dependence per series")
    for r in sorted((r for r in health if r["variant"] == variant and r["granularities"] == 4 and r["part"] == "hands"
                     and r["split"] == "test"), key=lambda r: r["seed"]):
        cells = [f"x{f:.2f} / {d:.3f}" + ("*" if f < ALIVE else " ") for f, d in zip(r["freeze"], r["input_dependence"])]
        print(f"  seed {r['seed']}: " + "   ".join(cells))
print(f"  (* = dead: freezing it raises the error by less than {ALIVE - 1:.0%})")
shipped_seed = load_checkpoint(CHECKPOINTS / "tokenizer_mgvqvae.pt").train_config["seed"]
for variant in ("mgvqvae", "tcn-decoder"):
    for split in ("test", "val"):
        ran = sorted({r["seed"] for r in health if r["variant"] == variant and r["granularities"] == 4 and r["split"] == split})
        print(f"{variant:11s} seeds whose every upper and hands series is alive (>= x{ALIVE}) on the {split} clips: "
              f"{healthy_seeds(health, variant, 4, split=split)} of {ran}")
print("shipped:", SHIPPED_VARIANT, "seed", shipped_seed)

# %% [markdown]
# *Takeaway:* two recipes, five seeds each. With the shipped recipe (`mgvqvae`, the paper's TransTCN
# decoders) the upper body's four series are alive in every seed, the hands' are not: one series died
# in two of the five seeds (seed 0 its 8-frame series, seed 4 its 2-frame one), and both times the
# dead series' input dependence had fallen below 0.1 while every live series sits at 0.2 or more: the
# position code of section 3, in a recipe that usually avoids it. So the shipped tokenizer is the first
# seed whose every upper and hands series is alive on the *validation* clips, a rule fixed before its
# test figures were read (`scripts/recipes/train_checkpoints.sh`); sections 3-5 were measured on it. With the
# "w/o TransTCN" decoders (`tcn-decoder`: upsample, then convs) every upper and hands series is alive
# in all five seeds, on the test clips and on the validation clips (its weakest hands series, in any
# seed and split, at x1.09): the recipe issue 31 asks for. Why it does not ship yet is the last part of the
# recipe runs below.
# The other variants' rows (three seeds each, `[k/n]` says) add two measured facts.
# With Eq. 6's compensated start the upper body's 4- and 8-frame series end 1500 steps carrying
# almost nothing (about x1.0 in every seed), while the literal reading, with the same codebook cures
# and dropout, keeps nearly all its series alive (the exception, printed in brackets, is one seed's
# upper 8-frame series): the start is not the whole story; the recipe runs below find what is. And without coarse-to-fine dropout (`plain-sum`) the hands' 2-, 4- and
# 8-frame series carry nothing in every seed: the 1-frame series does all the work, which is what
# the dropout is for. The granularity rows (three seeds each, TransTCN decoders) add a third: with five series the
# hands' 4-frame series is dead in all three seeds and its 2-frame series in two, while every upper-body
# series stays alive.
# More series than the hands need share the work unevenly, and some are left with none of it.

# %% [markdown]
# ### Recipes over five seeds: Eq. 6's mechanism, the dropout, and equal compute
#
# The sweep trains all four parts at once and three seeds per variant. Three questions need more:
# does any recipe keep every upper and hands series alive in **every** seed; *why* does Eq. 6's
# compensated start lose; and does the MGVQ-VAE still win when the VQ-VAE gets the same compute?
# `scripts/experiments/recipe_seeds.py` trains one part at a time, seeds 0-4, 1500 steps, and writes
# `results/recipe_seeds.jsonl` (JRMSE and each series' freeze ratio on the test and the validation
# clips). Its recipes:
#
# - `shipped` (unscaled convs, codebook cures, coarse-to-fine dropout 0.5), `no-dropout`
#   (drop_fine 0) and `dropout-0.75`;
# - Eq. 6's mechanism. The candidate: Adam's step is about lr whatever the gradient's size, so a
#   weight ks times larger (the compensated start) moves ks times less relative to itself, and the
#   network learns as if its learning rate were lr / ks. `compensated` is Eq. 6 with that start;
#   `compensated-step` keeps Eq. 6's forward pass and start but gives those weights ks times the
#   step (`tcn.INITS`), which under Adam makes it the unscaled network written another way. If the
#   candidate is right, `compensated-step` trains like `no-dropout` and unlike `compensated`, and
#   `compensated-x3` (three times the steps) closes part of the gap;
# - equal compute: `vqvae` at equal steps, `vqvae-time` given the steps the MGVQ-VAE's training time
#   buys (per-step times measured in turns in the same process), `vqvae-flops` the same in FLOPs
#   (`torch.utils.flop_counter`, forward and backward).

# %%
from m3g_lite.experiments.sweep_health import format_recipes, recipe_summary

rec_rows = [json.loads(line) for line in (RESULTS / "recipe_seeds.jsonl").read_text().splitlines() if line.strip()]
rec = {(r.part, r.recipe): r for r in recipe_summary(rec_rows, "test")}
print(format_recipes(sorted(rec.values(), key=lambda r: (r.part, r.recipe))))
val = {(r.part, r.recipe): r for r in recipe_summary(rec_rows, "val")}
for p in ("upper", "hands"):
    print(f"  {p:5s} on the validation clips, alive: " + ", ".join(
        f"{k[1]} {v.alive}/{v.n}" for k, v in sorted(val.items()) if k[0] == p and v.alive is not None))
budget = {r["part"]: r for r in rec_rows if r["recipe"] == "vqvae-flops" and r["split"] == "test"}
for p, r in sorted(budget.items()):
    f, t = r["flops_per_step"], r["seconds_per_step"]
    print(f"{p:5s} one training step: MGVQ-VAE {f['mgvqvae'] / 1e9:.2f} GFLOP vs VQ-VAE {f['vqvae'] / 1e9:.2f} "
          f"(x{f['mgvqvae'] / f['vqvae']:.2f}); time x{t['mgvqvae'] / t['vqvae']:.1f} on this machine")

# %%
from m3g_lite.experiments.sweep_health import recipe_difference

for p in ("upper", "hands"):
    print(f"{p}:")
    for a, b in (("compensated", "no-dropout"), ("compensated-step", "no-dropout"), ("compensated-step", "compensated"),
                 ("compensated-x3", "compensated"), ("tcn-decoder", "shipped"), ("shipped", "vqvae"), ("shipped", "vqvae-time"),
                 ("shipped", "vqvae-flops"), ("tcn-decoder", "vqvae-time"), ("tcn-decoder", "vqvae-flops"),
                 ("no-dropout", "vqvae-time")):
        if (p, a) in rec and (p, b) in rec:
            d = recipe_difference(rec_rows, p, a, b)  # paired by seed, over the seeds both ran
            print(f"  {a} - {b}: {d.mean / 1e-2:+.4f} x1e-2 over {d.n} seeds" + ("" if d.p is None else f", p = {d.p:.2g}"))

# %% [markdown]
# *Takeaway:* three answers, each over five seeds.
#
# **Eq. 6's mechanism is Adam's step.** On the upper body the compensated start ends 1500 steps
# about 40 % above the unscaled network without dropout (0.121 against 0.087 x1e-2, paired
# p = 0.002), with a dead coarse series in two seeds. `compensated-step` computes exactly Eq. 6's
# forward pass from the same start and differs only in its step; it lands on the unscaled network
# (0.085, p = 0.42 against it) with every series alive, and three times the steps take the
# compensated start past it (0.075 at 4500 steps). The hands read the same. So what Eq. 6 costs here
# is an effective learning rate of lr / ks: the division itself costs nothing, and, trained so that
# it changes nothing, it gains nothing either. The paper's Table 4 has Eq. 6 winning in every part;
# this course measures it losing at equal steps and tying once its step is compensated. The shipped
# recipe keeps `scaled=False`, the simpler of the two that tie (`m3g_lite/tcn.py` says so too).
#
# **No dropout setting keeps both parts alive; the TCN decoders do.** Trained one part at a time,
# the shipped recipe keeps every series alive in 3 of 5 seeds on the upper body and in none on the
# hands (the bundles of the sweep did better on the hands, 3 of 5: the seed decides at this margin).
# Without the dropout the upper body's series live in 5 of 5 (4 of 5 on the validation clips, one
# 8-frame series at x1.046) and its error falls by a fifth, but the hands' coarse series die in every
# seed; with more dropout (0.75) the hands' live in 5 of 5 on both splits while the upper body's die
# in one or two. The shipped recipe with the "w/o TransTCN" decoders (`tcn-decoder`: upsample, then
# convs, Table 3's ablation) keeps every upper and hands series alive in 5 of 5 seeds on both splits,
# with the widest margins (weakest x1.64 upper, x1.09 hands), a lower upper-body error than the
# shipped recipe (0.094 against 0.110, paired p = 0.024) and the same hands error; its bundles
# (all four parts, the health table above) are alive in 5 of 5 too. The paper's Table 3 has TransTCN
# ahead; on this corpus's reconstruction the constrained decoder (two frames of a token share three
# taps, `m3g_lite.tcn`) is the better one on both counts.
#
# **Equal compute.** An MGVQ-VAE training step costs 2.4-2.6 VQ-VAE steps in FLOPs and 2.2 in time
# here (measured on the shipped network; the TCN decoders cost a few percent more FLOPs). Given that
# budget the VQ-VAE improves (upper 0.138 -> 0.122, hands 0.156 -> 0.145), and: on the upper body
# the MGVQ-VAE is still ahead in every seed (shipped recipe, p = 0.013 at equal time, 0.026 at equal
# FLOPs; with the TCN decoders 0.094, p = 0.001 at both); on the hands the VQ-VAE is ahead in every
# seed (p = 0.002 at equal time against the shipped recipe, 0.016 against `tcn-decoder`). The
# granularities pay for their compute on the upper body, not on the hands.

# %% [markdown]
# **Why `tcn-decoder` is not shipped yet: the predictor on it.** A tokenizer is shipped for the
# predictor built on it, and issue 30's must-shows hold that predictor to following the speech in
# every training seed. So before replacing the shipped file, `scripts/experiments/reship_diagnosis.py` trained
# the shipped predictor recipe on a `tcn-decoder` bundle (seed 0, the command of
# `scripts/recipes/train_checkpoints.sh` with that variant) at training seeds 0-2 and scored it on the
# 63-clip held-out corpus (`results/reship_diagnosis.jsonl`), next to two candidate cures: the body
# stream also hearing each frame's fused audio (`frame-audio`, a deviation of notebook 06), and the
# Eq. 12 views of the audio trained with Eq. 6's step compensated (`step-views`, this section's
# finding applied to the predictor). Then a question of where: a bundle with TCN decoders for the
# hands only, the part whose series die under TransTCN, and the shipped TransTCN decoders everywhere
# else (`tcn-hands`, seed 0; its own series health is printed first). Last, the candidate the next
# subsection builds, `part-recipes` (each part trained on its own with its own recipe), first with the
# shipped TransTCN face (`part-recipes-transtcn-face`), then with the face's TCN decoders, and three rows
# that ask where its loss of a real voice comes from (`tuned-tcn-face`, `mgvqvae-alone`, `mgvqvae-joint`;
# the end of this section says what they test). Sync gap: how
# much more the gesturing joints move on the speech's onsets than off them (notebook 07), against the
# same motion shifted in time.

# %%
diag_path = RESULTS / "reship_diagnosis.jsonl"
diag = [json.loads(line) for line in diag_path.read_text().splitlines() if line.strip()] if diag_path.exists() else []
truth = next((r for r in diag if r["row"] == "ground truth"), None)
if truth is None:
    print("not run yet (python scripts/experiments/reship_diagnosis.py)")
else:
    print(diag[0]["test_set"], f"| ground truth's Sync gap {truth['Sync gap']:.3f}")
    for r in (r for r in diag if r["row"].startswith("tokenizer ")):  # a tokenizer's own health, once
        print(f"  {r['tokenizer']}: every upper and hands series alive (>= x{ALIVE}): "
              + ", ".join(f"{sp} {all(min(f) >= ALIVE for f in fr.values())} (weakest x{min(min(f) for f in fr.values()):.4f})"
                          for sp, fr in r["freeze"].items())
              + "; test JRMSE x1e-2 " + ", ".join(f"{p} {v / 1e-2:.3f}" for p, v in r["jrmse"]["test"].items()))
    from m3g_lite.experiments.sweep_health import held_out_clips, run_health  # the measurement the script's health row made

    shipped_health = run_health(mg_tok, held_out_clips(DATA, "test"))
    print("  the shipped bundle's test JRMSE x1e-2: " + ", ".join(f"{p} {h['jrmse'] / 1e-2:.3f}"
                                                             for p, h in shipped_health.items()))
    for name in dict.fromkeys(r["row"] for r in diag if "overrides" in r):  # the rows of a trained predictor
        rs = sorted((r for r in diag if r["row"] == name), key=lambda r: r["train_seed"])
        print(f"  {name:28s} on {rs[0]['tokenizer']:30s} Sync gap per training seed "
              + ", ".join(f"{r['train_seed']}: {r['Sync gap']:+.3f} ({r['Sync gap'] / truth['Sync gap']:+.2f}x)" for r in rs)
              + f" | FGD x1e-3 {np.mean([r['FGD'] for r in rs]) / 1e-3:.2f}, face MSE x1e-3 "
              f"{np.mean([r['MSE'] for r in rs]) / 1e-3:.2f} ({rs[0]['gen_seeds']} generation seeds each)")

# %% [markdown]
# *Takeaway:* on the TCN-decoder tokenizer the shipped predictor recipe does not follow the speech:
# its Sync gap at training seeds 0-2 is between -0.3 and 0.6 times the ground truth's, where the same
# recipe on the shipped tokenizer reaches about 1.5 times it in every seed (notebook 07's held-out
# table). Compensating Eq. 6's step in the predictor's
# views changes nothing (about 0 at seed 0), so a slowly learning coarse view is not the cause.
# Letting the body stream hear each frame's audio brings some of it back, unevenly: about 1.0, 0.8
# and 0.4 times the ground truth over the three seeds, short of issue 30's bar (0.9 times in every
# seed), while the single-granular baseline with the same change follows the speech in every seed.
# Where the timing is lost: with TCN decoders for the hands alone the unchanged predictor follows the
# speech in all three seeds (1.1-1.6 times the ground truth's gap), so it is the other parts' TCN
# decoders that cost it (the `part-recipes` rows, whose face decodes with TCNs too, narrow it to the
# upper or the lower body's). That bundle is no finished recipe either: at its one seed the upper body's
# 8-frame series falls just short of the threshold on both splits (the printed weakest ratios),
# its upper-body error is higher than the shipped bundle's, and the face MSE of its predictors
# (3.63-3.67 x1e-3) is above the shipped M3G's on the same corpus (notebook 07's held-out table). So the course does not ship a new
# tokenizer yet: the shipped one keeps TransTCN (and a hands series that dies in two seeds of five).
# Reconstruction and generation disagree about the decoder, the paper's Table 3 question read on a
# paired metric. The next subsection finds why bundles and parts disagree, and builds the candidate
# after `tcn-hands` from it (`part-recipes`, the last rows above).

# %% [markdown]
# **Why a bundle loses what its parts kept.** The recipe runs train one part at a time. The same
# recipes put together (`part-tuned`: the upper body's `compensated-step`, the hands' `dropout-0.75`)
# and trained as one bundle at seeds 0-4 (`results/part_tuned_health.jsonl`) lost series the parts had
# kept. A bundle trained as one model (the sum of the four parts' losses, one optimizer) couples its
# parts in two ways. The first is one random stream: a part's first weights and its dropout draws
# depend on the parts built and drawn before it, so "seed 3" of a bundle is another draw than seed 3
# of the part alone. The second is one gradient clip on the norm of *all* gradients
# (`TrainConfig.grad_clip`, the course's safety net). `scripts/experiments/bundle_coupling.py` measures
# the second: each part's gradient norm and how often the clip scales it, trained jointly and alone
# (`results/bundle_coupling.jsonl`, the shipped recipe, seed 0).

# %%
from m3g_lite.experiments import sweep_health as sh

tuned = [json.loads(line) for line in (RESULTS / "part_tuned_health.jsonl").read_text().splitlines() if line.strip()]
print("part-tuned trained as one bundle, seeds 0-4 (test clips):")
print(sh.format_summary(sh.summarize(tuned, "test")))
for split in ("test", "val"):
    print(f"  seeds whose every upper and hands series is alive on the {split} clips: "
          f"{sh.healthy_seeds(tuned, 'part-tuned', 4, split=split)}")
coupling = [json.loads(line) for line in (RESULTS / "bundle_coupling.jsonl").read_text().splitlines() if line.strip()]
print("\nthe global clip, trained jointly vs alone: share of steps it scales, mean factor, median norm before it")
for r in coupling:
    print(f"  {r['how']:5s} {r['part']:5s} steps {r['steps'][0]:3d}-{r['steps'][1]:3d}: clipped {r['clipped_fraction']:4.0%}"
          f"  factor {r['mean_clip_scale']:.2f}  norm {r['median_norm']:.2f}")

# %% [markdown]
# *Takeaway:* trained alone, the upper body and the hands are clipped only in their first 50 steps or so;
# trained jointly, nearly every step is clipped, because the face's and the lower body's gradients (two
# to seven times the hands') push the total over the threshold, so the hands' and the upper body's steps
# are scaled by a factor (about 0.6) that those two parts set. Adam divides a step by the gradient's running size, so a constant factor would
# change nothing; this one changes from step to step with the face's own noise. Together with the shared
# random stream, a part in a bundle does not train as the part did alone, and the recipe runs' "5 of 5"
# said nothing about the bundle. The course's fix is the rule, not a tuned knob: every part now trains
# on its own (`m3g_lite.stage1.train_parts`: its own seed, initial weights, data order, dropout draws,
# optimizer and clip), so the part a bundle ships *is* the part the recipe runs measured (a test checks
# that a part comes out the same alone and in a bundle). The paper does not say how its part tokenizers
# train; EMAGE, whose part split M3G follows, trains a separate VQ-VAE per part.
#
# With that rule a bundle's health is its parts' health, and the recipe runs give it over five seeds.
# `part-recipes` takes for each part the recipe with the widest margin there: the upper body's
# `compensated-step` (Eq. 6's forward pass, its step compensated, no dropout) and the hands' TCN
# decoders (TransTCN elsewhere, because it is the other parts' TCN decoders that cost the predictor its
# timing, above); the lower body and the face as the shipped recipe.

# %%
# which recipe row of the recipe runs each part of a candidate is (stage1's part-recipes and tuned-tcn-face)
candidates = {"part-recipes": {"upper": "compensated-step", "hands": "tcn-decoder"},
              "tuned-tcn-face": {"upper": "compensated-step", "hands": "dropout-0.75"}}
for cand, parts_of in candidates.items():
    for split in ("test", "val"):
        rows = [r for r in rec_rows if r["split"] == split and parts_of.get(r["part"]) == r["recipe"]]
        alive = {s: all(min(r["freeze"]) >= ALIVE for r in rows if r["seed"] == s) for s in sorted({r["seed"] for r in rows})}
        weakest = {p: min(min(r["freeze"]) for r in rows if r["part"] == p) for p in parts_of}
        print(f"{cand}, {split} clips: every upper and hands series alive in seeds "
              f"{[s for s, a in alive.items() if a]} of {list(alive)}; weakest series "
              + ", ".join(f"{p} x{w:.3f}" for p, w in weakest.items()))
for cand, recipe in candidates.items():
    part_rows = next((r for r in diag if r["row"] == f"tokenizer {cand}"), None)
    if part_rows is not None:  # the seed-0 bundle as train-tokenizer made it: the parts of the recipe runs, unchanged
        same = all(part_rows["freeze"][sp][p] == next(r["freeze"] for r in rec_rows if r["split"] == sp and r["seed"] == 0
                                                      and r["part"] == p and r["recipe"] == recipe[p])
                   for sp in ("test", "val") for p in recipe)
        print(f"{cand}: the seed-0 bundle's freeze ratios equal its parts' recipe rows:", same)
# issue 30's bars for a shipped M3G, per training seed, against the held-out floors of notebook 07's table
held_rows = {r["method"]: r for r in json.loads((RESULTS / "evaluation_heldout.json").read_text())["summary"]}
statue, ridge = held_rows["training mean pose"]["MSE"]["mean"], held_rows["ridge from audio"]["MSE"]["mean"]
single_fgd = held_rows["single-granular"]["FGD"]["mean"]
print(f"bars: Sync gap >= 0.9x the ground truth's, face MSE >= 20 % below the statue ({statue / 1e-3:.3f} x1e-3) "
      f"and below the ridge ({ridge / 1e-3:.3f}), FGD <= single-granular's ({single_fgd / 1e-3:.2f} x1e-3)")
for name in ("part-recipes-transtcn-face", "part-recipes", "tuned-tcn-face", "mgvqvae-alone", "mgvqvae-joint",
             *(f"mgvqvae-joint seed{s}" for s in (2, 3, 4))):
    for r in sorted((r for r in diag if r["row"] == name), key=lambda r: r["train_seed"]):
        below = 1 - r["MSE"] / statue
        print(f"  {name:26s} seed {r['train_seed']}: Sync gap {r['Sync gap'] / truth['Sync gap']:.2f}x, "
              f"face MSE {r['MSE'] / 1e-3:.3f} ({below:.1%} below the statue{'' if below >= 0.2 else ', short'}), "
              f"FGD {r['FGD'] / 1e-3:.2f}")
# issue 30's real-speech bar (>= 4 of 5 recordings of a real reader follow their speech) on every kept model
from m3g_lite.seedstats import seed_summary

speech = [r for r in diag if r["row"].startswith("real speech ")]
by_row = {name: sorted((r for r in speech if r["row"] == name), key=lambda r: r["train_seed"])
          for name in dict.fromkeys(r["row"] for r in speech)}
ref = by_row.get("real speech shipped", [])
tok_of = {r["row"]: r["tokenizer"] for r in diag if "overrides" in r}  # a candidate row's tokenizer
print("\nreal speech: recordings that pass the shift test (of 5) per training seed; over the seeds, recordings passed"
      "\nand mean synchrony; Welch's p of the per-seed values against the shipped model's (one tokenizer draw, seeds 0-2)")
for name, rs in by_row.items():
    p_pass = seed_summary([r["passed"] for r in rs], [r["passed"] for r in ref]).p if rs is not ref else None
    p_sync = seed_summary([np.mean(r["synchrony"]) for r in rs], [np.mean(r["synchrony"]) for r in ref]).p \
        if rs is not ref else None
    row = name[len("real speech "):]
    label = row if row not in tok_of else f"{row} on {tok_of[row]}"
    seeds = f"seed {rs[0]['train_seed']}" if len(rs) == 1 else f"seeds {rs[0]['train_seed']}-{rs[-1]['train_seed']}"
    print(f"  {label}, {seeds}: " + ", ".join(str(r["passed"]) for r in rs)
          + f"  | {sum(r['passed'] for r in rs)} of {sum(r['of'] for r in rs)}, synchrony "
          f"{np.mean([np.mean(r['synchrony']) for r in rs]):+.3f}"
          + ("" if p_pass is None else f" | p {p_pass:.2g} (passes), {p_sync:.2g} (synchrony)"))

# %% [markdown]
# *Takeaway:* with each part trained on its own, `part-recipes` keeps every upper and hands series
# alive in 5 of 5 seeds on both splits (the weakest printed above), and its seed-0 bundle, made by
# `train-tokenizer`, holds those very parts: the series health of the bundle and of the recipe runs
# agree to the last digit. On the corpus's held-out speech (flite voices) the predictor trained on it
# follows the speech in every training seed (Sync gap 1.25-1.59 times the ground truth's, seeds 0-4)
# with an FGD below the single-granular model's in each. Its face is 19.5, 20.9, 21.4, 19.7 and 19.6 %
# below the statue: 20.6 % on average over seeds 0-2, but three single seeds a few tenths short of 20 %.
#
# **Real speech is where it fails.** The last table runs issue 30's real-speech test on every kept
# model (`m3g_lite.experiments.human_speech`, the README's `results/human_speech.json`: five recordings
# of a real reader, LJ Speech, never committed; a recording passes when the motion's speed follows the
# speech's onsets beyond 95 % of time-shifted controls; the shipped model must pass 4 of 5). The shipped M3G's own
# recipe, on the shipped tokenizer, passes 5, 3 and 5 recordings at its training seeds 0-2 (13 of 15; the
# p-values of the table are against these three models, one tokenizer draw). The predictor on
# `part-recipes` passes 1, 3, 1, 1 and 2 (8 of 25; Welch's p = 0.031 on the per-seed counts), about
# the single-granular model's 4 of 15; its mean synchrony is lower too, but within the seeds' noise
# (p = 0.23). So the course does not ship it: at training seed 0, the seed a shipped checkpoint is,
# it fails the bar (1 of 5 against at least 4). The other rows place it. The `tcn-decoder`
# predictors follow no recording at all, as they follow none of the corpus's speech. `tcn-hands`
# (TCN decoders on the hands only) passes 2, 5 and 0: the widest spread of any row, and within noise
# of the shipped recipe (p = 0.31). Two readings follow. The real-speech test is sensitive to the
# training seed even for the shipped recipe (its seed 1 would fail it), so one model passing it says
# little about a recipe, and a comparison needs several training seeds, as here. And a candidate
# that follows the corpus's voices in every seed can still lose a real one: the flite voices of the
# corpus are the only speech the predictor ever trained on. Which of `part-recipes`' changes (its
# upper body's Eq. 6, its TCN hands and face, each part trained alone) costs the real voice is what
# the next rows ask.
#
# `tuned-tcn-face` asks whether the hands' TCN decoders are the cause: `part-recipes` with the hands
# of `part-tuned` (TransTCN, coarse-to-fine dropout 0.75; alive in 5 of 5 seeds part by part, with the
# thinnest margin, printed above). They are not: its predictors pass 1, 2 and 1 real recordings (4 of
# 15, p = 0.029 against the shipped recipe), as few as `part-recipes`', while their Sync gap on the
# corpus's voices is the highest of any row (1.39-1.81 times the ground truth's). Its face, the same
# face tokenizer, sits at 19.5-21.5 % again. So following the corpus's voices does not predict
# following a real one. What the
# two candidates share is the upper body's recipe (Eq. 6 with its step given back, no dropout), the
# TCN face, and parts trained alone. `mgvqvae-alone` changes only the last: the shipped recipe, each
# part trained on its own, seed 0 (its hands' series are not all alive: the recipe runs found that
# recipe part by part alive in 0 of 5 seeds on the hands; the row asks about the voice, not the series).
# Its predictors pass 0, 3 and 2 recordings (5 of 15, p = 0.078), and their face is 17.9-19.1 % below
# the statue, short of the bar in every seed, while their Sync gap on the corpus is fine (1.33-2.0
# times). So the shipped recipe with its parts trained alone loses the real voice and the face
# too. That left one suspect all three candidates share, the per-part training rule, and one
# confound: each of these tokenizers is seed 0, the shipped one seed 1. `mgvqvae-joint` separates
# the two: the shipped command itself (`--joint`) at seed 0, the seed the selection rule passed over.
# Its predictors pass 1, 2 and 0 recordings (3 of 15), no more than the parts trained alone, and
# their face is 19.3-20.1 % below the statue. So it is not the rule. Every seed-0 bundle measured here,
# whatever its recipe or rule, gives predictors that follow a real voice in 3-8 of 15 (or 25)
# recordings, the shipped bundle (seed 1) 13 of 15. Is that the tokenizer's draw, or were the seed-0
# bundles compared with a lucky one? The next rows measure the shipped recipe at four more draws.

# %% [markdown]
# **How often does a draw follow a real voice?** If the draw decides, the question for a recipe is a
# rate. `mgvqvae-joint seed2` to `seed4` are the shipped command at tokenizer seeds 2-4 (the sweep's
# runs of those seeds: the next cell checks that their series health is the sweep's), each with the
# predictor trained at seeds 0-2 by the shipped predictor recipe. With seed 0 (`mgvqvae-joint`) and
# seed 1 (the shipped bundle, row `shipped`) they are five draws of the shipped recipe. For each draw:
# whether every upper and hands series is alive (the sweep's health rows, section 5's rule), the real
# recordings its three predictors pass, and whether the model `scripts/recipes/train_predictor.sh`
# would ship on it (training seed 0) passes issue 30's bar.

# %%
from m3g_lite.experiments.human_speech import MUST_PASS

draw_rows = {0: "mgvqvae-joint", 1: "shipped", **{s: f"mgvqvae-joint seed{s}" for s in (2, 3, 4)}}
alive_in = {split: healthy_seeds(health, "mgvqvae", 4, split=split) for split in ("test", "val")}
print(f"the shipped recipe (mgvqvae, G=4, --joint) by tokenizer seed: every upper and hands series alive (>= x{ALIVE}),"
      f"\nreal recordings passed (of 5) per predictor training seed, and the seed-0 predictor against the bar (>= {MUST_PASS})")
ships, pairs = [], []
for s, row in draw_rows.items():
    rs = by_row.get(f"real speech {row}", [])
    if not rs:
        print(f"  tokenizer seed {s}: not run yet (scripts/experiments/reship_diagnosis.py --rows '{row}')")
        continue
    ships.append(rs[0]["train_seed"] == 0 and rs[0]["passed"] >= MUST_PASS)
    pairs += [r["passed"] >= MUST_PASS for r in rs]
    print(f"  tokenizer seed {s}: alive on val {s in alive_in['val']}, test {s in alive_in['test']} | passes "
          + ", ".join(str(r["passed"]) for r in rs) + f" ({sum(r['passed'] for r in rs)} of {sum(r['of'] for r in rs)})"
          + f" | seed-0 predictor {'passes' if ships[-1] else 'fails'}")
print(f"draws whose seed-0 predictor passes: {sum(ships)} of {len(ships)}; "
      f"models (draw, training seed) that pass: {sum(pairs)} of {len(pairs)}")
# does the draw decide? One-way ANOVA of the per-model passes across the draws, the shipped draw against the
# other four, and part-recipes (one draw, 5 training seeds) against the shipped recipe's every model
from scipy import stats

per_draw = {s: [r["passed"] for r in by_row.get(f"real speech {row}", [])] for s, row in draw_rows.items()}
if all(len(v) > 1 for v in per_draw.values()):
    pooled = [x for v in per_draw.values() for x in v]
    rest = [x for s, v in per_draw.items() if s != 1 for x in v]
    recipes = [r["passed"] for r in by_row.get("real speech part-recipes", [])]
    print(f"passes per model by draw, one-way ANOVA: p = {stats.f_oneway(*per_draw.values()).pvalue:.2f}; "
          f"the shipped draw ({np.mean(per_draw[1]):.2f} a model) against the other four ({np.mean(rest):.2f}): "
          f"Welch p = {seed_summary(per_draw[1], rest).p:.2f}")
    print(f"part-recipes ({np.mean(recipes):.2f} a model, {len(recipes)} training seeds) against the shipped recipe's "
          f"{len(pooled)} models ({np.mean(pooled):.2f}): Welch p = {seed_summary(recipes, pooled).p:.2f}; models that "
          f"pass: {sum(x >= MUST_PASS for x in recipes)} of {len(recipes)} against {sum(x >= MUST_PASS for x in pooled)} "
          f"of {len(pooled)}")
for s in (2, 3, 4):  # the draws measured here are the sweep's runs of those seeds (the same command)
    mine = next((r for r in diag if r["row"] == f"tokenizer mgvqvae-joint seed{s}"), None)
    if mine is not None:
        sweep_of = {(r["split"], r["part"]): r["freeze"] for r in health
                    if r["variant"] == "mgvqvae" and r["granularities"] == 4 and r["seed"] == s}
        same = all(abs(a - b) < 1e-3 for sp, fr in mine["freeze"].items() for p, f in fr.items()
                   for a, b in zip(f, sweep_of[(sp, p)]))
        print(f"  tokenizer seed {s}: its freeze ratios equal the sweep's seed-{s} run's (within 1e-3): {same}")
# the real-speech test gives a model the audio alone (its recordings come without transcripts): do the draws
# that lose a real voice lose the corpus's timing too once its words are gone? (generation seed 0 each way)
alone = [r for r in diag if r["row"].startswith("audio only ")]
if alone:
    print("\nthe held-out corpus with its words -> from its audio alone, generation seed 0: Sync gap (x the ground truth's);"
          "\nand the same model's real recordings passed")
for r in alone:
    name = r["row"][len("audio only "):]
    pair = next((t for t in diag if t["row"] == name and t["train_seed"] == r["train_seed"] and "overrides" in t), None)
    words = pair["sync_gap_per_gen_seed"][0] if pair else r["with_words_sync_gap_per_gen_seed"][0]
    real = next((t for t in speech if t["row"] == f"real speech {name}" and t["train_seed"] == r["train_seed"]), None)
    print(f"  {name}, training seed {r['train_seed']}: {words / truth['Sync gap']:.2f}x -> "
          f"{r['sync_gap_per_gen_seed'][0] / truth['Sync gap']:.2f}x | real recordings passed "
          + ("-" if real is None else f"{real['passed']} of {real['of']}"))
feat = next((r for r in diag if r["row"] == "audio features"), None)  # what differs in a real voice
if feat is not None:
    print("\nthe audio as the predictor sees it (normalised by the training corpus), mean over recordings / clips:")
    for src in ("real speech", "held-out corpus"):
        f = feat[src]
        print(f"  {src:15s} ({f['n']:2d}): quiet frames {f['quiet_share']:.0%} | onset z median {f['onset_z_p50']:+.2f}, "
              f"90th {f['onset_z_p90']:.2f}, 99th {f['onset_z_p99']:.2f} | amplitude z median {f['amplitude_z_p50']:+.2f}")
rhythm = next((r for r in diag if r["row"] == "audio rhythm"), None)  # and its timing: onsets and pauses
if rhythm is not None:
    for src in ("real speech", "training corpus"):
        f = rhythm[src]
        print(f"  {src:15s} ({f['n']:2d}): onset peaks {f['onset_peaks_per_s']:.1f} a second, "
              f"{f['onset_peaks_per_speaking_s']:.1f} a speaking second | pauses (>= 0.2 s quiet) "
              f"{f['pauses_per_s']:.2f} a second, {f['mean_pause_s']:.2f} s long")
# is it the levels? The same recordings with their onset and amplitude remapped by rank onto the training corpus's
# values (reship_diagnosis.level_matcher): every onset and pause keeps its time, the levels become flite's. The
# motion is tested against the recordings' own onsets, the same 5 generation seeds; the pair is one model's.
levels = [r for r in diag if r["row"].startswith("corpus levels ")]
if levels:
    print("\nreal recordings passed (of 5) on their own levels -> on the corpus's, and mean synchrony over the 5")
    for r in levels:
        print(f"  {r['row'][len('corpus levels '):]}, training seed {r['train_seed']}: {r['passed_own']} -> "
              f"{r['passed_corpus']} | synchrony {np.mean(r['synchrony_own']):+.3f} -> {np.mean(r['synchrony_corpus']):+.3f}")
    change = [np.mean(r["synchrony_corpus"]) - np.mean(r["synchrony_own"]) for r in levels]
    print(f"change in mean synchrony, corpus levels - own, over the {len(change)} models: {np.mean(change):+.3f} "
          f"+- {np.std(change, ddof=1):.3f}; paired t-test p = "
          f"{stats.ttest_rel([np.mean(r['synchrony_corpus']) for r in levels], [np.mean(r['synchrony_own']) for r in levels]).pvalue:.2f}")

# %% [markdown]
# *Takeaway:* five draws of the shipped recipe, three predictors each. Their predictors pass 3, 13,
# 8, 10 and 6 of 15 real recordings. The shipped draw is the best of the five, but the draws differ
# no more than the training seeds make them differ (one-way ANOVA over the 15 models, p = 0.09; the
# shipped draw against the other four, p = 0.06). So "the tokenizer's draw decides", the reading the
# rows above suggested, is not established: the seed-0 bundles had been compared with the luckiest of
# five draws. Against the recipe's fifteen models (2.67 recordings a model) `part-recipes` (1.6) is
# not significantly worse either (p = 0.09). What the table does establish is how rarely one model
# clears issue 30's bar: 4 of the shipped recipe's 15 models pass 4 of 5 recordings (2 of the 5
# seed-0 predictors, the ones `scripts/recipes/train_predictor.sh` would ship), and none of
# `part-recipes`' 5. Series health does not predict it: seed 3, alive on both splits, gives a seed-0
# predictor that fails; seed 4, whose hands lose their 2-frame series, gives one that passes. Only
# the shipped seed 1 has both, and the rule that picked it looked at series health alone. So no
# recipe measured here can ship seed 0 with no rule and keep issue 30's real-speech bar: the shipped
# recipe's seed 0 fails both, `part-recipes`' seed 0 keeps its series and fails the voice, and a
# seed-0 model of either clears the voice about one time in four.
#
# Why a real voice is harder, first what it is not: its missing words. The real-speech test gives a
# model the audio alone (these recordings come without transcripts), but on the corpus the same M3G
# models keep their timing without words: their Sync gap does not fall when the words are removed,
# for the draws that lose a real voice as for the shipped model (the audio-only table
# above; only the single-granular model's falls, 1.25 to 1.05 times). The audio does differ. The real
# reader pauses less (27 % quiet frames against the corpus's 42 %), and her onset envelope has less
# contrast: its quiet frames sit higher and its peaks lower than flite's (the audio table). But those
# levels are not what the predictors miss. With each recording's onset and amplitude remapped by rank
# onto the corpus's values (every frame keeps its place in time, the levels become flite's), the five
# models pass 6 of 25 recordings instead of 9, and their mean synchrony changes by -0.001 +- 0.023
# (paired t-test p = 0.95, last table): no failing model is rescued, and the shipped model loses two
# recordings. What a rank map keeps is the time structure, and there the two differ in one way (the
# rhythm lines of the audio table): the reader speaks at about flite's syllable rate (4.4 onset peaks
# a speaking second against 4.0) but pauses less and half as long (0.35 pauses a second of 0.39 s
# against 0.44 of 0.83 s; the 0.3 s between her sentences are the test's joins). On the corpus the
# long pauses are where speech and stillness part most plainly; in a real reader's speech a
# predictor has to follow the onsets inside the speech. That is the suspect left, measured but not
# tested: training audio with a reader's shorter pauses (the corpus script's `pause_after`), or more
# voices, are the candidates, and this notebook does not train them.

# %% [markdown]
# ## 6. The paper's tables in miniature, with their floors
#
# The paper compares (Table 4) the VQ-VAE with the MGVQ-VAE and with an "unscaled" MGVQ-VAE, sweeps
# the number of granularities 1-5 (Table 2), and replaces TransTCN by a TCN decoder (Table 3, "w/o
# TransTCN"). Here the rows are: `vqvae`; `mgvqvae`, the shipped recipe (which is the paper's
# "unscaled" row plus the repairs of section 3); `eq6-compensated` and `eq6-literal`, the same with
# Eq. 6's division in its two readings (the paper's "MGVQ-VAE" row); `plain-sum`, without
# coarse-to-fine dropout; `tcn-decoder`. Every configuration was trained for 1500 steps (batch 32) on the corpus's train
# split and evaluated on its test clips, by the resumable sweep `scripts/experiments/tokenizer_sweep.sh`, which
# appends each finished run to `results/tokenizer_sweep_*.jsonl`. At a given seed every variant sees
# the same batches in the same order and starts from the same random numbers. The column `n` of the
# summary says how many seeds each row has: the sweep takes hours on a 2-core CPU and was filled in
# over several sessions (5 seeds for VQ-VAE and MGVQ-VAE, 3 for every other row).
#
# Under the variants, the floors of notebook 03 (computed here, in a few seconds), and a row that
# flags any column which cannot rank the variants (its best variant is within 20 % of a constant).

# %%
from m3g_lite.experiments import ablate_tokenizer
from m3g_lite.floors import floor_table

rows = []
for name in ("tokenizer_sweep_variants.jsonl", "tokenizer_sweep_granularity.jsonl"):
    path = RESULTS / name
    if path.exists():
        rows += [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
summary = ablate_tokenizer.summarize(rows, reference=("mgvqvae", 4))
floors = floor_table(data)
print(ablate_tokenizer.format_summary(summary, floors))
print("seeds per row:", {f"{s['variant']} G={s['granularities']}": s["n"] for s in summary if s["part"] == "upper"})

# %% [markdown]
# The same numbers, read as the paper's claims: the mean JRMSE of both rows, Welch's t-test over the
# seeds, and Hedges' g (the difference in pooled standard deviations; |g| > 0.8 is a large effect).

# %%
from m3g_lite.seedstats import seed_summary

cell = {(s["variant"], s["granularities"], s["part"]): s for s in summary}
errors = {}  # (variant, G, part) -> JRMSE per seed, for Welch's test of any pair of rows
for r in rows:
    errors.setdefault((r["variant"], r["granularities"], r["part"]), []).append(r["jrmse"])
parts = ["face", "upper", "hands", "lower", "global"]

def claim(a, b, label):
    if not any(cell.get((*a, p)) and cell.get((*b, p)) for p in parts):
        print(f"{label:30s} not run yet")
        return
    for p in parts:
        x, y = cell.get((*a, p)), cell.get((*b, p))
        if x is None or y is None:
            continue
        t = seed_summary(errors[(*a, p)], errors[(*b, p)])  # Welch's test and Hedges' g, a against b
        pv, g = t.p, t.g
        verdict = "lower" if x["mean"] < y["mean"] else "higher"
        if pv is None:
            print(f"{label:30s} {p:6s}: {x['mean']:.3e} vs {y['mean']:.3e} -> {verdict} (one seed: no test)")
            continue
        sig = "significant" if pv < 0.05 else "not significant"
        print(f"{label:30s} {p:6s}: {x['mean']:.3e} vs {y['mean']:.3e} -> {verdict} ({sig}, p={pv:.2g}, "
              f"g={abs(g):.1f}, n={x['n']}+{y['n']})")

claim((SHIPPED_VARIANT, 4), ("vqvae", 1), "shipped MGVQ-VAE vs VQ-VAE")
claim(("tcn-decoder", 4), ("vqvae", 1), "TCN-decoder MGVQ-VAE vs VQ-VAE")
claim(("eq6-compensated", 4), ("mgvqvae", 4), "Eq. 6 (compensated) vs no Eq. 6")
claim(("eq6-literal", 4), ("mgvqvae", 4), "Eq. 6 (literal) vs no Eq. 6")
claim(("mgvqvae", 4), ("plain-sum", 4), "coarse-to-fine dropout vs plain")
claim(("mgvqvae", 4), ("tcn-decoder", 4), "TransTCN vs TCN decoder")
counts = sorted({s["granularities"] for s in summary if s["variant"] == "mgvqvae"})
if len(counts) > 1:
    best = {p: min((s for s in summary if s["variant"] == "mgvqvae" and s["part"] == p), key=lambda s: s["mean"])["granularities"]
            for p in parts}
    print("granularity count with the lowest mean error, per part:", best)
    for g in counts:
        if g != 4:
            claim(("mgvqvae", g), ("mgvqvae", 4), f"G={g} vs G=4")
else:
    print("granularity sweep (Table 2): not run yet")

# %% [markdown]
# **Why the hands may not separate the two.** A measured check, not a guess: the script
# `scripts/experiments/hands_capacity.py` trains hands-only tokenizers of both kinds at the shipped setting,
# at twice the width (80) and for twice the steps (3000), one seed each, and appends each run to
# `results/tokenizer_hands_capacity.jsonl`. Next to them, the k-means floor of the table above.

# %%
from m3g_lite.floors import KMEANS_NAME

cap_path = RESULTS / "tokenizer_hands_capacity.jsonl"
cap = [json.loads(line) for line in cap_path.read_text().splitlines() if line.strip()] if cap_path.exists() else []
kmeans_hands = next(v["hands"] for k, v in floors.items() if k.startswith(KMEANS_NAME))
print(f"hands JRMSE (x1e-2), hands-only tokenizers, seed 0; {KMEANS_NAME}: {approx(kmeans_hands / 1e-2, '.3f')} "
      "(fitted here: ≈ marks digits that move with the CPU)")
for setting in dict.fromkeys(r["setting"] for r in cap):
    got = {r["variant"]: r for r in cap if r["setting"] == setting}
    cells = "  ".join(f"{v} {got[v]['jrmse'] / 1e-2:.3f} ({got[v]['seconds']:.0f} s)" if v in got else f"{v} -"
                      for v in ("vqvae", "mgvqvae"))  # seconds: the run's wall-clock, one core, as the file stored it
    first = next(iter(got.values()))
    print(f"  {setting:9s} (width {first['hidden']}, {first['steps']} steps): {cells}")

# %% [markdown]
# One seed says little. Twice the steps is the setting that moved both variants most, so it was rerun
# at five seeds (`scripts/experiments/hands_capacity.py --settings "steps x2" --seeds 5`, about 12 minutes of one
# core per seed, in `results/tokenizer_hands_steps.jsonl`). At a given seed both variants see the same
# batches in the same order, so the two runs of a seed form a pair. Below are the pairs, Welch's test,
# which ignores the pairing, the paired t-test, which uses it, and Hedges' g.

# %%
from m3g_lite.seedstats import paired_p, seed_summary

steps_path = RESULTS / "tokenizer_hands_steps.jsonl"
st = [json.loads(line) for line in steps_path.read_text().splitlines() if line.strip()] if steps_path.exists() else []
by_seed = {(r["variant"], r["seed"]): r["jrmse"] for r in st}
pair_seeds = sorted(s for v, s in by_seed if v == "mgvqvae" and ("vqvae", s) in by_seed)
mg_h, vq_h = [by_seed["mgvqvae", s] for s in pair_seeds], [by_seed["vqvae", s] for s in pair_seeds]
print("hands JRMSE (x1e-2), hands-only tokenizers, 3000 steps, width 40")
for s, a, b in zip(pair_seeds, mg_h, vq_h):
    print(f"  seed {s}: MGVQ-VAE {a / 1e-2:.3f}  VQ-VAE {b / 1e-2:.3f}  difference {(a - b) / 1e-2:+.3f}")
if len(pair_seeds) >= 2:
    t = seed_summary(mg_h, vq_h)
    ref = seed_summary(vq_h)
    print(f"MGVQ-VAE {t.mean / 1e-2:.3f} ± {t.std / 1e-2:.3f}, VQ-VAE {ref.mean / 1e-2:.3f} ± {ref.std / 1e-2:.3f} "
          f"(n={t.n}); MGVQ-VAE lower in {sum(a < b for a, b in zip(mg_h, vq_h))} of {t.n} seeds")
    print(f"Welch p = {t.p:.2g}, paired t-test p = {paired_p(mg_h, vq_h):.2g}, Hedges' g = {t.g:.1f}")
else:
    print("not run yet")

# %% [markdown]
# **Takeaway.** At twice the steps the MGVQ-VAE reconstructs the hands better than the VQ-VAE: lower
# in every seed, significant by both tests, with a large effect. At the sweep's 1500 steps the two do
# not separate on the hands (the table above). So the hands column of Table 4 in miniature measures a
# budget that is too small for the hands, the part with the most channels (180 of them), and not an
# absence of benefit from the granularities at equal steps. At equal compute it is another matter:
# each run's seconds (in brackets above, one seed) put an MGVQ-VAE run at about twice a VQ-VAE run,
# and the VQ-VAE given twice the steps, about the MGVQ-VAE's time at the shipped steps, reconstructs
# the hands better than that MGVQ-VAE. We did not rerun the whole sweep at 3000 steps: that would
# cost twice its hours.

# %% [markdown]
# ### How smooth is a reconstruction?
#
# Notebook 07 finds generated motion about twice as jerky as the data. Before blaming the predictor,
# ask the tokenizer: the predictor can only choose tokens, and the decoder turns any tokens into
# motion. `scripts/experiments/reconstruction_smoothness.py` puts the test clips through every tokenizer the
# sweep kept and divides the reconstruction's mean acceleration (and jerk, and speed) of the
# gesturing joints by the ground truth's, averaged over clips: 1 is as smooth as the data
# (`results/tokenizer_smoothness.jsonl`). For the VQ-VAE and the MGVQ-VAE it also decodes the
# encoders' latents *without* quantising them ("continuous"): if that is smooth, the jitter is in
# the codes, not in the decoder.

# %%
from scipy import stats

sm_path = RESULTS / "tokenizer_smoothness.jsonl"
sm = [json.loads(line) for line in sm_path.read_text().splitlines() if line.strip()] if sm_path.exists() else []
groups = {}
for r in sm:
    groups.setdefault((r["variant"], r["granularities"], r["reading"]), []).append(r)
print(f"{'tokenizer':22s}{'reading':>12s}{'accel':>16s}{'jerk':>16s}{'speed':>16s}   n")
for (v, g, reading), rs in sorted(groups.items()):
    cells = "".join(f"{np.mean([r[k] for r in rs]):>10.2f} ± {np.std([r[k] for r in rs], ddof=1) if len(rs) > 1 else 0:.2f}"
                    for k in ("accel", "jerk", "speed"))
    print(f"{v + ' G=' + str(g):22s}{reading:>12s}{cells}   {len(rs)}")
mg = [r["accel"] for r in groups.get(("mgvqvae", 4, "tokens"), [])]
vq = [r["accel"] for r in groups.get(("vqvae", 1, "tokens"), [])]
if len(mg) > 1 and len(vq) > 1:
    print(f"MGVQ-VAE vs VQ-VAE, acceleration ratio: {np.mean(mg):.2f} vs {np.mean(vq):.2f}, "
          f"Welch p = {stats.ttest_ind(mg, vq, equal_var=False).pvalue:.2g}")

# %% [markdown]
# Read the table as a diagnosis:
# - every tokenizer's reconstruction is **about twice as jerky as the data** (ratio 1.7-3.1) while
#   its speed is near the data's (1.1-1.3x): the motion is right in the large and trembles in the
#   small. The predictor inherits this: notebook 07's generated motion, decoded as the paper does, is
#   no smoother than the reconstruction it is decoded by.
# - the VQ-VAE's decoder fed its encoder's latents directly ("continuous") is nearly as smooth as
#   the data; through the codebook it is about twice as jerky. So the VQ-VAE's jitter is
#   **quantisation**: one token per frame, and neighbouring frames that snap to different codes.
#   (For the MGVQ-VAE the continuous reading is worse, not better: its four decoders were trained
#   only on codes and never saw latents between them; that reading says little there.)
# - the multi-granular tokenizer is smoother than the single-granular one: the printed Welch line
#   compares them over the sweep's seeds. Coarse tokens cannot snap every frame.
#
# Can the recipe fix it, and at what price? `scripts/experiments/smoothness_recipe.py` retrains the upper body
# and hands (seed 1, the shipped seed) with Eq. 7's acceleration term weighted more than the paper's
# 1, and for twice the steps (`results/tokenizer_smoothness_recipe.jsonl`):

# %%
from m3g_lite import pairing as P

rc_path = RESULTS / "tokenizer_smoothness_recipe.jsonl"
rc = [json.loads(line) for line in rc_path.read_text().splitlines() if line.strip()] if rc_path.exists() else []
print(f"{'setting':10s}{'steps':>7s}{'accel':>8s}{'speed':>8s}{'bandwidth Hz':>14s}{'upper x1e-2':>13s}{'hands x1e-2':>13s}")
for r in rc:
    print(f"{r['setting']:10s}{r['steps']:>7d}{r['accel']:>8.2f}{r['speed']:>8.2f}{r['bandwidth_hz']:>14.1f}"
          f"{r['upper'] / 1e-2:>13.3f}{r['hands'] / 1e-2:>13.3f}")
gt_bw = np.mean([P.bandwidth_hz(m) for m in data.eval_motions])
print(f"ground truth bandwidth: {gt_bw:.1f} Hz (95 % of the velocity's power below it)")

# %% [markdown]
# *Takeaway:* the recipe does not buy smoothness cheaply here. Weighting the acceleration term 3x
# gains little (about 2.1x to 2.0x the data's acceleration) for about 8 % more upper-body error;
# 10x brings the reconstruction to about 1.6x and its bandwidth from about 13 Hz to 9 Hz, for about
# 35 % more upper-body error and 8 % more on the hands. Twice the steps lowers the error (upper
# body about a quarter) and the jerkiness a little (about 2.0x): training longer helps without a
# trade, but slowly. One seed each, so read these as sizes, not tests. The shipped recipe keeps
# Eq. 7's weights of 1: the jitter is the price of quantising one token per frame at this budget,
# and notebook 07 reads its Accel column knowing that the tokenizer, not the predictor, sets most
# of it. The cure that costs no error comes after the decoder: the excess is a flicker above the
# data's own frequencies, and notebook 07 (section 5b) removes it with a low-pass whose width is
# fitted to the training motion's bandwidth (`m3g_lite/smoothing.py`, a named deviation).

# %% [markdown]
# **What reproduces and what does not.** The printed lines are the evidence; this reads them as of
# this execution (`n` in the summary says how many seeds each row has).
#
# - **Table 4, MGVQ-VAE against VQ-VAE, 5 seeds:** the MGVQ-VAE's error is lower on the face, the
#   upper body, the lower body and the translation, each significant (p < 0.05) with a large effect
#   (|g| > 1.5). On the **hands** the two are equal within noise at the sweep's 1500 steps, so there
#   the paper's claim is not shown. The reason, as measured: at 1500 steps the hands are still
#   learning. Hands-only runs at twice the steps lower both (and bring both below the k-means floor).
#   Over 5 paired seeds, the MGVQ-VAE is then lower in every seed, significant by Welch's and by the
#   paired test. Twice the width helps both a little without separating them (one seed only). So the
#   claim holds for the hands at equal *steps*, once both have enough of them. Not at equal compute:
#   an MGVQ-VAE training step costs about 2.4 times a VQ-VAE step here, in time and in FLOPs (G
#   encoders and decoders; section 5's recipe runs measure both), and given that budget the VQ-VAE
#   is below the MGVQ-VAE on the hands in every one of five seeds (the paired lines there). The
#   twice-the-steps budget was also chosen after one-seed runs, so the p-value it earned is not a
#   prespecified test. On the upper body the MGVQ-VAE stays ahead at equal time and at equal FLOPs.
# - **Eq. 6** (both readings, 3 seeds each, against the shipped recipe, which is the paper's
#   "Unscaled" row): the paper finds the division helps; here it hurts. With either start the error
#   is higher on every column: significantly on face, upper body and hands with the compensated
#   start, on face and upper body with the literal one. This is why the shipped recipe leaves Eq. 6
#   out.
# - **Coarse-to-fine dropout** (`plain-sum` is without it; 3 seeds): without it the error is *lower*
#   on the upper body (significantly) and on the face (not significantly), about the same on hands
#   and lower body, and higher on the translation (significantly at 2 seeds, no longer at 3); but
#   section 5's health table shows what the dropout buys: without it the hands' coarse series carry
#   nothing, in every seed. A trade between reconstruction and series that carry information, which
#   the course's recipe makes in favour of the granularities.
# - **TransTCN** (Table 3's "w/o TransTCN" is `tcn-decoder`; 3 seeds): the plain TCN decoder
#   reconstructs face and upper body significantly better here, hands, lower body and translation
#   within noise, and (section 5, five seeds) keeps every series alive where TransTCN loses one: the
#   paper's largest Table 3 effect is not reproduced on this corpus's reconstruction. It is in
#   generation: the predictor trained on a TCN-decoder tokenizer stops following the speech (section
#   5's last table; notebook 07's ablation saw it first, on a paired metric).
# - **Table 2, the number of granularities** (G = 4 has the MGVQ-VAE's 5 seeds, every other count
#   three): the face error falls with every granularity added up to four (G = 1, 2 and 3 each
#   significantly above G = 4, p < 0.01), and so does the lower body's (G = 2 and G = 3 significantly
#   above G = 4); on the upper body one granularity is significantly worse than four, two and three
#   lie in between without a significant difference. G = 5 ties G = 4 on every column (every p > 0.25),
#   and G = 4 has the lowest mean error on every column but the hands'.
#   On the hands no count separates from another. So more granularities help up to four and the
#   fifth adds nothing measurable, close to the paper's finding that G = 4 is best, with G = 5 a tie
#   here
#   rather than a loss. G = 1 *is* the VQ-VAE: with one series TransTCN has no transposed stage and
#   the dropout nothing to drop, so its numbers equal the VQ-VAE's seed for seed.
# - **Floors:** both tokenizers are far below the trivial floors in every column, so every column
#   can rank them; a k-means codebook of single frames is still lower than both on the face, hands
#   and lower body. Only on the upper body do the tokenizers beat it, both of them: the VQ-VAE by a
#   little (0.127 against 0.131), the MGVQ-VAE clearly (0.109). The floor-check row flags the hands
#   and the lower body, where no variant at all gets below it.

# %% [markdown]
# ## 7. One small configuration, live
#
# The whole sweep is too long for a notebook; here is one cell of it, small: upper body only, 2
# granularities against the VQ-VAE, 60 steps each, one seed. (Too short to decide anything: it
# shows the machinery the sweep ran.) After 60 steps even the first decimal moves with the CPU's
# arithmetic (7.3 here, 7.8 with AVX2 kernels), so the numbers print behind "≈" and the cell checks
# only what holds on any CPU: the two-granularity model is ahead at this point.

# %%
from m3g_lite.experiments.ablate_tokenizer import evaluate_tokenizers
from m3g_lite.stage1 import train_tokenizers
from m3g_lite.train import TrainConfig

small = TrainConfig(steps=60, batch_size=16, log_every=30)
short = {}
for variant, g in (("vqvae", 1), ("mgvqvae", 2)):
    tok, res = train_tokenizers(data, variant, g, ("upper",), small)
    short[g] = evaluate_tokenizers(tok, data.eval_motions[:1])["upper"]["jrmse"]
    print(f"{variant:8s} G={g}: upper JRMSE {approx(short[g] / 1e-2, '.1f')} x1e-2 (Rot6D MSE) after {res.steps_done} steps")
print("G=2 ahead of G=1 after 60 steps:", short[2] < short[1])
assert short[2] < short[1]

# %% [markdown]
# ## 8. Explore it yourself
#
# Pick the tokenizer (G = 1 or G = 4), a clip, and which granularities to decode; the widget draws
# the upper-body token timelines under the annotations and the middle frame of the reconstruction.

# %%
# NBVAL_IGNORE_OUTPUT
from m3g_lite.explorer import TokenizerExplorer

explorer = TokenizerExplorer({"MGVQ-VAE (G=4)": mg_tok, "VQ-VAE (G=1)": vq_tok},
                             dict(zip(data.eval_ids, data.eval_motions)),
                             {i: load_annotations(DATA / "annotations" / f"{i}.json") for i in data.eval_ids})
explorer

# %% [markdown]
# ## Summary
# - The MGVQ-VAE encodes a part into G token series of 1, 2, 4, 8 frames per token against one
#   codebook, and reconstructs by summing G decoders. A two-granularity one fits in one class; with the
#   library's weights loaded it gives the library's tokens and motion exactly, and even it needs
#   notebook 02's codebook cures to keep more than a few codes alive.
# - A series can be present and carry nothing. Input dependence, perplexity and the freeze test find
#   it; under the literal reading of Eq. 6 (PyTorch's default weights, divided by the kernel size) the
#   8-frame series is such a position code. The compensated initialisation repairs the start, but
#   Eq. 6 still loses, and the five-seed recipe runs find why: under Adam a conv ks times larger
#   moves ks times less. Giving those convs ks times the step (Eq. 6's forward pass kept) removes the
#   loss, and three times the steps make up for it. So the shipped recipe leaves Eq. 6 out and relies
#   on notebook 02's codebook cures and coarse-to-fine dropout.
# - What each series carries, measured by freezing it, with one gesture level per frame (the
#   shortest gesture covering it; no level holds half the frames, the hands have three): in the
#   shipped tokenizer every series of upper body and hands carries information. Over five seeds and
#   63 held-out clips the hands' coarser series favour phrase frames (the paper's picture, as a
#   gradient), the upper body's do not (with the TCN decoders they favour phrase over word frames,
#   not over beats); in frequency both parts' coarser series carry slower motion, in both recipes.
# - One run is one seed: the shipped recipe keeps every upper-body series alive in 3 of 5 seeds and
#   every hands series in none when a part is trained alone, and the sweep's bundles lose a hands
#   series in two of five. With the "w/o TransTCN" decoders every series lives in 5 of 5 seeds of
#   both parts, bundles included, but the shipped predictor trained on that tokenizer stops following
#   the speech: a tokenizer is judged by the predictor built on it too. A bundle trained as one model
#   does not train its parts as they train alone (one random stream, one gradient clip that the face
#   and lower body trigger in nearly every step), so each part now trains on its own, and
#   `part-recipes` keeps every upper and hands series alive in 5 of 5 seeds. Its predictor follows the
#   corpus's speech in every training seed but a real reader's less often than the shipped model's
#   seeds (8 of 25 recordings against 13 of 15; 1 of 5 at seed 0), so the shipped seed is still the
#   one a rule on the validation clips picked. Over five draws of the shipped recipe, three
#   predictors each, 4 of 15 models clear issue 30's real-speech bar (2 of the 5 seed-0 ones), the
#   draws differ no more than the training seeds do (p = 0.09), and `part-recipes` is within that
#   noise too (p = 0.09); only the shipped seed 1 both keeps every series and clears the bar. So no
#   recipe measured ships seed 0 with no rule and keeps that bar. A real voice is not hard for want of
#   its words (the models keep their timing on the corpus without them), nor for its levels (remapped
#   onto the corpus's, they rescue no model); its shorter pauses are the suspect left, and a real voice
#   is a test the corpus cannot stand in for.
# - Tables 2-4 in miniature, with floors, Welch's test and Hedges' g: over 5 seeds the MGVQ-VAE beats
#   the VQ-VAE significantly on face, upper body, lower body and translation, and on the upper body
#   it stays ahead when the VQ-VAE gets the same training time or FLOPs. On the hands it does not at
#   1500 steps; it does at twice the steps (lower in each of 5 paired seeds), but an MGVQ-VAE step
#   costs 2.4 VQ-VAE steps, and at equal compute the VQ-VAE is ahead on the hands in every seed. More
#   granularities help up to four (three seeds per count), and a fifth adds nothing measurable.
# - Every tokenizer's reconstruction is about twice as jerky as the data. For the VQ-VAE that is
#   quantisation (its decoder fed continuous latents is nearly as smooth as the data); the MGVQ-VAE
#   is significantly smoother than the VQ-VAE; the recipe buys smoothness only with error (Eq. 7's
#   acceleration term x10) or slowly, with more steps; a low-pass after the decoder does it
#   without error (notebook 07, section 5b).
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
# 1. **Build · Kernel scaling.** Write `MyScaledConv1d`, a drop-in `nn.Conv1d` that computes Eq. 6,
#    `Conv(f, ks, s, p) / ks`, for any kernel size, stride and padding, bias included. Then explain why
#    dividing a conv by a constant changes training under Adam although it does not change what the
#    network can represent.
# 2. **Build · Mean pooling over 2^i frames.** Write `pool(h, i)`: (B, T, D) in, the means of
#    consecutive blocks of 2^i frames out, for any T (a last, shorter block is completed by repeating
#    the last frame): the predictor's "mean view" (Eq. 11).
# 3. **Predict · How many codes does a dead series use?** In section 3, before the literal reading's
#    measurements.
# 4. **Investigate · Repair the collapse.** Start from the literal recipe and bring every series of
#    the upper body back to life within the shipped 1500 steps: perplexity 4 or more and a freeze
#    ratio of x1.05 or more. Which of the changes of section 3 does the coarse series need, and why
#    (look at the input dependence and the freeze ratio the check prints)?
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** Under Adam, the compensated Eq. 6 network and the unscaled one start from the same
#   function. What single change to the optimiser would make their whole training runs identical
#   (up to rounding, and ignoring the gradient clipping of `TrainConfig.grad_clip`: why does it matter)?
# - **Q2.** The corpus's phrase gestures last 27-64 frames, longer than the largest token (8 frames) at
#   G = 4. Why might G = 5 still not help, as the paper also found? Check your answer against the
#   granularity sweep's rows.
#
# **A project** (longer than a lesson, not checked): in two of the five seeds one hands series died
# (section 5's per-seed lines: its input dependence fell below 0.1 while the live ones sit at 0.2-1.7).
# Notebook 02's dead-code reset re-seeds a code that nothing uses; design the analogue for a series
# that the decoder does not listen to. How would you detect it during training, cheaply, and what would
# you re-initialise? Test your cure on those seeds with `python -m m3g_lite ablate-tokenizer
# --save-dir ...` and `python -m m3g_lite sweep-health`.

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** Scale each Eq. 6 convolution's learning rate by its kernel size (a parameter group per kernel
#    size, lr x ks). Adam's step is nearly invariant to the gradient's scale, so both networks move
#    each *weight* by about lr per step; but the compensated network's effective weight is weight / ks,
#    so its function moves ks times slower. With lr x ks the effective weights take the same steps,
#    and the runs agree up to rounding and Adam's epsilon (whose size relative to the gradients now
#    differs). Gradient clipping breaks the equality: it clips the *global* gradient norm, and the
#    compensated network's gradients are ks times smaller, so the two clip at different steps, by
#    different factors.
#
# **Q2.** Each series' encoder already sees far more than its token size: the receptive field is
#    (2 n_res + 5) 2^i frames, 72 frames for the 8-frame series, so phrase-scale context reaches the
#    coarsest tokens at G = 4. A 16-frame series adds only four tokens per 64-frame window for the
#    predictor to guess from speech, another decoder whose output is added to the sum, and another
#    share of the same codebook. Notebook 04's Table 2 rows say whether G = 5 helps here.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Kernel scaling.**

# %%
from m3g_lite.course import checks

# SOLUTION: a drop-in nn.Conv1d whose output is Eq. 6's, Conv(f, ks, s, p) / ks, bias included
from torch import nn


class MyScaledConv1d(nn.Conv1d):
    """Eq. 6: Conv(f, ks, s, p) / ks."""

    def forward(self, x):
        return super().forward(x) / self.kernel_size[0]
# END SOLUTION

checks.scaled_conv(MyScaledConv1d)

# %% [markdown]
# **Exercise 2 · Build · Mean pooling over 2^i frames.**

# %%
from m3g_lite.course import checks

# SOLUTION: return (B, ceil(T / 2^i), D), the mean of every block of 2^i consecutive frames (the last block completed with the last frame)
def pool(h, i):
    """(B, T, D) -> (B, ceil(T / 2^i), D): means of consecutive blocks of 2^i frames."""
    m = token_size(i)  # 2^i frames a block
    extra = (-h.shape[1]) % m
    if extra:
        h = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], dim=1)
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(dim=2)
# END SOLUTION

checks.mean_pool(pool)

# %% [markdown]
# **Exercise 4 · Investigate · Repair the collapse.** Section 3 showed the literal
# recipe's 8-frame series dead. Write `make_config(part)`: start from the literal recipe (its five
# settings, in the docstring, each differ from the shipped defaults) and change only what you think
# brings the upper body's series back. The check trains the upper body with your config for 1500
# steps on the corpus, as long as the shipped tokenizer trains (about a minute on a laptop CPU), then
# prints, for each series of the held-out clips, its perplexity, the codes it used, the input
# dependence of its latents (section 3: 0.01 or less is a position code) and its freeze ratio. It
# passes when **every** series is alive by both of section 3's tests: perplexity 4 or more, and
# freezing it raises the error by at least 5 % (x1.05). A series can use many codes and still carry
# nothing: that is what the freeze ratio sees. Run it once on the literal recipe unchanged and read
# the columns before changing anything: does the encoder fail, the codebook, or neither? Then change
# one thing at a time. (`outcomes.coarse_series_alive(make_config, seed=1)` retrains from another
# start: a change that revives the series only sometimes is not a repair.)

# %%
from m3g_lite.course import outcomes
from m3g_lite.part_tokenizers import part_config

# SOLUTION: return the literal recipe's TokenizerConfig with the changes the check's numbers point at
def make_config(part):
    """The tokenizer config of ``part`` (the check asks for "upper", G = 4): the literal recipe, repaired.

    The literal recipe: part_config(part, scaled=True, scaled_init="pytorch", reset_dead_codes=False,
    codebook_init="random", drop_fine=0.0).
    """
    # Measured over seeds 0-4 at the check's 1500 steps (scripts/experiments/exercise4_configs.py,
    # results/exercise4_configs.jsonl): the literal recipe's 8-frame latent barely depends on the input
    # (~1e-4: Eq. 6 on PyTorch's weights starts encoder 3's output about 4^3 times too small); with the
    # codebook cures alone its 8-frame series stays on about one code in 5 of 5 seeds; with Eq. 6's
    # compensated start and the cures every series is alive in 3 of 5, and with coarse-to-fine dropout
    # added to those in 0 of 5; the shipped defaults (Eq. 6 dropped, cures, dropout), trained upper body
    # alone, 3 of 5. Dropping Eq. 6 (the paper's "Unscaled" row) and curing the codebook keeps every
    # series alive in 5 of 5 seeds (the 8-frame freeze ratio x1.08-x1.44); the plain sum (Eq. 5) stays.
    return part_config(part, scaled=False, reset_dead_codes=True, codebook_init="kmeans", drop_fine=0.0)
# END SOLUTION

outcomes.coarse_series_alive(make_config)
