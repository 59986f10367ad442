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
# # 02 · Vector quantization from scratch
#
# **Learning goals**
# - write nearest-code search as one matrix product, and see the codebook's Voronoi cells;
# - know why argmin blocks the gradient, and how the straight-through estimator and the two
#   stop-gradient terms of Eq. 7 (codebook and commitment) let a VQ autoencoder train;
# - recognise **codebook collapse** (a few codes win everything) from two numbers, usage and
#   perplexity, and cure it with dead-code reset, EMA updates or data initialisation;
# - quantize real motion frames and read the result as tokens;
# - check the toy built here against the library.
#
# **Modules explained:** `m3g_lite.quantize` (the quantizer Q of the MGVQ-VAE, Eq. 4 and 7;
# `VectorQuantizer`, `QuantizerConfig`, `perplexity`), `m3g_lite.train` (the one training loop:
# `train`, `TrainConfig`, `LossOutput`).
#
# M3G turns motion into integers: an encoder maps frames to vectors, and a quantizer replaces each
# vector by the nearest entry of a learned **codebook**, remembering only which entry it took
# (Eq. 4). Everything later in the course (multi-granular tokens, the token predictor) stands on
# this one operation, so we build it by hand first, on points we can draw.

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
from m3g_lite import approx  # "≈0.045": a number whose last digits depend on the CPU (m3g_lite.runtime)

m3g_lite.setup(seed=0, threads=2)

import math
from typing import NamedTuple

import matplotlib.pyplot as plt
from matplotlib import patheffects
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

# %% [markdown]
# ## 1. Nearest-code search on 2-D points
#
# Our data: 2 048 points in 8 clusters on a ring. A codebook is just a (K, D) tensor, here K = 16
# codes of D = 2 numbers, picked as 16 random data points. To quantize a point we find the code
# with the smallest squared distance. Computing all N × K distances by broadcasting,
# `((z[:, None] - C[None]) ** 2).sum(-1)`, builds an (N, K, D) tensor first. Expanding the square,
#
# $$\|z - c\|^2 = \|z\|^2 - 2\, z \cdot c + \|c\|^2,$$
#
# needs only **one matrix product** `z @ C.T` (N, K) plus two vectors of norms.

# %%
g = torch.Generator().manual_seed(0)
n_clusters, n_per = 8, 256
ring = torch.arange(n_clusters) * 2 * math.pi / n_clusters
centres = 2.0 * torch.stack([torch.cos(ring), torch.sin(ring)], 1) + 0.3 * torch.randn(n_clusters, 2, generator=g)
X = (centres[:, None] + 0.25 * torch.randn(n_clusters, n_per, 2, generator=g)).reshape(-1, 2)  # (N, 2)


def squared_distances(z, C):
    """(N, D), (K, D) -> (N, K): ||z||^2 - 2 z.c + ||c||^2, one matrix product."""
    return (z * z).sum(1, keepdim=True) - 2 * z @ C.T + (C * C).sum(1)  # (N, 1) - (N, K) + (K,)


def toy_nearest(z, C):
    """Index of the nearest code for each row of z: (N, D) -> (N,) int64 (Eq. 4's argmin)."""
    return squared_distances(z, C).argmin(1)


K = 16
C = X[torch.randperm(len(X), generator=g)[:K]].clone()  # (K, 2) codebook: 16 random data points
idx = toy_nearest(X, C)  # (N,) one token per point
brute = ((X[:, None] - C[None]) ** 2).sum(-1)  # (N, K, 2) summed to (N, K): the slow way
print("points", tuple(X.shape), "| codebook", tuple(C.shape), "| tokens", tuple(idx.shape), idx.dtype)
print("same tokens as the broadcast distances:", torch.equal(idx, brute.argmin(1)))
print("distances agree to 1e-5:", torch.allclose(squared_distances(X, C), brute, atol=1e-5))
N_m, K_m, D_m = 11_424, 128, 78  # section 4: training frames, largest codebook, upper-body width
print(f"float32 memory for section 4's motion frames: broadcast (N, K, D) {N_m * K_m * D_m * 4 / 1e6:.0f} MB, "
      f"distance matrix (N, K) {N_m * K_m * 4 / 1e6:.1f} MB")

# %% [markdown]
# Every code owns the region of the plane closer to it than to any other code: its **Voronoi
# cell**. Quantizing replaces every point by its cell's code. We colour a grid by `toy_nearest`
# and count the points per cell.

# %%
xs = torch.linspace(-3.5, 3.5, 300)
grid = torch.stack(torch.meshgrid(xs, xs, indexing="xy"), -1).reshape(-1, 2)  # (300*300, 2)
cells = toy_nearest(grid, C).reshape(300, 300)
counts = torch.bincount(idx, minlength=K)
mse = (X - C[idx]).pow(2).sum(1).mean()

fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), gridspec_kw={"width_ratios": [1, 1.4]})
colours = plt.cm.tab20(np.arange(K))  # one colour per code, the same in both panels
axes[0].imshow(colours[cells][..., :3], origin="lower", extent=(-3.5, 3.5, -3.5, 3.5), alpha=0.5,
               interpolation="nearest")
axes[0].scatter(X[:, 0], X[:, 1], s=1, c="0.35")
axes[0].scatter(C[:, 0], C[:, 1], s=40, c="k", marker="x")
for k, (cx, cy) in enumerate(C.tolist()):
    axes[0].annotate(str(k), (cx, cy), xytext=(3, 3), textcoords="offset points", fontsize=8, weight="bold",
                     path_effects=[patheffects.withStroke(linewidth=2, foreground="w")])
