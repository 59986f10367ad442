"""Run by tests/test_distributed.py, once under torchrun (2 processes) and once alone.

Trains a tiny upper-body tokenizer for a few steps on fixed random windows and
saves the final weights to OUT/<rank0|rank1|single>.pt.
"""
import os
import sys

import numpy as np
import torch

from m3g_lite.part_tokenizers import PartTokenizers, part_config
from m3g_lite.train import TrainConfig, train


def main(out: str) -> None:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    items = []
    for _ in range(16):
        f = rng.normal(0, 0.1, (32, 437)).astype(np.float32)
        f[:, :330] += np.tile(np.array([1, 0, 0, 0, 1, 0], np.float32), 55)
        items.append({"features": f})
    # "plain": no randomness that depends on the shard (so 2 processes can equal 1); "cures": the shipped
    # recipe's k-means start, dead-code reset and coarse-to-fine dropout, whose replicas must still agree.
    cures = len(sys.argv) > 2 and sys.argv[2] == "cures"
    # (plain is also the recipe this test was calibrated on: with Eq. 6 off, the geodesic loss's float32 gradient
    # noise near zero angle, amplified by Adam, moves a few weights by ~4e-6 between 1 and 2 processes.)
    extra = {} if cures else dict(scaled=True, scaled_init="pytorch", reset_dead_codes=False, codebook_init="random",
                                  drop_fine=0.0)
    model = PartTokenizers(lambda p: part_config(p, hidden=8, latent_dim=8, codebook_size=16, granularities=2,
                                                 **extra), parts=("upper",))
    train(model, items, cfg=TrainConfig(steps=4, batch_size=8, log_every=2, threads=1, seed=0), progress=False)
    rank = os.environ.get("RANK")
    tag = ("single" if rank is None else f"rank{rank}") + ("_cures" if cures else "")
    torch.save(model.state_dict(), os.path.join(out, f"{tag}.pt"))


if __name__ == "__main__":
    main(sys.argv[1])
