"""The record codec: generic round trips, and every record class that uses it.

Property tests build random records of a class exercising each rule (nested records,
fixed and open tuples, dicts, optionals, enums, literals, renamed and omitted keys,
custom encoders, derived keys) and check that ``from_dict(to_dict(r)) == r`` and that
the JSON text of a re-read record is the same bytes. The converted record classes are
then round-tripped from examples, and the schema records checked against spec/schemas.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from skillmotion_bench import bench_runner
from skillmotion_bench.provenance import StaleReport
from skillmotion_bench.speed import GateSpeed, RunnerSpeed
from skillmotion_composer.feasibility import FeasibilityModel
from skillmotion_composer.plan import Plan, PlanStep
from skillmotion_io.core.errors import SkillMotionError
from skillmotion_io.core.findings import Finding
from skillmotion_io.core.records import JsonRecord, codec, from_dict, keys, to_dict
from skillmotion_io.embodiment_profiles import EmbodimentProfile, JointSpec
from skillmotion_io.environment_stamp import EnvironmentStamp
from skillmotion_io.exporters.base import ExportedFile
from skillmotion_io.exporters.job import ExportReport
from skillmotion_io.library.check_tracking import CheckTrackingResult
from skillmotion_io.library.compact import CompactionResult
from skillmotion_io.library.reindex import ReindexResult
from skillmotion_io.library.upgrade import UpgradeResult
from skillmotion_io.model import boundary, composition, execution, semantic
from skillmotion_io.spec_resources import schema, validator
from skillmotion_io.validation.explain import Explanation
from skillmotion_runner import records as run_records
from skillmotion_runner.routing import Switch
from skillmotion_sources.rl_policy.schedule import Command, CommandSchedule
from skillmotion_sources.rl_policy.schedule_plan import RolloutPlan
from skillmotion_viewer.catalogue.quality import Flag
from skillmotion_viewer.catalogue.records import TrackerEvidence

REPO = Path(__file__).resolve().parents[1]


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


@dataclass(frozen=True)
class Plain:
    x: float
    pairs: tuple[tuple[str, int], ...] = ()


@dataclass(frozen=True, kw_only=True)
class Around(JsonRecord, order=("first", ..., "total")):
    plain: Plain
    first: int
    pairs: tuple[tuple[str, int], ...] = field(default=(), metadata=codec(encode=dict, decode=lambda d: tuple(d.items())))

    @property
    def total(self) -> int:
        return sum(n for _, n in self.pairs)


def test_rest_of_the_fields_and_a_plain_nested_dataclass() -> None:
    r = Around(plain=Plain(x=1), first=2, pairs=(("a", 1), ("b", 2)))
    doc = r.to_dict()
    assert list(doc) == ["first", "plain", "pairs", "total"] and doc["total"] == 3
    assert doc["plain"] == {"x": 1, "pairs": []} and isinstance(doc["plain"]["x"], int)  # as asdict: as given
    assert doc["pairs"] == {"a": 1, "b": 2} and Around.from_dict(doc) == r


def test_skipped_fields_and_misspelt_order() -> None:
    @dataclass(frozen=True, kw_only=True)
    class Cached(JsonRecord):
        x: int
        memo: list[int] = field(default_factory=list, metadata=codec(skip=True))

    assert Cached(x=1, memo=[2]).to_dict() == {"x": 1} and Cached.from_dict({"x": 1, "memo": [3]}).memo == []

    @dataclass(frozen=True)
    class Misspelt(JsonRecord, order=("y",)):
        x: int

    with pytest.raises(TypeError, match="'y'"):
        Misspelt(x=1).to_dict()


def test_a_missing_required_key_is_a_key_error() -> None:
    with pytest.raises(KeyError, match="frame"):
        Inner.from_dict({"pos": [0, 0, 0]})


# Every record class that uses the codec: each must round-trip random instances byte for byte.
CONVERTED: tuple[type, ...] = (
    boundary.BoundaryProfile, boundary.ExitFeasibility, boundary.Boundary, boundary.BoundaryPair,
    composition.CompositionSegment, composition.CompositionBoundary, composition.Composition,
    execution.Evidence, execution.TrackerConfig, execution.InterfaceRequirements, execution.Admission,
    execution.ExecutionDescriptor,
    semantic.Provenance, semantic.MotionAttributes, semantic.SemanticDescriptor,
    Finding,
    run_records.Segment, run_records.EpisodeHeader, run_records.Event, run_records.SegmentOutcome,
    run_records.EpisodeRecord, Switch,
    PlanStep, Plan,
    EnvironmentStamp, ExportedFile, Explanation, UpgradeResult, CheckTrackingResult, CompactionResult, ReindexResult,
    bench_runner.LoopTiming, bench_runner.PhysicsRates, bench_runner.MemoryUse, bench_runner.Profile, StaleReport,
    RunnerSpeed, GateSpeed, TrackerEvidence, Flag,
    Command, CommandSchedule, RolloutPlan, FeasibilityModel, ExportReport, EmbodimentProfile, JointSpec,
)
# The asset metadata parts with a schema of their own, and the vectors that must read back unchanged.
SCHEMA_OF = {"semantic": semantic.SemanticDescriptor, "boundary": boundary.BoundaryPair,
             "execution": execution.ExecutionDescriptor}
NOT_CARRIED = ("newer_minor", "unknown_field")  # vectors whose extra members a reader drops (SPEC.md section 7)

_json_leaf = st.none() | st.booleans() | st.integers(-1000, 1000) | st.text(max_size=4) | finite


def strategy_for(hint: Any) -> st.SearchStrategy[Any]:
    """Random values of a field's type hint, within what JSON can carry."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return st.one_of(*(st.none() if a is type(None) else strategy_for(a) for a in args))
    if origin is Literal:
        return st.sampled_from(args)
    if origin is tuple:
        if args and args[-1] is Ellipsis:
            return st.lists(strategy_for(args[0]), max_size=3).map(tuple)
        return st.tuples(*(strategy_for(a) for a in args))
    if origin is list:
        return st.lists(strategy_for(args[0]), max_size=3)
    if origin in (dict, Mapping) or hint is dict:
        value = strategy_for(args[1]) if args else _json_leaf
        return st.dictionaries(st.text(max_size=4), value, max_size=3)
    if hint is Any:
        return _json_leaf
    if dataclasses.is_dataclass(hint):
        return records_of(hint)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return st.sampled_from(hint)
    if hint is Path:
        return st.just(Path("a/b.json"))
    return {bool: st.booleans(), int: st.integers(-10**6, 10**6), float: finite, str: st.text(max_size=6)}[hint]