axes[0].set(title="16 codes (x) and their Voronoi cells", xlabel="$z_1$", ylabel="$z_2$", aspect="equal")
axes[1].bar(np.arange(K), counts, color=colours)
axes[1].axhline(len(X) / K, color="k", lw=0.8, ls="--", label="uniform share")
axes[1].set(title="points per code (= per cell)", xlabel="code index", ylabel="points", xticks=np.arange(0, K, 3))
axes[1].legend()
plt.tight_layout()
plt.show()
print(f"points per code: min {counts.min().item()}, max {counts.max().item()} (uniform would be {len(X) // K})")
print("codes per cluster:", torch.bincount(toy_nearest(C, centres), minlength=n_clusters).tolist())
print(f"mean squared quantization error {mse.item():.3g} "
      f"(mean squared distance of a point to its own cluster centre: {2 * 0.25 ** 2:.3g})")

# %% [markdown]
# *Takeaway:* the cells tile the plane, and each code stands for the points of its cell. Codes
# picked at random from the data crowd some clusters (three clusters get three codes) and miss
# others (one gets a single code, one none), so their shares range from 36 to 356 points where a
# uniform share would be 128. The mean squared error, 0.234, is about twice a point's spread around its own
# cluster centre (0.125): 16 points summarise 2 048, not perfectly.

# %% [markdown]
# ## 2. Training through argmin
#
# In a VQ-VAE the vectors to quantize come from an encoder `z = E(x)`, and the decoder sees only
# the codes: `x̂ = D(z_q)`. To train the encoder, the reconstruction's gradient must get from
# `z_q` back to `z`. But `z_q = C[argmin ...]` is a table lookup: the index is an integer, and
# there is no path from `z` to it. A gradient check with autograd:

# %%
z = torch.randn(6, 2, requires_grad=True)  # six "encoder outputs"
codes = C.clone().requires_grad_(True)
target = torch.randn(6, 2)

zq = codes[toy_nearest(z.detach(), codes.detach())]  # (6, 2) the lookup
((zq - target) ** 2).sum().backward()
print("without the straight-through estimator, gradient reaching z:", z.grad)

zq_st = z + (zq - z).detach()  # forward value zq, backward: d zq_st / d z = identity
grad_zq = 2 * (zq - target).detach()  # what d loss / d zq is
((zq_st - target) ** 2).sum().backward()
print("with it: forward value equals zq:", torch.allclose(zq_st, zq),
      "| z.grad equals d loss / d zq:", torch.allclose(z.grad, grad_zq))

# %% [markdown]
# The **straight-through estimator** (van den Oord et al. 2017) pretends, on the way back, that
# quantizing was the identity: the decoder's gradient at `z_q` is copied onto `z` unchanged. In
# code that is `z + (z_q - z).detach()`: its value is `z_q`, and only the `z` term carries gradient.
#
# That copy leaves two things untrained: the codes themselves (the reconstruction never reaches
# them) and the distance between `z` and its code (nothing stops the encoder drifting away from
# every code). Eq. 7 adds one stop-gradient (`sg`, `.detach()`) term for each, with weight 1:
#
# - codebook term `||sg[F] − F̂||²`: moves each **code** towards the vectors it won;
# - commitment term `||F − sg[F̂]||²`: keeps the **encoder** output close to its code.
#
# Their values are equal; they differ only in where their gradient goes:

# %%
for name, make_loss in [("codebook", lambda zq, z: F.mse_loss(zq, z.detach())),
                        ("commitment", lambda zq, z: F.mse_loss(z, zq.detach()))]:
    z = torch.randn(200, 2, requires_grad=True)
    codes = C.clone().requires_grad_(True)
    i = toy_nearest(z.detach(), codes.detach())
    make_loss(codes[i], z).backward()
    moved = int((codes.grad.abs().sum(1) > 0).sum()) if codes.grad is not None else 0
    print(f"{name:10s} term: gradient to z {z.grad is not None}, to codes {codes.grad is not None}"
          f" ({moved} of {K} codes get one; {i.unique().numel()} codes won a vector)")


# %% [markdown]
# Note the last count: **only codes that won a vector get a gradient**. Remember it for section 3.
#
# Packed together, nearest search, lookup, the straight-through copy and the two losses are the
# whole quantizer. It returns the same field names as the library's `QuantizerOutput`, so the two
# can swap in any loop below.

# %%
class ToyOutput(NamedTuple):
    quantized: torch.Tensor        # (N, D) codes in the forward pass, straight-through gradient to z
    indices: torch.Tensor          # (N,) tokens in [0, K)
    codebook_loss: torch.Tensor    # () ||sg[z] - zq||^2, mean over elements
    commitment_loss: torch.Tensor  # () ||z - sg[zq]||^2


class ToyVQ(nn.Module):
    """Eq. 4 and 7 by hand: nearest code, lookup, straight-through copy, the two sg terms."""

    def __init__(self, K, D):
        super().__init__()
        # Small codes around the origin: the usual VQ-VAE start (and m3g_lite's).
        self.codebook = nn.Parameter(torch.empty(K, D).uniform_(-1 / K, 1 / K))  # (K, D)

    def forward(self, z):  # z (N, D)
        idx = toy_nearest(z.detach(), self.codebook.detach())  # (N,) the search has no gradient
        zq = self.codebook[idx]  # (N, D) lookup: gradient to the codes that won
        return ToyOutput(quantized=z + (zq - z).detach(), indices=idx,
                         codebook_loss=F.mse_loss(zq, z.detach()), commitment_loss=F.mse_loss(z, zq.detach()))


def toy_perplexity(indices, K):
    """exp(entropy) of the token histogram: K when all codes are used equally, 1 when one code wins all."""
    p = torch.bincount(indices, minlength=K).float() / len(indices)
    p = p[p > 0]  # 0 log 0 = 0
    return torch.exp(-(p * p.log()).sum())


