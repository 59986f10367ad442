"""Is it the recipe or the seed? What each token series carries, for every run of a tokenizer sweep.

:mod:`m3g_lite.granularity` measures one trained bundle: whether series i of a
part carries information (freeze it to its most frequent token and see the
part's JRMSE rise) and whether its latents depend on the input at all. One
bundle is one seed. A series can be alive in one seed and dead in another:
the same recipe, the same data order, a different initialisation. Before a
course states "the 8-frame series carries nothing" or "every series carries
information", it has to know which of the two it is looking at.

This module runs those measurements over the checkpoints a sweep keeps
(``ablate-tokenizer --save-dir``, files ``<variant>_G<g>_seed<s>.pt``) and
appends one row per (run, part, split) to a JSON-lines file, resumable like
the sweep itself. :func:`summarize` then says, per series, the mean
freeze ratio over seeds and in how many seeds it is alive (ratio >= ALIVE).

Verb: ``python -m m3g_lite sweep-health --save-dir .cache/sweep --data data_samples``.
"""
from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from ..data import Beat2Folder
from ..errors import DataError
from ..fileio import atomic_write
from ..motion import Motion
from ..tokenizer import token_size

__all__ = ["ALIVE", "held_out_clips", "run_health", "run", "summarize", "format_summary",
           "healthy_seeds", "RecipeRow", "recipe_summary", "RecipeDifference", "recipe_difference", "format_recipes", "LevelPreference", "level_preference"]

# A series "carries information" when freezing it raises its part's JRMSE by at least 5 %
# (m3g_lite's threshold, the one notebook 04 checks the shipped tokenizer against).
ALIVE = 1.05
_RUN = re.compile(r"^(?P<variant>[a-z0-9-]+)_G(?P<g>\d+)_seed(?P<seed>\d+)\.pt$")


def held_out_clips(root, split: str = "test") -> dict[str, Motion]:
    """{clip id: Motion} of a BEAT2-layout folder's ``split`` ("test" or "val")."""
    folder = Beat2Folder(root)
    ids = folder.ids(split)
    if not ids:
        raise DataError(Path(root) / "train_test_split.csv", "type", f"at least one clip of split {split!r}",
                        "none listed")
    return {i: Motion.load(folder.paths(i).npz) for i in ids}


def run_health(tok, motions: Mapping[str, Motion], parts: Sequence[str] = ("upper", "hands"),
               window: int = 64) -> dict[str, dict[str, list[float] | float]]:
    """One bundle on some clips: {part: {"jrmse", "freeze": [per series], "input_dependence": [...],
    "perplexity": [...]}}. Freeze ratios as :func:`m3g_lite.granularity.freeze_effect` (no level
    breakdown); input dependence on windows of ``window`` frames cut back to back from the clips."""
    from ..granularity import freeze_effect, part_input_dependence, series_usage

    report = freeze_effect(tok, motions, parts)
    L = min(window, min(len(m) for m in motions.values()))
    feats = [torch.from_numpy(m.to_features()) for m in motions.values()]
    wins = torch.stack([f[s:s + L] for f in feats for s in range(0, len(f) - L + 1, L)])  # (B, L, 437)
    out = {}
    for p in parts:
        G = tok[p].config.granularities
        out[p] = {"jrmse": float(report.full[p]),
                  "freeze": [round(float(report.row(p, i).ratio), 4) for i in range(G)],
                  "input_dependence": [round(float(v), 4) for v in part_input_dependence(tok, p, wins)],
                  "perplexity": [round(s.perplexity, 3) for s in series_usage(tok, motions, p)]}
    return out


def run(save_dir, root, results, splits: Sequence[str] = ("test", "val"),
        parts: Sequence[str] = ("upper", "hands"), log=print) -> list[dict]:
    """:func:`run_health` for every multi-granular run kept in ``save_dir``, each split; rows appended to
    ``results`` (JSON lines) as they are measured, runs already there skipped. Returns every row."""
    from ..fileio import read_jsonl
    from ..stage1 import tokenizers_from_checkpoint

    save_dir, results = Path(save_dir), Path(results)
    if not save_dir.is_dir():
        raise DataError(save_dir, "save_dir", "a folder of sweep checkpoints (ablate-tokenizer --save-dir)",
                        "no such folder")
    rows = read_jsonl(results)
    done = {(r["variant"], r["granularities"], r["seed"], r["split"], r["part"]) for r in rows}
    clips = {s: held_out_clips(root, s) for s in splits}
    for path in sorted(save_dir.glob("*.pt")):
        m = _RUN.match(path.name)
        if m is None or int(m["g"]) < 2:
            continue  # not a sweep run, or single-granular (nothing to freeze against)
        key = (m["variant"], int(m["g"]), int(m["seed"]))
        todo = [s for s in splits if any((*key, s, p) not in done for p in parts)]
        if not todo:
            continue
        t0 = time.perf_counter()
        tok = tokenizers_from_checkpoint(path)
        new = [{"variant": key[0], "granularities": key[1], "seed": key[2], "split": s, "part": p, **h}
               for s in todo for p, h in run_health(tok, clips[s], parts).items()]
        results.parent.mkdir(parents=True, exist_ok=True)
        old = results.read_text() if results.exists() else ""
        # The whole file rewritten through a temporary file: a kill leaves the old file or the new one.
        with atomic_write(results, "w") as f:
            f.write(old + "".join(json.dumps(r) + "\n" for r in new))
        rows += new
        log(f"{path.name}: " + "; ".join(f"{r['split']} {r['part']} freeze " + " ".join(f"x{v:.2f}" for v in r["freeze"])
                                         for r in new) + f" ({time.perf_counter() - t0:.0f} s)")
    return rows


