"""From speech to a BEAT2 motion clip: the animator that ties the corpus modules together.

    words, phones, audio ──grammar.schedule──> primitives (the annotation file)
                  │                               │
                  └──face──> jaw, expressions     ├──gestures──> arm poses, head/torso angles
                                                  └──lower────> feet, pelvis, legs
                     all joints ──compose rotations──> Motion (55 x axis-angle, 30 fps)

Every joint's local rotation is built as a 3 x 3 matrix and composed by
multiplication; axis-angle appears only at the end, because that is what
BEAT2 stores. The spine's total turn (chest relative to pelvis) is split
evenly over spine1-3 by scaling its rotation vector, which composes back
exactly (same axis).

Values are rounded to multiples of 2^-16 (poses, rad; translation, m) and
2^-14 (expressions) before saving. That is far below what anyone can see
(15 micro-radians), lets the npz compress about 3x, and makes the bytes
independent of the last-ulp differences between CPUs, so a seed
regenerates the same files everywhere.

Shapes: T frames, J = 55 joints.
"""
from __future__ import annotations

import numpy as np

from ..motion import Motion, N_EXPRESSIONS
from ..rotations import matrix_to_axis_angle
from ..skeleton import JOINT_NAMES, NUM_JOINTS
from .arms import POS, solve_arms
from .curves import axis_rotation, euler_yxz
from .face import face
from .gestures import arm_channels, head_torso_channels
from .grammar import Event, schedule
from .lower import stand
from .speech import Speech
from .styles import SpeakerStyle
from .transcripts import FUNCTION_WORDS

__all__ = ["animate", "quantize", "POSE_STEP", "EXPR_STEP", "clip_rngs"]

POSE_STEP = 2.0 ** -16   # radians (and metres for the translation)
EXPR_STEP = 2.0 ** -14
_J = {name: JOINT_NAMES.index(name) for name in JOINT_NAMES}


def clip_rngs(seed: int, speaker: int, number: int) -> tuple[np.random.Generator, ...]:
    """Independent generators (text, schedule, motion) of one clip, from (seed, speaker, clip number).

    Each clip has its own streams, so a clip regenerates alone exactly as it came out of the
    whole corpus, and the motion streams do not depend on how much text was drawn.
    """
    ss = np.random.SeedSequence([int(seed), int(speaker), int(number)])
    return tuple(np.random.default_rng(s) for s in ss.spawn(3))


def quantize(x: np.ndarray, step: float) -> np.ndarray:
    return np.round(np.asarray(x, dtype=np.float64) / step) * step


def _split_rotation(R: np.ndarray, shares) -> list[np.ndarray]:
    """A rotation (T, 3, 3) as a product of rotations about its own axis with angle shares summing to 1."""
    rv = matrix_to_axis_angle(R)                      # (T, 3)
    angle = np.linalg.norm(rv, axis=-1)
    axis = rv / np.maximum(angle, 1e-12)[:, None]
    axis[angle < 1e-12] = (1.0, 0.0, 0.0)
    return [axis_rotation(axis, f * angle) for f in shares]


def animate(speech: Speech, style: SpeakerStyle, schedule_rng: np.random.Generator,
            motion_rng: np.random.Generator) -> tuple[Motion, list[Event]]:
    """The motion of one clip and the primitives it was made of."""
    T = speech.n_frames
    events = schedule(speech.words, speech.sentences, style, schedule_rng, T)
    jaw, expressions, voiced = face(speech.samples, speech.phones, events, style, motion_rng, T)
    ht = head_torso_channels(events, style, motion_rng, T, voiced)
    low = stand(events, motion_rng, T, torso_yaw=ht["torso"][:, 1])

    local = np.tile(np.eye(3), (T, NUM_JOINTS, 1, 1))  # (T, J, 3, 3)
    local[:, 0] = low["root"]
    for j, R in low["local"].items():
        local[:, j] = R
    # spine: the chest's wanted orientation in the world, relative to the pelvis, split over 3 joints
    pitch, yaw, roll = ht["torso"].T
    chest = euler_yxz(pitch, low["pelvis_yaw"] + 0.6 * yaw, roll)
    spine_total = np.swapaxes(low["root"], -1, -2) @ chest
    for j, R in zip(("spine1", "spine2", "spine3"), _split_rotation(spine_total, (0.35, 0.35, 0.30))):
        local[:, _J[j]] = R
    hp, hy, hr = ht["head"].T
    local[:, _J["neck"]] = euler_yxz(0.35 * hp, 0.35 * hy, 0.35 * hr)
    local[:, _J["head"]] = euler_yxz(0.65 * hp, 0.65 * hy, 0.65 * hr)

    stress = np.array(sorted({int(round(w.stress * 30)) for w in speech.words
                               if w.emphasis or w.text not in FUNCTION_WORDS}))
    poses = arm_channels(events, style, motion_rng, T, voiced, stress)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        # the collar lifts in shrugs and breaths, and comes forward when the hand reaches far forward
        reach = np.clip((poses[side][:, POS][:, 2] - 0.3) / 0.15, 0.0, 1.0)
        raise_ = ht[f"collar_{side}"] + 0.1 * np.clip(poses[side][:, POS][:, 1] + 0.12, 0.0, 0.3)
        local[:, _J[f"{side}_collar"]] = axis_rotation((0, 0, 1), sign * raise_) @ axis_rotation((0, 1, 0), -sign * 0.12 * reach)
    solve_arms(local, low["trans"], poses, elbow_out=style.elbow_out)
    local[:, _J["jaw"]] = axis_rotation((1, 0, 0), jaw)

    aa = quantize(matrix_to_axis_angle(local), POSE_STEP)  # (T, J, 3)
    expr = np.zeros((T, N_EXPRESSIONS))
    expr[:] = quantize(expressions, EXPR_STEP)
    motion = Motion(poses=aa, expressions=expr, trans=quantize(low["trans"], POSE_STEP))
    return motion, events