# %% [markdown]
# Now a tiny VQ autoencoder: 2-D point → MLP encoder → 2-D vector → `ToyVQ` with 16 codes →
# MLP decoder → 2-D point, trained on reconstruction + codebook + commitment. We train it with
# `m3g_lite.train.train`, the loop every model of the course uses. Its contract is small: a model
# has a `config` (a frozen dataclass, stored in checkpoints) and a method `loss(batch)` that
# returns a `LossOutput(total, terms)`: `total` is minimised, `terms` are logged. Data is any list
# of dicts of arrays; `TrainConfig` holds the recipe (steps, batch size, learning rate, seed).

# %%
import dataclasses

from m3g_lite.train import LossOutput, TrainConfig, train


@dataclasses.dataclass(frozen=True)
class ToyAEConfig:
    width: int = 32          # hidden units of the encoder and the decoder
    codebook_size: int = 16  # K
    dim: int = 2             # D: 2, so the latent space can be drawn


class ToyVQAE(nn.Module):
    def __init__(self, config=ToyAEConfig()):
        super().__init__()
        self.config = config
        self.encoder = nn.Sequential(nn.Linear(2, config.width), nn.ReLU(), nn.Linear(config.width, config.dim))
        self.vq = ToyVQ(config.codebook_size, config.dim)
        self.decoder = nn.Sequential(nn.Linear(config.dim, config.width), nn.ReLU(), nn.Linear(config.width, 2))

    def loss(self, batch):
        x = batch["x"]  # (B, 2)
        q = self.vq(self.encoder(x))
        rec = F.mse_loss(self.decoder(q.quantized), x)
        # Eq. 7's VQ part, commitment weight 1 (Eq. 7; the reconstruction term stands in for its L_rec/vel/acc).
        total = rec + q.codebook_loss + q.commitment_loss
        return LossOutput(total, {"rec": rec, "codebook": q.codebook_loss, "commitment": q.commitment_loss,
                                  "used": q.indices.unique().numel()})


points = [{"x": x} for x in X.numpy()]  # 2 048 items of shape (2,)
torch.manual_seed(0)
ae = ToyVQAE()
result = train(ae, points, cfg=TrainConfig(steps=800, batch_size=256, lr=3e-3, log_every=20), progress=False)
hist = result.history
print(f"{result.steps_done} steps; logged {len(hist)} times; terms: {[k for k in hist[0] if k != 'step']}")
with torch.no_grad():
    out = ae.vq(ae.encoder(X))
    X_hat = ae.decoder(ae.vq.codebook[out.indices])  # (N, 2): what the decoder makes of each point's code
# approx: "≈" marks a number whose last digits depend on the CPU (m3g_lite.runtime); the verdict does not
first, last = hist[0]["rec"], hist[-1]["rec"]
print(f"reconstruction MSE: first log {approx(first)}, last {approx(last)}; fell more than 10-fold: {last < first / 10}")
assert last < first / 10
print(f"codes used on all points: {out.indices.unique().numel()} of {ae.config.codebook_size}; "
      f"distinct reconstructions: {len(torch.unique(X_hat, dim=0))}")
print("codebook term == commitment term at every log:",
      all(math.isclose(h["codebook"], h["commitment"], rel_tol=1e-6) for h in hist))

# %%
steps = [h["step"] for h in hist]
fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), gridspec_kw={"width_ratios": [1.4, 1]})
axes[0].semilogy(steps, [h["rec"] for h in hist], label="reconstruction")
axes[0].semilogy(steps, [h["codebook"] for h in hist], label="codebook = commitment")
axes[0].set(title="training the toy VQ autoencoder", xlabel="step", ylabel="loss (MSE, log scale)")
axes[0].legend()
axes[1].scatter(X[:, 0], X[:, 1], s=2, c="0.75", label="data")
axes[1].scatter(X_hat[:, 0], X_hat[:, 1], s=30, c=out.indices, cmap="tab20", vmin=0, vmax=19, marker="x",
                label="reconstructions")
