"""Why the MGVQ-VAE does not beat the VQ-VAE on the hands (notebook 04, section 6): width or budget?
Runs :mod:`m3g_lite.experiments.hands_capacity` (its docstring says what), resumable.

    .venv/bin/python scripts/experiments/hands_capacity.py [--seeds 1] [--results results/tokenizer_hands_capacity.jsonl]
    # the test at power: twice the steps, 5 seeds (about 12 minutes of one core per seed)
    .venv/bin/python scripts/experiments/hands_capacity.py --settings "steps x2" --seeds 5 --results results/tokenizer_hands_steps.jsonl
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from m3g_lite.experiments.hands_capacity import SETTINGS  # noqa: E402
from m3g_lite.experiments import hands_capacity  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data_samples")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--results", default="results/tokenizer_hands_capacity.jsonl")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS),
                    help="which settings to run (default: all)")
    args = ap.parse_args()
    hands_capacity.run(args.data, args.results, seeds=args.seeds, settings=args.settings,
                       log=lambda line: print(line, flush=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
