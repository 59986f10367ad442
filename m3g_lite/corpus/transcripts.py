"""The sentence grammar: what the synthetic speakers say.

The corpus needs speech whose words *call for* gestures: deictic words
("you", "there", "this") for pointing, "I"/"me" for the hand to the chest,
"no"/"never" for head shakes, "all"/"everything" for spreading arms, "around"
/"again" for circling, questions for shrugs, emphasised words for beats. So
the transcripts are written by a small template grammar: a template is a
sentence with slots (``{place}``) filled from word lists, ``*word*`` marks an
emphasised word, and the final punctuation decides the kind of sentence
(statement, question, exclamation), which flite's intonation and the face
(question brows) both follow.

Everything is drawn from a ``numpy.random.Generator``, so a seed fixes the
text. :func:`vocabulary` lists every word the grammar can produce (the word
vector table is built for it).
"""
from __future__ import annotations

import dataclasses
import re

import numpy as np

from ..errors import DataError

__all__ = ["Sentence", "TEMPLATES", "SLOTS", "parse_sentence", "random_sentence", "vocabulary",
           "FUNCTION_WORDS"]

SLOTS: dict[str, tuple[str, ...]] = {
    "thing": ("idea", "project", "plan", "story", "problem", "question", "picture", "design", "machine",
              "garden", "recipe", "song", "book", "map", "model", "answer", "bridge", "painting"),
    "things": ("houses", "people", "trees", "lights", "boats", "colors", "ideas", "stars", "numbers", "roads"),
    "place": ("city", "river", "market", "station", "mountains", "beach", "village", "office", "school",
              "museum", "harbor", "library", "island", "valley"),
    "person": ("brother", "sister", "friend", "teacher", "neighbor", "father", "mother", "boss", "cousin"),
    "good": ("good", "important", "interesting", "simple", "beautiful", "clever", "useful", "strange",
             "difficult", "special"),
    "size": ("big", "small", "huge", "tiny", "little", "large"),
    "went": ("walked", "drove", "moved", "traveled", "came", "went", "ran", "sailed"),
    "do": ("build", "test", "clean", "open", "check", "share", "draw", "measure", "paint", "fix"),
    "when": ("yesterday", "last week", "this morning", "years ago", "every day", "last summer", "on monday"),
    "group": ("team", "family", "class", "town", "group", "world", "crowd", "village"),
    "feel": ("love", "like", "enjoy", "remember", "believe"),
}

# One template per line of thought; slots in braces, *emphasis* in stars.
TEMPLATES: tuple[str, ...] = (
    # statements with deixis (pointing on you / there / this / here)
    "I think this {thing} is *really* {good}.",
    "You can see all the {things} over there.",
    "This is the {thing} I told you about.",
    "There is a {size} {thing} right there, next to the {place}.",
    "Here is the {thing}, and there is the other one.",
    "You should look at this one first.",
    "My {person} showed me this {thing} {when}.",
    "We {went} all the way to the {place} and back.",
    "I was standing right here, and you were over there.",
    "Put it there, right next to that {thing}.",
    # self reference (hand to chest)
    "I {feel} this kind of {thing}.",
    "For me, it was the most {good} part of the day.",
    "I have to admit, I was *wrong* about that.",
    "We did it ourselves, my {person} and me.",
    # negation (head shake)
    "No, that is not what I meant.",
    "I never said that, and I *never* will.",
    "It is not {good} at all, not even a little.",
    "Nobody knew the answer, not even the {person}.",
    "No, no, we cannot do it like that.",
    # wholeness / spreading
    "Everything changed when we {went} to the {place}.",
    "The whole {group} came together that night.",
    "Everyone in the {group} wanted to help.",
    "It is all connected, every single part of it.",
    "All around the world, people {feel} a good {thing}.",
    # repetition / circling
    "You have to keep going, again and again.",
    "It goes around and around, over and over.",
    "Every day we {do} it, and every day it breaks again.",
    "We turned it around and started all over.",
    # size
    "It was a *huge* {thing}, much bigger than this one.",
    "Just a little bit, not too much.",
    "They gave me a {size} {thing} and a {size} box.",
    "The {place} is so big, you can get lost in it.",
    # sequence / sweeping
    "First we {do} the {thing}, then we {do} it, and finally we {do} it again.",
    "We {went} from the {place} to the {place} in one day.",
    "On one side the {place}, on the other side the {place}.",
    "Step by step, it got better and better.",
    # emphasis / must (fist beats)
    "You *must* tell me the truth.",
    "This is *very* important, so listen to me.",
    "We really need to {do} the {thing} today.",
    "It is *always* the same {thing}, *always*.",
    # presenting / holding
    "The {thing} has three parts, and each part matters.",
    "Let me explain the {thing} in a simple way.",
    "Imagine a {size} box, and inside the box a {thing}.",
    # questions (palm up, shrug, question brows)
    "Do you know where this {thing} goes?",
    "What do you think about that?",
    "Why would anyone do this?",
    "How can we fix all of this?",
    "Have you ever been to the {place}?",
    "Is that really what you want?",
    "What is the point of all this?",
    "Can you see it over there?",
    "Where did you put the {thing}?",
    "Maybe it was the {person}, who knows?",
    # exclamations
    "That is *amazing*!",
    "No way, not again!",
    "Look at this!",
    "Oh, I *love* that {thing}!",
)