axes[1].set(title="what the decoder can output", xlabel="$x_1$", ylabel="$x_2$", aspect="equal")
axes[1].legend(loc="center", fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* the reconstruction error falls from 1.93 to about 0.045 in 800 steps. The codebook (=
# commitment) term first rises, as the encoder spreads its outputs away from the tiny initial
# codes, then falls as the codes follow. The decoder turns all 2 048 points into exactly 16
# distinct outputs, one per code used: a VQ autoencoder can only output as many different things
# as it has live codes.

# %% [markdown]
# ## 3. Codebook collapse, and three cures
#
# Section 2 showed that only codes that win a vector get a gradient. A code that wins nothing
# never moves, so it never starts winning: it is **dead**. If the codes start far from where the
# vectors are, the few on the near side win everything and the rest die. This happens in real
# VQ-VAEs whenever the encoder's outputs are not where the initial codes are (the usual start is
# a tiny blob around the origin), and it is called codebook collapse.
#
# Two numbers diagnose it, both computed on all the data:
# - **live codes**: how many codes win at least one vector (the library reports the fraction,
#   `QuantizerOutput.usage`, per batch);
# - **perplexity** `exp(entropy of the token histogram)`: the effective number of codes. K codes
#   used equally give K; one code taking everything gives 1 (`m3g_lite.quantize.perplexity`).
#
# To see the codebook alone, we drop the encoder: the points themselves are the vectors to
# quantize, and K = 32 codes start in a blob at (4, 4), away from all data. `fit_codebook` is a
# bare loop (not `train`, for a reason that comes below): random batches, the codebook term as the
# loss (the commitment term has nothing to move here: the points have no parameters), and every
# 10 steps a measurement on all points with the codebook frozen (`eval` mode).
#
# **Exercise 3 · Predict · How many codes survive?** Before running the next cell, write down a
# number: `predict.ask` poses the question, `predict.reveal` (at the end of the cell after) sets your
# number beside the measured one.

# %%
from m3g_lite.course import predict

predict.ask("collapse", "32 codes start in a small blob at (4, 4), away from every point. After 300 steps "
            "of plain gradient updates, how many of them will win at least one point?", lo=0, hi=32)
my_prediction = None  # your number, before you run the next cell

# %%
K = 32
FAR = torch.tensor([4.0, 4.0]) + 0.3 * torch.randn(K, 2, generator=torch.Generator().manual_seed(1))  # (K, 2)


def start_far(vq):
    with torch.no_grad():
        vq.codebook.copy_(FAR)
        if hasattr(vq, "embed_sum"):  # the library's EMA quantizer: codebook = embed_sum / count, counts start at 1
            vq.embed_sum.copy_(FAR)
    return vq


def fit_codebook(vq, data, steps=300, lr=0.05, batch=256, seed=0, every=10):
    """Train a quantizer alone on fixed vectors; measure live codes, perplexity and error every `every` steps."""
    torch.manual_seed(seed)  # the dead-code reset draws from torch's global generator
    order = torch.Generator().manual_seed(seed)  # the batches: the same for every variant
    params = [p for p in vq.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr) if params else None
    hist = {"step": [], "live": [], "perplexity": [], "mse": []}
    for step in range(steps + 1):
        if step % every == 0:
            vq.eval()  # measuring must not change the codebook
            with torch.no_grad():
                out = vq(data)
            hist["step"].append(step)
            hist["live"].append(out.indices.unique().numel())
            hist["perplexity"].append(toy_perplexity(out.indices, len(vq.codebook)).item())
            hist["mse"].append((data - out.quantized).pow(2).sum(1).mean().item())
        if step == steps:
            break
        vq.train()
        out = vq(data[torch.randint(len(data), (batch,), generator=order)])
        if opt is not None:
            opt.zero_grad()
            (out.codebook_loss + out.commitment_loss).backward()
            opt.step()
    vq.eval()
    return hist


torch.manual_seed(1)
plain = start_far(ToyVQ(K, 2))
runs = {"plain": fit_codebook(plain, X)}
print(f"plain, codes start far: live codes {runs['plain']['live'][0]} -> {runs['plain']['live'][-1]} of {K}, "
      f"perplexity {runs['plain']['perplexity'][-1]:.3g}")
predict.reveal("collapse", my_prediction, measured=runs["plain"]["live"][-1])

# %% [markdown]
# Collapsed. Three cures, each a separate, named piece (as in `m3g_lite.quantize`, where all are
# off by default so the plain quantizer of Eq. 4/7 reads on its own):
#
# 1. **Dead-code reset** (T2M-GPT): keep a running average of how many vectors each code wins per
#    batch; before each step, move every code whose average is below 1 onto a random vector of the
#    batch. It then wins at least that vector, and must keep winning to stay alive.
# 2. **EMA updates** (van den Oord et al.; T2M-GPT, MoMask): instead of a gradient on the codebook
#    term, set each code to the running mean of the vectors it wins:
#    `count_k ← d·count_k + (1−d)·n_k`, `sum_k ← d·sum_k + (1−d)·Σ z`, `c_k = sum_k / count_k`
#    (decay d = 0.99). We take it from the library, `QuantizerConfig(ema=True)`, and you write it
#    in exercise 2. With EMA the codebook is a buffer, not a parameter: there is nothing for an
#    optimizer to hold, which is why `fit_codebook` is a bare loop and not `train`.
# 3. **Data initialisation**: start the codes on the data, e.g. K random vectors of the first
#    batch (`init="first_batch"` in the library, or a few k-means steps, `init="kmeans"`).

# %%
from m3g_lite.quantize import QuantizerConfig, VectorQuantizer, perplexity


class ToyVQReset(ToyVQ):
    """ToyVQ + dead-code reset: codes winning < `threshold` vectors per batch (running mean) are re-seeded."""

    def __init__(self, K, D, threshold=1.0, decay=0.99):
        super().__init__(K, D)
        self.threshold, self.decay = threshold, decay
        self.register_buffer("code_count", torch.ones(K))  # (K,) starts at 1: nobody is dead before trying

    def forward(self, z):
        if self.training:
            with torch.no_grad():
                dead = self.code_count < self.threshold  # (K,) bool
                n_dead = int(dead.sum())
                if n_dead:  # before the search, so the new codes can win in this very batch
                    self.codebook[dead] = z[torch.randint(len(z), (n_dead,))]
                    self.code_count[dead] = self.threshold
        out = super().forward(z)
        if self.training:
            with torch.no_grad():
                won = torch.bincount(out.indices, minlength=len(self.codebook)).float()  # (K,)
                self.code_count.mul_(self.decay).add_(won, alpha=1 - self.decay)
        return out


variants = {
    "dead-code reset": lambda: start_far(ToyVQReset(K, 2)),
    "EMA": lambda: start_far(VectorQuantizer(QuantizerConfig(codebook_size=K, dim=2, ema=True))),
    "EMA + reset": lambda: start_far(VectorQuantizer(QuantizerConfig(codebook_size=K, dim=2, ema=True,
                                                                     reset_dead_codes=True))),
}
finals = {"plain": plain}
for name, make in variants.items():
    torch.manual_seed(1)
    finals[name] = make()
    runs[name] = fit_codebook(finals[name], X)
torch.manual_seed(1)
finals["data init"] = ToyVQ(K, 2)
with torch.no_grad():
    finals["data init"].codebook.copy_(X[torch.randperm(len(X))[:K]])  # K random points ("first_batch")
runs["data init"] = fit_codebook(finals["data init"], X)

print(f"{'variant':16s} {'live codes':>10s} {'perplexity':>10s} {'error':>7s}   (after {runs['plain']['step'][-1]} steps)")
for name, h in runs.items():
    print(f"{name:16s} {h['live'][-1]:>7d}/{K} {h['perplexity'][-1]:10.3g} {h['mse'][-1]:7.3g}")
# The takeaways below rest on these two facts; the cell fails if a change breaks them.
assert max(runs[n]["live"][-1] for n in ("plain", "EMA")) < K // 4
assert all(runs[n]["live"][-1] == K for n in ("dead-code reset", "EMA + reset", "data init"))

# %%
fig, axes = plt.subplots(1, 5, figsize=(10, 2.5), sharex=True, sharey=True)
for ax, (name, vq) in zip(axes, finals.items()):
    codes = vq.codebook.detach()
    with torch.no_grad():
        live = torch.bincount(vq(X).indices, minlength=K) > 0  # (K,)
    ax.scatter(X[:, 0], X[:, 1], s=1, c="0.75")
    ax.scatter(FAR[:, 0], FAR[:, 1], s=4, c="tab:blue", alpha=0.4)
    ax.scatter(codes[~live, 0], codes[~live, 1], s=14, c="k", marker="x")
    ax.scatter(codes[live, 0], codes[live, 1], s=14, c="tab:red", marker="o")
    ax.set(title=f"{name}: {int(live.sum())} live", xlabel="$z_1$", aspect="equal")
axes[0].set_ylabel("$z_2$")
fig.legend(handles=[plt.Line2D([], [], ls="", marker=m, color=c, label=lab) for m, c, lab in
                    [(".", "tab:blue", "far start"), ("o", "tab:red", "live code"), ("x", "k", "dead code")]],
           loc="lower center", ncol=3, fontsize=8, frameon=False)
plt.tight_layout(rect=(0, 0.08, 1, 1))
plt.show()

# %% [markdown]
# *Takeaway:* with plain gradient updates only 2 of the 32 codes ever win, and they end up
# between clusters, each covering several; the other 30 never leave the blob. EMA alone does **not**
# revive them (3 live codes): a code that wins nothing keeps its running mean, so it stays put.
# Resetting dead codes (with or without EMA), or starting on the data, puts all 32 codes on the
# clusters.

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 3))
styles = {"plain": "-", "dead-code reset": "--", "EMA": "-", "EMA + reset": ":", "data init": "-."}  # some curves overlap
for name, h in runs.items():
    axes[0].plot(h["step"], h["live"], styles[name], lw=1.8, label=name)
    axes[1].plot(h["step"], h["perplexity"], styles[name], lw=1.8, label=name)
