"""The reference implementation against every committed conformance vector."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conformance_vectors import vectors
from skillmotion_io.codecs import load_raw
from skillmotion_io.spec_resources import fast_validator, validator
from skillmotion_io.validation import CODES, Severity
from skillmotion_io.validation.validator import DEFAULT_OPTIONS, ValidationOptions, validate_path

VALID = vectors("valid")
INVALID = vectors("invalid")
MOTION = vectors("motion")  # validated with layer 6 (forward kinematics) switched on


def _codes(path: Path, options: ValidationOptions = DEFAULT_OPTIONS) -> tuple[list[str], list[bool]]:
    reports = validate_path(path, options)
    return sorted({f.code for r in reports for f in r.findings}), [r.is_valid() for r in reports]


def test_vector_sets_are_substantial():
    assert len(VALID) >= 10
    assert len(INVALID) >= 10
    # one invalid vector per error code that a file can carry (SKM602 is a lookup error, not a file property)
    error_codes = {c for c, info in CODES.items() if info.severity is Severity.ERROR} - {"SKM602"}
    covered = {c for _, expected in INVALID + MOTION for c in expected}
    assert error_codes <= covered, f"error codes without an invalid vector: {sorted(error_codes - covered)}"


@pytest.mark.parametrize(("vector", "expected"), VALID, ids=[v.name for v, _ in VALID])
def test_valid_vector(vector: Path, expected: list[str]):
    codes, valid = _codes(vector)
    assert codes == expected
    assert valid and all(valid)


@pytest.mark.parametrize(("vector", "expected"), INVALID, ids=[v.name for v, _ in INVALID])
def test_invalid_vector_rejected_with_exactly_its_codes(vector: Path, expected: list[str]):
    codes, valid = _codes(vector)
    assert codes == expected
    assert not all(valid)


@pytest.mark.parametrize(("vector", "expected"), MOTION, ids=[v.name for v, _ in MOTION])
def test_motion_vector(vector: Path, expected: list[str]):
    codes, valid = _codes(vector, ValidationOptions(motion=True))
    assert codes == expected
    assert all(valid) == all(CODES[c].severity is not Severity.ERROR for c in expected)
    plain, _ = _codes(vector)  # without the motion layer the same files carry no finding
    assert plain == []


@pytest.mark.slow
def test_cli_motion_flag_runs_layer_6():
    sunk = next(str(v) for v, _ in MOTION if v.name.startswith("SKM509"))
    off = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "validate", sunk], capture_output=True)
    on = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "validate", "--motion", "--json", sunk],
                        capture_output=True, text=True)
    assert off.returncode == 0 and on.returncode == 1
    assert [f["code"] for f in json.loads(on.stdout)[0]["findings"]] == ["SKM509"]


@pytest.mark.slow
@pytest.mark.parametrize(("vector", "expected"), VALID + INVALID, ids=[v.name for v, _ in VALID + INVALID])
def test_schema_implementations_agree(vector: Path, expected: list[str]):
    """jsonschema (pure Python, the reference) and jsonschema-rs (the fast path) agree."""
    if vector.name.endswith(".skm-lib"):
        pytest.skip("library vectors hold several documents")
    raw = load_raw(vector)
    if raw.metadata is None:
        pytest.skip("no metadata to validate")
    assert validator("asset").is_valid(raw.metadata) == fast_validator("asset").is_valid(raw.metadata)


@pytest.mark.slow
def test_cli_exit_codes_on_vectors():
    valid = [str(v) for v, _ in VALID]
    invalid = [str(v) for v, _ in INVALID]
    ok = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "validate", *valid],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    bad = subprocess.run([sys.executable, "-m", "skillmotion_io.cli.main", "validate", "--json", *invalid],
                         capture_output=True, text=True)
    assert bad.returncode == 1
    assert "Traceback" not in bad.stderr
    reports = json.loads(bad.stdout)
    by_path = {r["path"]: sorted({f["code"] for f in r["findings"]}) for r in reports}
    for vector, expected in INVALID:
        assert by_path[str(vector)] == expected
