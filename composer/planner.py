"""The planner stage of the composer: an instruction becomes an ordered list of library labels.

A planner fixes the semantic order of a sequence ("walk forward, then squat, then wave twice" ->
``walk forward, squat, wave, wave``) and nothing else: which clip serves each label, where the seams go
and how the trajectories are blended are decided by the later stages. Keeping the plan to labels that
the library can actually serve means an impossible request fails here, with the nearest known labels,
instead of deep inside the search.

Two planners share one output (:class:`Plan`): :class:`OfflinePlanner` is deterministic and needs no
service, so CI and demos are reproducible; :class:`LlmPlanner` asks any OpenAI-compatible chat endpoint
and validates its reply against a JSON Schema and the vocabulary, never falling back silently.
"""

from __future__ import annotations

import difflib
import json
import os
import re
import urllib.error
import urllib.request
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

from jsonschema import Draft202012Validator

from skillmotion_io.errors import SkillMotionError

__all__ = [
    "PLAN_SCHEMA",
    "LlmPlanner",
    "OfflinePlanner",
    "Plan",
    "PlanStep",
    "Planner",
    "PlanningError",
    "Vocabulary",
    "make_planner",
    "parse_plan_reply",
    "plan_from_labels",
]

#: Two labels whose scores differ by less than this are reported as ambiguous.
AMBIGUITY_MARGIN = 0.05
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

#: Words dropped before matching, on both sides (phrases and vocabulary terms), so "please do a squat"
#: and "squat" are the same request.
FILLER_WORDS: frozenset[str] = frozenset({
    "please", "the", "a", "an", "do", "does", "doing", "then", "some", "robot", "also", "first", "now",
    "just", "can", "could", "would", "will", "you", "i", "want", "like", "to", "lets", "let", "us",
    "me", "it", "perform", "make", "start", "by", "with", "and", "again", "more", "next", "finally",
    "lastly", "okay", "ok", "go", "should", "for",
})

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
_STRIP_CHARS = " \t\r\n,;.!?:-→>=\"'()[]"

#: The shape of an LLM planner reply. Labels are checked against the vocabulary separately, so the
#: schema stays fixed and the error for an unknown label can name the nearest known ones.
PLAN_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "SkillMotion composer plan (LLM planner reply)",
    "type": "object",
    "required": ["steps"],
    "additionalProperties": False,
    "properties": {
        "steps": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "required": ["label", "phrase"],
                "additionalProperties": False,
                "properties": {
                    "label": {"type": "string", "minLength": 1},
                    "phrase": {"type": "string"},
                },
            },
        },
    },
}
_PLAN_VALIDATOR = Draft202012Validator(PLAN_SCHEMA)


class PlanningError(SkillMotionError):
    """An instruction cannot be turned into a plan the library can serve.

    ``phrase`` is the part of the instruction at fault and ``suggestions`` the nearest known labels,
    where there are any, so a caller can offer them without parsing the message.
    """

    code = "SKM801"

    def __init__(self, message: str, *, phrase: str | None = None,
                 suggestions: Sequence[str] = (), code: str | None = None) -> None:
        super().__init__(message, code=code)
        self.phrase = phrase
        self.suggestions = tuple(suggestions)


# --------------------------------------------------------------------------------------------------
# vocabulary and plan


def _tokens(text: str) -> list[str]:
    """Lower-case words: ``_`` and ``-`` count as spaces (labels use both), other punctuation goes."""
    text = re.sub(r"['’]", "", text.lower())
    return re.sub(r"[\W_]+", " ", text).split()


def _strip_filler(tokens: Sequence[str]) -> tuple[str, ...]:
    return tuple(t for t in tokens if t not in FILLER_WORDS)


@dataclass(frozen=True)
class _Term:
    """One name a label answers to: the label itself or one of its aliases, as matching keys."""

    key: tuple[str, ...]  # normalised words, filler stripped (all words where that leaves nothing)
    label: str
    kind: str  # "label" | "alias"
    text: str


