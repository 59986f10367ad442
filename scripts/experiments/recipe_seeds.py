"""Issue 31 items 4-6: tokenizer recipes part by part over seeds 0-4 (notebook 04, sections 3b and 6b).

For each part in --parts, recipe in --recipes and seed 0-4: train that part's tokenizer alone (batch 32, one
thread, the corpus's train split; 1500 steps unless the recipe says otherwise), keep it in
.cache/recipe_seeds/<recipe>/, and measure on the test and the val clips its JRMSE and, for every token
series, the freeze ratio and the perplexity (m3g_lite.experiments.sweep_health.run_health). Rows go to
results/recipe_seeds.jsonl, one per (part, recipe, seed, split); a rerun skips the (part, recipe, seed)
triples there. Summaries: m3g_lite.experiments.sweep_health.recipe_summary.

The recipes (overrides of part_config / vqvae_part_config):
  shipped            the shipped MGVQ-VAE recipe (unscaled convs, codebook cures, coarse-to-fine dropout 0.5)
  no-dropout         the same without coarse-to-fine dropout (drop_fine 0)
  dropout-0.75       the same with more of it (drop_fine 0.75: three windows in four lose their finer series)
  tcn-decoder        the shipped recipe with the "w/o TransTCN" decoders (upsample + convs, Table 3's ablation)
  eq6-literal        the shipped recipe with Eq. 6 on and PyTorch's start (codebook cures and dropout kept)
  compensated        Eq. 6 on, each conv started as its unscaled twin, no dropout
  compensated-step   as compensated, and Adam's step on those convs x ks (the mechanism test: if the
                     compensated start loses only because Adam moves ks-times-larger weights ks times less,
                     this one trains like no-dropout although its forward pass is Eq. 6's)
  compensated-x3     compensated, trained 4500 steps (does the slow start only need more steps?)
  vqvae              the single-granular VQ-VAE, 1500 steps (equal steps)
  vqvae-time         the VQ-VAE given the MGVQ-VAE's training time: steps = 1500 x the per-step time ratio,
                     measured in this run by interleaved timing of both models on this machine
  vqvae-flops        the VQ-VAE given the MGVQ-VAE's training FLOPs: steps = 1500 x the ratio of FLOPs per
                     training step (torch.utils.flop_counter, forward + backward)

    .venv/bin/python scripts/experiments/recipe_seeds.py [--parts upper hands] [--recipes shipped no-dropout ...]
    # about 1-1.5 minutes of one core per 1500-step run
"""
import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402
from torch.utils.flop_counter import FlopCounterMode  # noqa: E402

from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.experiments.sweep_health import held_out_clips, run_health  # noqa: E402
from m3g_lite.stage1 import tokenizer_data, train_tokenizers, variant_config  # noqa: E402
from m3g_lite.part_tokenizers import PartTokenizers  # noqa: E402
from m3g_lite.checkpoint import load_checkpoint, save_checkpoint
from m3g_lite.train import TrainConfig, collate  # noqa: E402

OUT = ROOT / "results" / "recipe_seeds.jsonl"
KEEP = ROOT / ".cache" / "recipe_seeds"
STEPS = 1500
EQ6 = {"scaled": True, "drop_fine": 0.0}
RECIPES = {  # name: (variant, overrides, steps or a rule)
    "shipped": ("mgvqvae", {}, STEPS),
    "no-dropout": ("mgvqvae", {"drop_fine": 0.0}, STEPS),
    "dropout-0.75": ("mgvqvae", {"drop_fine": 0.75}, STEPS),
    "tcn-decoder": ("mgvqvae", {"decoder": "tcn"}, STEPS),
    "eq6-literal": ("mgvqvae", {"scaled": True, "scaled_init": "pytorch"}, STEPS),
    "compensated": ("mgvqvae", {**EQ6, "scaled_init": "compensated"}, STEPS),
    "compensated-step": ("mgvqvae", {**EQ6, "scaled_init": "compensated-step"}, STEPS),
    "compensated-x3": ("mgvqvae", {**EQ6, "scaled_init": "compensated"}, 3 * STEPS),
    "vqvae": ("vqvae", {}, STEPS),
    "vqvae-time": ("vqvae", {}, "time"),
    "vqvae-flops": ("vqvae", {}, "flops"),
}


def make(variant: str, part: str, over: dict, data) -> PartTokenizers:
    """An untrained ``part`` tokenizer of the recipe, normalised on the training clips (as stage1 builds one)."""
    tok = PartTokenizers(lambda p: variant_config(variant, p, 4, **over), parts=(part,))
    tok.fit_stats([c.motion.to_features() for c in data.train.clips])
    return tok


