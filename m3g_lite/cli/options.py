"""The options several verbs share, written once: every verb that takes one of these takes it the same way."""
from __future__ import annotations

import argparse

from .. import bounds
from ..bounds import THREADS
from . import values as V

__all__ = ["output", "seeds", "granularities", "data", "json_flag", "threads", "device", "speakers", "seed", "steps", "batch_size", "parts", "ship", "training"]


def data(p: argparse.ArgumentParser, help: str = "a BEAT2-layout folder (the corpus, a BEAT2 download, one clip)"):
    p.add_argument("--data", required=True, type=V.input_folder, help=help)


def json_flag(p: argparse.ArgumentParser):
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")


def threads(p: argparse.ArgumentParser, default: int = 2):
    p.add_argument("--threads", type=V.bounded(THREADS), default=default,
                   help=f"torch CPU threads (default {default}; results reproduce bit for bit at a fixed count)")


def device(p: argparse.ArgumentParser):
    p.add_argument("--device", default="auto", type=V.device, help="auto (cuda when available), cpu, cuda, cuda:1, ...")


def speakers(p: argparse.ArgumentParser, what: str = "train on"):
    p.add_argument("--speakers", type=V.whole(0), nargs="+", default=None, help=f"{what} these speaker ids only")


def seed(p: argparse.ArgumentParser, help: str = "random seed (default 0)"):
    p.add_argument("--seed", type=V.seed, default=0, help=help)


def steps(p: argparse.ArgumentParser, default: int, what: str = "optimizer steps"):
    p.add_argument("--steps", type=V.whole(1), default=default, help=f"{what} (default {default})")


def batch_size(p: argparse.ArgumentParser, default: int = 32):
    p.add_argument("--batch-size", type=V.whole(1), default=default, help=f"windows of 64 frames per step (default {default})")


def parts(p: argparse.ArgumentParser, default=None):
    from ..motion import PART_NAMES

    p.add_argument("--parts", nargs="+", default=list(default or PART_NAMES), choices=list(PART_NAMES),
                   help="body parts (default: " + " ".join(default or PART_NAMES) + ")")


def ship(p: argparse.ArgumentParser):
    p.add_argument("--ship", action="store_true", help="drop the optimizer state at the end (smaller; no resume)")


def training(p: argparse.ArgumentParser, steps_default: int):
    """What every training verb takes: data, steps, batch size, seed, threads, device, speakers, json."""
    data(p)
    steps(p, steps_default)
    batch_size(p)
    seed(p)
    threads(p)
    device(p)
    speakers(p)
    p.add_argument("--save-every", type=V.whole(0), default=0,
                   help="also save the checkpoint every N steps (default 0: at the end and on Ctrl-C); a long run "
                        "killed or pre-empted then resumes from the last save (a multiple of 50 resumes exactly)")
    json_flag(p)


def output(p: argparse.ArgumentParser, help: str, *suffixes: str, required: bool = True, default=None):
    """``-o/--output``: a file to write (checked before any work: not a folder, a writable place)."""
    p.add_argument("-o", "--output", required=required, default=default, type=V.output_file(*suffixes), help=help)


def seeds(p: argparse.ArgumentParser, default: int, help: str, flag: str = "--seeds"):
    p.add_argument(flag, type=V.whole(1), default=default, help=f"{help} (default {default})")


GRANULARITIES = V.bounded(bounds.GRANULARITIES)


def granularities(p: argparse.ArgumentParser, many: bool = False):
    if many:
        p.add_argument("--granularities", nargs="+", type=GRANULARITIES, default=[4],
                       help="numbers of granularities G to sweep for the multi-granular variants, e.g. 1 2 3 4 5 "
                            "(G=4 means token sizes 1, 2, 4, 8 frames; at most 7: a 64-frame window)")
    else:
        p.add_argument("--granularities", type=GRANULARITIES, default=4,
                       help="G, the number of granularities (token sizes 1..2^(G-1); 1 to 7)")