@dataclass(frozen=True, kw_only=True)
class Vocabulary:
    """What the library can serve: labels with their admitted-asset counts, and aliases.

    The counts break ties between equally good matches (the label with more clips gives the later
    stages more to choose from), so they are part of the vocabulary rather than looked up later.
    """

    labels: dict[str, int]
    aliases: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for label, count in self.labels.items():
            if not isinstance(label, str) or not label.strip():
                raise PlanningError(f"vocabulary label {label!r} is not a non-empty string")
            if not isinstance(count, int) or count < 0:
                raise PlanningError(f"vocabulary label {label!r} has an invalid asset count {count!r}")
        for alias, label in self.aliases.items():
            if label not in self.labels:
                raise PlanningError(f"alias {alias!r} names {label!r}, which is not a label of the vocabulary")

    @classmethod
    def from_entries(cls, entries: Iterable[tuple[str, Sequence[str]]]) -> Vocabulary:
        """Build from one ``(label, aliases)`` pair per admitted asset.

        An alias claimed by several labels goes to the label with more assets (then the first
        alphabetically), and an alias that normalises to a label is dropped: the label wins, so adding
        an asset can never make an existing label unreachable.
        """
        counts: dict[str, int] = {}
        claims: dict[str, set[str]] = {}
        for label, aliases in entries:
            if isinstance(aliases, str):  # a lone alias passed as a string, not a list of characters
                aliases = (aliases,)
            counts[label] = counts.get(label, 0) + 1
            for alias in aliases:
                if alias and alias.strip():
                    claims.setdefault(alias.strip(), set()).add(label)
        label_keys = {tuple(_tokens(label)) for label in counts}
        resolved: dict[str, str] = {}
        for alias in sorted(claims):
            if tuple(_tokens(alias)) in label_keys:
                continue
            resolved[alias] = min(claims[alias], key=lambda lb: (-counts[lb], lb))
        return cls(labels=counts, aliases=resolved)

    @cached_property
    def _terms(self) -> tuple[_Term, ...]:
        terms: list[_Term] = []
        for label in sorted(self.labels):
            terms.append(_term(label, label, "label"))
        for alias in sorted(self.aliases):
            if _tokens(alias):
                terms.append(_term(alias, self.aliases[alias], "alias"))
        return tuple(t for t in terms if t.key)

    @cached_property
    def _words(self) -> frozenset[str]:
        return frozenset(w for t in self._terms for w in t.key)

    def _rank(self, label: str) -> tuple[int, str]:
        """Deterministic tie-break: more assets first, then alphabetical."""
        return (-self.labels.get(label, 0), label)


def _term(text: str, label: str, kind: str) -> _Term:
    words = _tokens(text)
    return _Term(key=_strip_filler(words) or tuple(words), label=label, kind=kind, text=text)


@dataclass(frozen=True, kw_only=True)
class PlanStep:
    """One step of a plan, with how it was matched so a user can see what the planner assumed."""

    label: str
    phrase: str
    match: str  # "exact" | "alias" | "fuzzy" | "given" | "llm"
    score: float
    alternatives: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"label": self.label, "phrase": self.phrase, "match": self.match, "score": self.score,
                "alternatives": list(self.alternatives)}


@dataclass(frozen=True, kw_only=True)
class Plan:
    """The ordered labels for an instruction, plus the evidence behind each of them."""

    instruction: str
    steps: tuple[PlanStep, ...]
    planner: str  # "offline" | "llm" | "given"
    warnings: tuple[str, ...] = ()

    @property
    def labels(self) -> list[str]:
        return [step.label for step in self.steps]

    def to_dict(self) -> dict:
        return {"instruction": self.instruction, "planner": self.planner, "labels": self.labels,
                "steps": [step.to_dict() for step in self.steps], "warnings": list(self.warnings)}