def summarize(rows: Sequence[Mapping], split: str = "test") -> list[dict]:
    """Per (variant, G, part, series i) on ``split``: mean and std of the freeze ratio over seeds, how many
    seeds have the series alive (ratio >= ALIVE), and the lowest ratio and its seed."""
    groups: dict[tuple, list[tuple[int, float]]] = {}
    for r in rows:
        if r["split"] != split:
            continue
        for i, v in enumerate(r["freeze"]):
            groups.setdefault((r["variant"], r["granularities"], r["part"], i), []).append((r["seed"], v))
    out = []
    for (variant, g, part, i), got in sorted(groups.items()):
        vals = np.array([v for _, v in got])
        worst = min(got, key=lambda sv: sv[1])
        out.append({"variant": variant, "granularities": g, "part": part, "series": i, "frames_per_token": token_size(i),
                    "n": len(vals), "mean": float(vals.mean()), "std": float(vals.std(ddof=1)) if len(vals) > 1 else 0.0,
                    "alive": int((vals >= ALIVE).sum()), "worst": float(worst[1]), "worst_seed": int(worst[0])})
    return out


def format_summary(summary: Sequence[Mapping]) -> str:
    """One line per (variant, G, part): each series' mean ± std freeze ratio and alive seeds."""
    groups: dict[tuple, list[Mapping]] = {}
    for s in summary:
        groups.setdefault((s["variant"], s["granularities"], s["part"]), []).append(s)
    lines = [f"Freeze ratio per series (JRMSE with series i frozen / all real), mean ± std over seeds; "
             f"[k/n] = alive (>= x{ALIVE:.2f}) in k of n seeds, worst seed in brackets"]
    for (variant, g, part), ss in groups.items():
        ss = sorted(ss, key=lambda s: s["series"])
        cells = [f"{s['frames_per_token']}f x{s['mean']:.2f}±{s['std']:.2f} [{s['alive']}/{s['n']}]"
                 + ("" if s["alive"] == s["n"] else f" (seed {s['worst_seed']}: x{s['worst']:.3f})") for s in ss]
        lines.append(f"  {variant} G={g} {part:5s}  " + "   ".join(cells))
    return "\n".join(lines)


def healthy_seeds(rows: Sequence[Mapping], variant: str = "mgvqvae", granularities: int = 4,
                  parts: Sequence[str] = ("upper", "hands"), split: str = "val") -> list[int]:
    """Seeds of (variant, G) whose every series of every part in ``parts`` is alive on ``split``, in seed
    order. A recipe the course ships must have all of them (issue 31: every series alive in 5 of 5 seeds,
    the shipped checkpoint seed 0, no selection rule); notebook 04 prints it for the paper's recipe and
    the shipped one."""
    by_seed: dict[int, dict[str, Mapping]] = {}
    for r in rows:
        if r["variant"] == variant and r["granularities"] == granularities and r["split"] == split:
            by_seed.setdefault(r["seed"], {})[r["part"]] = r
    return sorted(s for s, got in by_seed.items() if all(p in got and min(got[p]["freeze"]) >= ALIVE for p in parts))


# ---- recipes over seeds (scripts/experiments/recipe_seeds.py, scripts/experiments/level_seeds.py) -------------------------------------

class RecipeRow(NamedTuple):
    part: str
    recipe: str
    steps: int
    n: int                   # seeds
    jrmse: float             # mean over seeds
    jrmse_std: float         # sample std
    p: float | None          # paired t-test against the reference recipe over the seeds both have (same seed:
                             # same data order); None for the reference itself or fewer than 2 shared seeds
    alive: int | None        # seeds whose every series is alive (freeze >= ALIVE); None: single-granular
    worst: float | None      # the lowest freeze ratio of any series in any seed; None: single-granular


class RecipeDifference(NamedTuple):
    n: int               # seeds both recipes ran
    mean: float          # mean over them of JRMSE(a) - JRMSE(b), same seed paired
    p: float | None      # paired t-test; None with fewer than 2 seeds or no spread


