"""The course's one command line: ``python -m m3g_lite VERB [...]``.

Each verb is a small function here that parses its arguments and calls the
library; verbs that measure or evaluate take ``--json`` and then print exactly
one JSON object. Bad input ends with a one-line error (exit code 2), not a
traceback.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

from .errors import DataError


def _info(args) -> int:
    from .data import summarize

    summary = summarize(args.path)
    if args.json:
        print(json.dumps(summary))
        return 0 if not summary.get("problems") or summary.get("frames") else 1
    print(f"{summary['path']} ({summary['kind']})")
    for key in ("frames", "seconds", "fps", "speaker", "speakers", "clips", "foot_contact", "trans_range_m", "words", "audio"):
        if key in summary and summary[key] is not None:
            print(f"  {key}: {summary[key]}")
    for name, s in summary.get("splits", {}).items():
        print(f"  {name}: {s['clips']} clips, {s['seconds']} s")
    problems = summary.get("problems", [])
    print(f"  problems: {len(problems)}")
    for p in problems:
        print(f"    - {p}")
    return 0 if "frames" in summary else 1


def _render(args) -> int:
    from .motion import Motion
    from .render import save_animation

    motion = Motion.load(args.npz)
    if args.seconds is not None:
        motion = motion.slice(0, int(round(args.seconds * motion.fps)))
    out = save_animation(motion, args.output, audio=args.audio, every=args.every)
    print(f"wrote {out} ({len(motion)} frames, every {args.every})")
    return 0


def _doctor(args) -> int:
    from .doctor import report, run_checks

    checks = run_checks(render=not args.no_render)
    if args.json:
        print(json.dumps({"checks": [dataclasses.asdict(c) for c in checks]}))
    else:
        print(report(checks))
    return 0 if all(c.ok for c in checks) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m m3g_lite", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    p = sub.add_parser("info", help="summarise a clip (.npz) or a BEAT2-layout folder",
                       description="Frames, duration, speakers, splits and the problems found in a clip or a BEAT2 folder.")
    p.add_argument("path", help="a BEAT2 motion .npz or a BEAT2-layout folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_info)

    p = sub.add_parser("render", help="render a clip's skeleton to a GIF or MP4",
                       description="Render the 3D skeleton of a BEAT2 .npz; MP4 gets the audio muxed in when --audio is given.")
    p.add_argument("npz", help="a BEAT2 motion .npz")
    p.add_argument("--audio", help="a wav to mux into an .mp4")
    p.add_argument("-o", "--output", required=True, help="OUT.gif or OUT.mp4")
    p.add_argument("--every", type=int, default=1, help="render every N-th frame (default 1)")
    p.add_argument("--seconds", type=float, default=None, help="only the first S seconds")
    p.set_defaults(func=_render)

    p = sub.add_parser("doctor", help="check the course environment and say how to fix it",
                       description="Python and package versions, librosa's JIT cache, ffmpeg, the corpus, 3D rendering.")
    p.add_argument("--no-render", action="store_true", help="skip the rendering probe")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_doctor)

    # Verbs defined next to the code they drive (each module's add_cli registers its own).
    from . import (ablation, bench, corpus, edition, evaluate, feature_net, generate, generation_ablation, robustness,
                   site, stage2)

    corpus.add_cli(sub)
    ablation.add_cli(sub)
    robustness.add_cli(sub)
    stage2.add_cli(sub)
    generate.add_cli(sub)
    feature_net.add_cli(sub)
    evaluate.add_cli(sub)
    generation_ablation.add_cli(sub)
    edition.add_cli(sub)
    site.add_cli(sub)
    bench.add_cli(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if int(os.environ.get("RANK", "0")) > 0:  # under torchrun only rank 0 reports (every rank trains)
        sys.stdout = open(os.devnull, "w")
    try:
        return int(args.func(args) or 0)
    except DataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
