"""Checks for the investigate / repair exercises: they measure what the student made.

A *build* exercise (:mod:`m3g_lite.course.checks`) has a reference answer: the student's function is
compared with the library's on fresh inputs. An *investigate / repair* exercise has none. The
student reaches an outcome: a broken clip repaired, a codebook kept alive, a temperature found.
The check measures that outcome on the course corpus, prints the numbers next to the goal, and
when the goal is missed, a hint chosen by *what* the numbers show. The hint never gives the answer.
A notebook calls them as it calls the build checks::

    from m3g_lite.course import outcomes
    outcomes.clip_repaired(my_repair(outcomes.broken_clip()))

With the instructor edition's solution each exercise runs in well under 2 minutes on 2 cores
(``python scripts/experiments/exercise_times.py`` measures every exercise of the course). A stub that raises
``NotImplementedError`` is not caught here either: the student edition stops there.

Shapes: T frames, J joints, K codes.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
import torch

from .checks import CheckResult
from ..paths import CHECKPOINTS, DATA_SAMPLES
from ..runtime import approx  # a number of the student's live-trained model: its last digits vary with the CPU

__all__ = ["CASES", "OUTCOMES", "broken_clip", "clip_repaired", "own_speaker", "motion_codebook", "beats_the_floor",
           "coarse_series_alive", "LITERAL_RECIPE", "ALIVE_PERPLEXITY", "CHECK_STEPS", "LateAudio", "late_audio", "audio_realigned",
           "lively_temperature", "smooth_as_data"]

_CORPUS = DATA_SAMPLES
CASES = ("broken_clip", "late_audio")  # not checks: they hand the student the input of an exercise


def _verdict(name: str, ok: bool, head: str, lines: list[str], hint: str = "", quiet: bool = False):
    lines = [f"{'PASSED' if ok else 'FAILED'} outcomes.{name}: {head}"] + lines
    if not ok and hint:
        lines.append(f"  hint: {hint}")
    result = CheckResult(ok, name, lines)
    if not quiet:
        print(result)
    return result


def _folder():
    from ..data import Beat2Folder

    return Beat2Folder(_CORPUS)


# ---- notebook 01: a clip with two defects ---------------------------------------------------------------

BROKEN_CLIP = "2_awb_0_1_1"  # a test clip of the course corpus


def broken_clip():
    """A corpus clip as a careless export might leave it: two things are wrong, and the student finds them.

    (What: every frame is written twice, and the translation is in centimetres. The notebook never says;
    the check's hints point at the measurements that show it.)"""
    m = _folder().load(BROKEN_CLIP).motion
    return dataclasses.replace(m, poses=np.repeat(m.poses, 2, axis=0), expressions=np.repeat(m.expressions, 2, axis=0),
                               trans=np.repeat(m.trans * 100.0, 2, axis=0), source="checks.broken_clip()")


def clip_repaired(motion, quiet: bool = False):
    """``motion``: your repair of :func:`broken_clip`. Passes when every joint of every frame (forward
    kinematics, metres) is within 1 mm of the original clip's."""
    from ..motion import Motion

    name = "clip_repaired"
    if not isinstance(motion, Motion):
        return _verdict(name, False, "not a Motion", [f"  x  got {type(motion).__name__}, expected m3g_lite.motion.Motion "
                                                      "(dataclasses.replace(broken, ...) makes one)"], quiet=quiet)
    from ..audio import load_audio

    f = _folder()
    orig = f.load(BROKEN_CLIP).motion
    speech = load_audio(f.paths(BROKEN_CLIP).wav)
    audio_s = len(speech.samples) / speech.sr
    lines = [f"  frames: yours {len(motion)}, the original {len(orig)} ({motion.duration:.1f} s of motion for "
             f"{audio_s:.1f} s of speech)"]
    if len(motion) != len(orig):
        hint = (f"your clip lasts {motion.duration:.1f} s but its speech {audio_s:.1f} s. Plot one joint's "
                "position frame by frame over a second: how does it move from each frame to the next?")
        return _verdict(name, False, "the clip has the wrong number of frames", lines, hint, quiet)
    j, jo = motion.joints(), orig.joints()  # (T, J, 3) metres
    pose_err = float(np.abs((j - j[:, :1]) - (jo - jo[:, :1])).max())  # root-relative: the pose alone
    root_err = float(np.abs(j[:, 0] - jo[:, 0]).max())
    travel = float(np.linalg.norm(np.diff(j[:, 0], axis=0), axis=1).sum())
    lines += [f"  pose (joints relative to the pelvis): largest error {pose_err * 1000:.2f} mm",
              f"  place (the pelvis): largest error {root_err * 1000:.2f} mm; your pelvis travels {travel:.2f} m "
              f"over the clip"]
    if pose_err > 1e-3:
        hint = ("the body's pose differs from the original: neither defect is in the rotations, so the repair "
                "should leave every pose angle as it was in the broken clip")
        return _verdict(name, False, "the pose is not the original's", lines, hint, quiet)
    if root_err > 1e-3:
        hint = ("the pose is right but the body is in the wrong place. Compare how far the pelvis travels with "
                "the size of the body (forward kinematics gives both in metres): in what unit is trans stored?")
        return _verdict(name, False, "the body is not where the original stands", lines, hint, quiet)
    return _verdict(name, True, "the clip is the original, every joint within 1 mm", lines, quiet=quiet)


# ---- notebook 01b: a speaker of your own ----------------------------------------------------------------

OWN_SENTENCES = ("I think *you* should look at this one, not that one.",
                 "We *never* said it would be easy, but it is worth it.")
LEAD_GAIN, LEAD_RATIO = 1.35, 1.3  # the goal: left wrist 1.35x speaker 2's, and 1.3x its own right wrist


def _wrist_speeds(style, seed: int) -> np.ndarray:
    import tempfile
    from pathlib import Path

    from ..corpus import make_clip
    from ..motion import Motion
    from ..pairing import WRIST_JOINTS
    from ..viz import joint_speed

    with tempfile.TemporaryDirectory() as tmp:
        info = make_clip(Path(tmp), style, number=90, seed=seed, sentences=list(OWN_SENTENCES))
        m = Motion.load(Path(tmp) / "smplxflame_30" / f"{info['id']}.npz")
    return joint_speed(m.joints())[:, list(WRIST_JOINTS)].mean(0)  # (2,) m/s: left, right


def own_speaker(style, seeds: tuple[int, ...] = (0, 1), quiet: bool = False):
    """``style``: a :class:`~m3g_lite.corpus.SpeakerStyle` of your own. The corpus generator performs two
    fixed sentences with it and with speaker 2 (``seeds``); passes when your speaker's mean left-wrist
    speed is at least 1.35x speaker 2's and at least 1.3x your speaker's own right wrist (a lively,
    left-handed speaker). About 1 s (flite and the animation)."""
    from ..corpus import SpeakerStyle, speaker_by_id

    name = "own_speaker"
    if not isinstance(style, SpeakerStyle):
        return _verdict(name, False, "not a SpeakerStyle", [f"  x  got {type(style).__name__}, expected a SpeakerStyle "
                                                            "(dataclasses.replace(speaker_by_id(2), ...) makes one)"],
                        quiet=quiet)
    try:
        mine = np.mean([_wrist_speeds(style, s) for s in seeds], axis=0)
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001 -- a field value the generator rejects
        return _verdict(name, False, "the generator could not perform your speaker",
                        [f"  x  make_clip raised {type(e).__name__}: {e}"], quiet=quiet)
    ref = np.mean([_wrist_speeds(speaker_by_id(2), s) for s in seeds], axis=0)
    gain, ratio = mine[0] / ref[0], mine[0] / max(mine[1], 1e-9)
    lines = [f"  mean wrist speed over {len(seeds)} performances of {len(OWN_SENTENCES)} sentences (m/s):",
             f"     {'':12s}{'left':>7s}{'right':>7s}",
             f"     {'speaker 2':12s}{ref[0]:7.3f}{ref[1]:7.3f}",
             f"     {'yours':12s}{mine[0]:7.3f}{mine[1]:7.3f}",
             f"  {'ok' if gain >= LEAD_GAIN else 'x '} left wrist x{gain:.2f} speaker 2's (goal >= x{LEAD_GAIN:g})",
             f"  {'ok' if ratio >= LEAD_RATIO else 'x '} left / right x{ratio:.2f} (goal >= x{LEAD_RATIO:g})"]
    if gain < LEAD_GAIN:
        hint = ("the left wrist is not fast enough. Read SpeakerStyle's field comments: which ones set how far a "
                "gesture travels and how long its stroke takes, and which arm makes one-handed gestures?")
        return _verdict(name, False, "not lively enough on the left", lines, hint, quiet)
    if ratio < LEAD_RATIO:
        hint = ("both arms got faster together: your speaker is lively but not left-handed. Which fields decide "
                "which arm leads a one-handed gesture, and how often?")
        return _verdict(name, False, "the left arm does not lead", lines, hint, quiet)
    return _verdict(name, True, "a lively, left-handed speaker", lines, quiet=quiet)


# ---- notebook 02: a motion codebook that does not collapse -----------------------------------------------

CODEBOOK_K, MIN_LIVE, MAX_ANGLE_DEG = 32, 28, 3.5


def _upper_frames(split: str) -> torch.Tensor:
    from ..motion import Motion, part_features

    f = _folder()
    return torch.from_numpy(np.concatenate([part_features(Motion.load(f.paths(i).npz).to_features())["upper"]
                                            for i in f.ids(split)]))  # (N, 78)


def motion_codebook(vq, quiet: bool = False):
    """``vq``: a trained quantizer of K = 32 codes for the upper body's frames (78 numbers: 13 joints x
    Rot6D), called as ``vq(z)`` on (N, 78) and returning ``.indices`` (N,) and ``.quantized`` (N, 78), as
    notebook 02's ``ToyVQ`` and the library's ``VectorQuantizer`` do. Measured on the validation clips'
    frames: passes when at least 28 of the 32 codes win a frame and the mean joint-angle error is at
    most 3.5 degrees."""
    from .. import rotations as R

    name = "motion_codebook"
    book = getattr(vq, "codebook", None)
    if not callable(vq) or book is None:
        return _verdict(name, False, "not a quantizer", [f"  x  got {type(vq).__name__}: expected a module with a "
                                                         "`codebook` that maps (N, 78) vectors to codes"], quiet=quiet)
    if tuple(book.shape) != (CODEBOOK_K, 78):
        return _verdict(name, False, "the wrong codebook shape", [f"  x  codebook {tuple(book.shape)}, the exercise "
                                                                  f"asks for ({CODEBOOK_K}, 78)"], quiet=quiet)
    z = _upper_frames("val")
    was_training = getattr(vq, "training", False)
    try:
        vq.eval()  # measuring must not move the codes
        with torch.no_grad():
            out = vq(z)
    finally:
        vq.train(was_training)
    idx = out.indices.reshape(-1)
    live = int(idx.unique().numel())
    p = torch.bincount(idx, minlength=CODEBOOK_K).double() / len(idx)
    perplexity = float(torch.exp(-(p[p > 0] * p[p > 0].log()).sum()))
    Ra = R.rot6d_to_matrix(out.quantized.reshape(-1, 13, 6).double().numpy())
    Rb = R.rot6d_to_matrix(z.reshape(-1, 13, 6).double().numpy())
    err = float(np.degrees(R.geodesic_distance(Ra, Rb)).mean())
    lines = [f"  {len(z)} validation frames: {approx(live, 'd')} of {CODEBOOK_K} codes win one (perplexity "
             f"{approx(perplexity, '.1f')}), mean joint-angle error {approx(err, '.2f')} deg",
             f"  {'ok' if live >= MIN_LIVE else 'x '} live codes {approx(live, 'd')} (goal >= {MIN_LIVE})",
             f"  {'ok' if err <= MAX_ANGLE_DEG else 'x '} error {approx(err, '.2f')} deg (goal <= {MAX_ANGLE_DEG:g})"]
    if live < MIN_LIVE:
        hint = (f"{CODEBOOK_K - live} codes win no frame: they are dead, and a code that never wins never gets a "
                "gradient. Which of section 3's cures can move a code that wins nothing?")
        return _verdict(name, False, "the codebook has collapsed", lines, hint, quiet)
    if err > MAX_ANGLE_DEG:
        hint = ("the codes are alive but far from the frames they serve: have they converged? Compare the error "
                "after more steps, or with codes that start where the data is")
        return _verdict(name, False, "alive, but the frames are badly reconstructed", lines, hint, quiet)
    return _verdict(name, True, "every code serves motion, and serves it well", lines, quiet=quiet)


# ---- notebook 03: a tokenizer that beats doing nothing ----------------------------------------------------

FLOOR_SHARE = 0.5  # the goal: upper-body JRMSE at most half the training-mean floor's


def beats_the_floor(tok, quiet: bool = False):
    """``tok``: a :class:`~m3g_lite.part_tokenizers.PartTokenizers` with the upper body, trained by you (not the
    shipped checkpoint). Passes when its upper-body JRMSE on the held-out clips is at most half that of the
    training-mean floor (the average training pose, held still: notebook 03, section 5)."""
    from ..experiments.ablate_tokenizer import evaluate_tokenizers
    from ..floors import training_mean
    from ..metrics import jrmse
    from ..stage1 import tokenizer_data
    from ..part_tokenizers import PartTokenizers
    from ..checkpoint import load_checkpoint

    name = "beats_the_floor"
    if not isinstance(tok, PartTokenizers) or "upper" not in tok.parts:
        return _verdict(name, False, "not an upper-body tokenizer",
                        [f"  x  got {type(tok).__name__}" + (f" with parts {tok.parts}" if isinstance(tok, PartTokenizers)
                                                             else "") + ": expected PartTokenizers with 'upper'"],
                        quiet=quiet)
    shipped = CHECKPOINTS / "tokenizer_vqvae.pt"
    if shipped.exists():
        state = load_checkpoint(shipped).model_state
        key = next((k for k in state if "upper" in k.split(".") and k.endswith("codebook")), None)
        mine = dict(tok.state_dict()).get(key) if key else None
        if mine is not None and mine.shape == state[key].shape and torch.equal(mine, state[key]):
            return _verdict(name, False, "this is the shipped tokenizer", ["  x  its codebook is the shipped "
                                                                           "checkpoint's: train one of your own"],
                            quiet=quiet)
    data = tokenizer_data(_CORPUS)
    floor = training_mean([c.motion for c in data.train.clips])
    w = [len(m) for m in data.eval_motions]
    floor_score = float(np.average([jrmse(m, floor(m), "upper") for m in data.eval_motions], weights=w))
    score = evaluate_tokenizers(tok, data.eval_motions)["upper"]["jrmse"]
    goal = FLOOR_SHARE * floor_score
    lines = [f"  upper-body JRMSE on {len(data.eval_motions)} held-out clips: yours {approx(score, '.5f')}, the "
             f"training-mean floor {floor_score:.5f} (x{approx(score / floor_score, '.2f')} of it; goal <= "
             f"x{FLOOR_SHARE:g}, {goal:.5f})"]
    if score > floor_score:
        hint = ("worse than holding the average pose still: the tokenizer has not yet learnt to follow the motion. "
                "Look at the loss and the codebook use during training: where is the run when you stop it?")
        return _verdict(name, False, "worse than doing nothing", lines, hint, quiet)
    if score > goal:
        hint = ("it follows the motion (below the floor), but not yet by a factor of two. What limits a short run, "
                "and what can you change within the same time?")
        return _verdict(name, False, "better than nothing, not yet good", lines, hint, quiet)
    return _verdict(name, True, f"the tokenizer beats the floor by x{approx(floor_score / score, '.1f')}", lines,
                    quiet=quiet)


# ---- notebook 04: a coarse series that carries information ---------------------------------------------

# The paper's recipe read literally, what notebook 04's repair exercise starts from and the check reports
# changes against: Eq. 6 on PyTorch's default weights, a random codebook, no dead-code reset, the G decoders
# trained only as a sum (Eq. 5). Every one of these differs from the shipped TokenizerConfig defaults.
LITERAL_RECIPE = {"scaled": True, "scaled_init": "pytorch", "reset_dead_codes": False, "codebook_init": "random",
                  "drop_fine": 0.0}
# Every series must be alive by both of the course's tests (notebook 04, section 3): it uses codes (perplexity at
# least ALIVE_PERPLEXITY, 2 bits per token) and it carries information (freezing it raises the upper body's error
# by at least 5 %: m3g_lite.experiments.sweep_health.ALIVE). Measured (scripts/experiments/exercise4_configs.py,
# results/exercise4_configs.jsonl): at 300 steps no recipe has a coarse series that carries anything (freeze
# x1.00-1.01 for the 4- and 8-frame series of every config and seed, the shipped one's included, while
# perplexities reach 2-12, so a perplexity-only check passed dead series); at the shipped tokenizers' 1500 steps
# they do. So the check trains as long as the shipped tokenizer does (about a minute at one thread).
ALIVE_PERPLEXITY = 4.0
CHECK_STEPS = 1500
DEAD_LATENT = 0.01       # input dependence at or below this: the latent is the same for every clip


def coarse_series_alive(make_config, steps: int = CHECK_STEPS, seed: int = 0, quiet: bool = False):
    """``make_config(part)`` -> a ``TokenizerConfig``: does every series of the upper body (G = 4) stay alive?

    Trains an upper-body :class:`~m3g_lite.part_tokenizers.PartTokenizers` built from ``make_config("upper")`` for
    ``steps`` (at most ``CHECK_STEPS``, the shipped tokenizers' 1500) optimizer steps on the course corpus
    (batch 32, 1 CPU thread, ``seed``: the same config gives the same report on one machine), then measures
    every token series on the held-out clips: its perplexity, the codes it used, the input dependence of its
    latents (:func:`m3g_lite.granularity.input_dependence`, over 64-frame windows) and its freeze ratio (the
    upper body's error with the series frozen to its most frequent token over the error with every token
    real, :func:`m3g_lite.granularity.freeze_effect`). Passes when every series has perplexity at least
    ``ALIVE_PERPLEXITY`` and freeze ratio at least :data:`m3g_lite.experiments.sweep_health.ALIVE`. The hint on failure
    names what failed in the dead series: latents that do not depend on the input (the encoder), latents
    that do but land on few codes (the codebook), or codes that are used but carry nothing (no reason for
    the series to carry anything of its own). Takes about a minute at 1500 steps. Leaves the caller's torch
    RNG and thread count as they were; ``make_config`` raising ``NotImplementedError`` (the student
    edition's stub) propagates.
    """
    from ..granularity import freeze_effect, part_input_dependence, series_usage
    from ..motion import PART_DIMS
    from ..experiments.sweep_health import ALIVE
    from ..stage1 import tokenizer_data
    from ..part_tokenizers import PartTokenizers, part_config
    from ..tokenizer import TokenizerConfig
    from ..train import TrainConfig, train

    if not 1 <= steps <= CHECK_STEPS:
        raise ValueError(f"outcomes.coarse_series_alive: steps must be 1..{CHECK_STEPS} (the check trains on a CPU), "
                         f"got {steps}")
    name = "coarse_series_alive"

    def verdict(ok: bool, head: str, lines: list[str], hint: str = ""):
        return _verdict(name, ok, head, lines, hint, quiet)

    # ---- the config the student's function returns -------------------------------------------
    try:
        cfg = make_config("upper")
    except NotImplementedError:
        raise  # a stub: the student edition stops here on purpose
    except Exception as e:  # noqa: BLE001 -- report any error as a failed check
        return verdict(False, "make_config('upper') raised an error",
                       [f"  x  make_config('upper') raised {type(e).__name__}: {e}"])
    problem = None
    if cfg is None:
        problem = "make_config('upper') returned None (a missing `return`?)"
    elif not isinstance(cfg, TokenizerConfig):
        problem = (f"make_config('upper') returned a {type(cfg).__name__}, expected a TokenizerConfig "
                   "(part_config(part, ...) makes one)")
    elif cfg.in_dim != PART_DIMS["upper"]:
        other = next((p for p, d in PART_DIMS.items() if d == cfg.in_dim), None)
        problem = (f"in_dim={cfg.in_dim}" + (f" is the {other} part's width" if other else "")
                   + f": make_config('upper') must return the upper body's config ({PART_DIMS['upper']} channels); "
                   "build it from the `part` argument")
    elif cfg.granularities != 4:
        problem = f"granularities={cfg.granularities}: the exercise is about the four series of G=4"
    if problem is not None:
        return verdict(False, "not the upper body's G=4 config", [f"  x  {problem}"])
    literal = part_config("upper", **LITERAL_RECIPE)
    changes = [f"{f.name}={getattr(cfg, f.name)!r}" + (" (unused: scaled=False)" if f.name == "scaled_init"
                                                        and not cfg.scaled else "")
               for f in dataclasses.fields(cfg) if getattr(cfg, f.name) != getattr(literal, f.name)]
    lines = ["  changed from the literal recipe: " + (", ".join(changes) if changes else "nothing")]

    # ---- train it, then measure every series on the held-out clips -----------------------------------
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)  # all of it, statistics and measurements too: bit-reproducible at a fixed count
        data = tokenizer_data(_CORPUS)
        with torch.random.fork_rng(devices=[]):  # the caller's torch RNG comes back untouched
            torch.manual_seed(seed)
            tok = PartTokenizers(lambda part: cfg, parts=("upper",))
            tok.fit_stats([c.motion.to_features() for c in data.train.clips])
            train(tok, data.train, None, TrainConfig(steps=steps, batch_size=32, seed=seed, threads=1, device="cpu",
                                                     log_every=steps), progress=False)
        stats = series_usage(tok, data.eval_motions, "upper")
        feats = [torch.from_numpy(m.to_features()) for m in data.eval_motions]
        L = min(64, min(len(f) for f in feats))
        wins = torch.stack([f[s:s + L] for f in feats for s in range(0, len(f) - L + 1, L)])  # (B, L, 437)
        dep = part_input_dependence(tok, "upper", wins)  # G values
        report = freeze_effect(tok, data.eval_motions, ("upper",))
        freeze = [report.row("upper", i).ratio for i in range(cfg.granularities)]
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001 -- e.g. a config value the quantizer rejects
        return verdict(False, "training with your config raised an error",
                       lines + [f"  x  training raised {type(e).__name__}: {e}"])
    finally:
        torch.set_num_threads(threads)  # the caller's thread count back

    K = cfg.codebook_size
    frames = sum(len(m) for m in data.eval_motions)
    lines.append(f"  trained {steps} steps (batch 32, seed {seed}); tokens of {len(data.eval_motions)} held-out clips "
                 f"({frames} frames), input dependence over {len(wins)} windows of {L} frames")
    lines.append(f"     {'series':16s}{'perplexity':>11s}{'codes used':>14s}{'input dependence':>18s}{'freeze':>9s}")
    dead = []
    for st, d, f in zip(stats, dep, freeze):
        ok = st.perplexity >= ALIVE_PERPLEXITY and f >= ALIVE
        if not ok:
            dead.append((st, d, f))
        label = f"{st.frames_per_token} frame{'s' if st.frames_per_token > 1 else ''}/token"
        dtxt = approx(d, ".3f" if d >= 0.01 else ".1e")  # nan fails both tests: printed as ≈nan
        lines.append(f"  {'ok' if ok else 'x '} {label:16s}{approx(st.perplexity, '.2f'):>11s}"
                     f"{approx(st.distinct, 'd') + f' of {K}':>14s}{dtxt:>18s}{'x' + approx(f, '.2f'):>9s}")
    lines.append(f"  (alive: perplexity >= {ALIVE_PERPLEXITY:g} and freeze >= x{ALIVE:.2f}; input dependence: "
                 f"rms(f - mean f) / rms(mean f) of a series' latents f over the windows, {DEAD_LATENT:g} or less: "
                 "the same latent for every clip)")
    if not dead:
        return verdict(True, f"every series is alive (perplexity >= {ALIVE_PERPLEXITY:g}, freeze >= x{ALIVE:.2f})",
                       lines)
    names = ", ".join(f"{st.frames_per_token}-frame" for st, _, _ in dead)
    head = f"dead series: {names}"
    flat = [st for st, d, _ in dead if not d > DEAD_LATENT]  # (also nan: an all-zero latent)
    few = [st for st, d, _ in dead if d > DEAD_LATENT and st.perplexity < ALIVE_PERPLEXITY]
    if flat:
        n = flat[-1].frames_per_token
        hint = (f"the {n}-frame latents barely depend on the input (input dependence "
                f"{approx(dep[flat[-1].series], '.1e')}): every clip gets about the same latent, so no codebook can "
                "tell clips apart (a codebook cure cannot fix this on its own). Compare the finer series' input "
                "dependence above, and ask what sets the size of a coarse encoder's output when training starts "
                "(m3g_lite/tcn.py's docstring, on Eq. 6)")
    elif few:
        st = few[-1]
        hint = (f"the {st.frames_per_token}-frame latents do depend on the input (input dependence "
                f"{approx(dep[st.series], '.3f')}), yet they land on {approx(st.distinct, 'd')} "
                f"code{'s' if st.distinct > 1 else ''} (perplexity {approx(st.perplexity, '.2f')}): the encoder is not "
                "the problem, the codebook is. Notebook 02, section 3 ('Codebook collapse, and three cures') shows "
                "how codes die and what brings them back; which of those does your config use?")
    else:
        st, _, f = dead[-1]
        hint = (f"the {st.frames_per_token}-frame series uses its codes (perplexity {approx(st.perplexity, '.2f')}), "
                f"yet freezing it changes the error by x{approx(f, '.2f')}: it carries no information of its own. "
                "Eq. 5 only ever trains the sum of the decoders, and the finest series alone can reconstruct "
                "everything. What would give a coarse series a reason to carry something (section 3, the repair's "
                "third point)? And if your config keeps Eq. 6, the health table of section 5 says how its "
                "compensated start fares over 1500 steps")
    return verdict(False, head, lines, hint)


