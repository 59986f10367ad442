"""DistributedDataParallel under torchrun: 2 CPU processes (gloo) against one process."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import torch

WORKER = Path(__file__).with_name("ddp_worker.py")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_match_one_on_the_same_batches(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    run = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
                          "--master_addr", "127.0.0.1", "--master_port", str(_free_port()), str(WORKER), str(tmp_path)],
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    single = subprocess.run([sys.executable, str(WORKER), str(tmp_path)], env=env, capture_output=True, text=True,
                            timeout=300)
    assert single.returncode == 0, single.stderr[-3000:]
    r0, r1, one = (torch.load(tmp_path / f"{t}.pt") for t in ("rank0", "rank1", "single"))
    for k in one:
        assert torch.equal(r0[k], r1[k]), f"replicas differ in {k}"  # DDP keeps them identical
    # weights (not the codebook-usage counters, which each process keeps for its own shard)
    for k in (k for k in one if not k.endswith("code_count")):
        assert torch.allclose(r0[k], one[k], atol=1e-6, rtol=1e-5), f"{k}: 2 processes vs 1 differ"
    # and training did something: the weights moved from their initial values
    torch.manual_seed(0)
    from m3g_lite.part_tokenizers import PartTokenizers, part_config

    init = PartTokenizers(lambda p: part_config(p, hidden=8, latent_dim=8, codebook_size=16, granularities=2,
                                                scaled=True, scaled_init="pytorch", reset_dead_codes=False,
                                                codebook_init="random", drop_fine=0.0),
                          parts=("upper",)).state_dict()
    assert any(not torch.equal(init[k], one[k]) for k in one if init[k].is_floating_point())


def test_replicas_agree_with_the_codebook_cures_on(tmp_path):
    """k-means start and dead-code reset change the codebook outside the optimizer, from each process's own
    shard: the quantizer broadcasts rank 0's codebook so the replicas stay one model."""
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    run = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
                          "--master_addr", "127.0.0.1", "--master_port", str(_free_port()), str(WORKER), str(tmp_path),
                          "cures"], env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    r0, r1 = (torch.load(tmp_path / f"rank{r}_cures.pt") for r in (0, 1))
    for k in r0:
        assert torch.equal(r0[k], r1[k]), f"replicas differ in {k}"
