# %% [markdown]
# # 04 · Multi-granular tokens: the MGVQ-VAE
#
# **Learning goals**
# - build the MGVQ-VAE of the paper (Eq. 2-7): G encoders, one token series per granularity
#   (1, 2, 4, 8 frames per token), one shared codebook, G TransTCN decoders whose outputs are summed;
# - see the token series of each granularity under the speech and the corpus's gesture annotations;
# - decode one granularity alone and see what it carries;
# - read the paper's reconstruction tables in miniature, computed on our corpus, mean ± std over
#   seeds with a significance test, and say plainly what reproduces and what does not.
#
# **Modules explained:** `m3g_lite.tokenizer` (`MGVQVAE`, `PartTokenizers`), `m3g_lite.tcn`
# (`ScaledConv1d`: Eq. 6; `TransTCNDecoder`: Eq. 5), `m3g_lite.ablation` (the tables),
# `m3g_lite.explorer` (timelines and the explorer widget), `m3g_lite.metrics` (JRMSE).

# %%
import m3g_lite

m3g_lite.setup(seed=0, threads=2)

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from m3g_lite.ablation import load_or_train_tokenizers, tokenizer_data
from m3g_lite.corpus import load_annotations

DATA, CHECKPOINTS, RESULTS = Path("../data_samples"), Path("../checkpoints"), Path("../results")
data = tokenizer_data(DATA)
mg_tok = load_or_train_tokenizers(CHECKPOINTS / "tokenizer_mgvqvae.pt", data, variant="mgvqvae", granularities=4)
vq_tok = load_or_train_tokenizers(CHECKPOINTS / "tokenizer_vqvae.pt", data, variant="vqvae")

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
# ## 3. Token timelines under the gestures
#
# One held-out clip of the corpus: the four upper-body token series, each token a bar of its
# length, coloured by token id, above the upper-body gestures the corpus annotated.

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
# *Takeaway:* read the printed rates against their maxima. The 1-, 2- and 4-frame series change a
# few times a second, far below their maxima: their tokens repeat across held poses and change
# with the gestures. The 8-frame series barely changes at all: in this checkpoint the coarsest
# series has collapsed onto almost one code, so it carries next to nothing. (With Eq. 6's
# scaling, coarse latents start about ten times smaller than fine ones, see `m3g_lite/tcn.py`;
# section 5 shows whether scaling pays off on our data.)

# %% [markdown]
# ## 4. What each granularity carries
#
# Decode each series alone and look at the right wrist's height, and at how much each series'
# output moves (mean absolute frame-to-frame change of its 78 channels).

# %%
from m3g_lite.skeleton import JOINT_NAMES

wrist = JOINT_NAMES.index("right_wrist")
T = 240
seg = motion.slice(0, T)
tok_seg = mg_tok.encode_motion(seg)
fig, axes = plt.subplots(1, c.granularities + 1, figsize=(11, 2.4), sharey=True)
t = np.arange(T) / 30
orig_h = seg.joints()[:, wrist, 1]
axes[0].plot(t, orig_h, color="k")
axes[0].set(title="original", xlabel="time (s)", ylabel="right wrist height (m)")
for i, s in enumerate(c.sizes):
    m_i = mg_tok.decode_tokens(tok_seg, only=i, start_trans=seg.trans[0], betas=seg.betas)
    axes[i + 1].plot(t, m_i.joints()[:, wrist, 1])
    axes[i + 1].set(title=f"only {s} frame{'s' if s > 1 else ''}/token", xlabel="time (s)")
plt.tight_layout()
plt.show()
with torch.no_grad():
    motion_amount = [float(p.diff(dim=1).abs().mean()) for p in out.per_granularity]
    level = [float(p.abs().mean()) for p in out.per_granularity]
for s, a, l in zip(c.sizes, motion_amount, level):
    print(f"size {s}: mean |output| {l:.3f}, mean |change per frame| {a:.4f}")

