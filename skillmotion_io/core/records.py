"""One codec for dataclass records: ``to_dict`` and ``from_dict`` from the fields and their type hints.

Records cross every boundary as JSON (asset metadata, episode records, reports), and
hand-written method pairs drift: a field added to the class but not to one of its two
methods, a key spelled two ways. Here the fields are the one list. What a record does
differently from the plain rule is said once, beside the field, through
``dataclasses.field(metadata=codec(...))``; the order of keys, where it is not the
order of the fields, once per class (``class X(JsonRecord, order=(...))``).

The plain rule, by type hint: nested dataclasses become dicts (through their own
``to_dict`` where they have one), tuples and lists become lists, dicts keep their keys,
enums their value, paths their text; ``float`` and ``int`` fields are coerced with
``float()`` / ``int()`` both ways unless the class or the field says ``coerce=False``
(values as given) or ``coerce="read"`` (coerced when read, written as given). A
dataclass that is no ``JsonRecord`` (a plain one nested in a record) is written as
``dataclasses.asdict`` would, numbers as given.
``Any`` values are converted by what they are. Unknown keys are ignored when reading;
a missing key takes the field's default (or the field's ``missing`` value), and a
missing key without either raises ``KeyError`` as a hand-written reader would.
"""

from __future__ import annotations

import copy
import dataclasses
import enum
import numbers
import types
import typing
from collections.abc import Callable, Mapping, Sized
from pathlib import Path, PurePath
from typing import Any, ClassVar, Literal, Self, TypeVar

METADATA_KEY = "skillmotion_record"
Omit = Literal["none", "empty", "default"] | Callable[[Any], bool]
Coerce = bool | Literal["read"]
_NOTHING: Any = object()
T = TypeVar("T")
Convert = Callable[[Any], Any]


def _same(value: Any) -> Any:
    return value


@dataclasses.dataclass(frozen=True)
class FieldOptions:
    """How one field departs from the plain rule (see :func:`codec`)."""

    key: str | None = None
    omit: Omit | None = None
    encode: Callable[[Any], Any] | None = None
    decode: Callable[[Any], Any] | None = None
    coerce: Coerce | None = None
    missing: Any = _NOTHING
    skip: bool = False


def codec(*, key: str | None = None, omit: Omit | None = None, encode: Callable[[Any], Any] | None = None,
          decode: Callable[[Any], Any] | None = None, coerce: Coerce | None = None, missing: Any = _NOTHING,
          skip: bool = False) -> dict[str, FieldOptions]:
    """Field metadata for ``dataclasses.field(metadata=...)``.

    ``key``: the JSON key when it is not the field's name. ``omit``: leave the key out
    when the value is ``"none"``, ``"empty"`` (None or of length 0), equal to the
    field's ``"default"``, or when ``omit(record)`` is true. ``encode`` / ``decode``:
    the value's own conversion, replacing the plain rule. ``coerce``: the field's
    number coercion, over the class's. ``missing``: the value read when the key is
    absent, where it differs from the default. ``skip``: neither written nor read.
    """
    return {METADATA_KEY: FieldOptions(key=key, omit=omit, encode=encode, decode=decode, coerce=coerce,
                                       missing=missing, skip=skip)}


@dataclasses.dataclass(frozen=True)
class _Field:
    name: str
    key: str
    hint: Any
    options: FieldOptions
    coerce: Coerce
    default: Any  # _NOTHING: required
    factory: Callable[[], Any] | None = None  # the default's factory, where it has one
    derived: bool = False  # a key of ``order`` that is no field: written from the attribute, never read
    encode: Convert = _same  # the value as written
    decode: Convert = _same  # the value as read


@dataclasses.dataclass(frozen=True)
class _Spec:
    fields: tuple[_Field, ...]  # in key order
    # what to_dict runs per field, worked out once: (attribute, key, conversion, omission test or None)
    # (omit="none" is tested inline: the most common rule, and a call per field costs as much as the rest)
    writers: tuple[tuple[str, str, Convert, bool, Callable[[Any, Any], bool] | None], ...] = ()