@runtime_checkable
class Planner(Protocol):
    """Anything that turns an instruction into a :class:`Plan` over a vocabulary."""

    def plan(self, instruction: str, vocabulary: Vocabulary) -> Plan: ...


# --------------------------------------------------------------------------------------------------
# resolving one phrase to a label


@dataclass(frozen=True)
class _Candidate:
    label: str
    score: float
    kind: str  # the term's kind: "label" | "alias"
    span: tuple[int, int]  # words of the phrase key the term covers
    size: int  # words in the term


@dataclass(frozen=True)
class _Resolution:
    label: str
    match: str
    score: float
    alternatives: tuple[str, ...]
    warning: str | None


def _fold(tokens: Sequence[str], words: frozenset[str]) -> tuple[str, ...]:
    """Fold simple inflections onto vocabulary words ("walking" -> "walk", "squats" -> "squat").

    Only towards words the vocabulary uses, so folding can never invent a match by itself.
    """
    out = []
    for t in tokens:
        if t not in words and len(t) > 3:
            variants: list[str] = []
            if t.endswith("ing"):
                stem = t[:-3]
                variants += [stem, stem + "e"] + ([stem[:-1]] if len(stem) > 2 and stem[-1] == stem[-2] else [])
            elif t.endswith("ed"):
                stem = t[:-2]
                variants += [stem, t[:-1]] + ([stem[:-1]] if len(stem) > 2 and stem[-1] == stem[-2] else [])
            elif t.endswith("es"):
                variants += [t[:-2], t[:-1]]
            elif t.endswith("s") and not t.endswith("ss"):
                variants.append(t[:-1])
            t = next((v for v in variants if v in words), t)
        out.append(t)
    return tuple(out)


def _phrase_key(text: str, vocabulary: Vocabulary) -> tuple[str, ...]:
    words = _tokens(text)
    key = _fold(_strip_filler(words), vocabulary._words)
    if not key and words:  # a label made only of filler words ("robot") is still a label
        whole = tuple(words)
        if any(t.key == whole for t in vocabulary._terms):
            return whole
    return key


def _pick(cands: list[_Candidate], vocabulary: Vocabulary, *, by_size: bool) -> tuple[_Candidate, list[str]]:
    """The best candidate and the other labels that matched about as well, best first.

    A shorter term lying inside the chosen one's words ("walk" inside "walk forward") is the same
    request, not an alternative.
    """
    best_per_label: dict[str, _Candidate] = {}

    def order(c: _Candidate) -> tuple:
        size = -c.size if by_size else 0
        return (size, -c.score, c.kind != "label", *vocabulary._rank(c.label))

    for c in sorted(cands, key=order):
        best_per_label.setdefault(c.label, c)
    ranked = sorted(best_per_label.values(), key=order)
    best = ranked[0]
    alts = []
    for c in ranked[1:]:
        nested = c.size < best.size and best.span[0] <= c.span[0] and c.span[1] <= best.span[1]
        if not nested and c.score >= best.score - AMBIGUITY_MARGIN:
            alts.append(c.label)
    return best, alts