# %% [markdown]
# *Takeaway:* no series alone reproduces the wrist's path: the decoders were trained to be
# summed (Eq. 5), and each alone gives an offset, partial curve. The 1-frame series has the largest
# output (it carries most of the pose), the 2- and 4-frame series carry most of the change per
# frame (the gesture strokes), and the collapsed 8-frame series a constant.

# %% [markdown]
# ## 5. The paper's tables in miniature
#
# The paper compares (Table 4) the VQ-VAE with the MGVQ-VAE and with an "unscaled" MGVQ-VAE (no
# division by the kernel size, Eq. 6), sweeps the number of granularities 1-5 (Table 2), and
# replaces TransTCN by a TCN decoder (Table 3, "w/o TransTCN"). Every configuration here was trained
# for 400 steps with 3 seeds on the corpus's train split and evaluated on its test clips, by
#
#     python -m m3g_lite ablate-tokenizer --data data_samples --variants vqvae mgvqvae unscaled tcn-decoder --granularities 4 --steps 400 --seeds 3 --threads 1 --json
#     python -m m3g_lite ablate-tokenizer --data data_samples --variants mgvqvae --granularities 1 2 3 5 --steps 400 --seeds 3 --threads 1 --json
#
# (about 15 minutes each on a 2-core CPU; the JSON is in `results/`). 400 steps is far less than
# the shipped checkpoints' 1500: differences of training length are not in these tables.

# %%
from m3g_lite.ablation import format_table, summarize_results

rows = []
for name in ("tokenizer_ablation_variants.json", "tokenizer_ablation_granularity.json"):
    rows += json.loads((RESULTS / name).read_text())["results"]
summary = summarize_results(rows, reference=("mgvqvae", 4))
print(format_table(summary))

# %% [markdown]
# The same numbers, read as the paper's claims. Each line is computed: the mean JRMSE of both rows,
# and Welch's t-test over the 3 seeds (with 3 seeds only large differences can reach p < 0.05).

# %%
cell = {(s["variant"], s["granularities"], s["part"]): s for s in summary}
parts = ["face", "upper", "hands", "lower", "global"]

def claim(a, b, label):
    for p in parts:
        x, y = cell.get((*a, p)), cell.get((*b, p))
        if x is None or y is None:
            continue
        pv = y["p_vs_reference"] if a == ("mgvqvae", 4) else x["p_vs_reference"]
        verdict = "lower" if x["mean"] < y["mean"] else "higher"
        sig = "significant" if pv is not None and pv < 0.05 else "not significant"
        print(f"{label:34s} {p:6s}: {x['mean']:.3e} vs {y['mean']:.3e} -> {verdict} ({sig}, p={pv:.2g})")

claim(("mgvqvae", 4), ("vqvae", 1), "MGVQ-VAE vs VQ-VAE")
claim(("mgvqvae", 4), ("unscaled", 4), "scaled vs unscaled")
claim(("mgvqvae", 4), ("tcn-decoder", 4), "TransTCN vs TCN decoder")
best = {p: min((s for s in summary if s["variant"] == "mgvqvae" and s["part"] == p), key=lambda s: s["mean"])["granularities"]
        for p in parts}
print("granularity count with the lowest mean error, per part:", best)

# %% [markdown]
# **What reproduces and what does not.** A claim of the paper holds on our data where its line
# above says *lower* and *significant*. Read that way, **none of the paper's tokenizer claims is
# reproduced at this budget**: the MGVQ-VAE is lower than the VQ-VAE on some parts and higher on
# others, scaling and TransTCN do not win consistently, and the seed-to-seed spread (the ± in the
# table) is as large as the differences. The granularity count with the lowest mean error differs
# from part to part instead of being 4 everywhere. Reasons we can name: 400 steps is short (the
# shipped checkpoints, trained 1500 steps with one seed, do show the MGVQ-VAE lower on upper, hands
# and lower body: `python -m m3g_lite train-tokenizer` prints it), our models are small, our corpus
# is synthetic with few fast movements, and its coarsest token series collapse (section 3). The
# paper trained far longer on real motion capture. Exercise 3 asks you to rerun with more steps.