class JsonRecord:
    """Mixin giving a dataclass ``to_dict`` / ``from_dict`` through this module's codec.

    ``order``: the keys in the order they are written, where that is not the fields'
    order. Fields it leaves out follow in field order, or stand where it has ``...``;
    a name that is no field is written from the attribute of that name (a property,
    say) and not read back.
    ``coerce``: number coercion for the class's fields: True (the default), False or ``"read"``.
    ``unknown``: called with the sorted keys no field reads, where there are any (to raise
    the class's own error); without it they are ignored.
    """

    __record_order__: ClassVar[tuple[Any, ...] | None] = None
    __record_coerce__: ClassVar[Coerce] = True
    __record_unknown__: ClassVar[Callable[[list[str]], Any] | None] = None

    def __init_subclass__(cls, *, order: tuple[Any, ...] | None = None, coerce: Coerce | None = None,
                          unknown: Callable[[list[str]], Any] | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if order is not None:
            cls.__record_order__ = tuple(order)
        if coerce is not None:
            cls.__record_coerce__ = coerce
        if unknown is not None:
            cls.__record_unknown__ = staticmethod(unknown)  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Self:
        return from_dict(cls, data)


_SPECS: dict[type, _Spec] = {}
_REST = _Field(name="...", key="...", hint=Any, options=FieldOptions(), coerce=False, default=_NOTHING)


def _default_of(f: dataclasses.Field[Any]) -> tuple[Any, Callable[[], Any] | None]:
    if f.default is not dataclasses.MISSING:
        return f.default, None
    if f.default_factory is not dataclasses.MISSING:
        return _NOTHING, f.default_factory
    return _NOTHING, None


def _spec(cls: type) -> _Spec:
    spec = _SPECS.get(cls)
    if spec is not None:
        return spec
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} is not a dataclass")
    hints = typing.get_type_hints(cls)
    class_coerce: Coerce = getattr(cls, "__record_coerce__", False)  # a plain dataclass: as ``asdict``
    by_name: dict[str, _Field] = {}
    for f in dataclasses.fields(cls):
        options = f.metadata.get(METADATA_KEY, FieldOptions())
        if options.skip or not f.init:
            continue
        coerce = class_coerce if options.coerce is None else options.coerce
        default, factory = _default_of(f)
        hint = hints.get(f.name, Any)
        by_name[f.name] = _Field(name=f.name, key=options.key or f.name, hint=hint, options=options, coerce=coerce,
                                 default=default, factory=factory,
                                 encode=options.encode or _converter(hint, coerce is True, out=True),
                                 decode=options.decode or _converter(hint, bool(coerce), out=False))
    order = tuple(getattr(cls, "__record_order__", None) or ())
    if ... not in order:
        order = (*order, ...)
    ordered: list[_Field] = []
    for name in order:
        if name is ...:
            ordered.append(_REST)
        elif name in by_name:
            ordered.append(by_name.pop(name))
        elif not hasattr(cls, name):  # neither a field nor a property: a misspelt name
            raise TypeError(f"{cls.__name__}: order names {name!r}, which it does not have")
        else:
            ordered.append(_Field(name=name, key=name, hint=Any, options=FieldOptions(), coerce=False,
                                  default=_NOTHING, derived=True, encode=encode_value))
    at = ordered.index(_REST)
    fields = (*ordered[:at], *by_name.values(), *ordered[at + 1:])
    spec = _Spec(fields=fields, writers=tuple(
        (f.name, f.key, f.encode, f.options.omit == "none", None if f.options.omit == "none" else _omission(f))
        for f in fields))
    _SPECS[cls] = spec
    return spec


