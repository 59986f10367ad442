"""Does generated motion follow *human* speech? Runs :mod:`m3g_lite.experiments.human_speech` (its docstring
says what, on which recordings, and the must-show) and writes results/human_speech.json.

    .venv/bin/python scripts/experiments/human_speech.py [--speech DIR] [--seeds 5] [--out results/human_speech.json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from m3g_lite.experiments.human_speech import DEFAULT_SPEECH, ENV, N_RECORDINGS, SEEDS  # noqa: E402
from m3g_lite.experiments import human_speech  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speech", default=None, help=f"the LJ Speech folder (default ${ENV}, else {DEFAULT_SPEECH})")
    ap.add_argument("--seeds", type=int, default=SEEDS)
    ap.add_argument("--out", default=str(ROOT / "results" / "human_speech.json"))
    args = ap.parse_args()
    import torch

    from m3g_lite.fileio import atomic_write

    torch.set_num_threads(1)
    result = human_speech.run(args.speech, args.seeds)
    with atomic_write(Path(args.out), "w") as f:  # a temporary file beside it, renamed on success
        json.dump(result, f, indent=1)
    m, c = result["must_show"], result["control_mismatched_motion"]
    verdict = "holds" if m["holds"] else "FAILS"
    print(f"real speech: {m['passed']}/{N_RECORDINGS} recordings pass (must-show {verdict}); "
          f"control, mismatched motion: {c['passed']}/{N_RECORDINGS}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
