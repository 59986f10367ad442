"""The vector quantizer (Eq. 4 and 7): search, straight-through gradient, losses, EMA, resets, data init."""
import json
import math

import pytest
import torch
from torch import nn

from m3g_lite.bench import bench_quantizer, format_figures, main_bench
from m3g_lite.quantize import QuantizerConfig, QuantizerOutput, VectorQuantizer, perplexity


def clusters(n_per=64, centers=8, dim=4, spread=0.05, seed=0):
    """Points around ``centers`` well separated centres: (centers * n_per, dim)."""
    g = torch.Generator().manual_seed(seed)
    c = torch.randn(centers, dim, generator=g) * 3
    return (c[:, None] + spread * torch.randn(centers, n_per, dim, generator=g)).reshape(-1, dim)


def mean_nearest_distance(vq, z):
    return vq.distances(z).clamp_min(0).min(1).values.sqrt().mean().item()


@pytest.mark.parametrize("ema", [False, True])
def test_output_fields_shapes_and_range(ema):
    torch.manual_seed(0)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=32, dim=8, ema=ema))
    z = torch.randn(3, 5, 8)
    out = vq(z)
    assert isinstance(out, QuantizerOutput)
    assert out.quantized.shape == (3, 5, 8) and out.indices.shape == (3, 5) and out.indices.dtype == torch.int64
    assert out.indices.min() >= 0 and out.indices.max() < 32
    assert out.loss.shape == () and 1 <= out.perplexity.item() <= 15 and 0 < out.usage.item() <= 15 / 32
    # The loss is codebook + commitment * commitment term (Eq. 7 with weight 1); EMA drops the codebook term.
    assert torch.allclose(out.loss, out.codebook_loss + out.commitment_loss)
    assert (out.codebook_loss.item() == 0.0) == ema


def test_nearest_matches_brute_force_cdist():
    torch.manual_seed(1)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=100, dim=16))
    with torch.no_grad():
        vq.codebook.normal_()
    z = torch.randn(2000, 16)
    assert torch.equal(vq.nearest(z), torch.cdist(z, vq.codebook.detach()).argmin(1))
    assert torch.allclose(vq.distances(z), torch.cdist(z, vq.codebook.detach()) ** 2, atol=1e-3)


def test_straight_through_gradient_reaches_encoder():
    torch.manual_seed(0)
    encoder = nn.Linear(3, 8)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=16, dim=8))
    out = vq(encoder(torch.randn(10, 3)))
    # A loss on `quantized` alone: argmin has no gradient, only the straight-through copy reaches the encoder.
    (out.quantized ** 2).sum().backward()
    assert encoder.weight.grad is not None and encoder.weight.grad.abs().sum() > 0
    assert vq.codebook.grad is None  # the reconstruction never moves the codes (only the codebook loss does)


def test_quantized_values_are_codebook_vectors_and_decode_inverts_encode():
    torch.manual_seed(0)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=16, dim=8)).eval()
    z = torch.randn(4, 7, 8)
    out = vq(z)
    assert torch.allclose(out.quantized, vq.decode(vq.encode(z)), atol=1e-6)
    assert torch.equal(vq.encode(z), out.indices)
    assert torch.allclose(vq.decode(out.indices), vq.codebook[out.indices])


def test_codebook_gradient_plain_vs_ema():
    torch.manual_seed(0)
    z = torch.randn(64, 8)
    plain = VectorQuantizer(QuantizerConfig(codebook_size=16, dim=8))
    plain(z).codebook_loss.backward()
    assert plain.codebook.grad is not None and plain.codebook.grad.abs().sum() > 0

    ema = VectorQuantizer(QuantizerConfig(codebook_size=16, dim=8, ema=True))
    assert not ema.codebook.requires_grad and "codebook" not in dict(ema.named_parameters())
    before = ema.codebook.clone()
    ema.eval()
    ema(z)
    assert torch.equal(ema.codebook, before)  # eval: frozen
    ema.train()
    out = ema(z)
    assert not torch.equal(ema.codebook, before)  # train: the EMA moved the used codes
    used = torch.unique(out.indices)
    # The used codes moved towards the mean of their vectors (decay 0.99: 1% of the way per step).
    k = int(used[0])
    target = z[out.indices == k].mean(0)
    assert (ema.codebook[k] - target).norm() < (before[k] - target).norm()


def test_ema_converges_to_cluster_means():
    z = clusters(n_per=32, centers=4, dim=2, seed=3)
    cfg = QuantizerConfig(codebook_size=4, dim=2, ema=True, decay=0.8, init="first_batch")
    torch.manual_seed(0)
    vq = VectorQuantizer(cfg).train()
    for _ in range(60):
        vq(z)
    idx = vq.encode(z)
    for k in torch.unique(idx):
        assert torch.allclose(vq.codebook[k], z[idx == k].mean(0), atol=1e-3)


