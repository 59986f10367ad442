"""The verb ``generate``: speech in, full-body motion out."""
from __future__ import annotations

import time

from .. import bounds
from ..audio import SAMPLE_RATE
from ..generate import DEFAULT_CHECKPOINT, DEFAULT_TEMPERATURE
from ..smoothing import DECODE_SIGMA
from ..fileio import strict_json
from . import options
from . import values as V


def _print_synchrony(sync: dict) -> None:
    """The line of :func:`m3g_lite.pairing.synchrony_figures` (nothing for a clip too short to test)."""
    if sync["synchrony"] is not None:
        print(f"joint speed vs the speech's onsets: r = {sync['synchrony']:.3f} (circularly shifted speech: "
              f"95th percentile {sync['synchrony_shifted_p95']:.3f}, p = {sync['synchrony_p']:.3f}; "
              "m3g_lite.pairing)")


def _stream(args) -> int:
    """``generate --stream``: the wav pushed in chunks as if it arrived live (m3g_lite.stream)."""
    from ..audio import load_audio
    from ..errors import DataError
    from ..generate import drift
    from ..inputs import silence_note
    from ..pairing import synchrony_figures
    from ..stage2 import m3g_from_checkpoint
    from ..stream import StreamConfig, stream_figures, stream_motion

    if args.transcript is not None or args.textgrid is not None:
        raise DataError(args.wav, "--stream", "audio only (live speech comes without its words)",
                        "--transcript" if args.transcript is not None else "--textgrid")
    t0 = time.perf_counter()
    model = m3g_from_checkpoint(args.checkpoint)
    samples = load_audio(args.wav).samples
    motion, st = stream_motion(model, samples, chunk_s=args.chunk_ms / 1000, config=StreamConfig(lookahead=args.lookahead),
                               speaker=args.speaker, temperature=args.temperature, seed=args.seed,
                               decode_sigma=args.decode_sigma)
    notes = silence_note(samples)  # after the stream: too short a recording is its error, not a note
    motion.save(args.output, compressed=False)
    _extras(args, motion, samples)
    figures = {"output": str(args.output), "mode": "stream (audio only)", "lookahead_frames": args.lookahead,
               "chunk_ms": args.chunk_ms, **stream_figures(motion, st), "total_seconds": round(time.perf_counter() - t0, 2),
               "drift_end_m": round(drift(motion)["end_m"], 3), "notes": notes,
               **synchrony_figures(motion, samples)}  # afterwards, over the whole recording (offline features)
    if args.json:
        print(strict_json(figures))
        return 0
    for n in notes:
        print(f"note: {n}")
    print(f"wrote {args.output}: {len(motion)} frames ({figures['seconds_of_speech']} s) streamed in "
          f"{figures['chunks']} chunks of {args.chunk_ms:g} ms, audio only")
    print(f"latency: {st.latency_s:.3f} s of future audio per frame (lookahead {args.lookahead} frames + the features' "
          f"32 ms); with the chunks' own wait, at most {figures['measured_latency_s']} s measured")
    print(f"compute per chunk: median {figures['chunk_compute_ms_median']} ms, p95 {figures['chunk_compute_ms_p95']} ms, "
          f"max {figures['chunk_compute_ms_max']} ms (real time needs < {args.chunk_ms:g} ms)")
    _print_synchrony(figures)
    return 0


def _extras(args, motion, samples) -> None:
    """--video and --bvh, after the motion (-o) is written: a failure of one of them (a full disk) says which
    files were written before it, so no one takes a half-done run for a whole one."""
    from ..errors import DataError
    from ..fileio import machine_errors

    written = [str(args.output)]
    try:
        if args.video is not None:
            from ..render import save_animation

            with machine_errors(args.video):  # an encoder's own failure to write, named as ours are
                save_animation(motion, args.video, audio=(samples, SAMPLE_RATE))
            written.append(str(args.video))
        if args.bvh is not None:
            from ..bvh import write_bvh

            write_bvh(motion, args.bvh)
    except DataError as e:
        said = f"{e.got}; " if e.got is not None else ""
        raise DataError(e.path, e.field, e.expected, f"{said}written before it: {', '.join(written)}") from None


def _generate(args) -> int:
    import gc

    # Python's cycle collector runs every 700 new objects and walks the older ones every 10th and 100th time:
    # importing torch (hundreds of thousands of objects, none of them garbage) set it off 366 times, 0.2 s of a
    # fresh `generate` on this project's 2-core machine. Generation ends, and makes little cyclic garbage: one
    # run every 50,000 new objects is enough here (a training verb keeps the default).
    from ..errors import DataError

    before = gc.get_threshold()
    gc.set_threshold(50_000, 10, 10)
    try:
        return _offline_or_stream(args)
    except DataError as e:
        if e.path != "<in memory>":
            raise
        # the library checked an array it was handed: name the file it came from (a speaker the checkpoint
        # does not know, a recording too short for one window)
        raise DataError(args.checkpoint if e.field == "speaker" else args.wav, e.field, e.expected, e.got) from None
    finally:
        gc.set_threshold(*before)  # a caller in the same process (the tests) gets its own back


