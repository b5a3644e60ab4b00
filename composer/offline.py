"""The deterministic planner: an instruction split into steps by rule, each step resolved to a label.

:class:`OfflinePlanner` needs no network and no model, so tests, CI, demos and robots without a
service get the same plan for the same instruction and library every time. It splits on sequencing
words and punctuation ("walk forward, then squat, then wave twice"), never inside a label or alias
that contains such a word ("rock and roll"), reads repetition counts ("twice", "3 times", "x2"), and
resolves each step through :mod:`skillmotion_composer.vocabulary`. It does not understand free paraphrase; that
is what :class:`skillmotion_composer.llm.LlmPlanner` is for.
"""

from __future__ import annotations

import re
from typing import Any

from skillmotion_composer.errors import PlanningError
from skillmotion_composer.plan import Plan, PlanStep
from skillmotion_composer.vocabulary import Vocabulary, phrase_key, require_vocabulary, resolve_phrase, tokens

__all__ = ["MAX_REPEAT", "SEQUENCING_PHRASES", "STRIP_CHARS", "OfflinePlanner", "split_instruction"]

#: A repetition count above this is refused: it is a typo far more often than a request.
MAX_REPEAT = 100

#: Sequencing phrases that separate steps (case-insensitive, whole words), longest first so that
#: "and then" is one separator. Punctuation separators are in ``_PUNCT_SEPARATORS``.
SEQUENCING_PHRASES: tuple[str, ...] = (
    "and after that", "and afterwards", "and finally", "and then", "and next",
    "after that", "after which", "afterwards", "followed by", "subsequently",
    "finally", "lastly", "then", "next", "and",
)
_PUNCT_SEPARATORS = r"[;,!?\n]|\.(?!\d)|->|→|=>"

_NUMBER_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8,
                 "nine": 9, "ten": 10}
_NUM = r"(?:\d+|" + "|".join(_NUMBER_WORDS) + r")"
_REPEAT_RE = re.compile(
    rf"""\b(?P<word>once|twice|thrice)\b
       | \b(?P<n1>{_NUM})\s*times?\b
       | (?:\bx|×|\*)\s*(?P<n2>{_NUM})\b
       | \b(?P<n3>\d+)\s*(?:x|×)(?!\w)""",
    re.IGNORECASE | re.VERBOSE,
)
_SEPARATOR_RE = re.compile(
    r"\b(?:" + "|".join(p.replace(" ", r"\s+") for p in SEQUENCING_PHRASES) + r")\b|" + _PUNCT_SEPARATORS,
    re.IGNORECASE,
)
_SEPARATOR_WORDS = frozenset(w for p in SEQUENCING_PHRASES for w in p.split())
#: Characters stripped from both ends of a step before it is resolved.
STRIP_CHARS = " \t\r\n,;.!?:-→>=\"'()[]"


def _protected_spans(instruction: str, vocabulary: Vocabulary) -> list[tuple[int, int]]:
    """Where a label or alias containing a separator word ("rock and roll") occurs: never split there."""
    spans = []
    for t in vocabulary.terms:
        words = tokens(t.text)
        if not _SEPARATOR_WORDS.intersection(words):
            continue
        pattern = r"(?<!\w)" + r"[\W_]+".join(map(re.escape, words)) + r"(?!\w)"
        spans += [m.span() for m in re.finditer(pattern, instruction, re.IGNORECASE)]
    return spans


def split_instruction(instruction: str, vocabulary: Vocabulary) -> list[str]:
    """The steps of an instruction as written, split at sequencing words and punctuation."""
    protected = _protected_spans(instruction, vocabulary)
    chunks, start = [], 0
    for m in _SEPARATOR_RE.finditer(instruction):
        if any(a < m.end() and m.start() < b for a, b in protected):
            continue
        chunks.append(instruction[start:m.start()])
        start = m.end()
    chunks.append(instruction[start:])
    return [c.strip(STRIP_CHARS) for c in chunks if c.strip(STRIP_CHARS)]


def _repetition(chunk: str) -> tuple[int, str]:
    """The repeat count a chunk asks for ("twice", "3 times", "x2", "×2", "2x") and the chunk without it."""
    found = list(_REPEAT_RE.finditer(chunk))
    if not found:
        return 1, chunk
    if len(found) > 1:
        raise PlanningError(f"step {chunk.strip()!r} gives several repetition counts; give one",
                            phrase=chunk.strip())
    m = found[0]
    if m.group("word"):
        count = {"once": 1, "twice": 2, "thrice": 3}[m.group("word").lower()]
    else:
        raw = (m.group("n1") or m.group("n2") or m.group("n3")).lower()
        count = _NUMBER_WORDS[raw] if raw in _NUMBER_WORDS else int(raw)
    if not 1 <= count <= MAX_REPEAT:
        raise PlanningError(f"step {chunk.strip()!r} asks for {count} repetitions; allowed: 1 to {MAX_REPEAT}",
                            phrase=chunk.strip())
    return count, chunk[:m.start()] + " " + chunk[m.end():]


class OfflinePlanner:
    """A deterministic rule-based planner: the same instruction and library always give the same plan.

    It needs no network and no model, which is what tests, CI and offline robots need; it understands
    sequencing words, repetitions, aliases and typos, not free paraphrase (use
    :class:`skillmotion_composer.llm.LlmPlanner`).
    """

    name = "offline"

    def __init__(self, fuzzy_cutoff: float = 0.75) -> None:
        if not 0.0 < fuzzy_cutoff <= 1.0:
            raise PlanningError(f"fuzzy_cutoff must be in (0, 1], got {fuzzy_cutoff!r}")
        self.fuzzy_cutoff = fuzzy_cutoff

    def plan(self, instruction: str, vocabulary: Vocabulary) -> Plan:
        require_vocabulary(vocabulary)
        parsed: list[list[Any]] = []  # [phrase as written, phrase without its count, count] per step
        for chunk in split_instruction(instruction or "", vocabulary):
            count, rest = _repetition(chunk)
            if phrase_key(rest, vocabulary):
                parsed.append([chunk, rest, count])
            elif _REPEAT_RE.search(chunk):  # "wave, twice": the count is for the step before
                if not parsed:
                    raise PlanningError(f"{chunk!r} repeats nothing: no skill comes before it", phrase=chunk)
                if parsed[-1][2] != 1:
                    raise PlanningError(f"step {parsed[-1][0]!r} is given two repetition counts",
                                        phrase=parsed[-1][0])
                parsed[-1][0] = f"{parsed[-1][0]}, {chunk}"
                parsed[-1][2] = count
        if not parsed:
            raise PlanningError("empty instruction", phrase=instruction)

        steps: list[PlanStep] = []
        warnings: list[str] = []
        for phrase, rest, count in parsed:
            r = resolve_phrase(rest.strip(STRIP_CHARS), vocabulary, self.fuzzy_cutoff)
            step = PlanStep(label=r.label, phrase=phrase, match=r.match, score=r.score, alternatives=r.alternatives)
            steps += [step] * count
            if r.warning and r.warning not in warnings:
                warnings.append(r.warning)
        return Plan(instruction=instruction, steps=tuple(steps), planner=self.name, warnings=tuple(warnings))