axes[0].set(title="live codes (win >= 1 of 2 048 points)", xlabel="step", ylabel="codes", ylim=(0, K + 1))
axes[1].set(title="perplexity of the token histogram", xlabel="step", ylabel="effective codes", ylim=(0, K + 1))
axes[1].legend(fontsize=8)
plt.tight_layout()
plt.show()
h = runs["dead-code reset"]
revived = next(s for s, n in zip(h["step"], h["live"]) if n == K)
print(f"dead-code reset: all {K} codes live from step {revived}; "
      f"error plain {runs['plain']['mse'][-1]:.3g} vs reset {h['mse'][-1]:.3g} "
      f"({runs['plain']['mse'][-1] / h['mse'][-1]:.3g}x lower)")

# %% [markdown]
# *Takeaway:* plain and EMA-only stay at 2 and 3 live codes for all 300 steps, with perplexity
# 2 and 2.88. Reset revives 30 codes at the first measurement and all 32 from step 110, and its
# error is 40x lower (0.0526 vs 2.11). Even with all codes live the perplexity stays below 32
# (26.6 with reset, 27.3 with EMA + reset), because the codes do not split the points equally;
# data initialisation spreads them best (30.4) and has the lowest error (0.0456).

# %% [markdown]
# ## 4. Quantizing motion frames: a first taste of tokens
#
# Now real(istic) data: the upper-body part of every training frame of the course corpus, 13 joints
# × Rot6D = 78 numbers per frame (notebook 01). Without any encoder, we quantize frames directly:
# each frame becomes the index of its nearest "key pose". We use the cures of section 3 (data
# initialisation and dead-code reset) and measure, on the validation clips, the reconstruction
# error as a mean joint-rotation angle, for K = 8, 32 and 128 and for K = 1 (one mean pose).
# Only the motion files are read (`Motion.load`), not the audio, to keep the cell fast.

# %%
from m3g_lite import rotations as R
from m3g_lite.data import Beat2Folder
from m3g_lite.motion import Motion, part_features

folder = Beat2Folder("../data_samples")


def upper_frames(split):
    """One (T, 78) float32 array per clip: upper-body Rot6D, 13 joints x 6."""
    return [part_features(Motion.load(folder.paths(i).npz).to_features())["upper"] for i in folder.ids(split)]


train_frames = torch.from_numpy(np.concatenate(upper_frames("train")))  # (N, 78)
val_clips = [torch.from_numpy(f) for f in upper_frames("val")]
val_frames = torch.cat(val_clips)  # (N_val, 78)
assert train_frames.shape == (N_m, D_m)  # the sizes section 1 computed the memory for
print("train frames", tuple(train_frames.shape), "| val frames", tuple(val_frames.shape), f"in {len(val_clips)} clips")


def angle_error_deg(a, b):
    """Mean geodesic angle (degrees) between the joint rotations of two (N, 78) Rot6D arrays."""
    Ra = R.rot6d_to_matrix(a.reshape(-1, 13, 6).double().numpy())  # (N, 13, 3, 3); Gram-Schmidt makes codes valid
    Rb = R.rot6d_to_matrix(b.reshape(-1, 13, 6).double().numpy())
    return float(np.degrees(R.geodesic_distance(Ra, Rb)).mean())


