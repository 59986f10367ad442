"""``bench tokenizer``: FLOPs and per-component figures (a tiny batch; no timing is asserted)."""
import m3g_lite.tokenizer as tk
from m3g_lite.bench import HEADLINES, TOKENIZER_PARTS, bench_tokenizer, format_figures


def test_bench_tokenizer_flops_and_components():
    originals = (tk.geodesic_loss, tk._l1, tk.F)
    f = bench_tokenizer(batch=2, frames=16, repeats=1, threads=1)
    assert (tk.geodesic_loss, tk._l1, tk.F) == originals  # the timing wrappers are gone again
    # the figures the bench had before stay
    assert {"vqvae_step_ms", "mgvqvae_step_ms", "vqvae_frames_per_s", "mgvqvae_frames_per_s",
            "mgvqvae_over_vqvae_time", "vqvae_params", "mgvqvae_params"} <= f.keys()
    assert f["vqvae_flops"] > 0 and f["mgvqvae_flops"] > 0
    # 4 encoders and 4 decoders per part against 1 and 1: the MGVQ-VAE must cost more FLOPs
    assert f["mgvqvae_over_vqvae_flops"] > 1
    assert f["mgvqvae_over_vqvae_flops"] == round(f["mgvqvae_flops"] / f["vqvae_flops"], 3)
    head, target = HEADLINES["tokenizer"]
    assert head == "time_over_flop_ratio" and target == "<= 1.2" and f[head] > 0
    for m in ("vqvae", "mgvqvae"):
        assert all(f[f"{m}_ms.{k}"] >= 0 for k in TOKENIZER_PARTS if k != "forward_other")
        assert f[f"{m}_ms.step_total"] > 0
        for d in ("forward", "backward"):
            parts = [f[f"{m}_gflop.{c}.{d}"] for c in ("encoders", "quantizer", "decoders", "loss_and_other")]
            assert f[f"{m}_gflop.encoders.{d}"] > 0 and f[f"{m}_gflop.decoders.{d}"] > 0
            assert abs(sum(parts) - f[f"{m}_gflop.{d}"]) < 1e-3  # the components add up to the step
        assert abs(f[f"{m}_gflop.forward"] + f[f"{m}_gflop.backward"] - f[f"{m}_flops"] / 1e9) < 1e-3
    text = format_figures("tokenizer", f)
    assert "time_over_flop_ratio" in text
    table = text.split("\n\n", 1)[1].splitlines()
    assert table[0].split()[:3] == ["component", "vq", "ms"]
    assert [r.split()[0] for r in table[2:]][:3] == ["encoders", "quantizer", "decoders"]


def test_bench_busy_reports_every_setting_and_its_ratio_to_idle():
    from m3g_lite.bench import bench_busy

    f = bench_busy(seconds=1.0, repeats=1, loads=(0, 1))
    for load in (0, 1):
        for policy in ("active", "passive"):
            for threads in (1, 2):
                assert f[f"load{load}.{policy}.threads{threads}_s"] > 0
    for policy in ("active", "passive"):
        for threads in (1, 2):
            key = f"load1.{policy}.threads{threads}"
            assert f[f"{key}_over_idle"] == round(f[f"{key}_s"] / f[f"load0.{policy}.threads{threads}_s"], 2)
        for load in (0, 1):
            key = f"load{load}.{policy}"
            assert f[f"{key}.threads2_over_threads1"] == round(f[f"{key}.threads2_s"] / f[f"{key}.threads1_s"], 2)
    head, target = HEADLINES["busy"]
    assert head == "load1.passive.threads1_over_idle" and head in f and target == "<= 1.3"


def test_openmp_threads_sleep_unless_the_user_says_otherwise(monkeypatch):
    import os

    from m3g_lite._env import configure_environment

    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    configure_environment()
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    configure_environment()
    assert os.environ["OMP_WAIT_POLICY"] == "ACTIVE"  # a value already set wins


def test_cold_cli_times_the_shell_command_against_a_bare_torch_import():
    from m3g_lite.bench import cold_cli

    f = cold_cli(seconds=2.0, repeats=1)
    assert set(f) == {"cold_cli_s", "torch_import_s", "cold_cli_over_torch_import"}
    assert f["cold_cli_s"] > 0 and f["torch_import_s"] > 0
    assert abs(f["cold_cli_over_torch_import"] - f["cold_cli_s"] / f["torch_import_s"]) < 0.02  # (of the unrounded)
    assert HEADLINES["generate"] == ("realtime_factor", ">= 300")


def test_bench_stream_reports_latency_and_compute_per_chunk_idle_and_busy():
    from m3g_lite.bench import bench_stream

    f = bench_stream(seconds=3.0)
    assert f["latency_s"] == round((8 + f["lookahead_frames"]) / 30 + 0.032, 3)
    assert f["latency_s"] <= f["measured_latency_s"] <= f["latency_s"] + f["chunk_s"] + 1e-9
    for load in (0, 1):
        for threads in (1, 2):
            key = f"load{load}.threads{threads}"
            assert 0 < f[f"{key}.chunk_ms_median"] <= f[f"{key}.chunk_ms_p95"] <= f[f"{key}.chunk_ms_max"]
            assert f[f"{key}.realtime_factor"] > 0
    assert f["chunk_ms_p95"] == f["load0.threads1.chunk_ms_p95"]
    assert f["busy_over_idle_p95"] == round(f["load1.threads1.chunk_ms_p95"] / f["chunk_ms_p95"], 2)
    assert f["offline_realtime_factor"] > 0
    assert abs(f["stream_over_offline_speed"] - f["load0.threads1.realtime_factor"] / f["offline_realtime_factor"]) < 0.05
    assert HEADLINES["stream"][0] == "chunk_ms_p95"


def test_generate_worker_times_each_stage():
    from m3g_lite.bench import generate_worker

    f = generate_worker(2.0, 1, 1)
    stages = [f[f"stage_{k}_s"] for k in ("features", "windows", "decode", "write")]
    assert all(s > 0 for s in stages)
    assert sum(stages) <= f["wall_s"] * 3  # the same work as one call, timed in its parts (a noisy machine)
    assert f["windows"] == 1 and f["peak_rss_mb"] > 0
    assert "model_gflop" not in f
    counted = generate_worker(2.0, 1, 1, flops=True)
    assert 0 < counted["model_gflop"] < 1  # one 64-frame window (a minute's 32 windows: about 7.5 GFLOP)
    rate = counted["model_gflop"] / counted["predictor_and_decoder_s"]  # both rounded: within a few %
    assert abs(counted["model_gflop_per_s"] - rate) <= 0.05 * rate + 0.1