def test_frozen_codebook_gives_same_indices():
    torch.manual_seed(0)
    for cfg in (QuantizerConfig(codebook_size=16, dim=4, ema=True, reset_dead_codes=True),
                QuantizerConfig(codebook_size=16, dim=4, init="kmeans")):
        vq = VectorQuantizer(cfg).eval()
        z = torch.randn(200, 4)
        state = {k: v.clone() for k, v in vq.state_dict().items()}
        a, b = vq(z).indices, vq(z).indices
        assert torch.equal(a, b)
        assert all(torch.equal(v, state[k]) for k, v in vq.state_dict().items())


def test_dead_code_reset_revives_unused_codes():
    torch.manual_seed(0)
    z = clusters(n_per=32, centers=8, dim=4)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=32, dim=4, reset_dead_codes=True))
    with torch.no_grad():
        vq.codebook.fill_(100.0)       # 31 codes far from every point ...
        vq.codebook[0] = z.mean(0)     # ... one code near all of them: it wins everything
    first = vq(z)
    assert first.usage.item() == 1 / 32
    second = vq(z)  # the first step left 31 codes with an EMA count below 1: now re-seeded on the data
    assert second.usage.item() > 0.25 and second.perplexity.item() > 4
    assert (vq.codebook == 100.0).all(1).sum() == 0


def test_data_init_places_codes_on_the_data():
    z = clusters(n_per=32, centers=8, dim=4)  # 8 tight clusters, 16 codes
    dist = {}
    for method in ("random", "first_batch", "kmeans"):
        torch.manual_seed(0)
        vq = VectorQuantizer(QuantizerConfig(codebook_size=16, dim=4, init=method, kmeans_iters=20))
        assert bool(vq.initialized) == (method == "random")
        vq(z)  # the first training forward initialises
        assert bool(vq.initialized)
        dist[method] = mean_nearest_distance(vq, z)
        if method != "random":
            # Init runs once: a second batch does not re-place the codes.
            codes = vq.codebook.detach().clone()
            vq(z + 10)
            assert torch.allclose(vq.codebook.detach(), codes)
    assert dist["first_batch"] < 0.05 * dist["random"]
    # Lloyd's iterations move the codes onto cluster centres: closer than the sampled points.
    assert dist["kmeans"] < dist["first_batch"] and dist["kmeans"] < 0.1


def test_perplexity_uniform_and_single_code():
    assert math.isclose(perplexity(torch.full((64,), 5)).item(), 64, rel_tol=1e-5)
    assert math.isclose(perplexity(torch.tensor([0, 0, 12, 0])).item(), 1.0, rel_tol=1e-6)
    vq = VectorQuantizer(QuantizerConfig(codebook_size=4, dim=2)).eval()
    with torch.no_grad():
        vq.codebook.copy_(torch.tensor([[0.0, 0], [10, 0], [0, 10], [10, 10]]))
    out = vq(vq.codebook.detach().repeat(3, 1))
    assert math.isclose(out.perplexity.item(), 4, rel_tol=1e-5) and out.usage.item() == 1.0
    out = vq(torch.zeros(10, 2))
    assert math.isclose(out.perplexity.item(), 1, rel_tol=1e-6) and out.usage.item() == 0.25


def test_wrong_width_and_bad_init_are_refused():
    vq = VectorQuantizer(QuantizerConfig(codebook_size=4, dim=3))
    with pytest.raises(ValueError, match="last dim 3"):
        vq(torch.zeros(2, 4))
    with pytest.raises(ValueError, match="init"):
        VectorQuantizer(QuantizerConfig(init="kmeans++"))


def test_bench_quantizer_small_and_output(capsys):
    figures = bench_quantizer(n=2000, K=64, D=16, repeats=2)
    assert {"search_ms", "matmul_ms", "search_over_matmul", "n", "K", "D"} <= figures.keys()
    assert figures["n"] == 2000 and figures["search_ms"] > 0
    assert "search_over_matmul" in format_figures("quantizer", figures)
    assert main_bench(["nope"]) == 2


def test_bench_summary_runs_several_benches_in_one_table(monkeypatch, capsys):
    import m3g_lite.bench as B

    monkeypatch.setattr(B, "BENCHES", {"quantizer": lambda: {"search_ms": 3.0, "search_over_matmul": 1.5},
                                       "generate": lambda: {"realtime_factor": 210.0, "peak_rss_mb": 600.0}})
    assert B.main_bench([]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["bench", "figure", "value", "target"]
    assert any(line.split()[:4] == ["generate", "realtime_factor", "210.0", ">="] for line in out)
    assert B.main_bench([], as_json=True) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [json.loads(x)["bench"] for x in lines] == ["generate", "quantizer"]  # sorted by name
