"""The SkillMotion specification as package data (installed as ``skillmotion_spec``).

Only file locations live here: the normative content is SPEC.md, arrays.json,
schemas/ and profiles/ beside this file.
"""

from pathlib import Path

SPEC_DIR = Path(__file__).resolve().parent
SCHEMA_DIR = SPEC_DIR / "schemas"
PROFILE_DIR = SPEC_DIR / "profiles"
ARRAYS_FILE = SPEC_DIR / "arrays.json"
CONFORMANCE_DIR = SPEC_DIR / "conformance"

__all__ = ["SPEC_DIR", "SCHEMA_DIR", "PROFILE_DIR", "ARRAYS_FILE", "CONFORMANCE_DIR"]
