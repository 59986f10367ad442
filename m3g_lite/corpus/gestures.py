"""What each primitive of the grammar does to the arms, the head and the torso.

Arms are built in three layers, one arm pose (``arms.py``) per frame:

1. the speaker's rest posture, with a slow drift so that no hand is ever
   perfectly still;
2. phrase gestures (hold, spread, circle, sweep, shrug), each blended over
   the layer below with its weight envelope ``w``: ``P <- (1 - w) P + w G``;
3. word gestures (point, self, palm_up, size, fist_beat), blended the same
   way over the phrase layer -- so a point during a held phrase leaves from
   the held pose and returns to it, and two gestures in a row co-articulate
   instead of dropping to rest in between;

and then beats are *added*: a 4-8 frame down-and-back stroke of the wrist
with a flick of the hand, on whatever the arm is doing.

The weight envelopes rise and fall with minimum-jerk profiles
(``curves.envelope``), so there are no jumps; the rise of a word gesture
ends on its apex (the stressed syllable).

Head and torso are three angles each (pitch, yaw, roll; ``curves.euler_yxz``)
to which nods, shakes, turns, shrugs and leans *add*: angles about the same
axis of one joint may be added; different joints and axes are composed as
rotations later.

Shapes: T frames; arm poses (T, 27); angle channels (T, 3) = pitch, yaw, roll.
"""
from __future__ import annotations

import numpy as np

from .arms import DEV, FLEX, HAND, POS, SIDES, SWIVEL, TWIST, arm_pose
from .curves import bump, envelope, keyframes, minimum_jerk, smooth_noise
from .grammar import Event
from .hands import shape
from .styles import REST_POSTURES, SpeakerStyle

__all__ = ["arm_channels", "head_torso_channels", "GESTURE_SPACE"]

GESTURE_SPACE = np.array([0.03, -0.32, 0.27])  # centre of the space gestures happen in (out, up, fwd)
V_MAX = 1.5  # m/s: the fastest a gesture's minimum-jerk move may peak (BEAT2 wrists: p99 2.0 m/s)
# (channels, fastest peak): the wrist position (m/s), the wrist angles and the finger curls (rad/s)
_LIMITS = ((POS, V_MAX), (slice(TWIST, DEV + 1), 6.0), (HAND, 9.0))
_BEAT_DIR = np.array([0.0, -1.0, 0.35]) / np.hypot(1.0, 0.35)  # a beat strikes down and a little forward


def _scaled(pos, amp: float) -> np.ndarray:
    """A gesture position scaled by the speaker's amplitude about the gesture-space centre."""
    return GESTURE_SPACE + amp * (np.asarray(pos, dtype=np.float64) - GESTURE_SPACE)