# ---- notebook 05: audio that starts late -----------------------------------------------------------------

LATE_CLIP = "1_kal_0_1_1"   # a test clip whose motion and onsets line up within a frame at lag 0
MAX_OFF_FRAMES = 3          # the goal: aligned within 0.1 s


class LateAudio(NamedTuple):
    clip_id: str
    motion: object          # the clip's Motion, untouched
    samples: np.ndarray     # (n,) float32, the speech starting late (silence first), the same length
    sr: int


def late_audio(seed: int = 0) -> LateAudio:
    """The speech of a corpus clip, delayed by an unknown 0.2-0.8 s (``seed`` picks it), as a recording
    whose audio and video drifted apart would be."""
    from ..audio import load_audio

    f = _folder()
    speech = load_audio(f.paths(LATE_CLIP).wav)
    x = speech.samples.astype(np.float32)
    delay = int(np.random.default_rng(seed).uniform(0.2, 0.8) * speech.sr)
    return LateAudio(LATE_CLIP, f.load(LATE_CLIP).motion, np.concatenate([np.zeros(delay, np.float32), x[:len(x) - delay]]),
                     speech.sr)


def audio_realigned(case: LateAudio, samples, quiet: bool = False):
    """``samples``: your repair of ``case.samples`` (the same length, at ``case.sr``). Passes when it lines up
    with the clip's original recording within 3 frames (0.1 s), measured by the lag at which their onset
    envelopes agree best."""
    from ..pairing import lagged_correlation, onset_envelope

    name = "audio_realigned"
    if not isinstance(case, LateAudio):
        return _verdict(name, False, "not a late_audio case", ["  x  pass the case checks.late_audio() gave you"],
                        quiet=quiet)
    x = np.asarray(samples, dtype=np.float64).reshape(-1)
    if abs(len(x) - len(case.samples)) > case.sr // 30:
        return _verdict(name, False, "the wrong length",
                        [f"  x  {len(x)} samples, the clip has {len(case.samples)} (keep the length: pad what you cut)"],
                        quiet=quiet)
    T = len(case.motion)
    from ..audio import load_audio

    orig = load_audio(_folder().paths(case.clip_id).wav).samples
    lags = list(range(-45, 46))
    r = lagged_correlation(onset_envelope(x.astype(np.float32), T, sr=case.sr), onset_envelope(orig, T, sr=case.sr), lags)
    off = lags[int(np.argmax(r))]  # > 0: yours comes after the original, still late
    lines = [f"  your audio against the original recording: {'late' if off > 0 else 'early' if off < 0 else 'on time'} "
             f"by {abs(off)} frame{'s' if abs(off) != 1 else ''} ({abs(off) / 30:.2f} s; goal <= {MAX_OFF_FRAMES} frames)"]
    if off > MAX_OFF_FRAMES:
        hint = ("your speech still starts after the motion's. Which signal of the clip can tell you when the speaker "
                "speaks, without the original recording?")
        return _verdict(name, False, "still late", lines, hint, quiet)
    if off < -MAX_OFF_FRAMES:
        hint = ("you moved it past the right place. Check the sign convention of the lag you measured "
                "(pairing.lagged_correlation's docstring)")
        return _verdict(name, False, "now early", lines, hint, quiet)
    return _verdict(name, True, "the speech is back in place", lines, quiet=quiet)