FIELD_VALUES = {("RolloutPlan", "name"): st.just("wide")}  # fields that take one of a few names


def records_of(cls: type) -> st.SearchStrategy[Any]:
    """Random instances of ``cls``; those its own checks refuse (a non-positive duration, say) are skipped."""
    hints = typing.get_type_hints(cls)

    def make(**kwargs: Any) -> Any:
        try:
            return cls(**kwargs)
        except SkillMotionError:
            return None

    fields = {f.name: FIELD_VALUES[cls.__name__, f.name] if (cls.__name__, f.name) in FIELD_VALUES
              else strategy_for(hints[f.name]) for f in dataclasses.fields(cls) if f.init}
    return st.builds(make, **fields).filter(lambda r: r is not None)


@pytest.mark.parametrize("cls", CONVERTED, ids=lambda c: c.__name__)
def test_every_converted_record_round_trips_byte_for_byte(cls: type) -> None:
    @settings(max_examples=40, deadline=None)
    @given(records_of(cls))
    def check(record: Any) -> None:
        try:
            text = json.dumps(record.to_dict())
        except ZeroDivisionError:  # a derived key of impossible values (a run of no wall time)
            assume(False)
        again = cls.from_dict(json.loads(text))  # type: ignore[attr-defined]
        assert json.dumps(again.to_dict()) == text

    check()


def _vector_metadata() -> list[tuple[str, dict[str, Any]]]:
    out = []
    for path in sorted((REPO / "spec" / "conformance" / "valid").glob("*.skm.zarr/zarr.json")):
        name = path.parent.name
        if not name.startswith(NOT_CARRIED):
            out.append((name, json.loads(path.read_text())["attributes"]["skillmotion"]))
    return out