def _resolve(phrase: str, key: tuple[str, ...], vocabulary: Vocabulary, cutoff: float) -> _Resolution:
    """Exact label, then exact alias, then the longest label or alias inside the phrase, then fuzzy."""
    terms = vocabulary._terms
    n = len(key)
    whole = (0, n)
    exact = [_Candidate(t.label, 1.0, t.kind, whole, n) for t in terms if t.key == key]
    if exact:
        labels_first = [c for c in exact if c.kind == "label"] or exact
        best, alts = _pick(labels_first, vocabulary, by_size=False)
        alts += [c.label for c in exact if c.label != best.label and c.label not in alts]
        match, why = ("exact" if best.kind == "label" else "alias"), "has the same name"
        return _finish(phrase, best.label, match, 1.0, alts, why)

    contained = []
    for t in terms:
        k = len(t.key)
        for i in range(n - k + 1):
            if key[i:i + k] == t.key:
                contained.append(_Candidate(t.label, 1.0, t.kind, (i, i + k), k))
    text = " ".join(key)
    if contained:
        best, alts = _pick(contained, vocabulary, by_size=True)
        if best.size < n:  # words left over: a longer term may be what was meant ("walk forwrd")
            for label in _longer_close(key, best, vocabulary, cutoff):
                if label != best.label and label not in alts:
                    alts.append(label)
        return _finish(phrase, best.label, "exact" if best.kind == "label" else "alias", 1.0, alts,
                       "is also mentioned or close")

    fuzzy = []
    for t in terms:
        k = len(t.key)
        target = " ".join(t.key)
        fuzzy.append(_Candidate(t.label, difflib.SequenceMatcher(None, text, target).ratio(), t.kind, whole, k))
        if n > k:  # the term against every run of as many words, so extra words do not sink a typo
            for i in range(n - k + 1):
                window = " ".join(key[i:i + k])
                score = difflib.SequenceMatcher(None, window, target).ratio()
                fuzzy.append(_Candidate(t.label, score, t.kind, (i, i + k), k))
    best, alts = _pick(fuzzy, vocabulary, by_size=False)
    if best.score < cutoff:
        raise _unknown(phrase, text, vocabulary)
    return _finish(phrase, best.label, "fuzzy", round(best.score, 4), alts, "matched about as well")


def _longer_close(key: tuple[str, ...], best: _Candidate, vocabulary: Vocabulary, cutoff: float) -> list[str]:
    """Labels of terms longer than ``best`` that fuzzily cover its words: reported, never chosen.

    The containment rule comes before fuzzy matching, so "walk forwrd" plans "walk"; naming "walk
    forward" as an alternative lets the user see the likely typo.
    """
    found: dict[str, float] = {}
    for t in vocabulary._terms:
        k = len(t.key)
        if k <= best.size:
            continue
        target = " ".join(t.key)
        for i in range(max(0, best.span[1] - k), min(best.span[0], len(key) - k) + 1):
            score = difflib.SequenceMatcher(None, " ".join(key[i:i + k]), target).ratio()
            if score >= cutoff:
                found[t.label] = max(found.get(t.label, 0.0), score)
    return sorted(found, key=lambda lb: (-found[lb], *vocabulary._rank(lb)))


def _finish(phrase: str, label: str, match: str, score: float, alts: list[str], why: str) -> _Resolution:
    warning = None
    if alts:
        warning = (f"ambiguous step {phrase!r}: chose {label!r}, but {', '.join(map(repr, alts))} {why}; "
                   "name the skill exactly or separate skills with 'then'")
    return _Resolution(label, match, score, tuple(alts), warning)


def _nearest(text: str, vocabulary: Vocabulary, n: int = 3) -> list[str]:
    labels = sorted(vocabulary.labels)
    return difflib.get_close_matches(text, labels, n=n, cutoff=0.3) or labels[:n]


def _unknown(phrase: str, text: str, vocabulary: Vocabulary) -> PlanningError:
    nearest = _nearest(text or phrase.lower(), vocabulary)
    return PlanningError(f"unknown skill {phrase!r}: no label or alias of the library matches it; "
                         f"nearest known labels: {', '.join(nearest)}", phrase=phrase, suggestions=nearest)


def _resolve_text(phrase: str, vocabulary: Vocabulary, cutoff: float) -> _Resolution:
    key = _phrase_key(phrase, vocabulary)
    if not key:
        raise _unknown(phrase, "", vocabulary)
    return _resolve(phrase, key, vocabulary, cutoff)


def _require_vocabulary(vocabulary: Vocabulary) -> None:
    if not vocabulary.labels:
        raise PlanningError("the vocabulary is empty: the library has no admitted assets to plan with")


# --------------------------------------------------------------------------------------------------
# splitting an instruction into steps


