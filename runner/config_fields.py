"""Reading the runner's frozen config dataclasses from JSON-like documents, with errors that name the field."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

KINDS: dict[Any, str] = {float: "a number", int: "a whole number", str: "a string"}


def convert_fields(doc: Mapping[str, Any], known: Mapping[str, Callable[[Any], Any]], what: str) -> dict[str, Any]:
    """``doc``'s values through the converter ``known`` gives each field; ``ValueError`` naming ``what`` and
    the field for an unknown field or a value its converter refuses."""
    unknown = sorted(set(doc) - set(known))
    if unknown:
        raise ValueError(f"{what}: unknown field {unknown[0]!r}")
    out: dict[str, Any] = {}
    for key, value in doc.items():
        try:
            out[key] = known[key](value)
        except (TypeError, ValueError):
            raise ValueError(f"{what}: field {key!r} is {value!r}, not {KINDS.get(known[key], 'a valid value')}") \
                from None
    return out