# ---- notebooks 06 and 07: the shipped model's sampling and its low-pass ----------------------------------

SPEED_RANGE = (0.95, 1.05)   # notebook 06's goal: wrist speed within 5 % of the ground truth's
ACCEL_RANGE = (0.9, 1.1)     # notebook 07's goal: wrist acceleration within 10 % of the ground truth's


def _generated(temperature: float | None, decode_sigma: float | None):
    """The shipped M3G on the corpus's test clips (audio + words, their speakers, seed 0): (generated, real)."""
    from ..generate import generate_motion
    from ..inputs import speech_inputs
    from ..stage2 import m3g_from_checkpoint

    model = m3g_from_checkpoint(CHECKPOINTS / "predictor_m3g.pt")
    f = _folder()
    kw = {k: v for k, v in (("temperature", temperature), ("decode_sigma", decode_sigma)) if v is not None}
    gens, reals, wavs = [], [], []
    for i in f.ids("test"):
        clip, p = f.load(i), f.paths(i)
        inputs = speech_inputs(p.wav, textgrid=p.textgrid)
        gens.append(generate_motion(model, inputs.audio, inputs.words, speaker=clip.speaker, seed=0, **kw).motion)
        reals.append(clip.motion)
        wavs.append(p.wav)
    return gens, reals, wavs


