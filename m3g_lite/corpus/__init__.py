"""m3g_lite's own speech-gesture corpus: synthetic speech, procedural gestures with known primitives.

BEAT2 may not be redistributed, and no openly licensed speech-gesture motion
capture exists, so the course makes its own corpus (``data_samples/``): speech
from the offline synthesizer flite, and full-body motion from a *gesture
grammar* whose primitives -- beats of 4-8 frames, word gestures of 12-24,
phrase gestures of 24-64, posture shifts of 2-6 s -- are written down with
their frames. Those known durations are what lets the course show what each
granularity of M3G's multi-granular tokenizer captures.

One concept per module:

- ``transcripts`` -- the sentence grammar (what is said);
- ``speech``      -- flite synthesis, word and phone timings, pocketsphinx check;
- ``styles``      -- the four speakers' gesture styles;
- ``grammar``     -- the primitives and their scheduling on the speech; annotation files;
- ``gestures``    -- what each primitive does to arms, head and torso;
- ``arms``, ``hands``, ``lower``, ``face`` -- the body parts; ``curves`` -- envelopes, rotations, IK;
- ``animate``     -- all of it into a BEAT2 :class:`~m3g_lite.motion.Motion`;
- ``build``       -- the folder on disk (the ``make-samples`` verb is in m3g_lite.cli); ``stats`` -- realism numbers.
"""
from .build import (SLICE_SENTENCES, clip_id, make_clip, make_samples, make_slice,
                    regenerate_motion)
from .grammar import PRIMITIVES, load_annotations
from .stats import BEAT2_REFERENCE, corpus_stats, motion_stats
from .styles import SPEAKERS, SpeakerStyle, speaker_by_id

__all__ = ["make_samples", "make_clip", "make_slice", "regenerate_motion", "load_annotations", "clip_id", "PRIMITIVES", "SPEAKERS", "SpeakerStyle", "speaker_by_id",
           "motion_stats", "corpus_stats", "BEAT2_REFERENCE", "SLICE_SENTENCES"]
