"""Issue 31 item 1 over five seeds: what freezing each series does on each gesture level (notebook 04, section 5).

For each part in --parts and seeds 0-4: the part's tokenizer of recipe --recipe as scripts/experiments/recipe_seeds.py
keeps it (.cache/recipe_seeds/<recipe>/<part>_seed<s>.pt; trained here the same way where it is missing),
scored on the course's held-out corpus (m3g_lite.heldout: generator seed 1, 63 clips, 956 s; made and cached
on first use) with every frame given one gesture level (the shortest gesture of the part covering it,
m3g_lite.granularity.level_masks). One row per (recipe, part, seed) goes to
results/level_seeds.jsonl: frames per level and, per series, the freeze ratio on each level's frames. A rerun
skips the rows there. Summary: m3g_lite.experiments.sweep_health.level_summary.

    .venv/bin/python scripts/experiments/level_seeds.py [--recipe shipped] [--parts upper hands]   # seconds per kept model
"""
import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts" / "experiments"))  # recipe_seeds, beside this script

import torch  # noqa: E402

from m3g_lite.fileio import append_jsonl, read_jsonl  # noqa: E402
from m3g_lite.granularity import freeze_effect  # noqa: E402
from m3g_lite.corpus import load_annotations  # noqa: E402
from m3g_lite.heldout import heldout_set  # noqa: E402
from m3g_lite.stage1 import tokenizer_data  # noqa: E402
from recipe_seeds import RECIPES, kept_or_trained  # noqa: E402

OUT = ROOT / "results" / "level_seeds.jsonl"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", default="shipped", choices=[k for k, v in RECIPES.items() if v[0] == "mgvqvae"])
    ap.add_argument("--parts", nargs="+", default=["upper", "hands"])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    done = {(r["recipe"], r["part"], r["seed"]) for r in read_jsonl(OUT)} if OUT.exists() else set()
    data = tokenizer_data(ROOT / "data_samples")
    held = heldout_set()
    motions = {c.id: c.motion for c in held.clips}
    if not any(g["label"] == "hand_flick" for g in load_annotations(held.folder / "annotations" / f"{held.clips[0].id}.json")):
        raise SystemExit(f"{held.folder}: made before the hands' beat level existed (no hand_flick annotations); "
                         "delete the folder and run again (it is remade)")
    test_set = f"held-out corpus: generator seed {held.seed}, {len(held.clips)} clips, {held.seconds:.0f} s"
    steps = RECIPES[args.recipe][2]
    for seed in range(args.seeds):
        for part in args.parts:
            if (args.recipe, part, seed) in done:
                continue
            tok, _ = kept_or_trained(args.recipe, part, seed, data)
            report = freeze_effect(tok, motions, (part,), annotations=held.folder)
            G = tok[part].config.granularities
            rows = [report.row(part, i) for i in range(G)]
            row = {"recipe": args.recipe, "part": part, "seed": seed, "steps": steps, "test_set": test_set,
                   "frames": report.frames[part], "frames_per_token": [r.frames_per_token for r in rows],
                   "freeze": [round(r.ratio, 4) for r in rows],
                   "freeze_by_level": [{k: (None if v != v else round(v, 4)) for k, v in r.by_level.items()}
                                       for r in rows]}
            append_jsonl(OUT, [row])
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