mean_pose = train_frames.mean(0, keepdim=True)  # (1, 78): the best single code
table = {1: {"train": angle_error_deg(mean_pose.expand_as(train_frames), train_frames),
             "val": angle_error_deg(mean_pose.expand_as(val_frames), val_frames), "used": 1, "perplexity": 1.0,
             "top": 1.0, "changes": 0.0}}
motion_vq = {}
for K_motion in (8, 32, 128):
    torch.manual_seed(0)
    vq = ToyVQReset(K_motion, 78)
    with torch.no_grad():
        vq.codebook.copy_(train_frames[torch.randperm(len(train_frames))[:K_motion]])  # data init
    fit_codebook(vq, train_frames, steps=500, lr=3e-3, batch=256, every=500)
    with torch.no_grad():
        tr, va = vq(train_frames), vq(val_frames)
        tokens = [vq(c).indices for c in val_clips]
    changes = sum(int((t[1:] != t[:-1]).sum()) for t in tokens) / (len(val_frames) / 30)  # token changes per second
    motion_vq[K_motion] = vq
    table[K_motion] = {"train": angle_error_deg(tr.quantized, train_frames),
                       "val": angle_error_deg(va.quantized, val_frames),
                       "used": va.indices.unique().numel(), "perplexity": toy_perplexity(va.indices, K_motion).item(),
                       "top": torch.bincount(va.indices).max().item() / len(val_frames), "changes": changes}
print("errors: mean joint angle (deg); usage, perplexity, top code share and token changes per second on val frames")
print("(≈: trained here, its last digit moves with the CPU's arithmetic; the assertion below does not)")
print(f"{'K':>4s} {'train':>7s} {'val':>7s} {'gap':>6s} {'codes used':>11s} {'perplexity':>10s} {'top share':>10s} {'changes/s':>10s}")
for k, r in table.items():
    a = (lambda x, spec: approx(x, spec)) if k > 1 else (lambda x, spec: f"{x:{spec}}")  # K = 1: the mean, no training
    print(f"{k:4d} {a(r['train'], '.2f'):>7s} {a(r['val'], '.2f'):>7s} {a(r['val'] - r['train'], '.2f'):>6s} "
          f"{a(r['used'], 'd'):>4s} of {k:<3d} {a(r['perplexity'], '.1f'):>10s} {a(r['top'], '.3f'):>10s} "
          f"{a(r['changes'], '.2f'):>10s}")
val_err = [r["val"] for r in table.values()]
assert all(a > b for a, b in zip(val_err, val_err[1:])), "more codes should mean a smaller validation error"

# %%
Ks = list(table)
fig, axes = plt.subplots(1, 2, figsize=(9, 3))
axes[0].plot(Ks, [table[k]["train"] for k in Ks], "o-", label="train frames")
axes[0].plot(Ks, [table[k]["val"] for k in Ks], "s-", label="validation frames")
axes[0].set(xscale="log", xticks=Ks, xticklabels=[str(k) for k in Ks], title="upper-body reconstruction error",
            xlabel="codebook size K (log scale)", ylabel="mean joint angle error (deg)", ylim=(0, None))
axes[0].minorticks_off()
axes[0].legend()
for k in Ks[1:]:
    with torch.no_grad():
        share = torch.bincount(motion_vq[k](val_frames).indices, minlength=k).float() / len(val_frames)
    share = share.sort(descending=True).values
    axes[1].plot(np.arange(1, k + 1), share, ".-", label=f"K = {k}")
axes[1].set(xscale="log", yscale="log", title="code usage on validation frames", xlabel="code rank",
            ylabel="fraction of frames")
axes[1].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# *Takeaway:* more codes, smaller error, with diminishing returns: on validation frames one mean
# pose is off by 6.13° per joint, 8 codes by 4.18°, 32 by 3.31° and 128 by 3.00°, so each 4x more
# codes buys less. The gap between train and validation error grows with K (0.00°, 0.13°, 0.48°):
# the large codebook starts to memorise training poses, and only 108 of its 128 codes win a
# validation frame. Usage is skewed: at K = 8 one code takes 34% of the frames, and the
# perplexity (5.3, 20.7, 73.0) stays well below K.
#
# What do such tokens look like over time? One validation clip, its first 10 seconds, as a strip
# of token ids per K (one colour per token id).

# %%
clip = val_clips[0][:300]  # (300, 78): 10 s at 30 fps
fig, axes = plt.subplots(3, 1, figsize=(9, 2.6), sharex=True)
runs_per_k = {}
for ax, k in zip(axes, (8, 32, 128)):
    with torch.no_grad():
        t = motion_vq[k](clip).indices
    runs_per_k[k] = len(t) / (1 + int((t[1:] != t[:-1]).sum()))  # mean run length in frames
    ax.imshow(t[None].numpy() % 20, aspect="auto", cmap="tab20", vmin=0, vmax=19, interpolation="nearest",
              extent=(0, len(t) / 30, 0, 1))
    ax.vlines((torch.nonzero(t[1:] != t[:-1]).squeeze(1) + 1).numpy() / 30, 0, 1, color="w", lw=0.6)  # token changes
    ax.set_yticks([0.5], [f"K = {k}"])
axes[-1].set_xlabel("time (s)")
axes[0].set_title("tokens of one validation clip (colour = token id mod 20, white line = token change)")
plt.tight_layout()
plt.show()
print("mean run of one token in this clip (frames):", ", ".join(f"K={k}: {approx(v, '.1f')}" for k, v in runs_per_k.items()))
assert runs_per_k[8] > runs_per_k[32] > runs_per_k[128] > 2  # tokens last several frames, shorter as K grows

# %% [markdown]
# *Takeaway:* a token holds for several frames, on average 17.6 frames at K = 8, 8.3 at K = 32
# and 4.1 at K = 128 in this clip (over all validation clips the tokens change 2.95, 5.19 and
# 8.29 times a second, table above). Per-frame tokens are redundant: neighbouring frames repeat the same
# token. M3G's multi-granular tokens exploit that: one token for a span of frames (notebooks 03
# and 04).