def _offline_or_stream(args) -> int:
    import torch

    torch.set_num_threads(args.threads)
    if args.stream:
        return _stream(args)

    from ..generate import drift, generate_file
    from ..pairing import synchrony_figures
    from ..motion import FPS

    t0 = time.perf_counter()
    gen, inputs = generate_file(args.wav, args.output, args.transcript, args.textgrid, args.speaker,
                                checkpoint=args.checkpoint, temperature=args.temperature, seed=args.seed,
                                decode_sigma=args.decode_sigma)
    _extras(args, gen.motion, inputs.samples)
    d = drift(gen.motion)
    sync = synchrony_figures(gen.motion, inputs.audio)
    figures = {"output": str(args.output), "video": args.video,
               "bvh": None if args.bvh is None else str(args.bvh), "frames": len(gen.motion),
               "seconds_of_speech": round(len(gen.motion) / FPS, 2), "mode": inputs.mode, "notes": inputs.notes,
               "windows": gen.windows, "generation_seconds": round(gen.seconds, 3),
               "total_seconds": round(time.perf_counter() - t0, 2), "drift_end_m": round(d["end_m"], 3),
               "drift_max_m": round(d["max_m"], 3), **sync}
    if args.json:
        print(strict_json(figures))
    else:
        for n in inputs.notes:
            print(f"note: {n}")
        print(f"wrote {args.output}: {figures['frames']} frames ({figures['seconds_of_speech']} s), mode "
              f"{inputs.mode}, {gen.windows} windows in {gen.seconds:.2f} s; root drift {d['end_m']:.2f} m "
              f"(max {d['max_m']:.2f} m)" + (f"; video {args.video}" if args.video else "")
              + (f"; BVH {args.bvh}" if args.bvh else ""))
        _print_synchrony(sync)
    return 0


def register(sub) -> None:
    p = sub.add_parser("generate", help="speech (.wav) -> full-body motion (.npz, BEAT2 format), optionally an MP4",
                       description="Generate full-body motion for a speech recording with a trained M3G checkpoint.")
    p.add_argument("wav", type=V.input_file, help="speech recording (any sample rate; resampled to 16 kHz)")
    options.output(p, "motion .npz to write (opens in the SMPL-X Blender add-on)", ".npz")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--transcript", help="the words spoken (aligned offline with pocketsphinx)")
    g.add_argument("--textgrid", type=V.input_file, help="a Praat TextGrid with a 'words' tier (as BEAT2 ships)")
    p.add_argument("--speaker", type=V.whole(0), default=None, help="speaker id the model was trained on (default: first)")
    p.add_argument("--video", default=None, type=V.output_file(".mp4", ".gif"),
                   help="also write an MP4 (skeleton + the audio) or GIF")
    p.add_argument("--bvh", default=None, type=V.output_file(".bvh"),
                   help="also write a BVH (55 SMPL-X joints, Y up, metres; opens in Blender and other tools)")
    p.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT), type=V.input_file,
                   help="M3G checkpoint (train-predictor)")
    p.add_argument("--temperature", type=V.bounded(bounds.TEMPERATURE), default=DEFAULT_TEMPERATURE,
                   help=f"0: most likely tokens (a calm speaker); > 0: sample (default {DEFAULT_TEMPERATURE})")
    options.seed(p, "random seed for sampling")
    p.add_argument("--decode-sigma", type=V.bounded(bounds.DECODE_SIGMA), default=DECODE_SIGMA,
                   help=f"low-pass over the decoded motion, frames (default {DECODE_SIGMA}: fitted to the data's "
                        "bandwidth, m3g_lite.smoothing; 0: the paper's decoding, about twice the data's acceleration)")
    p.add_argument("--stream", action="store_true",
                   help="read the wav as if it arrived live: 100 ms chunks in, motion out as soon as its window "
                        "allows (m3g_lite.stream; audio only); prints the latency and the compute per chunk")
    p.add_argument("--lookahead", type=V.bounded(bounds.LOOKAHEAD), default=4,
                   help="--stream: frames of future audio each step waits for (default 4: 0.43 s of latency)")
    p.add_argument("--chunk-ms", type=V.bounded(bounds.CHUNK_MS), default=100,
                   help="--stream: milliseconds of audio per chunk (default 100)")
    # One thread, not the training verbs' two: generation runs thousands of small operations, and a second
    # thread's wake-up for each costs more than it shares (`bench busy`, this project's 2-core machine, 60 s
    # of speech: 0.55 s at 1 thread, 0.88 s at 2, idle; 0.59 against 0.68 s with one core taken). The tokens
    # are the same at either count, the motion within 1e-6 (the face's oneDNN decoding; tests/test_generate.py).
    p.add_argument("--threads", type=V.bounded(bounds.THREADS), default=1,
                   help="torch CPU threads (default 1: generation's small steps run faster on one; "
                        "the tokens are the same at any count)")
    options.json_flag(p)
    p.set_defaults(func=_generate)
