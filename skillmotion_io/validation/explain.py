"""What a finding code means, read from the spec itself (SPEC.md section 11's table and the
sections it cites), so that ``skillmotion validate --explain CODE`` can never drift from the text."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cache

from skillmotion_io.core.errors import UsageError
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_spec import SPEC_DIR

LAYER_NUMBERS = {"container": 1, "schema": 2, "version": 2, "arrays": 3, "embodiment": 4, "consistency": 5,
                 "boundary": 5, "execution": 5, "motion": 6}
_ROW = re.compile(r"^\| `(SKM\d{3})` \| (\w+) \| (\w+) \| ([\d., ]+) \| (.+) \|$", re.M)
_HEADING = re.compile(r"^(#{2,3}) (\d+(?:\.\d+)?)\.? (.+)$", re.M)


def _sections_out(sections: tuple[tuple[str, str], ...]) -> list[dict[str, str]]:
    return [{"number": n, "title": t} for n, t in sections]


def _sections_in(sections: list[dict[str, str]]) -> tuple[tuple[str, str], ...]:
    return tuple((s["number"], s["title"]) for s in sections)


@dataclass(frozen=True, kw_only=True)
class Explanation(JsonRecord, coerce=False):
    code: str
    severity: str
    layer: str
    layer_number: int | None  # None: not a validation layer (library lookups)
    meaning: str
    # (number, title) of each section the table cites, written as {number, title}
    sections: tuple[tuple[str, str], ...] = field(metadata=codec(encode=_sections_out, decode=_sections_in))
    rules: tuple[str, ...]  # the paragraphs and list items of those sections that name the code
    precedence: tuple[str, ...]  # the rules of section 11.1 that name it: which code wins where two apply


@cache
def _spec() -> str:
    return (SPEC_DIR / "SPEC.md").read_text(encoding="utf-8")


def _section_text(spec: str, number: str) -> tuple[str, str]:
    """The title and body of section ``number`` (up to the next heading of the same or a higher level)."""
    headings = list(_HEADING.finditer(spec))
    for i, h in enumerate(headings):
        if h.group(2) == number:
            level = len(h.group(1))
            end = next((n.start() for n in headings[i + 1:] if len(n.group(1)) <= level), len(spec))
            return h.group(3).strip(), spec[h.end():end]
    return "", ""


def _blocks(text: str) -> list[str]:
    """Paragraphs, list items and table rows of markdown ``text``, each on one line (a row's cells
    joined by ' | ')."""
    out: list[str] = []
    current: list[str] = []
    for line in text.splitlines() + [""]:
        stripped = line.strip()
        starts_item = bool(re.match(r"^(- |\d+\. )", stripped))
        if not stripped or stripped.startswith("|") or starts_item:
            if current:
                out.append(" ".join(current))
            current = [stripped] if starts_item else []
            if stripped.startswith("|") and not set(stripped) <= set("|-: "):
                out.append(" | ".join(cell.strip() for cell in stripped.strip("|").split("|")))
            continue
        current.append(stripped)
    return out


def explain(code: str) -> Explanation:
    """The spec's row for ``code`` and the rules its sections state with it; UsageError when unknown."""
    wanted = code.strip().upper()
    spec = _spec()
    row = next((m for m in _ROW.finditer(spec) if m.group(1) == wanted), None)
    if row is None:
        raise UsageError(f"--explain: {code!r} is not a finding code of the spec (SPEC.md section 11)")
    _, severity, layer, cited, meaning = row.groups()
    sections, rules = [], []
    for number in (s.strip() for s in cited.split(",")):
        title, body = _section_text(spec, number)
        sections.append((number, title))
        rules += [b for b in _blocks(body) if f"`{wanted}`" in b and b not in rules]
    precedence = [b for b in _blocks(_section_text(spec, "11.1")[1]) if f"`{wanted}`" in b]
    return Explanation(code=wanted, severity=severity, layer=layer, layer_number=LAYER_NUMBERS.get(layer),
                       meaning=meaning, sections=tuple(sections), rules=tuple(rules), precedence=tuple(precedence))


def format_explanation(e: Explanation) -> str:
    layer = f"layer {e.layer_number} ({e.layer})" if e.layer_number else f"{e.layer} (not a validation layer)"
    lines = [f"{e.code}  {e.severity}, {layer}", f"  {e.meaning}",
             "  defined in SPEC.md " + "; ".join(f"section {n} {t}" for n, t in e.sections)]
    for rule in e.rules:
        lines.append("  - " + rule.removeprefix("- "))
    if e.precedence:
        lines.append("  precedence (SPEC.md section 11.1):")
        lines += ["  - " + re.sub(r"^\d+\. ", "", rule) for rule in e.precedence]
    return "\n".join(lines)