def _number(value, what: str, lo: float, hi: float, unit: str = "a number"):
    """(value as a float, None), or (None, the line saying what is wrong) when it is no number in [lo, hi]."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None, f"  x  {what} must be a number, got {value!r}"
    return (x, None) if lo <= x <= hi else (None, f"  x  {x:g}: expected {unit} from {lo:g} to {hi:g}")


def lively_temperature(temperature, quiet: bool = False):
    """``temperature``: the sampling temperature you found. The shipped M3G generates the test clips at it
    (every other setting the default); passes when the generated wrists move, on average, within 5 % of the
    ground truth's speed. Prints what that costs in acceleration (jitter). About 10 s."""
    from ..pairing import WRIST_JOINTS, relative_smoothness

    name = "lively_temperature"
    t, problem = _number(temperature, "temperature", 0, 5)
    if problem:
        return _verdict(name, False, "not a temperature", [problem], quiet=quiet)
    gens, reals, _ = _generated(t, None)
    w = relative_smoothness(gens, reals, WRIST_JOINTS)
    lo, hi = SPEED_RANGE
    ok = lo <= w["speed"] <= hi
    lines = [f"  {len(gens)} test clips at temperature {t:g}: wrist speed x{w['speed']:.3f} of the ground truth's "
             f"(goal x{lo:g}-x{hi:g}), acceleration x{w['accel']:.2f}, jerk x{w['jerk']:.2f}"]
    if ok:
        return _verdict(name, True, "the wrists move as fast as the data's", lines, quiet=quiet)
    calm = w["speed"] < lo
    hint = (f"the generated speaker is {'calmer' if calm else 'livelier'} than the data. What does the temperature do "
            "to the choice among a series' tokens (section 5), and which way must it go? Measure a few values")
    return _verdict(name, False, "calmer than the data" if calm else "livelier than the data", lines, hint, quiet)


