"""Verbs about data: ``info``, ``render``, ``doctor``, ``make-samples``."""
from __future__ import annotations

import argparse
import dataclasses

from .. import bounds
from ..errors import DataError
from ..fileio import strict_json
from ..corpus.styles import SPEAKERS
from . import options
from . import values as V


def _info(args) -> int:
    from ..data import summarize

    summary = summarize(args.path)
    ok = 0 if summary.get("frames") else 1  # the same rule as text and as JSON: nothing readable is a failure
    if args.json:
        print(strict_json(summary))
        return ok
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
    return ok


def _render(args) -> int:
    from ..motion import Motion
    from ..render import save_animation

    motion = Motion.load(args.npz)
    if args.seconds is not None:
        motion = motion.slice(0, int(round(args.seconds * motion.fps)))
    if len(motion) == 0:  # before the renderer starts: nothing to draw is the input's fault, said as such
        got = "0 frames" + ("" if args.seconds is None else f" in its first {args.seconds:g} s")
        raise DataError(args.npz, "poses", "at least one frame to render", got)
    out = save_animation(motion, args.output, audio=args.audio, every=args.every)
    print(f"wrote {out} ({len(motion)} frames, every {args.every})")
    return 0


def _pixels(text: str) -> int:
    """A slide's width or height: a positive multiple of 16 (what the video encoders take)."""
    n = V.whole(16)(text)
    if n % 16:
        raise argparse.ArgumentTypeError(f"expected a multiple of 16 pixels, got {text!r}")
    return n


def _slide(args) -> int:
    from ..motion import Motion
    from ..slides import save_slide, save_slide_animation

    if args.labels is not None and len(args.labels) != len(args.npz):  # before any file is read
        args.parser.error(f"argument --labels: expected one label per clip ({len(args.npz)}), "
                          f"got {len(args.labels)}")
    motions = [Motion.load(p) for p in args.npz]
    if args.seconds is not None:
        motions = [m.slice(0, int(round(args.seconds * m.fps))) for m in motions]
    for p, m in zip(args.npz, motions):
        if len(m) == 0:
            raise DataError(p, "poses", "at least one frame to render", "0 frames")
    n = min(len(m) for m in motions)
    if args.output.suffix.lower() == ".png":
        if not 0 <= args.frame < n:
            shortest = min(zip(args.npz, motions), key=lambda pm: len(pm[1]))[0]
            raise DataError(shortest, "poses", f"at least {args.frame + 1} frames for --frame {args.frame}",
                            f"{n} frames")
        out = save_slide(motions, args.output, labels=args.labels, frame=args.frame, size=tuple(args.size))
        print(f"wrote {out}: frame {args.frame} of {len(motions)} clip(s), {args.size[0]}x{args.size[1]}")
    else:
        out = save_slide_animation(motions, args.output, labels=args.labels, audio=args.audio,
                                   size=tuple(args.size), every=args.every)
        print(f"wrote {out}: {n} frames (every {args.every}) of {len(motions)} clip(s), {args.size[0]}x{args.size[1]}")
    return 0


def _export(args) -> int:
    from ..bvh import EULER_ORDER, write_bvh
    from ..motion import Motion

    motion = Motion.load(args.npz)
    out = write_bvh(motion, args.output, rest_joints=args.rest_joints)  # a bad .npy is named by the library
    print(f"wrote {out}: {len(motion)} frames at {motion.fps} fps, 55 joints, Y up, metres, Euler "
          f"{' '.join(a + 'rotation' for a in EULER_ORDER)} (degrees)")
    return 0


def _doctor(args) -> int:
    from ..course.doctor import failed, report, run_checks, warm_jit_cache

    if args.warm:  # before the checks, so the JIT cache's check sees the result (and --json stays one object)
        said = warm_jit_cache()
        if not args.json:
            print(said)
    checks = run_checks(render=not args.no_render)
    if args.json:
        print(strict_json({"checks": [dataclasses.asdict(c) for c in checks]}))
    else:
        print(report(checks))
    return 1 if failed(checks) else 0  # only the course's checks fail it: the machine's are optional


def _make_samples(args) -> int:
    from ..corpus import make_samples

    summary = make_samples(args.out_dir, seed=args.seed, minutes=args.minutes, overwrite=args.overwrite,
                           speakers=args.speakers, progress=None if args.quiet else print)
    print(strict_json(summary, indent=1))
    return 0