# Words that carry no stress in running speech: no beats on them (the grammar uses this list;
# flite's lexicon marks every monosyllable stressed).
FUNCTION_WORDS = frozenset(
    "a an the and or but so of to in on at by for from with as is was were are be been it its it's "
    "that's do did does have has had can will would should must not no i me my we us our you your "
    "he she they them their there here this that these those what who why how where when which "
    "just very really all".split())

_PAUSE_S = {"statement": (0.30, 0.80), "question": (0.45, 1.00), "exclamation": (0.35, 0.85)}
_LONG_PAUSE = (1.2, 1.8)   # now and then a speaker stops to think
_P_LONG_PAUSE = 0.12
_P_RANDOM_EMPHASIS = 0.35  # a sentence without a marked emphasis gets one on a content word


@dataclasses.dataclass(frozen=True)
class Sentence:
    """One sentence as flite will say it.

    ``text``: what flite reads (punctuation kept: it shapes the prosody);
    ``words``: the spoken words, lower case, punctuation removed (the TextGrid's words);
    ``emphasis``: indices into ``words`` that are emphasised;
    ``kind``: "statement", "question" or "exclamation"; ``pause_after``: seconds of silence after it.
    """

    text: str
    words: tuple[str, ...]
    emphasis: tuple[int, ...]
    kind: str
    pause_after: float


_WORD = re.compile(r"[A-Za-z]+(?:'[A-Za-z]+)?")


def parse_sentence(marked: str, pause_after: float = 0.5) -> Sentence:
    """A sentence written with ``*emphasis*`` marks -> :class:`Sentence`.

    Refuses an empty transcript (no words), and characters flite would expand
    into words of its own (digits, symbols), which would break the word timings.
    """
    if not marked or not _WORD.search(marked):
        raise DataError(None, "transcript", "a sentence with at least one word", repr(marked))
    bad = sorted(set(re.sub(r"[A-Za-z'*\s.,!?;:\-]", "", marked).replace("-", "")))
    if bad:
        raise DataError(None, "transcript", "letters, spaces, apostrophes and . , ! ? ; : only "
                        "(flite reads digits and symbols as extra words)", f"{''.join(bad)!r} in {marked!r}")
    words, emphasis = [], []
    for token in marked.split():
        for w in _WORD.findall(token):
            if token.startswith("*") or token.rstrip(".,!?;:").endswith("*"):
                emphasis.append(len(words))
            words.append(w.lower())
    text = marked.replace("*", "")
    stripped = text.rstrip()
    kind = "question" if stripped.endswith("?") else "exclamation" if stripped.endswith("!") else "statement"
    return Sentence(text=text, words=tuple(words), emphasis=tuple(emphasis), kind=kind,
                    pause_after=float(pause_after))


def _fill(template: str, rng: np.random.Generator) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: SLOTS[m.group(1)][rng.integers(len(SLOTS[m.group(1)]))], template)


def random_sentence(rng: np.random.Generator, avoid: set[int] = frozenset()) -> tuple[int, Sentence]:
    """(template index, sentence) drawn from the grammar, avoiding the template indices in ``avoid``."""
    choices = [i for i in range(len(TEMPLATES)) if i not in avoid] or list(range(len(TEMPLATES)))
    k = int(choices[rng.integers(len(choices))])
    marked = _fill(TEMPLATES[k], rng)
    kind = "question" if marked.endswith("?") else "exclamation" if marked.endswith("!") else "statement"
    lo, hi = _LONG_PAUSE if rng.random() < _P_LONG_PAUSE else _PAUSE_S[kind]
    s = parse_sentence(marked, pause_after=round(float(rng.uniform(lo, hi)), 3))
    if not s.emphasis and rng.random() < _P_RANDOM_EMPHASIS:
        content = [i for i, w in enumerate(s.words) if w not in FUNCTION_WORDS]
        if content:
            s = dataclasses.replace(s, emphasis=(int(content[rng.integers(len(content))]),))
    return k, s


def vocabulary() -> list[str]:
    """Every word the grammar can say, sorted (the corpus's word list)."""
    words: set[str] = set()
    for t in TEMPLATES:
        words.update(w.lower() for w in _WORD.findall(re.sub(r"\{\w+\}", " ", t)))
    for options in SLOTS.values():
        for o in options:
            words.update(w.lower() for w in _WORD.findall(o))
    return sorted(words)
