"""Loads the machine-readable parts of spec/: schemas, the array table, profiles.

The spec is the source of truth; code reads it instead of restating it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

import jsonschema_rs
from referencing import Registry, Resource

from skillmotion_spec import ARRAYS_FILE, SCHEMA_DIR

if TYPE_CHECKING:
    from jsonschema import Draft202012Validator


@dataclass(frozen=True, kw_only=True)
class ArraySpec:
    """One row of spec/arrays.json."""

    name: str
    shape: tuple[str | int, ...]
    unit: str
    required: bool
    meaning: str

    def expected_shape(self, T: int, n: int, B: int | None) -> tuple[int, ...]:
        dims = {"T": T, "n": n, "B": B if B is not None else -1}
        return tuple(dims[d] if isinstance(d, str) else d for d in self.shape)


@cache
def array_specs() -> tuple[ArraySpec, ...]:
    table = json.loads(ARRAYS_FILE.read_text())
    return tuple(
        ArraySpec(name=a["name"], shape=tuple(a["shape"]), unit=a["unit"], required=a["required"],
                  meaning=a["meaning"])
        for a in table["arrays"]
    )


@cache
def allowed_dtypes() -> tuple[str, ...]:
    return tuple(json.loads(ARRAYS_FILE.read_text())["dtypes"])


def array_names(*, required_only: bool = False) -> tuple[str, ...]:
    return tuple(a.name for a in array_specs() if a.required or not required_only)


@cache
def schema_registry() -> Registry:
    """All schemas under spec/schemas, keyed by their $id, for offline $ref resolution."""
    resources = []
    for path in sorted(SCHEMA_DIR.glob("*.schema.json")):
        contents = json.loads(path.read_text())
        resources.append((contents["$id"], Resource.from_contents(contents)))
    return Registry().with_resources(resources)


@cache
def schema(name: str) -> dict[str, Any]:
    return json.loads((SCHEMA_DIR / f"{name}.schema.json").read_text())


@cache
def validator(name: str) -> Draft202012Validator:
    """A compiled Draft 2020-12 validator for ``spec/schemas/<name>.schema.json`` (jsonschema imported here:
    checking uses :func:`fast_validator`, and the data model imports this module)."""
    from jsonschema import Draft202012Validator

    return Draft202012Validator(schema(name), registry=schema_registry())


@cache
def fast_validator(name: str) -> jsonschema_rs.Validator:
    """The same schema compiled by jsonschema-rs: ~500x faster than ``validator``.

    Validation runs on every read, so this is the one used in the hot path; the
    conformance suite checks that both implementations agree on every vector.
    """
    resources = [(json.loads(p.read_text())["$id"], json.loads(p.read_text()))
                 for p in sorted(SCHEMA_DIR.glob("*.schema.json"))]
    return jsonschema_rs.Draft202012Validator(schema(name), registry=jsonschema_rs.Registry(resources))
