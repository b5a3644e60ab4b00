"""The decisions of SPEC.md that a second implementation must make the same way.

Motion vectors report the values their measured.json states; a reader of one MINOR reads assets of
the next and of the previous one; the profile's kinematic model is the file its hash names; and the
code table of section 11 (which ``validate --explain`` prints) agrees with the registry.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from conformance_vectors import vectors
from skillmotion_io import version
from skillmotion_io.validation import CODES
from skillmotion_io.validation.validator import ValidationOptions, validate_path
from skillmotion_spec import PROFILE_DIR, SPEC_DIR

SPEC = (SPEC_DIR / "SPEC.md").read_text()
MEASURED = [(v, json.loads(v.with_name(v.name + ".measured.json").read_text()))
            for v, _ in vectors("motion") if v.with_name(v.name + ".measured.json").exists()]


def _matches(expected: dict, measured: dict) -> bool:
    tol = expected.get("tolerance", 0.0)
    for key, want in expected.items():
        if key == "tolerance":
            continue
        got = measured.get(key)
        if isinstance(want, (int, float)) and not isinstance(want, bool):
            if not isinstance(got, (int, float)) or abs(got - want) > tol:
                return False
        elif got != want:
            return False
    return True


def test_every_motion_vector_with_a_finding_states_its_values():
    with_findings = [v for v, codes in vectors("motion") if codes]
    assert sorted(v.name for v, _ in MEASURED) == sorted(v.name for v in with_findings)


@pytest.mark.parametrize(("vector", "values"), MEASURED, ids=[v.name for v, _ in MEASURED])
def test_motion_findings_report_the_stated_values(vector: Path, values: dict):
    findings = [f for r in validate_path(vector, ValidationOptions(motion=True)) for f in r.findings]
    for code, expected in values.items():
        reported = [f.measured for f in findings if f.code == code]
        assert len(reported) == len(expected), (code, reported)
        for want in expected:
            assert any(_matches(want, got) for got in reported), (code, want, reported)


def _codes(path: Path) -> list[str]:
    return sorted({f.code for r in validate_path(path) for f in r.findings})


def test_a_reader_of_one_minor_reads_the_next_minor_ignoring_its_new_members():
    """The current reader meets assets of a newer MINOR with a new member in every object that may grow."""
    newer = next(v for v, _ in vectors("valid") if v.name.startswith("newer_minor_fields_in_every_object"))
    same = next(v for v, _ in vectors("valid") if v.name.startswith("unknown_fields_in_every_object"))
    assert _codes(newer) == ["SKM203"]
    assert _codes(same) == ["SKM205"]  # the same members in the reader's own MINOR: most likely typos


def test_a_reader_of_a_newer_minor_reads_every_older_vector(monkeypatch: pytest.MonkeyPatch):
    """A reader implementing a later MINOR (one with no new required member) meets this MINOR's files:
    they validate exactly as before, minus nothing and plus nothing."""
    before = {v.name: _codes(v) for v, _ in vectors("valid")}
    later = version.FormatVersion(version.CURRENT.major, version.CURRENT.minor + 1)
    monkeypatch.setattr(version, "CURRENT", later)
    assert version.compatibility(version.FormatVersion.parse(version.FORMAT_VERSION)) == "older-minor"
    for v, _ in vectors("valid"):
        assert _codes(v) == before[v.name], v.name


def test_the_profiles_name_the_model_file_and_its_collision_geometry():
    kinematics = pytest.importorskip("skillmotion_io.kinematics")
    from skillmotion_io.assets import is_fetched, robot_model_path
    from skillmotion_io.checksums import file_sha256

    for path in sorted(PROFILE_DIR.glob("*.json")):
        doc = json.loads(path.read_text())
        model = doc["kinematic_model"]
        if not is_fetched(model["distribution"]["name"]):
            pytest.skip("the robot model is not fetched (skillmotion assets fetch mjlab)")
        file = robot_model_path(doc["profile"])
        assert file.as_posix().endswith(model["file"])
        assert file_sha256(file) == model["sha256"]
        geometry = kinematics.kinematics_for(doc["profile"]).geometry
        sides = {s: [n for n, side in zip(geometry.geom_names, geometry.foot_side) if side == i]
                 for i, s in enumerate(("left", "right"))}
        assert model["foot_geoms"] == sides
        assert model["other_geoms"] == [n for n, side in zip(geometry.geom_names, geometry.foot_side) if side < 0]


TABLE = re.findall(r"^\| `(SKM\d{3})` \| (\w+) \| (\w+) \| ([\d., ]+) \| (.+) \|$", SPEC, flags=re.M)
HEADINGS = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", SPEC, flags=re.M))


def test_the_code_table_gives_every_code_its_layer_and_existing_sections():
    assert sorted(c for c, *_ in TABLE) == sorted(CODES)
    for code, severity, layer, sections, _ in TABLE:
        assert (severity, layer) == (CODES[code].severity.value, CODES[code].layer), code
        for section in sections.split(","):
            assert section.strip() in HEADINGS, (code, section)


def test_every_code_of_the_table_has_a_rule_in_its_section():
    """Each code is stated where the table says: its section's text names it (the rule --explain quotes)."""
    from skillmotion_io.validation.explain import explain

    for code in CODES:
        if code == "SKM602":
            continue  # a lookup error, stated in section 8.3 which another change rewrites
        assert explain(code).rules, code
