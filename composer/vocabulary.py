"""What the library can serve, and how one phrase of an instruction resolves to one of its labels.

A :class:`Vocabulary` is the labels of the admitted assets (with how many assets serve each) plus
their aliases. :func:`resolve_phrase` turns a phrase ("walking forwrd", "do a squat") into one label
with the evidence behind the choice: an exact label, then an exact alias, then the longest label or
alias inside the phrase, then fuzzy matching above a cutoff; otherwise a :class:`PlanningError` naming
the nearest labels. Every planner resolves through this module, so "which label did this phrase mean"
has one answer whichever planner split the instruction.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

from skillmotion_composer.errors import PlanningError

__all__ = [
    "AMBIGUITY_MARGIN",
    "FILLER_WORDS",
    "Resolution",
    "Term",
    "Vocabulary",
    "nearest_labels",
    "phrase_key",
    "require_vocabulary",
    "resolve_phrase",
    "tokens",
]

#: Two labels whose scores differ by less than this are reported as ambiguous.
AMBIGUITY_MARGIN = 0.05

#: Words dropped before matching, on both sides (phrases and vocabulary terms), so "please do a squat"
#: and "squat" are the same request.
FILLER_WORDS: frozenset[str] = frozenset({
    "please", "the", "a", "an", "do", "does", "doing", "then", "some", "robot", "also", "first", "now",
    "just", "can", "could", "would", "will", "you", "i", "want", "like", "to", "lets", "let", "us",
    "me", "it", "perform", "make", "start", "by", "with", "and", "again", "more", "next", "finally",
    "lastly", "okay", "ok", "go", "should", "for",
})


def tokens(text: str) -> list[str]:
    """Lower-case words: ``_`` and ``-`` count as spaces (labels use both), other punctuation goes."""
    text = re.sub(r"['’]", "", text.lower())
    return re.sub(r"[\W_]+", " ", text).split()


def _strip_filler(words: Sequence[str]) -> tuple[str, ...]:
    return tuple(t for t in words if t not in FILLER_WORDS)


@dataclass(frozen=True)
class Term:
    """One name a label answers to: the label itself or one of its aliases, as matching keys."""

    key: tuple[str, ...]  # normalised words, filler stripped (all words where that leaves nothing)
    label: str
    kind: str  # "label" | "alias"
    text: str


def _term(text: str, label: str, kind: str) -> Term:
    words = tokens(text)
    return Term(key=_strip_filler(words) or tuple(words), label=label, kind=kind, text=text)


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
        label_keys = {tuple(tokens(label)) for label in counts}
        resolved: dict[str, str] = {}
        for alias in sorted(claims):
            if tuple(tokens(alias)) in label_keys:
                continue
            resolved[alias] = min(claims[alias], key=lambda lb: (-counts[lb], lb))
        return cls(labels=counts, aliases=resolved)

    @cached_property
    def terms(self) -> tuple[Term, ...]:
        """Every label and alias as a matching term, labels first, each group alphabetical."""
        terms: list[Term] = []
        for label in sorted(self.labels):
            terms.append(_term(label, label, "label"))
        for alias in sorted(self.aliases):
            if tokens(alias):
                terms.append(_term(alias, self.aliases[alias], "alias"))
        return tuple(t for t in terms if t.key)

    @cached_property
    def words(self) -> frozenset[str]:
        """Every word any term uses (inflections fold only onto these)."""
        return frozenset(w for t in self.terms for w in t.key)

    def rank(self, label: str) -> tuple[int, str]:
        """Deterministic tie-break: more assets first, then alphabetical."""
        return (-self.labels.get(label, 0), label)


def require_vocabulary(vocabulary: Vocabulary) -> None:
    """Refuse to plan over an empty vocabulary, with a message that says why it is empty."""
    if not vocabulary.labels:
        raise PlanningError("the vocabulary is empty: the library has no admitted assets to plan with")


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
class Resolution:
    """The label a phrase resolved to, how (``match``, ``score``), and what else matched as well."""

    label: str
    match: str  # "exact" | "alias" | "fuzzy"
    score: float
    alternatives: tuple[str, ...]
    warning: str | None


def _fold(words: Sequence[str], known: frozenset[str]) -> tuple[str, ...]:
    """Fold simple inflections onto vocabulary words ("walking" -> "walk", "squats" -> "squat").

    Only towards words the vocabulary uses, so folding can never invent a match by itself.
    """
    out = []
    for t in words:
        if t not in known and len(t) > 3:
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
            t = next((v for v in variants if v in known), t)
        out.append(t)
    return tuple(out)


def phrase_key(text: str, vocabulary: Vocabulary) -> tuple[str, ...]:
    """The words of ``text`` that matching compares: filler dropped, inflections folded.

    Empty when the text holds nothing but filler, unless the whole text is itself a term (a label
    made only of filler words, such as "robot", is still a label).
    """
    words = tokens(text)
    key = _fold(_strip_filler(words), vocabulary.words)
    if not key and words:
        whole = tuple(words)
        if any(t.key == whole for t in vocabulary.terms):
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
        return (size, -c.score, c.kind != "label", *vocabulary.rank(c.label))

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


def _resolve(phrase: str, key: tuple[str, ...], vocabulary: Vocabulary, cutoff: float) -> Resolution:
    """Exact label, then exact alias, then the longest label or alias inside the phrase, then fuzzy."""
    terms = vocabulary.terms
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
    for t in vocabulary.terms:
        k = len(t.key)
        if k <= best.size:
            continue
        target = " ".join(t.key)
        for i in range(max(0, best.span[1] - k), min(best.span[0], len(key) - k) + 1):
            score = difflib.SequenceMatcher(None, " ".join(key[i:i + k]), target).ratio()
            if score >= cutoff:
                found[t.label] = max(found.get(t.label, 0.0), score)
    return sorted(found, key=lambda lb: (-found[lb], *vocabulary.rank(lb)))


def _finish(phrase: str, label: str, match: str, score: float, alts: list[str], why: str) -> Resolution:
    warning = None
    if alts:
        warning = (f"ambiguous step {phrase!r}: chose {label!r}, but {', '.join(map(repr, alts))} {why}; "
                   "name the skill exactly or separate skills with 'then'")
    return Resolution(label, match, score, tuple(alts), warning)


def nearest_labels(text: str, vocabulary: Vocabulary, n: int = 3) -> list[str]:
    """Up to ``n`` labels closest to ``text`` (the first ``n`` alphabetically when none is close)."""
    labels = sorted(vocabulary.labels)
    return difflib.get_close_matches(text, labels, n=n, cutoff=0.3) or labels[:n]


def _unknown(phrase: str, text: str, vocabulary: Vocabulary) -> PlanningError:
    nearest = nearest_labels(text or phrase.lower(), vocabulary)
    return PlanningError(f"unknown skill {phrase!r}: no label or alias of the library matches it; "
                         f"nearest known labels: {', '.join(nearest)}", phrase=phrase, suggestions=nearest)


def resolve_phrase(phrase: str, vocabulary: Vocabulary, cutoff: float) -> Resolution:
    """The label ``phrase`` means, or a :class:`PlanningError` naming the nearest labels.

    ``cutoff`` is the least fuzzy similarity (0 to 1) accepted when no label or alias matches exactly.
    """
    key = phrase_key(phrase, vocabulary)
    if not key:
        raise _unknown(phrase, "", vocabulary)
    return _resolve(phrase, key, vocabulary, cutoff)