def _protected_spans(instruction: str, vocabulary: Vocabulary) -> list[tuple[int, int]]:
    """Where a label or alias containing a separator word ("rock and roll") occurs: never split there."""
    spans = []
    for t in vocabulary._terms:
        words = _tokens(t.text)
        if not _SEPARATOR_WORDS.intersection(words):
            continue
        pattern = r"(?<!\w)" + r"[\W_]+".join(map(re.escape, words)) + r"(?!\w)"
        spans += [m.span() for m in re.finditer(pattern, instruction, re.IGNORECASE)]
    return spans


def _split(instruction: str, vocabulary: Vocabulary) -> list[str]:
    protected = _protected_spans(instruction, vocabulary)
    chunks, start = [], 0
    for m in _SEPARATOR_RE.finditer(instruction):
        if any(a < m.end() and m.start() < b for a, b in protected):
            continue
        chunks.append(instruction[start:m.start()])
        start = m.end()
    chunks.append(instruction[start:])
    return [c.strip(_STRIP_CHARS) for c in chunks if c.strip(_STRIP_CHARS)]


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


# --------------------------------------------------------------------------------------------------
# planners


class OfflinePlanner:
    """A deterministic rule-based planner: the same instruction and library always give the same plan.

    It needs no network and no model, which is what tests, CI and offline robots need; it understands
    sequencing words, repetitions, aliases and typos, not free paraphrase (use :class:`LlmPlanner`).
    """

    name = "offline"

    def __init__(self, fuzzy_cutoff: float = 0.75) -> None:
        if not 0.0 < fuzzy_cutoff <= 1.0:
            raise PlanningError(f"fuzzy_cutoff must be in (0, 1], got {fuzzy_cutoff!r}")
        self.fuzzy_cutoff = fuzzy_cutoff

    def plan(self, instruction: str, vocabulary: Vocabulary) -> Plan:
        _require_vocabulary(vocabulary)
        parsed: list[list[Any]] = []  # [phrase as written, phrase without its count, count] per step
        for chunk in _split(instruction or "", vocabulary):
            count, rest = _repetition(chunk)
            if _phrase_key(rest, vocabulary):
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
            r = _resolve_text(rest.strip(_STRIP_CHARS), vocabulary, self.fuzzy_cutoff)
            step = PlanStep(label=r.label, phrase=phrase, match=r.match, score=r.score, alternatives=r.alternatives)
            steps += [step] * count
            if r.warning and r.warning not in warnings:
                warnings.append(r.warning)
        return Plan(instruction=instruction, steps=tuple(steps), planner=self.name, warnings=tuple(warnings))


def plan_from_labels(labels: Sequence[str], vocabulary: Vocabulary, *, fuzzy_cutoff: float = 0.75) -> Plan:
    """The ``--plan a,b,c`` path: the user names the steps, each resolved like a phrase.

    Exact and alias matches are reported as ``"given"``; a typo corrected by fuzzy matching stays
    ``"fuzzy"`` (with a warning), because the user should see that the plan is not what they typed.
    """
    _require_vocabulary(vocabulary)
    if isinstance(labels, str):  # "a,b,c" as one string, not a sequence of characters
        labels = labels.split(",")
    items = [item.strip() for item in labels if item and item.strip()]
    if not items:
        raise PlanningError("empty plan: no labels given")
    steps, warnings = [], []
    for item in items:
        r = _resolve_text(item, vocabulary, fuzzy_cutoff)
        if r.match == "fuzzy":
            warnings.append(f"{item!r} is not a label; read it as {r.label!r} (similarity {r.score:.2f})")
            step = PlanStep(label=r.label, phrase=item, match="fuzzy", score=r.score, alternatives=r.alternatives)
        else:
            step = PlanStep(label=r.label, phrase=item, match="given", score=1.0, alternatives=r.alternatives)
        steps.append(step)
        if r.warning and r.warning not in warnings:
            warnings.append(r.warning)
    return Plan(instruction=", ".join(items), steps=tuple(steps), planner="given", warnings=tuple(warnings))