@pytest.mark.parametrize(("name", "meta"), _vector_metadata(), ids=lambda v: v if isinstance(v, str) else "")
def test_vectors_read_back_unchanged_and_match_their_schemas(name: str, meta: dict[str, Any]) -> None:
    for part, cls in SCHEMA_OF.items():
        doc = cls.from_dict(meta[part]).to_dict()  # type: ignore[attr-defined]
        assert json.dumps(doc) == json.dumps(meta[part]), (name, part)
        errors = list(validator(part).iter_errors(doc))
        assert not errors, (name, part, errors[:1])


def test_unknown_keys_raise_the_class_error_where_it_has_one() -> None:
    with pytest.raises(SkillMotionError, match=r"unknown command keys \['speed'\]"):
        Command.from_dict({"duration_s": 1.0, "speed": 2})
    assert Command.from_dict({"duration_s": "1.5"}) == Command(duration_s=1.5)  # read as float() would
    assert Inner.from_dict({"frame": 1, "pos": [0, 0, 0], "unknown": 1}).frame == 1  # ignored without a hook


def _resolve(node: dict[str, Any], doc: str) -> tuple[dict[str, Any], str]:
    """``node`` with its ``$ref`` followed (within ``doc`` or into another schema file)."""
    while "$ref" in node:
        target, _, pointer = node["$ref"].partition("#")
        doc = target.removesuffix(".schema.json") or doc
        node = schema(doc)
        for part in filter(None, pointer.split("/")):
            node = node[part]
    return node, doc


def _object_of(node: dict[str, Any], doc: str) -> tuple[dict[str, Any], str]:
    """The object schema a record field's value must match: through refs, nullable choices and array items."""
    node, doc = _resolve(node, doc)
    for choice in node.get("oneOf", node.get("anyOf", ())):
        choice, cdoc = _resolve(choice, doc)
        if choice.get("type") == "object":
            return choice, cdoc
    if node.get("type") == "array":
        return _object_of(node["items"], doc)
    return node, doc


def _record_in(hint: Any) -> type | None:
    """The record class a field holds (itself, optional, or as the items of a tuple), if any."""
    for arg in (hint, *typing.get_args(hint)):
        if isinstance(arg, type) and issubclass(arg, JsonRecord):
            return arg
        inner = [a for a in typing.get_args(arg) if isinstance(a, type) and issubclass(a, JsonRecord)]
        if inner:
            return inner[0]
    return None


def _check_against_schema(cls: type, node: dict[str, Any], doc: str, where: str, *, view: bool = False) -> int:
    """Every key the codec writes is one the schema names, every key it requires is always written (not for
    a ``view``: a record that reads part of a document); nested records likewise. Returns the number of
    record classes checked."""
    node, doc = _object_of(node, doc)
    written = keys(cls)
    props = node.get("properties", {})
    assert set(written) <= set(props), (where, sorted(set(written) - set(props)))
    always = {k for k, (_, a) in written.items() if a}
    assert view or set(node.get("required", ())) <= always, (where, sorted(set(node.get("required", ())) - always))
    checked = 1
    for key, (hint, _) in written.items():
        inner = _record_in(hint)
        if inner is not None:
            checked += _check_against_schema(inner, props[key], doc, f"{where}.{key}", view=view)
    return checked


def test_the_schemas_name_every_key_the_codec_writes_and_it_always_writes_what_they_require() -> None:
    checked = sum(_check_against_schema(cls, schema(part), part, part) for part, cls in SCHEMA_OF.items())
    assert checked >= 15  # the descriptors, boundaries, profile, feasibility, admission, evidence, provenance, ...
    assert _check_against_schema(Finding, schema("report")["properties"]["findings"], "report", "report.findings")
    assert _check_against_schema(EmbodimentProfile, schema("profile"), "profile", "profile", view=True) == 2


@pytest.mark.parametrize("path", sorted((REPO / "spec" / "profiles").glob("*.json")), ids=lambda p: p.stem)
def test_an_embodiment_profile_writes_what_it_read_under_the_documents_keys(path: Path) -> None:
    doc = json.loads(path.read_text())
    profile = EmbodimentProfile.from_dict(doc)
    written = profile.to_dict()
    assert {k: doc[k] for k in written} == written  # the same values, as read (no number coerced)
    assert EmbodimentProfile.from_dict(written) == profile