def recipe_difference(rows: Sequence[Mapping], part: str, a: str, b: str, split: str = "test") -> RecipeDifference:
    """Recipe ``a`` against ``b`` on ``part``, paired by seed (same seed: same data order)."""
    from ..seedstats import paired_p

    def jrmse(recipe):
        return {r["seed"]: r["jrmse"] for r in rows if r["part"] == part and r["recipe"] == recipe and r["split"] == split}

    x, y = jrmse(a), jrmse(b)
    seeds = sorted(set(x) & set(y))
    d = [x[s] - y[s] for s in seeds]
    return RecipeDifference(len(seeds), float(np.mean(d)) if d else math.nan,
                            paired_p([x[s] for s in seeds], [y[s] for s in seeds]))


def recipe_summary(rows: Sequence[Mapping], split: str = "test", reference: str = "shipped") -> list[RecipeRow]:
    """Per (part, recipe) on ``split``: JRMSE mean ± std over seeds, its paired test against ``reference``,
    and in how many seeds every series carries information."""
    groups: dict[tuple[str, str], dict[int, Mapping]] = {}
    for r in rows:
        if r["split"] == split:
            groups.setdefault((r["part"], r["recipe"]), {})[r["seed"]] = r
    out = []
    for (part, recipe), by_seed in groups.items():
        seeds = sorted(by_seed)
        vals = np.array([by_seed[s]["jrmse"] for s in seeds])
        p = None if recipe == reference else recipe_difference(rows, part, recipe, reference, split).p
        multi = len(by_seed[seeds[0]]["freeze"]) > 1
        out.append(RecipeRow(part, recipe, int(by_seed[seeds[0]]["steps"]), len(seeds), float(vals.mean()),
                             float(vals.std(ddof=1)) if len(vals) > 1 else 0.0, p,
                             sum(min(by_seed[s]["freeze"]) >= ALIVE for s in seeds) if multi else None,
                             min(min(by_seed[s]["freeze"]) for s in seeds) if multi else None))
    return out


def format_recipes(summary: Sequence[RecipeRow], reference: str = "shipped") -> str:
    lines = [f"Recipes over seeds (held-out JRMSE x1e-2, mean ± std; p: paired t-test against {reference}; "
             f"alive: seeds with every series >= x{ALIVE:.2f}, and the weakest series of any seed)"]
    for r in summary:
        alive = "  (single-granular)" if r.alive is None else f"  alive {r.alive}/{r.n}, weakest x{r.worst:.3f}"
        p = "" if r.p is None else f"  p = {r.p:.2g}"
        lines.append(f"  {r.part:5s} {r.recipe:17s} {r.steps:5d} steps  {r.jrmse / 1e-2:.3f} ± "
                     f"{r.jrmse_std / 1e-2:.3f} (n = {r.n}){p}{alive}")
    return "\n".join(lines)


class LevelPreference(NamedTuple):
    part: str
    levels: tuple[str, str]     # (short, long): the preference is ratio[long] / ratio[short]
    frames: Mapping[str, int]   # frames per level (the same clips in every seed)
    prefs: list[list[float]]    # per seed, per series
    slopes: list[float]         # per seed: slope of log(preference) on log2(frames per token)
    mean: float
    std: float
    p: float | None             # one-sample t-test of the slopes against 0 (exploratory, not prespecified)
    rises: int                  # seeds whose slope is positive (coarser series: longer gestures, the paper's idea)


def level_preference(rows: Sequence[Mapping], part: str, levels: tuple[str, str] = ("beat", "phrase"),
                     recipe: str = "shipped") -> LevelPreference:
    """Per seed (``results/level_seeds.jsonl``): how much more freezing series i hurts ``levels[1]``'s frames
    than ``levels[0]``'s, and whether that grows with the token's size."""
    from scipy import stats

    from ..seedstats import log2_slope

    mine = sorted((r for r in rows if r["part"] == part and r["recipe"] == recipe), key=lambda r: r["seed"])
    if not mine:
        raise ValueError(f"level_preference: no rows of part {part!r}, recipe {recipe!r}")
    short, long_ = levels
    prefs = [[b[long_] / b[short] for b in r["freeze_by_level"]] for r in mine]
    slopes = np.array([log2_slope(p, r["frames_per_token"]) for p, r in zip(prefs, mine)])
    p = float(stats.ttest_1samp(slopes, 0.0).pvalue) if len(slopes) >= 2 and slopes.std() > 0 else None
    return LevelPreference(part, levels, dict(mine[0]["frames"]), prefs, slopes.tolist(), float(slopes.mean()),
                           float(slopes.std(ddof=1)) if len(slopes) > 1 else 0.0, p, int((slopes > 0).sum()))