# %% [markdown]
# ## 5. The toy against `m3g_lite.quantize`
#
# `m3g_lite.quantize.VectorQuantizer` is the quantizer the MGVQ-VAE uses. Given the same codebook
# it must give the same tokens, losses, straight-through gradient and perplexity as our toy. One
# difference in the code: its `nearest` drops the `||z||²` term (the same for every code of a
# row, so it cannot change the argmin) and fuses the rest into one `addmm`. We check:
#
# 1. on fresh random inputs and a random codebook: the same tokens as `nearest`, the same
#    distances as `distances`;
# 2. on the validation frames with the K = 128 motion codebook: the same output fields;
# 3. the same gradient reaching the input;
# 4. the same training run: section 3's dead-code-reset run, repeated with the library's
#    `reset_dead_codes=True`, gives the same history.

# %%
checks = {}
torch.manual_seed(123)
lib = VectorQuantizer(QuantizerConfig(codebook_size=64, dim=8))
with torch.no_grad():
    lib.codebook.normal_()
z = torch.randn(5000, 8)
checks["tokens == nearest"] = torch.equal(toy_nearest(z, lib.codebook.detach()), lib.nearest(z))
checks["distances"] = torch.allclose(squared_distances(z, lib.codebook.detach()), lib.distances(z), atol=1e-4)

toy = motion_vq[128]
lib = VectorQuantizer(QuantizerConfig(codebook_size=128, dim=78)).eval()  # eval: no codebook updates
with torch.no_grad():
    lib.codebook.copy_(toy.codebook)
z_toy, z_lib = val_frames.clone().requires_grad_(True), val_frames.clone().requires_grad_(True)
a, b = toy(z_toy), lib(z_lib)
checks["indices"] = torch.equal(a.indices, b.indices)
checks["quantized"] = torch.allclose(a.quantized, b.quantized)
checks["codebook loss"] = torch.allclose(a.codebook_loss, b.codebook_loss)
checks["commitment loss"] = torch.allclose(a.commitment_loss, b.commitment_loss)
checks["perplexity"] = (torch.allclose(toy_perplexity(a.indices, 128), b.perplexity)
                       and torch.allclose(b.perplexity, perplexity(torch.bincount(b.indices, minlength=128))))
a.quantized.pow(2).sum().backward()
b.quantized.pow(2).sum().backward()
checks["straight-through gradient"] = torch.allclose(z_toy.grad, z_lib.grad)

torch.manual_seed(1)
lib_run = fit_codebook(start_far(VectorQuantizer(QuantizerConfig(codebook_size=K, dim=2, reset_dead_codes=True))), X)
toy_run = runs["dead-code reset"]
checks["training run (reset)"] = (lib_run["live"] == toy_run["live"]
                                  and np.allclose(lib_run["perplexity"], toy_run["perplexity"])
                                  and np.allclose(lib_run["mse"], toy_run["mse"]))
for name, ok in checks.items():
    print(f"{name:26s} {ok}")
assert all(checks.values()), [name for name, ok in checks.items() if not ok]
print("toy == library:", all(checks.values()))

# %% [markdown]
# ## Summary
# - A codebook is a (K, D) tensor; quantizing is `argmin` over squared distances, computed for all
#   pairs with one matrix product (`||z||² − 2 z·c + ||c||²`). Each code owns a Voronoi cell.
# - argmin has no gradient. The straight-through estimator `z + (z_q − z).detach()` copies the
#   decoder's gradient onto the encoder; Eq. 7's codebook term moves the codes, its commitment
#   term (weight 1) holds the encoder near them. Both have the same value, not the same gradient.
# - Only codes that win vectors learn. Codes that start where no vector goes stay dead:
#   **collapse**, seen as few live codes and a low perplexity. Dead-code reset and data
#   initialisation cure it; EMA updates alone did not here, EMA with reset did.
# - Quantizing upper-body frames with K key poses: the error falls with K with diminishing returns,
#   usage is skewed, and each token lasts several frames, a redundancy multi-granular tokens exploit.
# - `m3g_lite.quantize.VectorQuantizer` gives the toy's tokens, losses, gradients and training run;
#   `m3g_lite.train.train` trains any model with a `loss(batch) -> LossOutput`.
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
# 1. **Build · Nearest-code search for large N.** Write `nearest_chunked(z, C, chunk=1024)`: the same
#    tokens as `VectorQuantizer.nearest`, bit for bit, but never holding more than a (chunk, K)
#    distance matrix in memory. How much memory would the (N, K) matrix take for N = 100 000 and K = 512?
# 2. **Build · The EMA update.** Write `ema_step(codebook, embed_sum, count, z, indices, decay, eps)`:
#    one step of section 3's EMA cure, returning the new codebook and the two running averages, so that
#    it agrees with `QuantizerConfig(ema=True)` step after step (the library smooths the counts so that
#    a code that won nothing does not divide by zero). Then explain from your code why EMA alone left
#    the far codes of section 3 where they were.
# 3. **Predict · How many codes survive?** In section 3, before the collapse run.
# 4. **Investigate · Keep a motion codebook alive.** `ToyVQ(32, 78)` started as it is (a small blob
#    at the origin) collapses on section 4's upper-body frames: try it. Make a 32-code quantizer for
#    those frames, trained with `fit_codebook` for at most 500 steps, of which at least 28 codes win a
#    validation frame and whose mean joint-angle error on the validation frames is at most 3.5
#    degrees. The check measures your trained quantizer.
#
# **Questions to discuss** (the instructor's guide has answers)
#
# - **Q1.** k-means initialisation: start section 3's far codebook instead from 10 Lloyd iterations
#   on the data (`vq.init_from_data(X, "kmeans")`). What do live codes, perplexity and error look like
#   at step 0, and what is left for the training steps to do?
# - **Q2.** Without the straight-through estimator: feed the decoder `self.vq.codebook[q.indices]`
#   instead of `q.quantized` in `ToyVQAE.loss`. The reconstruction still improves: which parameters
#   does its gradient reach now, and what is the encoder left to learn from?
# - **Q3.** Why can perplexity never exceed the number of live codes? A codebook has 512 live codes
#   and perplexity 20: healthy or not?
# - **Q4.** What would happen to the encoder outputs if the commitment weight were 0, and to the
#   codes if the codebook term were dropped (without EMA)?
# - **Q5.** Section 4's K = 128 codebook leaves some codes unused on validation frames although all
#   were used on training frames. Is that collapse?

