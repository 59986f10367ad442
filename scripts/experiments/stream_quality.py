"""Streaming against offline generation on the corpus's test split: results/stream_quality.jsonl.

    python scripts/experiments/stream_quality.py [--seeds 5] [--results results/stream_quality.jsonl]

Appends one row per (method, generation seed) as it goes and skips rows already there, so a stopped run
resumes. About a minute per seed on 2 cores. Notebook 06 reads the file (m3g_lite.experiments.stream_quality).
"""
import argparse
import time

from m3g_lite.bench import DATA_SAMPLES
from m3g_lite.experiments.stream_quality import RESULTS
from m3g_lite.experiments import stream_quality

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--results", default=str(RESULTS))
    args = ap.parse_args()
    t0 = time.time()
    rows = stream_quality.run(DATA_SAMPLES, seeds=args.seeds, results=args.results,
                              log=lambda m: print(f"[{time.time() - t0:5.0f} s] {m}", flush=True))
    print(stream_quality.format_summary(stream_quality.summarize(rows)))