def _phrase_gesture(e: Event, side: str, rng, stress: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(traj (n, 27), weight (n,)) of a phrase gesture on one arm; ``stress``: stressed-syllable frames."""
    n = e.end - e.start
    a = e.amp
    hand = shape(e.variant if e.variant in ("relaxed", "open", "pinch", "point", "fist") else "relaxed")
    jitter = rng.normal(0, 0.02, 3)
    if e.label == "hold":
        # hands held up in gesture space, moved to a new spot on every stressed syllable:
        # the continuous, rhythm-locked drift of real speakers' hands between larger gestures
        p = _scaled((0.0, -0.24, 0.31) + jitter, a)
        k0 = arm_pose(p, twist=0.2, flex=-0.1, hand=hand)
        keys, last = [(0.0, k0)], -99
        for f in stress[(stress > e.start + 0.3 * n) & (stress < e.end - 0.3 * n)]:
            if f - last < 12:  # at most one new spot per ~0.4 s
                continue
            last = f
            k = k0.copy()
            k[POS] += rng.normal(0, 1, 3) * np.array([0.08, 0.065, 0.05]) * a
            k[TWIST] += rng.normal(0, 0.15)
            keys.append(((f - e.start + 0.5) / n, k))
        keys.append((1.0, k0))
        return keyframes(n, keys), envelope(n, max(6, int(0.3 * n)), max(6, int(0.3 * n)))
    if e.label == "spread":
        k0 = arm_pose(_scaled((-0.06, -0.22, 0.31) + jitter, a), twist=1.0, flex=-0.1, hand=shape("open"))
        k1 = arm_pose(_scaled((0.25, -0.16, 0.25) + jitter, a), twist=1.35, flex=-0.25, hand=shape("open"))
        traj = keyframes(n, [(0.0, k0), (0.22, k0), (0.62, k1), (1.0, k1)])
        return traj, envelope(n, int(0.22 * n), int(0.3 * n))
    if e.label == "circle":
        c = _scaled((0.05, -0.22, 0.31) + jitter, a)
        r = 0.06 * a
        turns = float(np.clip(n / 32.0, 1.0, 1.75))
        u = (np.arange(n) + 0.5) / n
        phi = 2 * np.pi * turns * minimum_jerk((u - 0.12) / 0.78)
        base = arm_pose(c, twist=0.25, flex=0.1, hand=shape("relaxed"))
        traj = np.repeat(base[None], n, 0)
        traj[:, POS] += r * np.stack([0.25 * np.sin(phi), np.cos(phi) - 1.0, np.sin(phi)], -1)
        return traj, envelope(n, int(0.15 * n), int(0.2 * n))
    if e.label == "sweep":
        k0 = arm_pose(_scaled((-0.10, -0.25, 0.33) + jitter, a), twist=-0.7, hand=shape("open"))
        k1 = arm_pose(_scaled((0.26, -0.22, 0.27) + jitter, a), twist=-0.5, flex=-0.1, hand=shape("open"))
        traj = keyframes(n, [(0.0, k0), (0.25, k0), (0.8, k1), (1.0, k1)])
        return traj, envelope(n, int(0.25 * n), int(0.25 * n))
    if e.label == "shrug":
        k = arm_pose(_scaled((0.13, -0.31, 0.24) + jitter, a), twist=1.45, flex=-0.35, hand=shape("open"))
        return np.repeat(k[None], n, 0), envelope(n, int(0.4 * n), int(0.35 * n))
    raise KeyError(e.label)


_POINT = {"you": (0.00, -0.10, 0.45), "there": (0.21, -0.08, 0.37), "this": (-0.03, -0.28, 0.36)}


def _word_gesture(e: Event, side: str, rng, stress=None) -> tuple[np.ndarray, np.ndarray]:
    """(traj (n, 27), weight (n,)) of a word gesture on one arm; the rise ends on the apex."""
    n = e.end - e.start
    a = e.amp
    rise = max(4, e.apex - e.start)
    fall = max(5, int(0.38 * n))
    jitter = rng.normal(0, 0.015, 3)
    if e.label == "point":
        k = arm_pose(_scaled(np.add(_POINT[e.variant], jitter), a), twist=-0.5, flex=0.05, hand=shape("point"))
        traj = np.repeat(k[None], n, 0)
        traj[:, POS] += 0.02 * np.array([0, 0, 1.0]) * bump((np.arange(n) - e.apex + e.start + 4) / 8.0)[:, None]
        return traj, envelope(n, rise, fall)
    if e.label == "self":
        k = arm_pose(np.add((-0.09, -0.15, 0.19), jitter * 0.5), twist=0.6, flex=0.8, dev=-0.35, hand=shape("open"))
        return np.repeat(k[None], n, 0), envelope(n, rise, fall)
    if e.label == "palm_up":
        k = arm_pose(_scaled(np.add((0.09, -0.24, 0.34), jitter), a), twist=1.45, flex=-0.25, hand=shape("open"))
        return np.repeat(k[None], n, 0), envelope(n, rise, fall)
    if e.label == "size":
        if e.variant == "small":
            k = arm_pose(np.add((-0.06, -0.22, 0.34), jitter), twist=0.3, hand=shape("pinch"))
        else:
            k = arm_pose(_scaled(np.add((0.23, -0.21, 0.30), jitter), a), twist=0.1, flex=-0.1, hand=shape("open"))
        return np.repeat(k[None], n, 0), envelope(n, rise, fall)
    if e.label == "fist_beat":
        ua = (e.apex - e.start + 0.5) / n
        up = arm_pose(_scaled(np.add((0.03, -0.13, 0.30), jitter), a), twist=0.0, flex=-0.15, hand=shape("fist"))
        down = arm_pose(_scaled(np.add((0.03, -0.30, 0.33), jitter), a), twist=0.0, flex=0.15, hand=shape("fist"))
        traj = keyframes(n, [(0.0, up), (max(0.05, ua - 0.14), up), (ua, down), (1.0, down)])
        return traj, envelope(n, max(3, int((ua - 0.12) * n)), fall)
    raise KeyError(e.label)


def _limit_speed(traj: np.ndarray, w: np.ndarray, start: np.ndarray, end: np.ndarray) -> None:
    """Shrink a gesture (in place) whose hand would move faster than a human's.

    A gesture has a fixed number of frames; when the hand starts far away (from the
    rest posture at the sides, say) the full excursion cannot be made in time, so the
    gesture is made smaller instead: scaled toward the poses the hand has when it
    starts and ends (``start``, ``end``: (27,) arm poses of the layer below). A
    minimum-jerk move of distance D over t seconds peaks at 1.875 D / t. Position,
    wrist angles and finger curls are limited separately (``_LIMITS``).
    """
    full = w >= w.max() - 1e-6
    rise = max(int(np.argmax(full)), 1) / 30.0
    fall = max(int(np.argmax(full[::-1])), 1) / 30.0
    for channels, v_max in _LIMITS:
        x = traj[:, channels]
        d_in = np.linalg.norm(x - start[channels], axis=-1).max()
        d_out = np.linalg.norm(x - end[channels], axis=-1).max()
        inner = np.linalg.norm(np.diff(x, axis=0), axis=-1).max(initial=0.0) * 30.0
        k = min(1.0, v_max * rise / 1.875 / max(d_in, 1e-9), v_max * fall / 1.875 / max(d_out, 1e-9),
                v_max / max(inner, 1e-9))
        if k < 1.0:
            anchor = 0.5 * (start[channels] + end[channels])
            traj[:, channels] = anchor + k * (x - anchor)


def arm_channels(events: list[Event], style: SpeakerStyle, rng: np.random.Generator, T: int,
                 voiced: np.ndarray, stress: np.ndarray) -> dict[str, np.ndarray]:
    """Arm poses (T, 27) for "left" and "right" from the clip's events (layers 1-3 above).

    ``voiced``: (T,) 0..1 speech activity: the hands never stop moving while speaking;
    ``stress``: frames of the stressed syllables (held hands move on to a new spot on each).
    """
    rest = REST_POSTURES[style.rest]
    out = {}
    for side in SIDES:
        P = np.repeat(arm_pose(rest, twist=0.0, flex=0.05, hand=shape(style.hand_shape if style.hand_shape != "pinch"
                                                                          else "relaxed"))[None], T, 0)
        P[:, POS] += smooth_noise(rng, T, 14, 0.010, 3)            # slow drift of the resting hand
        P[:, TWIST] += smooth_noise(rng, T, 14, 0.06)[:, 0]
        P[:, FLEX] += smooth_noise(rng, T, 10, 0.06)[:, 0]
        P[:, HAND] += smooth_noise(rng, T, 4, 0.11, 20) * np.r_[np.ones(15), 0.4 * np.ones(5)]
        activity = np.zeros(T)
        for level, fn in (("phrase", _phrase_gesture), ("word", _word_gesture)):
            for e in events:
                if e.level != level or e.part != "upper" or e.side not in (side, "both"):
                    continue
                if e.label in ("head_shake", "head_turn"):
                    continue
                traj, w = fn(e, side, rng, stress)
                sl = slice(e.start, e.end)
                _limit_speed(traj, w, P[e.start], P[e.end - 1])
                P[sl] = (1 - w[:, None]) * P[sl] + w[:, None] * traj
                activity[sl] = np.maximum(activity[sl], w)
        # beats: added on top, bigger when the hand is up in gesture space
        for e in events:
            if e.label != "beat" or e.side not in (side, "both"):
                continue
            n = e.end - e.start
            # the stroke peaks on the apex frame (the stressed vowel): bump centred there
            u = (np.arange(n) + 0.5 - (e.apex - e.start + 0.5) + n / 2) / n
            b = bump(u)
            sl = slice(e.start, e.end)
            scale = e.amp * (0.55 + 0.45 * activity[sl])
            P[sl, POS] += (0.055 * scale * b)[:, None] * _BEAT_DIR
            P[sl, FLEX] += 0.30 * scale * b
            P[sl, 7:22] -= (0.15 * b)[:, None]                       # the fingers open a little on the hit
        P[:, SWIVEL] += 0.15 * activity                              # elbows lift a little while gesturing
        # speech-locked sway: small, quick (about 1.5 Hz) movements while talking, more when gesturing
        sway = smooth_noise(rng, T, 5, 0.011, 3) * (voiced * (0.35 + 0.65 * activity))[:, None]
        P[:, POS] += sway * style.amplitude
        out[side] = P
    return out


def head_torso_channels(events: list[Event], style: SpeakerStyle, rng: np.random.Generator, T: int,
                        voiced: np.ndarray) -> dict[str, np.ndarray]:
    """Angle channels (T, 3) pitch/yaw/roll for "head" and "torso", and (T,) "collar" raise (radians).

    ``voiced``: (T,) 0..1 speech activity; the head moves more while speaking.
    """
    head = np.zeros((T, 3))
    torso = np.zeros((T, 3))
    collar = {"left": np.zeros(T), "right": np.zeros(T)}
    head += smooth_noise(rng, T, 16, 1.0, 3) * np.array([0.025, 0.035, 0.015])
    head += smooth_noise(rng, T, 5, 1.0, 3) * np.array([0.020, 0.015, 0.008]) * voiced[:, None]
    torso += smooth_noise(rng, T, 24, 1.0, 3) * np.array([0.010, 0.015, 0.006])
    # posture: a lean/twist the torso keeps between posture shifts
    state = rng.uniform([-0.01, -0.05, -0.02], [0.06, 0.05, 0.02])
    posture = np.repeat(state[None], T, 0)
    for e in events:
        n = e.end - e.start
        sl = slice(e.start, e.end)
        u = (np.arange(n) + 0.5) / n
        env = envelope(n, max(3, int(0.3 * n)), max(3, int(0.3 * n)))
        sgn = 1.0 if e.side == "left" else -1.0 if e.side == "right" else 0.0
        if e.label == "posture_shift":
            new = rng.uniform([-0.02, -0.07, -0.03], [0.08, 0.07, 0.03])
            s = minimum_jerk(u)[:, None]
            posture[sl] = state + s * (new - state)
            posture[e.end:] = new
            state = new
        elif e.label == "head_nod":
            b = bump(u)
            head[sl, 0] += 0.085 * e.amp * b
        elif e.label == "head_shake":
            cycles = 2.0 if n >= 16 else 1.5
            head[sl, 1] += 0.15 * e.amp * np.sin(2 * np.pi * cycles * u) * np.sin(np.pi * u) ** 2
        elif e.label == "head_turn":
            head[sl, 1] += 0.22 * e.value * env
            torso[sl, 1] += 0.05 * e.value * env
        elif e.label == "shrug":
            for arm in ("left", "right"):
                collar[arm][sl] += 0.15 * e.amp * env
            head[sl, 2] += 0.07 * np.sign(e.value or 1.0) * env
            head[sl, 0] -= 0.03 * env
        elif e.label == "point" and e.variant == "there":
            head[sl, 1] += 0.12 * sgn * env
            torso[sl, 1] += 0.05 * sgn * env
        elif e.label == "point" and e.variant == "you":
            head[sl, 0] += 0.03 * env
        elif e.label == "spread":
            torso[sl, 0] -= 0.03 * env
            head[sl, 0] -= 0.04 * env
        elif e.label == "self":
            head[sl, 0] += 0.04 * env
            torso[sl, 0] -= 0.015 * env
        elif e.label == "fist_beat":
            b = bump((np.arange(n) - (e.apex - e.start) + 6) / 12.0)
            torso[sl, 0] += 0.035 * b
            head[sl, 0] += 0.05 * b
        elif e.label == "beat":
            b = bump(u)
            torso[sl, 0] += 0.012 * e.amp * b
            head[sl, 0] += 0.02 * e.amp * b
        elif e.label == "breath":
            inhale = np.where(u < 0.4, minimum_jerk(u / 0.4), 1.0 - minimum_jerk((u - 0.4) / 0.6))
            torso[sl, 0] -= 0.012 * e.amp * inhale
            for arm in ("left", "right"):
                collar[arm][sl] += 0.02 * e.amp * inhale
    torso += posture
    head[:, 0] -= 0.6 * posture[:, 0]  # the head keeps the eyes level when the torso leans
    return {"head": head, "torso": torso, "collar_left": collar["left"], "collar_right": collar["right"]}