# %% [markdown]
# <!-- instructor only: the student edition leaves this cell out -->
# **Answers to the conceptual questions** (instructor edition)
#
# **Q1.** k-means puts every code on a cluster of points before the first step, so nearly all K codes are
#    live at step 0, the perplexity is close to K and the error is already near its final value: the
#    training steps only polish. It is the strongest of the three cures here, and the most expensive
#    (a few passes over the data), which is why the library offers it only at initialisation.
# **Q2.** The decoder then reads the codes themselves, so the reconstruction's gradient reaches the
#    decoder and the codebook (each code that won a vector moves to reconstruct better), but not the
#    encoder: the lookup by index has no gradient. The encoder learns only from the commitment term,
#    which pulls its outputs toward whatever codes they are nearest to. Nothing tells it to put two
#    different inputs on different codes, so it learns nothing about the reconstruction.
# **Q3.** Perplexity is exp(entropy) of the code-use distribution, and the entropy of a distribution over
#    n codes with non-zero use is at most log n (equal only when all n are used equally often). So
#    perplexity <= live codes. 512 live codes at perplexity 20: every code wins sometimes, but most
#    tokens go to about twenty of them; not collapse, but a skewed, wasteful codebook (look at the
#    sorted use curve before calling it healthy).
# **Q4.** Without the commitment term nothing pulls the encoder toward the codes: its outputs can drift
#    and grow while the codes chase them, and the quantisation error (what the decoder sees as noise)
#    grows. Without the codebook term (and without EMA) the codes never move: only the encoder is
#    trained (straight-through and commitment), so it must find the random initial codes, and the few
#    nearest to the data win everything: collapse.
# **Q5.** No. Collapse means codes that win nothing on the data the model trains on. A code that serves a
#    rare training pose can simply be missing from a small validation sample. Compare the validation
#    frames' usage with that of an equally large sample of training frames before calling it dead.

# %% [markdown]
# ## Checked exercises
#
# Each exercise ends with a call to `m3g_lite.course.checks` or `m3g_lite.course.outcomes`. In the instructor edition
# the solution is filled in (between `# SOLUTION` and `# END SOLUTION`); `python -m m3g_lite
# student-edition` replaces it by a stub that raises `NotImplementedError` and states the goal.

# %% [markdown]
# **Exercise 1 · Build · Nearest-code search for large N.**

# %%
from m3g_lite.course import checks

# SOLUTION: return the index of the nearest code for every row of z, the library's tokens exactly, holding at most (chunk, K) distances at a time
def nearest_chunked(z, C, chunk=1024):
    """(N, D), (K, D) -> (N,) int64, one (chunk, K) distance matrix at a time."""
    return torch.cat([squared_distances(z[s:s + chunk], C).argmin(1) for s in range(0, len(z), chunk)])
# END SOLUTION

checks.nearest_code(nearest_chunked)

# %% [markdown]
# **Exercise 2 · Build · The EMA update.**

# %%
from m3g_lite.course import checks

# SOLUTION: return (codebook, embed_sum, count) after one EMA step on the batch z and its indices, as QuantizerConfig(ema=True) updates them
def ema_step(codebook, embed_sum, count, z, indices, decay=0.99, eps=1e-5):
    """One EMA codebook step: -> (codebook, embed_sum, count)."""
    K = codebook.shape[0]
    wins = torch.bincount(indices, minlength=K).to(count.dtype)
    count = decay * count + (1 - decay) * wins
    embed_sum = decay * embed_sum + (1 - decay) * torch.zeros_like(embed_sum).index_add_(0, indices, z)
    n = count.sum()
    return embed_sum / ((count + eps) / (n + K * eps) * n)[:, None], embed_sum, count
# END SOLUTION

checks.ema_step(ema_step)

# %% [markdown]
# **Exercise 4 · Investigate · Keep a motion codebook alive.** First the collapse, measured: a plain
# `ToyVQ(32, 78)` from its own start, trained like section 4's codebooks.

# %%
from m3g_lite.course import outcomes

torch.manual_seed(0)
plain_motion = ToyVQ(32, 78)
fit_codebook(plain_motion, train_frames, steps=500, lr=3e-3, batch=256, every=500)
outcomes.motion_codebook(plain_motion)


# %%
from m3g_lite.course import outcomes
# SOLUTION: return a 32-code quantizer for the (N, 78) upper-body frames, trained with fit_codebook for at most 500 steps, that stays alive
def my_motion_codebook():
    """-> a trained quantizer with a (32, 78) codebook."""
    # The plain codebook's codes start where no frame is, so one wins everything and the rest never move.
    # The dead-code reset moves every code that wins nothing onto a frame of the batch, keeping the start.
    torch.manual_seed(0)
    vq = ToyVQReset(32, 78)
    fit_codebook(vq, train_frames, steps=500, lr=3e-3, batch=256, every=500)
    return vq
# END SOLUTION

outcomes.motion_codebook(my_motion_codebook())