def _batch(data, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    return collate([data.train[int(i)] for i in torch.randint(len(data.train), (32,), generator=g)])


def step_flops(tok: PartTokenizers, batch: dict) -> int:
    """FLOPs of one training step's forward and backward pass on ``batch`` (the optimizer's are negligible)."""
    tok.train()
    with FlopCounterMode(display=False) as fc:
        tok.loss(batch).total.backward()
    tok.zero_grad()
    return int(fc.get_total_flops())


def step_seconds(toks: dict, batch: dict, steps: int = 20, rounds: int = 5) -> dict[str, float]:
    """Median seconds per training step of each model, timed in turns (a busy core slows both alike)."""
    opts = {k: torch.optim.AdamW(t.parameters(), lr=3e-4, fused=True) for k, t in toks.items()}
    times = {k: [] for k in toks}
    for _ in range(rounds):
        for k, t in toks.items():
            t.train()
            t0 = time.perf_counter()
            for _ in range(steps):
                opts[k].zero_grad()
                t.loss(batch).total.backward()
                opts[k].step()
            times[k].append((time.perf_counter() - t0) / steps)
    return {k: statistics.median(v) for k, v in times.items()}


def budgets(part: str, data) -> dict:
    """The VQ-VAE's equal-time and equal-FLOPs step counts for ``part``, measured now."""
    torch.manual_seed(0)
    toks = {v: make(v, part, {}, data) for v in ("mgvqvae", "vqvae")}
    batch = _batch(data, 0)
    flops = {k: step_flops(t, batch) for k, t in toks.items()}
    secs = step_seconds(toks, batch)
    return {"flops_per_step": flops, "seconds_per_step": secs,
            "time": round(STEPS * secs["mgvqvae"] / secs["vqvae"]),
            "flops": round(STEPS * flops["mgvqvae"] / flops["vqvae"])}


def kept_or_trained(name: str, part: str, seed: int, data, steps: int | None = None) -> tuple[PartTokenizers, bool]:
    """Recipe ``name``'s tokenizer of ``part`` at ``seed``: the kept one in .cache/recipe_seeds/, else trained
    here (``steps``: the recipe's own unless given) and kept. Returns it and whether it was trained here."""
    variant, over, own = RECIPES[name]
    steps = steps if steps is not None else own
    path = KEEP / name / f"{part}_seed{seed}.pt"
    if path.exists():
        tok = make(variant, part, over, data)
        load_checkpoint(path, tok)
        return tok, False
    cfg = TrainConfig(steps=steps, batch_size=32, seed=seed, threads=1, device="cpu", log_every=steps)
    tok, _ = train_tokenizers(data, variant, 4, (part,), cfg, progress=False, overrides=over)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(path, tok, None, steps, [])
    return tok, True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["upper", "hands"])
    ap.add_argument("--recipes", nargs="+", default=list(RECIPES), choices=list(RECIPES))
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    done = {(r["part"], r["recipe"], r["seed"]) for r in read_jsonl(OUT)} if OUT.exists() else set()
    data = tokenizer_data(ROOT / "data_samples")
    splits = {s: held_out_clips(ROOT / "data_samples", s) for s in ("test", "val")}
    measured = {}
    for seed in range(args.seeds):
        for part in args.parts:
            for name in args.recipes:
                if (part, name, seed) in done:
                    continue
                variant, over, steps = RECIPES[name]
                extra = {}
                if isinstance(steps, str):  # equal compute: measured once per part and process
                    if part not in measured:
                        measured[part] = budgets(part, data)
                        print(json.dumps({"part": part, **measured[part]}), flush=True)
                    extra = {k: measured[part][k] for k in ("flops_per_step", "seconds_per_step")}
                    steps = measured[part][steps]
                t0 = time.perf_counter()
                tok, trained_here = kept_or_trained(name, part, seed, data, steps)
                train_s = round(time.perf_counter() - t0, 1) if trained_here else None  # None: kept from before
                rows = []
                for split, motions in splits.items():
                    h = run_health(tok, motions, (part,))[part]
                    rows.append({"part": part, "recipe": name, "variant": variant, "overrides": over, "seed": seed,
                                 "steps": steps, "split": split, "jrmse": h["jrmse"], "freeze": h["freeze"],
                                 "perplexity": h["perplexity"], "input_dependence": h["input_dependence"],
                                 "train_seconds": train_s, **extra})
                append_jsonl(OUT, rows)
                print(json.dumps(rows[0]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