def keys(cls: type) -> dict[str, tuple[Any, bool]]:
    """Each key a record of ``cls`` may write, with its type hint and whether it is always written
    (no omission rule); what a schema is checked against."""
    return {f.key: (f.hint, f.options.omit is None) for f in _spec(cls).fields}


def _omission(f: _Field) -> Callable[[Any, Any], bool] | None:
    """The field's test ``(value, record) -> leave the key out``; None where it is always written."""
    omit = f.options.omit
    if omit is None:
        return None
    if omit == "none":
        return lambda value, _: value is None
    if omit == "empty":
        return lambda value, _: value is None or (isinstance(value, Sized) and len(value) == 0)
    if omit == "default":
        if f.default is _NOTHING and f.factory is None:
            raise TypeError(f"field {f.name}: omit='default' without a default")
        factory = f.factory
        return lambda value, _: bool(value == (factory() if factory is not None else f.default))
    if callable(omit):
        return lambda _, obj: bool(omit(obj))
    raise ValueError(f"unknown omit rule {omit!r} for field {f.name}")


def to_dict(obj: Any) -> dict[str, Any]:
    """The JSON-ready dict of a dataclass record, keys in the record's order."""
    out: dict[str, Any] = {}
    plain = _PLAIN
    for name, key, encode, omit_none, omitted in _spec(type(obj)).writers:
        value = getattr(obj, name)
        if (omit_none and value is None) or (omitted is not None and omitted(value, obj)):
            continue
        out[key] = value if type(value) in plain and encode is encode_value else encode(value)
    return out


def from_dict(cls: type[T], data: Mapping[str, Any]) -> T:
    """The record of type ``cls`` that :func:`to_dict` wrote as ``data``."""
    spec = _spec(cls)
    on_unknown = getattr(cls, "__record_unknown__", None)
    if on_unknown is not None:
        extra = sorted(set(data) - {f.key for f in spec.fields})  # derived keys too: to_dict writes them
        if extra:
            on_unknown(extra)
    kwargs: dict[str, Any] = {}
    for f in spec.fields:
        if f.derived:
            continue
        if f.key not in data:
            if f.options.missing is not _NOTHING:
                kwargs[f.name] = copy.copy(f.options.missing)  # a fresh {} each time
            elif f.default is _NOTHING and f.factory is None:
                raise KeyError(f.key)
            continue
        kwargs[f.name] = f.decode(data[f.key])
    return cls(**kwargs)


def _args(hint: Any) -> tuple[Any, tuple[Any, ...]]:
    """The hint's origin and arguments, with ``X | None`` read as ``X``."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        rest = tuple(a for a in args if a is not type(None))
        if len(rest) == 1:
            return _args(rest[0])
        return Any, ()
    if origin is None:
        return hint, ()
    return origin, args


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


_PLAIN = frozenset({str, int, float, bool, type(None)})


def encode_value(value: Any) -> Any:
    """A value of no particular type (``Any``) the way :func:`to_dict` writes it: by what it is."""
    if type(value) in _PLAIN:
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        own = getattr(value, "to_dict", None)
        return own() if callable(own) else to_dict(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, (tuple, list)):
        return [encode_value(v) for v in value]
    if isinstance(value, Mapping):
        return {k: encode_value(v) for k, v in value.items()}
    return value


_CONVERTERS: dict[tuple[Any, bool, bool], Convert] = {}


def _converter(hint: Any, coerce: bool, *, out: bool) -> Convert:
    """The conversion of a field's values, worked out once per type hint: writing (``out``) or reading."""
    key = (hint, coerce, out)
    try:
        return _CONVERTERS[key]
    except KeyError:
        pass
    except TypeError:  # an unhashable hint
        return (_encoder if out else _decoder)(*_args(hint), coerce)
    made = _CONVERTERS[key] = (_encoder if out else _decoder)(*_args(hint), coerce)
    return made


