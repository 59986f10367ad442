"""What streaming costs: :mod:`m3g_lite.stream` against offline generation, on the corpus's test split.

Every method generates each test clip from its own speech (audio only: live speech comes without its
words, so the offline rows get none either), seeded by the clip's first frames, at generation seeds
0 .. seeds-1, and is scored with the columns of :mod:`m3g_lite.evaluate` (:func:`m3g_lite.evaluate.score`).
The two that can see what streaming might break:

- **Sync gap** (paired: each motion's synchrony with its own speech minus with the other clips'): does
  the motion still follow its speech when each frame hears only A frames of what comes next?
- **Accel** and **Jerk** (ratios to the ground truth): does stepping every 8 frames add jitter?

Rows (:data:`METHODS`): the ground truth; offline generation; streaming at lookahead 0, 4 (the default)
and 8 frames with the onset's floor measured from the sound heard so far (live), and at 4 with the floor
known ahead (``loudest_db`` of the clip, features then bit for bit offline's); and the floor every paired
column is read against: offline generation driven by another clip's speech ("offline, other speech",
whose Sync gap is what motion unrelated to its speech gets). A difference stream minus offline is paired
per (clip, seed): :func:`paired_difference`.

``python scripts/experiments/stream_quality.py`` appends one row per (method, seed) to ``results/stream_quality.jsonl``
and resumes; notebook 06 reads it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..evaluate import CHECKPOINTS, generate_for, score, test_clips
from ..fileio import append_jsonl, read_jsonl
from ..pairing import relative_smoothness

__all__ = ["METHODS", "RESULTS", "run", "summarize", "paired_difference",
           "format_summary"]

RESULTS = Path("results") / "stream_quality.jsonl"
# method -> how it generates: ("offline", None) | ("stream", (lookahead, floor known ahead)) | ("other", None)
METHODS = {
    "offline": ("offline", None),
    "stream A=0": ("stream", (0, False)),
    "stream A=4": ("stream", (4, False)),
    "stream A=8": ("stream", (8, False)),
    "stream A=4, floor known": ("stream", (4, True)),
    "offline, other speech": ("other", None),
}
COLUMNS = ("Sync", "Sync gap", "BC excess", "Accel", "Jerk", "FGD", "BC", "Diversity")


def _generate(kind: str, arg, model, clip, wav_samples, other, seed: int):
    from ..audio import loudest_db
    from ..stream import StreamConfig, stream_motion

    if kind in ("offline", "other"):  # vocab None: audio only
        return generate_for(model, clip, None, seed, driver=clip if kind == "offline" else other), None
    speaker = clip.speaker if clip.speaker in model.config.predictor.speakers else None
    kw = dict(speaker=speaker, seed_motion=clip.motion, seed=seed, start_trans=clip.motion.trans[0])
    T = len(clip)
    lookahead, known = arg
    motion, st = stream_motion(model, wav_samples, config=StreamConfig(lookahead=lookahead),
                               loudest_db=loudest_db(wav_samples) if known else None, **kw)
    if len(motion) < T:
        raise ValueError(f"stream_quality: the stream gave {len(motion)} frames for a {T}-frame clip")
    return motion.slice(0, T), st


def run(root, seeds: int = 5, checkpoint=CHECKPOINTS / "predictor_m3g.pt", results=RESULTS,
        methods=None, log=lambda msg: None) -> list[dict]:
    """Score every method at generation seeds 0 .. seeds-1 (see the module docstring); rows already in
    ``results`` are kept and skipped. One dict per (method, seed): the :data:`COLUMNS`, per-clip gaps and
    accelerations, and for streams the compute per chunk (median, p95, ms) and the latency."""
    import torch

    from ..audio import load_audio
    from ..stage2 import m3g_from_checkpoint

    path = Path(results) if results is not None else None
    out = read_jsonl(path) if path is not None and path.exists() else []
    done = {(r["method"], r["seed"]) for r in out}
    model = m3g_from_checkpoint(checkpoint)
    clips, wavs, _ = test_clips(root)
    samples = [load_audio(w).samples if isinstance(w, (str, Path)) else np.asarray(w, np.float32) for w in wavs]
    gt = [c.motion for c in clips]
    todo = [("ground truth", 0)] if ("ground truth", 0) not in done else []
    todo += [(m, s) for s in range(seeds) for m in (methods or METHODS) if (m, s) not in done]
    for name, s in todo:
        streams = []
        if name == "ground truth":
            gen = gt
        else:
            kind, arg = METHODS[name]
            torch.set_num_threads(1 if kind == "stream" else 2)  # each as it runs fastest (bench stream)
            made = [_generate(kind, arg, model, c, x, clips[(i + 1) % len(clips)], s)
                    for i, (c, x) in enumerate(zip(clips, samples))]
            gen, streams = [m for m, _ in made], [st for _, st in made if st is not None]
        row = {"method": name, "seed": s, **score(gt, gen, wavs), "Jerk": relative_smoothness(gen, gt)["jerk"]}
        if streams:
            ms = np.concatenate([st.compute_ms for st in streams])
            row.update({"chunk_ms_median": float(np.median(ms)), "chunk_ms_p95": float(np.percentile(ms, 95)),
                        "latency_s": streams[0].latency_s,
                        "measured_latency_s": float(max(st.measured_latency_s()[16:].max() for st in streams))})
        out.append(row)
        if path is not None:
            append_jsonl(path, [row])
        log(f"{name} seed {s}: " + ", ".join(f"{k} {row[k]:.3f}" for k in COLUMNS))
    return out


def summarize(rows: list[dict]) -> dict[str, dict]:
    """method -> {column: (mean, std over seeds)}, and "seeds"."""
    out = {}
    for name in ("ground truth", *METHODS):
        rs = [r for r in rows if r["method"] == name]
        if rs:
            out[name] = {"seeds": len(rs), **{k: (float(np.mean([r[k] for r in rs])), float(np.std([r[k] for r in rs])))
                                               for k in COLUMNS}}
    return out


def paired_difference(rows: list[dict], method: str, base: str = "offline", column: str = "gap_per_clip") -> dict:
    """``method`` minus ``base`` per (clip, seed) of a per-clip column: mean, how many of the pairs are above 0,
    and the two-sided p-value of a paired t-test (scipy)."""
    from scipy import stats

    a = {r["seed"]: r[column] for r in rows if r["method"] == method}
    b = {r["seed"]: r[column] for r in rows if r["method"] == base}
    d = np.array([x - y for s in sorted(a.keys() & b.keys()) for x, y in zip(a[s], b[s])])
    if len(d) < 2:
        raise ValueError(f"paired_difference: {method!r} and {base!r} share {len(d)} (clip, seed) pairs")
    return {"method": method, "base": base, "n": len(d), "mean": float(d.mean()), "above": int((d > 0).sum()),
            "p": float(stats.ttest_1samp(d, 0.0).pvalue)}


def format_summary(summary: dict[str, dict]) -> str:
    """The table notebook 06 prints: mean ± std over seeds per method and column."""
    w = max(len(m) for m in summary)
    lines = [f"{'method':<{w}}  seeds  " + "  ".join(f"{c:>15}" for c in COLUMNS)]
    for m, s in summary.items():
        cells = [f"{s[c][0]:7.3f} ± {s[c][1]:5.3f}" for c in COLUMNS]
        lines.append(f"{m:<{w}}  {s['seeds']:>5}  " + "  ".join(f"{c:>15}" for c in cells))
    return "\n".join(lines)
