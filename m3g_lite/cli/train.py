"""Training verbs: ``train-tokenizer`` (stage 1), ``train-predictor`` (stage 2), ``train-feature-net`` (FGD)."""
from __future__ import annotations

import dataclasses
import os
import time

from ..paths import CHECKPOINTS
from ..stage1 import SHIPPED_VARIANT, TOKENIZER_STEPS, VARIANTS
from ..stage2 import ABLATIONS, DEVIATIONS, PREDICTOR_STEPS
from ..fileio import strict_json, writer_lock
from . import options
from . import values as V


def _ran(res) -> str:
    """'420 steps this run', or how far a resumed run got: the summary never credits a run with earlier steps."""
    return f"{res.steps_run} steps this run" if res.steps_run != res.steps_done else "all in this run"


def _ship(path, model, cfg) -> None:
    """Rewrite a finished checkpoint with weights, statistics and configs only (no optimizer state): about a
    third of the size, and it cannot be resumed."""
    from ..checkpoint import load_checkpoint, save_checkpoint

    ck = load_checkpoint(path)
    save_checkpoint(path, model, None, ck.step, ck.history, train_config=cfg)


def _one_writer(verb):
    """The verb holds its checkpoint (``-o``) from start to end (m3g_lite.fileio.writer_lock): a second
    training into the same file is refused before it loads anything, and none can slip in between the
    training and a rewrite after it (``--ship``, the face read-out's gains)."""
    def locked(args) -> int:
        if int(os.environ.get("RANK", "0")) > 0:  # under torchrun only rank 0 writes (and holds the file)
            return verb(args)
        with writer_lock(args.output):
            return verb(args)
    locked.__name__ = locked.__qualname__ = verb.__name__
    locked.__doc__ = verb.__doc__
    return locked


@_one_writer
def _train_tokenizer(args) -> int:
    import torch

    from ..experiments.ablate_tokenizer import evaluate_tokenizers
    from ..stage1 import tokenizer_data, train_tokenizers
    from ..train import TrainConfig

    torch.set_num_threads(args.threads)
    data = tokenizer_data(args.data, speakers=args.speakers)
    cfg = TrainConfig(steps=args.steps, batch_size=args.batch_size, seed=args.seed, threads=args.threads,
                      device=args.device, save_every=args.save_every)
    t0 = time.perf_counter()
    tok, res = train_tokenizers(data, args.variant, args.granularities, tuple(args.parts), cfg,
                                checkpoint=args.output, progress=None if not args.json else False, joint=args.joint)
    if args.ship:
        _ship(args.output, tok, cfg)
    scores = evaluate_tokenizers(tok, data.eval_motions)
    figures = {"variant": args.variant, "granularities": 1 if args.variant == "vqvae" else args.granularities,
               "steps": res.steps_done, "steps_run": res.steps_run, "train_seconds": round(res.seconds, 1),
               "total_seconds": round(time.perf_counter() - t0, 1), "held_out": data.how, "checkpoint": str(args.output),
               "jrmse": {p: s["jrmse"] for p, s in scores.items()},
               "angle_deg": {p: s["angle_deg"] for p, s in scores.items() if p != "global"}}
    if args.json:
        print(strict_json(figures))
    else:
        from ..metrics import format_jrmse

        print(f"trained {args.variant} (G={figures['granularities']}) to step {res.steps_done} ({_ran(res)}) in "
              f"{res.seconds:.0f} s; "
              f"held out: {data.how}; checkpoint {args.output}")
        for p, s in scores.items():
            print("  " + format_jrmse(p, s["jrmse"]) + ("" if p == "global" else f", mean angle {s['angle_deg']:.2f} deg"))
    return 0


@_one_writer
def _train_predictor(args) -> int:
    import torch

    from ..predictor import require_body_parts
    from ..stage1 import tokenizers_from_checkpoint
    from ..stage2 import ablation_config, predictor_data, require_same_tokenizers, token_accuracy, train_predictor
    from ..train import TrainConfig

    torch.set_num_threads(args.threads)
    tok = tokenizers_from_checkpoint(args.tokenizer)
    require_body_parts(tok, args.tokenizer)  # before loading any data
    require_same_tokenizers(args.output, tok, args.tokenizer)  # a resume with another --tokenizer: refused
    data = predictor_data(args.data, speakers=args.speakers)
    cfg = TrainConfig(steps=args.steps, batch_size=args.batch_size, seed=args.seed, threads=args.threads,
                      device=args.device, save_every=args.save_every)
    t0 = time.perf_counter()
    config = ablation_config(args.ablation)
    if args.coarse_input is not None:  # given: it overrides the row's reading (the chosen-coarse rows read "chosen")
        config = dataclasses.replace(config, coarse_input=args.coarse_input)
    model, res = train_predictor(data, tok, config, cfg, checkpoint=args.output,
                                 progress=None if not args.json else False)
    if args.ship:
        _ship(args.output, model, cfg)
    acc = token_accuracy(model, data.val)
    figures = {"ablation": args.ablation, "steps": res.steps_done, "steps_run": res.steps_run,
               "train_seconds": round(res.seconds, 1),
               "total_seconds": round(time.perf_counter() - t0, 1), "held_out": data.how,
               "checkpoint": str(args.output), "token_accuracy": acc,
               "final_loss": res.history[-1]["loss"] if res.history else None}
    if args.json:
        print(strict_json(figures))
    else:
        print(f"trained the predictor ({args.ablation}) to step {res.steps_done} ({_ran(res)}) in {res.seconds:.0f} s; "
              f"held out: {data.how}; checkpoint {args.output}")
        for p, a in acc.items():
            print(f"  {p:>5} token accuracy per granularity: " + ", ".join(f"{x:.3f}" for x in a))
    return 0