def _strip_fence(content: str) -> str:
    """Drop one Markdown code fence around the JSON: some servers add it despite ``response_format``."""
    m = re.fullmatch(r"\s*```(?:json)?\s*(.*?)\s*```\s*", content, re.DOTALL | re.IGNORECASE)
    return m.group(1) if m else content


def parse_plan_reply(content: Any, vocabulary: Vocabulary) -> tuple[PlanStep, ...]:
    """Validate an LLM reply (JSON text) against :data:`PLAN_SCHEMA` and the vocabulary.

    Raises :class:`PlanningError` whose message is the validation error, worded for the model to read
    on the retry as much as for a user.
    """
    if not isinstance(content, str):
        raise PlanningError(f"reply has no text content (got {type(content).__name__})")
    try:
        doc = json.loads(_strip_fence(content))
    except json.JSONDecodeError as exc:
        raise PlanningError(f"reply is not valid JSON: {exc}") from None
    errors = sorted(_PLAN_VALIDATOR.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if errors:
        msgs = []
        for e in errors[:5]:
            where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in e.absolute_path)
            msgs.append(f"{'reply' + where}: {e.message}")
        raise PlanningError("reply does not match the plan schema: " + "; ".join(msgs))
    unknown = [(i, s["label"]) for i, s in enumerate(doc["steps"]) if s["label"] not in vocabulary.labels]
    if unknown:
        msgs = []
        for i, label in unknown:
            near = _nearest(label, vocabulary)
            msgs.append(f"steps[{i}].label {label!r} is not a label of the vocabulary (nearest: {', '.join(near)})")
        raise PlanningError("; ".join(msgs), phrase=unknown[0][1], suggestions=_nearest(unknown[0][1], vocabulary))
    return tuple(PlanStep(label=s["label"], phrase=s["phrase"], match="llm", score=1.0) for s in doc["steps"])


_REPLY_FORM = '{"steps": [{"label": "<one of the labels>", "phrase": "<the words of the instruction>"}]}'


def _system_prompt(vocabulary: Vocabulary) -> str:
    by_label: dict[str, list[str]] = {}
    for alias, label in sorted(vocabulary.aliases.items()):
        by_label.setdefault(label, []).append(alias)
    lines = []
    for label in sorted(vocabulary.labels):
        aliases = by_label.get(label)
        lines.append(f"- {label}" + (f" (also called: {', '.join(aliases)})" if aliases else ""))
    return (
        "You plan motion sequences for a humanoid robot. Turn the user's instruction into the ordered "
        "list of skills to perform, choosing every label ONLY from the list below (write the label, "
        "not an alias). Repeat a step once per repetition: 'wave twice' is two 'wave' steps. Do not "
        "describe trajectories.\n\n"
        "Available labels:\n" + "\n".join(lines) + "\n\n"
        "Reply with JSON only, no prose and no code fence, exactly of this form:\n" + _REPLY_FORM
    )


