"""Issue 31 item 4: how training all parts as one model couples them (notebook 04, section 5).

Part by part, a recipe kept every series alive in 5 of 5 seeds; trained jointly as a bundle, the same
recipe lost series in some seeds (results/part_tuned_health.jsonl). A joint bundle couples its parts in
two ways: one random stream (a part's first weights and dropout draws depend on the parts before it) and
one clip on the global gradient norm (m3g_lite.train.TrainConfig.grad_clip). This measures the second: the
shipped recipe (mgvqvae, G = 4) trained jointly and each part alone, seed 0, batch 32, --steps steps; per
step each part's gradient norm before the clip and the factor the clip scales it by. One row per (how,
part, stretch of steps) to results/bundle_coupling.jsonl, written whole at the end (a few minutes of
one core).

    .venv/bin/python scripts/experiments/bundle_coupling.py [--steps 300]
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from m3g_lite.fileio import atomic_write  # noqa: E402
from m3g_lite.part_tokenizers import PART_NAMES, PartTokenizers  # noqa: E402
from m3g_lite.stage1 import tokenizer_data, variant_config  # noqa: E402
from m3g_lite.train import TrainConfig, collate, epoch_batches  # noqa: E402

OUT = ROOT / "results" / "bundle_coupling.jsonl"
STRETCHES = ((0, 50), (50, 150), (150, None))


def grad_norms(parts: tuple[str, ...], data, steps: int, seed: int = 0) -> list[tuple[float, dict]]:
    """Train ``parts`` as one model as m3g_lite.train.train does (seeded, AdamW, the global clip); per step the
    clip's total norm and each part's norm before it."""
    cfg = TrainConfig(steps=steps, batch_size=32, seed=seed)
    torch.manual_seed(seed)
    tok = PartTokenizers(lambda p: variant_config("mgvqvae", p, 4), parts=parts)
    tok.fit_stats([c.motion.to_features() for c in data.train.clips])
    opt = torch.optim.AdamW(tok.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    torch.manual_seed(seed)
    batches = epoch_batches(len(data.train), cfg.batch_size, seed)
    tok.train()
    out = []
    for _ in range(steps):
        loss = tok.loss(collate([data.train[int(i)] for i in next(batches)])).total
        opt.zero_grad(set_to_none=True)
        loss.backward()
        norms = {p: float(torch.linalg.vector_norm(torch.stack([q.grad.norm() for q in tok.tokenizers[p].parameters()
                                                                 if q.grad is not None])))
                 for p in parts}
        total = float(torch.nn.utils.clip_grad_norm_(list(tok.parameters()), cfg.grad_clip))
        opt.step()
        out.append((total, norms))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    torch.set_num_threads(1)
    data = tokenizer_data(ROOT / "data_samples")
    clip = TrainConfig().grad_clip
    rows = []
    for how, groups in (("joint", [PART_NAMES]), ("alone", [(p,) for p in PART_NAMES])):
        for parts in groups:
            steps = grad_norms(parts, data, args.steps)
            for lo, hi in STRETCHES:
                stretch = steps[lo:hi]
                scale = [min(1.0, clip / t) for t, _ in stretch]
                for p in parts:
                    rows.append({"how": how, "part": p, "steps": [lo, hi or args.steps], "recipe": "mgvqvae G=4 seed 0",
                                 "clipped_fraction": sum(t > clip for t, _ in stretch) / len(stretch),
                                 "mean_clip_scale": statistics.fmean(scale),
                                 "median_norm": statistics.median(n[p] for _, n in stretch)})
    with atomic_write(OUT, "w") as f:  # a failed run leaves the last file whole
        f.write("".join(json.dumps(r) + "\n" for r in rows))
    for r in rows:
        print(r)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