def _scalar(hint: Any, coerce: bool) -> Convert | None:
    """For a hint of plain JSON scalars: ``_same`` where they are written as they are, ``float`` where
    coerced to float; None for any other hint."""
    origin, _ = _args(hint)
    if origin is Literal or origin in (str, bool) or (origin in (int, float) and not coerce):
        return _same
    return float if origin is float else None


def _encoder(origin: Any, args: tuple[Any, ...], coerce: bool) -> Convert:
    if origin is tuple and args and args[-1] is not Ellipsis:
        if all(_scalar(a, coerce) is _same for a in args):
            return lambda v: list(v) if isinstance(v, (tuple, list)) else encode_value(v)
        items = [_converter(a, coerce, out=True) for a in args]
        return lambda v: [f(x) for f, x in zip(items, v, strict=False)] if isinstance(v, (tuple, list)) \
            else encode_value(v)
    if origin in (tuple, list):
        scalar = _scalar(args[0], coerce) if args else None
        if scalar is _same:  # a list of plain values, as a hand-written list(...) gives it
            return lambda v: list(v) if isinstance(v, (tuple, list)) else encode_value(v)
        if scalar is float:
            return lambda v: list(map(float, v)) if isinstance(v, (tuple, list)) else encode_value(v)
        item = _converter(args[0] if args else Any, coerce, out=True)
        return lambda v: [item(x) for x in v] if isinstance(v, (tuple, list)) else encode_value(v)
    if origin in (dict, Mapping):
        value = _converter(args[1] if len(args) == 2 else Any, coerce, out=True)
        return lambda v: {k: value(x) for k, x in v.items()} if isinstance(v, Mapping) else encode_value(v)
    if coerce and origin is float:
        return lambda v: v if type(v) is float else float(v) if _is_real(v) else encode_value(v)
    if coerce and origin is int:
        return lambda v: v if type(v) is int else \
            int(v) if isinstance(v, numbers.Integral) and not isinstance(v, bool) else encode_value(v)
    record: type[Any] = origin if isinstance(origin, type) else object
    if dataclasses.is_dataclass(record) and callable(getattr(record, "to_dict", None)):  # the record's own
        return lambda v: _own_dict(v) if isinstance(v, record) else encode_value(v)
    return encode_value


def _own_dict(record: Any) -> Any:
    return record.to_dict()


def _decoder(origin: Any, args: tuple[Any, ...], coerce: bool) -> Convert:
    made = _decoder_of(origin, args, coerce)
    if made is _same:
        return made
    return lambda v: None if v is None else made(v)


def _decoder_of(origin: Any, args: tuple[Any, ...], coerce: bool) -> Convert:
    if isinstance(origin, type):
        if dataclasses.is_dataclass(origin):
            own = getattr(origin, "from_dict", None)
            return own if callable(own) else lambda v: from_dict(origin, v)
        if issubclass(origin, enum.Enum):
            return origin
        if issubclass(origin, PurePath):
            return Path if origin is PurePath else origin
    if origin is tuple and args and args[-1] is not Ellipsis:
        items = [_converter(a, coerce, out=False) for a in args]
        return lambda v: tuple(f(x) for f, x in zip(items, v, strict=False))
    if origin in (tuple, list):
        item = _converter(args[0] if args else Any, coerce, out=False)
        if item is _same:
            return tuple if origin is tuple else list
        return (lambda v: tuple([item(x) for x in v])) if origin is tuple else (lambda v: [item(x) for x in v])
    if origin in (dict, Mapping):
        value = _converter(args[1] if len(args) == 2 else Any, coerce, out=False)
        return dict if value is _same else lambda v: {k: value(x) for k, x in v.items()}
    if coerce and origin is float:  # as a reader's float(): "1.5" too
        return lambda v: v if type(v) is float else float(v) if _is_real(v) or isinstance(v, str) else v
    if coerce and origin is int:
        return lambda v: v if type(v) is int else int(v) if _is_real(v) or isinstance(v, str) else v
    return _same