@_one_writer
def _train_feature_net(args) -> int:
    import torch

    from ..feature_net import held_out_l1, train_feature_net
    from ..stage1 import tokenizer_data
    from ..train import TrainConfig

    torch.set_num_threads(args.threads)
    data = tokenizer_data(args.data, speakers=args.speakers)
    cfg = TrainConfig(steps=args.steps, batch_size=args.batch_size, seed=args.seed, threads=args.threads,
                      device=args.device, save_every=args.save_every)
    net, res = train_feature_net(data, cfg, checkpoint=args.output)
    _ship(args.output, net, cfg)  # always: FGD's network is never resumed
    held = net.features(data.eval_motions)
    figures = {"steps": res.steps_done, "steps_run": res.steps_run, "train_seconds": round(res.seconds, 1),
               "final_loss": res.history[-1]["loss"], "held_out_l1": held_out_l1(net, data.eval_motions),
               "held_out_features": list(held.shape), "checkpoint": str(args.output)}
    print(strict_json(figures) if args.json else
          f"trained the FGD feature network to step {res.steps_done} ({_ran(res)}) in {res.seconds:.0f} s; held-out L1 "
          f"{figures['held_out_l1']:.4f} (Rot6D units); {held.shape[0]} held-out feature vectors; {args.output}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("train-tokenizer", help="train per-part tokenizers on a BEAT2-layout folder",
                       description="Train one tokenizer variant for each body part and save a checkpoint; "
                                   "prints the held-out JRMSE per part.")
    options.training(p, steps_default=TOKENIZER_STEPS)
    options.parts(p)
    p.add_argument("--variant", default=SHIPPED_VARIANT, choices=VARIANTS,
                   help=f"which tokenizer (default {SHIPPED_VARIANT}, the shipped recipe)")
    options.granularities(p)
    p.add_argument("--joint", action="store_true",
                   help="train the parts as one model (one optimizer, one gradient clip, one random stream), as "
                        "the tokenizers trained before each part trained on its own (m3g_lite.stage1.train_parts)")
    options.output(p, "checkpoint path (.pt); an existing one is resumed")
    options.ship(p)
    p.set_defaults(func=_train_tokenizer)

    p = sub.add_parser("train-predictor", help="train the multi-granular token predictor on a BEAT2-layout folder",
                       description="Stage 2 of M3G: train the token predictor against a trained tokenizer "
                                   "checkpoint; prints held-out token accuracy per part and granularity.")
    options.training(p, steps_default=PREDICTOR_STEPS)
    p.add_argument("--tokenizer", default=str(CHECKPOINTS / "tokenizer_mgvqvae.pt"), type=V.input_file,
                   help="tokenizer checkpoint (stage 1)")
    options.output(p, "where to save the M3G checkpoint (.pt); an existing one is resumed")
    p.add_argument("--ablation", default="full", choices=[*ABLATIONS, *DEVIATIONS],
                   help="a Table 3 ablation or a named deviation (default: full)")
    p.add_argument("--coarse-input", default=None, choices=["soft", "chosen"],
                   help="what each finer head sees of the coarser series (Eq. 16): its soft scores (the default of "
                        "every row but chosen-coarse*) or "
                        "the token chosen there (teacher-forced in training, sampled coarse to fine in generation)")
    options.ship(p)
    p.set_defaults(func=_train_predictor)

    p = sub.add_parser("train-feature-net", help="train the auto-encoder whose features FGD compares",
                       description="Train m3g_lite's FGD feature network on a BEAT2-layout folder's train split.")
    options.training(p, steps_default=1500)
    options.output(p, "checkpoint to write (the shipped one is checkpoints/feature_net.pt)")
    p.set_defaults(func=_train_feature_net)