def register(sub) -> None:
    p = sub.add_parser("info", help="summarise a clip (.npz) or a BEAT2-layout folder",
                       description="Frames, duration, speakers, splits and the problems found in a clip or a BEAT2 folder.")
    p.add_argument("path", help="a BEAT2 motion .npz or a BEAT2-layout folder")
    options.json_flag(p)
    p.set_defaults(func=_info)

    p = sub.add_parser("render", help="render a clip's skeleton to a GIF or MP4",
                       description="Render the 3D skeleton of a BEAT2 .npz; MP4 gets the audio muxed in when --audio is given.")
    p.add_argument("npz", type=V.input_file, help="a BEAT2 motion .npz")
    p.add_argument("--audio", type=V.input_file, help="a wav to mux into an .mp4")
    options.output(p, "OUT.gif or OUT.mp4", ".gif", ".mp4")
    p.add_argument("--every", type=V.whole(1), default=1, help="render every N-th frame (default 1)")
    p.add_argument("--seconds", type=V.number(0, 1e6, lo_open=True), default=None, help="only the first S seconds")
    p.set_defaults(func=_render)

    p = sub.add_parser("slide", help="clips side by side for a slide: the skeleton fills the frame, labels readable",
                       description="Render one or more BEAT2 .npz side by side with a camera fitted to them (the "
                                   "skeleton fills most of the frame), each under its label: a PNG of one frame, or "
                                   "a GIF / MP4 (with --audio) of the clips (m3g_lite.slides).")
    p.add_argument("npz", nargs="+", type=V.input_file, help="BEAT2 motion .npz files, left to right")
    options.output(p, "OUT.png (one frame), OUT.gif or OUT.mp4", ".png", ".gif", ".mp4")
    p.add_argument("--labels", nargs="+", default=None, help="one label per clip, e.g. 'ground truth' 'M3G'")
    p.add_argument("--frame", type=V.whole(0), default=0, help="the frame a PNG shows (default 0)")
    p.add_argument("--size", nargs=2, type=_pixels, default=[1280, 720], metavar=("W", "H"),
                   help="the slide's width and height in pixels, multiples of 16 (default 1280 720)")
    p.add_argument("--audio", type=V.input_file, help="a wav to mux into an .mp4")
    p.add_argument("--every", type=V.whole(1), default=1, help="animate every N-th frame (default 1)")
    p.add_argument("--seconds", type=V.number(0, 1e6, lo_open=True), default=None, help="only the first S seconds")
    p.set_defaults(func=_slide, parser=p)

    p = sub.add_parser("export", help="a clip (.npz: ground truth, reconstruction, generated) as a BVH",
                       description="Write a BEAT2 .npz as BVH: the 55-joint SMPL-X hierarchy on m3g_lite's rest "
                                   "skeleton (or --rest-joints), 30 fps, Y up, metres, Euler angles in degrees in "
                                   "the order Z X Y (m3g_lite.bvh).")
    p.add_argument("npz", type=V.input_file, help="a BEAT2 motion .npz")
    options.output(p, "OUT.bvh", ".bvh")
    p.add_argument("--rest-joints", type=V.input_file, default=None,
                   help="a .npy of your SMPL-X model's (55, 3) rest joints in metres (default: m3g_lite's skeleton)")
    p.set_defaults(func=_export)

    from ..course.doctor import python_range  # stdlib only: cheap at parser time

    p = sub.add_parser("doctor", help="check the course environment and say how to fix it",
                       description=f"The course's checks (Python {python_range()}, the pinned packages, the corpus) and "
                                   "the machine's (librosa's JIT cache, ffmpeg, the speech and test tools, 3D rendering), "
                                   "each failing one with its fix for this platform. Exit code 1 when a course "
                                   "check fails; the machine's are optional (the course runs without them).")
    p.add_argument("--no-render", action="store_true", help="skip the rendering probe")
    p.add_argument("--warm", action="store_true",
                   help="first fill librosa's JIT cache (~30 s once; the first librosa call is fast after it)")
    options.json_flag(p)
    p.set_defaults(func=_doctor)

    p = sub.add_parser(
        "make-samples", help="generate the synthetic speech-gesture corpus (BEAT2 layout)",
        description="Synthesize speech with flite and procedural gestures with known primitives, "
                    "and write a BEAT2-layout folder (see data_samples/README.md).")
    p.add_argument("out_dir", metavar="OUT_DIR", type=V.output_folder,
                   help="folder to write (new or empty, or use --overwrite)")
    options.seed(p, "random seed (default 0: the committed corpus)")
    p.add_argument("--minutes", type=V.bounded(bounds.MINUTES), default=8.5,
                   help="total duration in minutes (default 8.5; at most 600)")
    p.add_argument("--speakers", type=int, nargs="+", default=None, choices=[s.id for s in SPEAKERS],
                   help="speaker ids (default: all)")
    p.add_argument("--overwrite", action="store_true", help="write over an existing corpus in OUT_DIR")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=_make_samples)
