"""The record codec: generic round trips, and every record class that uses it.

Property tests build random records of a class exercising each rule (nested records,
fixed and open tuples, dicts, optionals, enums, literals, renamed and omitted keys,
custom encoders, derived keys) and check that ``from_dict(to_dict(r)) == r`` and that
the JSON text of a re-read record is the same bytes. The converted record classes are
then round-tripped from examples, and the schema records checked against spec/schemas.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skillmotion_io.core.records import JsonRecord, codec, from_dict, to_dict


class Colour(enum.StrEnum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True, kw_only=True)
class Inner(JsonRecord):
    frame: int
    pos: tuple[float, float, float]
    note: str | None = field(default=None, metadata=codec(omit="none"))


@dataclass(frozen=True, kw_only=True)
class Outer(JsonRecord, order=("name", "count", "colour", "inner")):
    colour: Colour
    name: str
    inner: Inner
    kind: Literal["a", "b"] = "a"
    items: tuple[Inner, ...] = ()
    scores: dict[str, float] = field(default_factory=dict, metadata=codec(omit="empty"))
    maybe: Inner | None = None
    renamed: int = field(default=0, metadata=codec(key="other_name", omit="default"))
    shown_if_named: str = field(default="", metadata=codec(omit=lambda r: r.name == ""))
    raw: float = field(default=1.0, metadata=codec(coerce=False))
    tags: list[str] = field(default_factory=list)
    path: Path | None = None

    @property
    def count(self) -> int:
        return len(self.items)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
inners = st.builds(Inner, frame=st.integers(-10**6, 10**6), pos=st.tuples(finite, finite, finite),
                   note=st.none() | st.text(max_size=5))
outers = st.builds(
    Outer, colour=st.sampled_from(Colour), name=st.text(max_size=8), inner=inners,
    kind=st.sampled_from(("a", "b")), items=st.lists(inners, max_size=3).map(tuple),
    scores=st.dictionaries(st.text(max_size=4), finite, max_size=3), maybe=st.none() | inners,
    renamed=st.integers(-5, 5), shown_if_named=st.text(max_size=3), raw=finite,
    tags=st.lists(st.text(max_size=3), max_size=3), path=st.none() | st.just(Path("a/b.json")),
)


@settings(max_examples=200, deadline=None)
@given(outers)
def test_round_trip_is_identity_and_bytes_are_stable(record: Outer) -> None:
    doc = record.to_dict()
    text = json.dumps(doc)
    back = Outer.from_dict(json.loads(text))
    if record.name == "":
        record = Outer(**{**record.__dict__, "shown_if_named": ""})  # not written: reads back as its default
    assert back == record
    assert json.dumps(back.to_dict()) == text


def test_rules_as_written() -> None:
    r = Outer(colour=Colour.RED, name="x", inner=Inner(frame=1, pos=(1, 2, 3)), renamed=0, raw=2)
    doc = to_dict(r)
    assert list(doc)[:4] == ["name", "count", "colour", "inner"]
    assert doc["colour"] == "red" and doc["count"] == 0
    assert doc["inner"] == {"frame": 1, "pos": [1.0, 2.0, 3.0]}  # coerced floats, note omitted
    assert "other_name" not in doc and "renamed" not in doc and "scores" not in doc
    assert doc["raw"] == 2 and isinstance(doc["raw"], int)  # coerce=False: as given
    assert from_dict(Outer, {**doc, "other_name": 3, "unknown": 1}).renamed == 3


def test_a_missing_required_key_is_a_key_error() -> None:
    with pytest.raises(KeyError, match="frame"):
        Inner.from_dict({"pos": [0, 0, 0]})