# %% [markdown]
# ## 6. One small configuration, live
#
# The whole sweep is too long for a notebook; here is one cell of it, small: upper body only, 2
# granularities against the VQ-VAE, 60 steps each, one seed. (Too short to decide anything: it
# shows the machinery the sweep ran.)

# %%
from m3g_lite.ablation import evaluate_tokenizers, train_tokenizers
from m3g_lite.metrics import format_jrmse
from m3g_lite.train import TrainConfig

small = TrainConfig(steps=60, batch_size=16, log_every=30)
for variant, g in (("vqvae", 1), ("mgvqvae", 2)):
    tok, res = train_tokenizers(data, variant, g, ("upper",), small)
    score = evaluate_tokenizers(tok, data.eval_motions[:1])["upper"]["jrmse"]
    print(f"{variant:8s} G={g}: {format_jrmse('upper', score)} after {res.steps_done} steps")

# %% [markdown]
# ## 7. Explore it yourself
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
#   codebook, and reconstructs by summing G decoders; any series can be decoded alone.
# - The tables above are the paper's Tables 2-4 in miniature, each number measured here, mean ±
#   std over 3 seeds, with Welch's t-test against the MGVQ-VAE with G = 4.
# - On our corpus, at 400 steps and 3 seeds, the paper's tokenizer claims are not reproduced: no
#   difference between the VQ-VAE and the MGVQ-VAE variants is significant (section 5 lists them).
#
# ## Exercises
# 1. **Kernel scaling by hand.** Write a `Conv1d` subclass whose forward divides by the kernel size
#    (Eq. 6) and check it against `m3g_lite.tcn.ScaledConv1d` with copied weights. Then explain why
#    dividing a conv by a constant changes training under Adam although it does not change what the
#    network can represent (hint: `m3g_lite/tcn.py`'s docstring).
# 2. **Mean pooling over 2^i frames.** Write `pool(h, i)` that averages consecutive blocks of 2^i
#    frames of a (B, T, D) tensor (padding T up to a multiple of 2^i by repeating the last frame),
#    the "mean view" the predictor of notebook 06 uses (Eq. 11). Check its output length against
#    `MGVQVAE.token_lengths`.
# 3. **More seeds.** Rerun `ablate-tokenizer` on the upper body only with `--seeds 5 --steps 1000`.
#    Which conclusions of section 5 change?
# 4. *(Conceptual)* The corpus's phrase gestures last 24-64 frames, longer than the largest token
#    (8 frames) at G = 4. Why might G = 5 still not help, as the paper also found?

# %% [markdown]
# ## Coding exercises, checked
#
# Each coding exercise ends with a call to `m3g_lite.checks`, which runs your function on fresh
# inputs against the library and says which case fails and why. In the instructor edition the
# solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError`.

# %% [markdown]
# **Exercise 1 · Kernel scaling by hand.**

# %%
from m3g_lite import checks

# SOLUTION: subclass nn.Conv1d; divide the whole output (bias included) by the kernel size
from torch import nn


class MyScaledConv1d(nn.Conv1d):
    """Eq. 6: Conv(f, ks, s, p) / ks."""

    def forward(self, x):
        return super().forward(x) / self.kernel_size[0]
# END SOLUTION

checks.scaled_conv(MyScaledConv1d)

# %% [markdown]
# **Exercise 2 · Mean pooling over 2^i frames.**

# %%
from m3g_lite import checks

# SOLUTION: pad with the last frame repeated, reshape to (B, T'/2^i, 2^i, D), mean over dim 2
def pool(h, i):
    """(B, T, D) -> (B, ceil(T / 2^i), D): means of consecutive blocks of 2^i frames."""
    m = 2 ** i
    extra = (-h.shape[1]) % m
    if extra:
        h = torch.cat([h, h[:, -1:].expand(-1, extra, -1)], dim=1)
    return h.reshape(h.shape[0], -1, m, h.shape[2]).mean(dim=2)
# END SOLUTION

checks.mean_pool(pool)
