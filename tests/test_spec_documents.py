"""The spec documents and the machine-readable spec agree with the implementation."""

from __future__ import annotations

import json
import re

from jsonschema import Draft202012Validator

from skillmotion_io.core.codes import CODES
from skillmotion_io.spec_resources import array_specs, schema_registry
from skillmotion_spec import SCHEMA_DIR, SPEC_DIR

SPEC = (SPEC_DIR / "SPEC.md").read_text()


def test_every_code_is_documented_with_its_severity():
    rows = dict(re.findall(r"^\| `(SKM\d{3})` \| (\w+) \|", SPEC, flags=re.M))
    assert set(rows) == set(CODES), set(rows) ^ set(CODES)
    for code, info in CODES.items():
        assert rows[code] == info.severity.value, code


def test_every_array_is_documented():
    for spec in array_specs():
        assert f"`{spec.name}`" in SPEC, spec.name


def test_schemas_are_valid_draft_2020_12_and_resolve_offline():
    registry = schema_registry()
    for path in SCHEMA_DIR.glob("*.schema.json"):
        doc = json.loads(path.read_text())
        Draft202012Validator.check_schema(doc)
        assert doc["$id"].endswith(path.name)
        assert registry.contents(doc["$id"]) == doc


def test_versioning_rules_are_written_down():
    text = (SPEC_DIR / "VERSIONING.md").read_text()
    for phrase in ("MAJOR", "MINOR", "must_understand", "SKM202", "SKM203", "SKM204"):
        assert phrase in text
