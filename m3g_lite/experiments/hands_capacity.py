"""Why the MGVQ-VAE does not beat the VQ-VAE on the hands (notebook 04, section 6): width or budget?

Hands-only tokenizers of both variants, trained on a folder's train split and scored (JRMSE) on its test
clips, in three settings (:data:`SETTINGS`): the shipped one (width 40, 1500 steps), twice the width (80),
twice the steps (3000). If both variants gain much from either, the hands column of the sweep measures a
shared limit, not the granularities. :func:`run` is resumable: each finished run appends one
row to the results file, and a rerun skips the runs already there. One torch thread: rows reproduce bit for
bit. ``python scripts/experiments/hands_capacity.py`` runs it (``results/tokenizer_hands_capacity.jsonl``; the test at
power, twice the steps at 5 seeds, ``results/tokenizer_hands_steps.jsonl``).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import torch

from ..fileio import append_jsonl, read_jsonl
from ..stage1 import tokenizer_data, train_tokenizers
from ..train import TrainConfig
from .ablate_tokenizer import evaluate_tokenizers

__all__ = ["SETTINGS", "run"]

SETTINGS = {"shipped": (40, 1500), "width x2": (80, 1500), "steps x2": (40, 3000)}  # name: (hidden, steps)


def run(root, results, seeds: int = 1, settings: Sequence[str] = tuple(SETTINGS),
        variants: Sequence[str] = ("vqvae", "mgvqvae"), log=print) -> list[dict]:
    """Train and score every (seed, setting, variant) not yet in ``results`` (JSON lines), appending a row
    {"variant", "setting", "hidden", "steps", "seed", "jrmse", "seconds"} for each; returns all the rows."""
    path = Path(results)
    rows = read_jsonl(path)  # a missing file is empty
    done = {(r["variant"], r["setting"], r["seed"]) for r in rows}
    data = tokenizer_data(root)
    torch.set_num_threads(1)
    for seed in range(seeds):
        for setting in settings:
            hidden, steps = SETTINGS[setting]
            for variant in variants:
                if (variant, setting, seed) in done:
                    continue
                t0 = time.perf_counter()
                cfg = TrainConfig(steps=steps, batch_size=32, seed=seed, threads=1, log_every=steps // 10)
                tok, _ = train_tokenizers(data, variant, 4, ("hands",), cfg, overrides={"hidden": hidden})
                score = evaluate_tokenizers(tok, data.eval_motions)["hands"]["jrmse"]
                row = {"variant": variant, "setting": setting, "hidden": hidden, "steps": steps, "seed": seed,
                       "jrmse": score, "seconds": round(time.perf_counter() - t0, 1)}
                append_jsonl(path, [row])  # one whole line per run: a kill loses at most this run
                rows.append(row)
                log(f"{variant:8s} {setting:9s} seed {seed}: hands JRMSE {score / 1e-2:.3f} x1e-2 "
                    f"({row['seconds']:.0f} s)")
    return rows
