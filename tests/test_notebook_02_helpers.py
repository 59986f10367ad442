"""Notebook 02's exercises are solvable as stated: reference solutions checked against m3g_lite.quantize.

Each test is the solution an instructor would give for one coding exercise of
notebooks/src/02_vector_quantization.py, compared with the library the way the
exercise tells students to compare it. A change to the library that breaks an
exercise's instructions fails here, not in a classroom.
"""
import torch

from m3g_lite.quantize import QuantizerConfig, VectorQuantizer


def toy_nearest(z, C):
    """The notebook's search: full squared distances, one matrix product."""
    return ((z * z).sum(1, keepdim=True) - 2 * z @ C.T + (C * C).sum(1)).argmin(1)


def nearest_chunked(z, C, chunk=1024):
    """Exercise 1: one matrix product per chunk of rows, without the ||z||^2 term."""
    c2 = (C * C).sum(1)  # (K,)
    return torch.cat([(c2 - 2 * z[s:s + chunk] @ C.T).argmin(1) for s in range(0, len(z), chunk)])


def test_exercise_1_chunked_nearest_matches_library():
    torch.manual_seed(0)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=512, dim=16))
    with torch.no_grad():
        vq.codebook.normal_()
    z = torch.randn(20_000, 16)  # the exercise uses 100 000; 20 000 keeps the test fast
    assert torch.equal(nearest_chunked(z, vq.codebook.detach()), vq.nearest(z))


def ema_step(codebook, embed_sum, count, z, decay=0.99, eps=1e-5):
    """Exercise 2: one EMA update; returns the new (codebook, embed_sum, count)."""
    K = len(codebook)
    idx = toy_nearest(z, codebook)  # (N,) assign with the codebook before the update
    n_k = torch.bincount(idx, minlength=K).float()  # (K,)
    count = decay * count + (1 - decay) * n_k
    sums = torch.zeros_like(embed_sum).index_add_(0, idx, z)  # (K, D)
    embed_sum = decay * embed_sum + (1 - decay) * sums
    n = count.sum()
    smoothed = (count + eps) / (n + K * eps) * n  # Laplace smoothing, total kept
    return embed_sum / smoothed[:, None], embed_sum, count


def test_exercise_2_ema_update_matches_library():
    torch.manual_seed(0)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=16, dim=2, ema=True)).train()
    codebook, embed_sum, count = vq.codebook.clone(), vq.embed_sum.clone(), vq.code_count.clone()
    for _ in range(5):
        z = torch.randn(256, 2) * 0.05  # near the small initial codes, so several codes win
        vq(z)
        codebook, embed_sum, count = ema_step(codebook, embed_sum, count, z)
        assert torch.allclose(codebook, vq.codebook, atol=1e-6)
    assert torch.allclose(count, vq.code_count)


def kmeans(X, K, iters=10):
    """Exercise 3: Lloyd iterations from K random points; codes that win nothing stay."""
    C = X[torch.randperm(len(X))[:K]].clone()
    for _ in range(iters):
        idx = toy_nearest(X, C)
        counts = torch.bincount(idx, minlength=K)
        sums = torch.zeros_like(C).index_add_(0, idx, X)
        moved = counts > 0
        C[moved] = sums[moved] / counts[moved, None].float()
    return C


def test_exercise_3_kmeans_matches_library_init():
    g = torch.Generator().manual_seed(0)
    X = torch.randn(8, 1, 2, generator=g) * 3 + 0.3 * torch.randn(8, 128, 2, generator=g)
    X = X.reshape(-1, 2)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=32, dim=2))
    torch.manual_seed(5)
    mine = kmeans(X, 32)
    torch.manual_seed(5)
    vq.init_from_data(X, "kmeans")
    assert torch.allclose(mine, vq.codebook.detach(), atol=1e-5)