class LlmPlanner:
    """A planner backed by any OpenAI-compatible chat-completions endpoint (OpenAI, vLLM, Ollama...).

    The reply must validate against :data:`PLAN_SCHEMA` and name only vocabulary labels; an invalid
    reply gets exactly one retry that shows the model its error, then fails. It never falls back to the
    offline planner: a plan the user did not ask for is worse than a clear error.
    """

    name = "llm"

    def __init__(self, base_url: str | None = None, model: str | None = None, api_key: str | None = None,
                 timeout_s: float = 30.0) -> None:
        base_url = base_url or os.environ.get("SKILLMOTION_LLM_BASE_URL") or os.environ.get("OPENAI_BASE_URL")
        model = model or os.environ.get("SKILLMOTION_LLM_MODEL")
        missing = []
        if not base_url:
            missing.append("an endpoint: base_url, or $SKILLMOTION_LLM_BASE_URL / $OPENAI_BASE_URL "
                           "(e.g. http://localhost:8000/v1)")
        if not model:
            missing.append("a model name: model, or $SKILLMOTION_LLM_MODEL")
        if missing or not base_url or not model:
            raise PlanningError("the LLM planner needs " + " and ".join(missing))
        self.base_url = base_url.rstrip("/")
        self.model = model
        self.api_key = api_key or os.environ.get("SKILLMOTION_LLM_API_KEY") or os.environ.get("OPENAI_API_KEY")
        self.timeout_s = timeout_s

    @property
    def url(self) -> str:
        return f"{self.base_url}/chat/completions"

    def _complete(self, messages: list[dict[str, str]]) -> Any:
        body = json.dumps({"model": self.model, "messages": messages, "temperature": 0,
                           "response_format": {"type": "json_object"}}).encode("utf-8")
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        request = urllib.request.Request(self.url, data=body, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(request, timeout=self.timeout_s) as response:
                raw = response.read()
        except urllib.error.HTTPError as exc:
            try:
                detail = exc.read(500).decode("utf-8", "replace").strip()
            except Exception:  # the body is only a courtesy: the status is the error
                detail = ""
            raise PlanningError(f"LLM endpoint {self.url} answered HTTP {exc.code} {exc.reason}"
                                + (f": {detail}" if detail else "")) from None
        except urllib.error.URLError as exc:
            raise PlanningError(f"cannot reach LLM endpoint {self.url}: {exc.reason}") from None
        except (TimeoutError, OSError) as exc:
            raise PlanningError(f"LLM endpoint {self.url} failed: {exc}") from None
        try:
            return json.loads(raw)["choices"][0]["message"].get("content")
        except (ValueError, KeyError, IndexError, TypeError, AttributeError):
            raise PlanningError(f"LLM endpoint {self.url} did not return a chat completion: "
                                f"{raw[:300].decode('utf-8', 'replace')!r}") from None

    def plan(self, instruction: str, vocabulary: Vocabulary) -> Plan:
        _require_vocabulary(vocabulary)
        if not (instruction or "").strip():
            raise PlanningError("empty instruction", phrase=instruction)
        messages = [{"role": "system", "content": _system_prompt(vocabulary)},
                    {"role": "user", "content": instruction}]
        content = self._complete(messages)
        try:
            steps = parse_plan_reply(content, vocabulary)
            warnings: tuple[str, ...] = ()
        except PlanningError as first:
            messages += [
                {"role": "assistant", "content": content if isinstance(content, str) else json.dumps(content)},
                {"role": "user", "content": f"Your reply was invalid: {first.message}\n"
                                            f"Reply again with JSON only, exactly of the form {_REPLY_FORM}, "
                                            "using only the available labels."},
            ]
            content = self._complete(messages)
            try:
                steps = parse_plan_reply(content, vocabulary)
            except PlanningError as second:
                raise PlanningError(f"the LLM planner gave an invalid plan twice: {second.message} "
                                    f"(first reply: {first.message})", phrase=instruction,
                                    suggestions=second.suggestions) from None
            warnings = (f"first LLM reply was invalid and was retried: {first.message}",)
        return Plan(instruction=instruction, steps=steps, planner=self.name, warnings=warnings)


def make_planner(name: str, **options: Any) -> Planner:
    """The planner a ``--planner NAME`` option asks for, with its constructor options."""
    planners: dict[str, type] = {"offline": OfflinePlanner, "llm": LlmPlanner}
    try:
        cls = planners[name]
    except KeyError:
        raise PlanningError(f"unknown planner {name!r}; choose one of: {', '.join(planners)}") from None
    try:
        return cls(**options)
    except TypeError as exc:
        raise PlanningError(f"invalid options for the {name} planner: {exc}") from None