def smooth_as_data(decode_sigma, quiet: bool = False):
    """``decode_sigma``: the width (frames) of the low-pass after the decoder that you found. The shipped M3G
    generates the test clips with it (default temperature, seed 0); passes when the generated wrists'
    mean acceleration is within 10 % of the ground truth's. Prints the wrist speed and the lag-0 synchrony
    next to it (what the blur costs). About 10 s."""
    from ..pairing import WRIST_JOINTS, lagged_correlation, onset_envelope, relative_smoothness, speed_envelope

    name = "smooth_as_data"
    s, problem = _number(decode_sigma, "decode_sigma", 0, 8, "frames")
    if problem:
        return _verdict(name, False, "not a filter width", [problem], quiet=quiet)
    gens, reals, wavs = _generated(None, s)
    w = relative_smoothness(gens, reals, WRIST_JOINTS)
    sync = np.mean([lagged_correlation(speed_envelope(g), onset_envelope(p, len(g)), [0])[0] for g, p in zip(gens, wavs)])
    lo, hi = ACCEL_RANGE
    lines = [f"  {len(gens)} test clips at decode_sigma {s:g}: wrist acceleration x{w['accel']:.3f} of the ground "
             f"truth's (goal x{lo:g}-x{hi:g}), speed x{w['speed']:.2f}, lag-0 synchrony {sync:+.3f}"]
    if lo <= w["accel"] <= hi:
        return _verdict(name, True, "the wrists are as smooth as the data's", lines, quiet=quiet)
    rough = w["accel"] > hi
    hint = (f"the generated wrists are {'jerkier' if rough else 'smoother'} than the data's: does a wider "
            "Gaussian remove more of the fast changes or fewer? Measure a few widths")
    return _verdict(name, False, "jerkier than the data" if rough else "smoother than the data", lines, hint, quiet)


# notebook -> the investigate checks its exercises end with (m3g_lite.course.checks.CHECKS has the build checks)
OUTCOMES = {"01": ("clip_repaired",), "01b": ("own_speaker",), "02": ("motion_codebook",), "03": ("beats_the_floor",),
            "04": ("coarse_series_alive",), "05": ("audio_realigned",), "06": ("lively_temperature",),
            "07": ("smooth_as_data",)}
