"""Speaker styles: what makes one synthetic speaker gesture unlike another.

Real gesture corpora show strong speaker idiosyncrasy -- BEAT2's speakers
differ in how big, how fast and how often they move, which hand leads, what
gestures they favour and how they stand. M3G feeds a learned *speaker
embedding* ``p_f`` to its face and body predictors (paper Eq. 9-10) so that
one model can produce each of them. To give that embedding something to learn,
every speaker of the m3g_lite corpus gets a :class:`SpeakerStyle`: a voice and
a handful of numbers the gesture grammar (``grammar.py``) and the animator
(``animate.py``) read.

The speaker number (``SpeakerStyle.id``) is the first field of every clip id,
``{id}_{name}_0_{n}_{n}``, exactly as in BEAT2 (``2_scott_0_1_1``), and is the
index the course's models use for the speaker embedding.
"""
from __future__ import annotations

import dataclasses

__all__ = ["SpeakerStyle", "SPEAKERS", "speaker_by_id", "REST_POSTURES"]

# Where the wrists rest between gestures, relative to the shoulder of their arm, in the
# chest frame and mirrored per side: (outward, up, forward) metres. Chosen by looking at
# renders: "sides" hangs the arms by the thighs, "belly" lets the hands meet loosely in
# front of the lower belly, "ready" keeps the forearms forward at waist height.
REST_POSTURES: dict[str, tuple[float, float, float]] = {
    "sides": (0.035, -0.485, 0.07),
    "belly": (-0.075, -0.40, 0.21),
    "ready": (0.005, -0.36, 0.27),
}


@dataclasses.dataclass(frozen=True)
class SpeakerStyle:
    """One synthetic speaker. Multipliers are relative to an average speaker (1.0)."""

    id: int                  # speaker number: first field of the clip id, speaker-embedding index
    name: str                # second field of the clip id
    voice: str               # flite voice (a 16 kHz one: kal16, awb, rms, slt)
    speech_rate: float       # flite duration_stretch: > 1 speaks slower
    pitch: float             # flite int_f0_target_mean (Hz), the voice's mean pitch
    amplitude: float         # scales every gesture's excursion from the gesture-space centre
    tempo: float             # scales gesture durations (< 1 = quicker strokes), clipped to each range
    handedness: str          # "right", "left" or "both": which arm leads one-handed gestures
    lead_share: float        # probability that a one-handed gesture uses the leading arm
    gesture_rate: float      # probability multiplier for word and phrase gestures
    beat_rate: float         # probability of a beat on a stressed syllable
    nod_rate: float          # probability of a head nod on an emphasised word or beat
    favourites: tuple[tuple[str, float], ...]  # (label, weight) preferred gestures
    rest: str                # key of REST_POSTURES
    elbow_out: float         # radians: extra outward swing of the elbows
    hand_shape: str          # the speaker's relaxed hand: "relaxed", "open" or "pinch" for beats
    posture_period_s: tuple[float, float]  # seconds between posture/weight shifts (min, max)
    step_rate: float         # steps per minute
    smile: float             # resting smile expression
    brow_activity: float     # scales brow raises
    jaw_gain: float          # scales mouth opening

    def favourite(self, label: str) -> float:
        """Weight of ``label`` in this speaker's repertoire (1.0 when not a favourite)."""
        return dict(self.favourites).get(label, 1.0)


# Four speakers, one per 16 kHz flite voice. Their differences are deliberately large
# (a real corpus shows them at least this clearly) so that a speaker embedding has a job.
SPEAKERS: tuple[SpeakerStyle, ...] = (
    SpeakerStyle(
        id=1, name="kal", voice="kal16", speech_rate=1.05, pitch=105.0,
        amplitude=0.85, tempo=1.15, handedness="right", lead_share=0.85,
        gesture_rate=0.9, beat_rate=0.55, nod_rate=0.55,
        favourites=(("hold", 2.0), ("self", 1.5), ("head_shake", 1.5)),
        rest="belly", elbow_out=0.0, hand_shape="relaxed",
        posture_period_s=(4.0, 8.0), step_rate=2.0, smile=0.05, brow_activity=0.8, jaw_gain=0.9),
    SpeakerStyle(
        id=2, name="awb", voice="awb", speech_rate=0.95, pitch=110.0,
        amplitude=1.3, tempo=0.9, handedness="both", lead_share=0.5,
        gesture_rate=1.25, beat_rate=0.9, nod_rate=0.3,
        favourites=(("spread", 2.5), ("point", 1.8), ("size", 1.5)),
        rest="sides", elbow_out=0.15, hand_shape="open",
        posture_period_s=(2.5, 5.0), step_rate=5.0, smile=0.2, brow_activity=1.3, jaw_gain=1.1),
    SpeakerStyle(
        id=3, name="rms", voice="rms", speech_rate=1.0, pitch=100.0,
        amplitude=1.0, tempo=1.0, handedness="left", lead_share=0.8,
        gesture_rate=1.0, beat_rate=0.8, nod_rate=0.8,
        favourites=(("circle", 2.5), ("fist_beat", 2.0), ("sweep", 1.5)),
        rest="ready", elbow_out=0.05, hand_shape="relaxed",
        posture_period_s=(3.0, 6.0), step_rate=3.0, smile=0.0, brow_activity=1.0, jaw_gain=1.0),
    SpeakerStyle(
        id=4, name="slt", voice="slt", speech_rate=0.92, pitch=170.0,
        amplitude=0.95, tempo=0.85, handedness="right", lead_share=0.7,
        gesture_rate=1.1, beat_rate=1.0, nod_rate=0.5,
        favourites=(("palm_up", 2.5), ("self", 1.8), ("shrug", 1.5)),
        rest="belly", elbow_out=-0.05, hand_shape="pinch",
        posture_period_s=(2.0, 4.5), step_rate=3.0, smile=0.35, brow_activity=1.2, jaw_gain=1.0),
)


def speaker_by_id(speaker: int | str) -> SpeakerStyle:
    """The style of speaker number ``speaker`` (an int, or its name such as "awb")."""
    for s in SPEAKERS:
        if s.id == speaker or s.name == speaker or str(s.id) == str(speaker):
            return s
    known = ", ".join(f"{s.id} ({s.name})" for s in SPEAKERS)
    raise ValueError(f"speakers: expected one of the synthetic speakers {known}, got {speaker!r}")
