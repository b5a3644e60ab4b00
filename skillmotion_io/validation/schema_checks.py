"""Layer 2: format version, JSON Schema, unknown and must-understand fields."""

from __future__ import annotations

from functools import cache
from typing import Any

from skillmotion_io.core.findings import Finding
from skillmotion_io.spec_resources import fast_validator, schema_registry
from skillmotion_io.version import CURRENT, FormatVersion, compatibility

Resolver = Any  # referencing's resolver type is not exported publicly
SCHEMA_BASE = "https://skillmotion.invalid/schemas/0.2/"

# A tree of the fields this reader understands: {key: subtree}; None means "any content".
FieldTree = dict[str, Any]


def _resolve(node: dict[str, Any], resolver: Resolver) -> tuple[dict[str, Any], Resolver]:
    while "$ref" in node:
        resolved = resolver.lookup(node["$ref"])
        node, resolver = resolved.contents, resolved.resolver
    return node, resolver


def _tree(node: dict[str, Any], base: Resolver, depth: int = 0) -> FieldTree | None:
    node, base = _resolve(node, base)
    if depth > 12:
        return None
    if "oneOf" in node:  # nullable objects: understand the union of the branches
        merged: FieldTree = {}
        for branch in node["oneOf"]:
            sub = _tree(branch, base, depth + 1)
            if sub:
                merged.update(sub)
        return merged or None
    if node.get("type") == "array" and isinstance(node.get("items"), dict):
        sub = _tree(node["items"], base, depth + 1)
        return {"[]": sub} if sub is not None else None
    props = node.get("properties")
    if isinstance(props, dict) and "additionalProperties" not in node:
        return {key: _tree(value, base, depth + 1) for key, value in props.items()}
    return None


@cache
def known_fields() -> FieldTree:
    resolver = schema_registry().resolver(base_uri=SCHEMA_BASE)
    tree = _tree({"$ref": "asset.schema.json"}, resolver)
    assert tree is not None
    return tree


def _unknown(doc: Any, tree: FieldTree | None, pointer: str, out: list[str]) -> None:
    if tree is None:
        return
    if "[]" in tree:
        if isinstance(doc, list):
            for i, item in enumerate(doc):
                _unknown(item, tree["[]"], f"{pointer}/{i}", out)
        return
    if not isinstance(doc, dict):
        return
    for key, value in doc.items():
        if key not in tree:
            out.append(f"{pointer}/{key}")
        else:
            _unknown(value, tree[key], f"{pointer}/{key}", out)


def unknown_fields(meta: dict[str, Any]) -> list[str]:
    out: list[str] = []
    _unknown(meta, known_fields(), "", out)
    return out


def understands(pointer: str) -> bool:
    """Whether this reader knows the field named by JSON pointer ``pointer``."""
    node: FieldTree | None = known_fields()
    for part in pointer.strip("/").split("/"):
        if node is None:
            return True  # inside a free-form object: the container field is understood
        if "[]" in node and part.isdigit():
            node = node["[]"]
            continue
        if part not in node:
            return False
        node = node[part]
    return True


def _pointer(path: Any) -> str:
    return "/" + "/".join(str(p) for p in path) if path else "/"


def check_version_and_schema(meta: dict[str, Any]) -> tuple[list[Finding], bool]:
    """Findings, and whether later layers may run (False after a fatal problem)."""
    findings: list[Finding] = []
    version = FormatVersion.parse(meta.get("format_version"))
    relation = compatibility(version) if version is not None else None
    if relation == "unsupported-major":
        assert version is not None
        findings.append(Finding.make(
            "SKM202", "/format_version",
            f"format version {version} has MAJOR {version.major}; this reader implements {CURRENT} "
            f"and cannot read MAJOR {version.major}", str(version)))
        return findings, False
    if relation == "newer-minor":
        findings.append(Finding.make(
            "SKM203", "/format_version",
            f"format version {version} is newer than this reader's {CURRENT}; unknown fields are ignored",
            str(version)))
    must = _must_understand(meta)
    errors = sorted(fast_validator("asset").iter_errors(meta), key=lambda e: [str(p) for p in e.instance_path])
    not_understood: list[str] = []
    for err in errors:
        pointer = _pointer(err.instance_path)
        owner = _listed_under(pointer, must) if relation == "newer-minor" else None
        if owner is not None:  # a newer MINOR's value (a new enum value, say) of a must-understand field
            if owner not in not_understood:
                not_understood.append(owner)
            continue
        findings.append(Finding.make("SKM201", pointer, err.message[:300]))
    if any(f.code == "SKM201" for f in findings):
        return findings, False
    not_understood += [p for p in must if p not in not_understood and not understands(p)]
    for pointer in not_understood:
        findings.append(Finding.make(
            "SKM204", pointer, f"field {pointer} is marked must-understand and this reader "
            f"(format {CURRENT}) does not implement it or its value"))
    if relation != "newer-minor":
        for pointer in unknown_fields(meta):
            if _listed_under(pointer, not_understood) is None:  # SKM204 already names it
                findings.append(Finding.make("SKM205", pointer, f"unknown field {pointer} is ignored"))
    return findings, not not_understood


def _must_understand(meta: dict[str, Any]) -> list[str]:
    listed = meta.get("must_understand", [])
    return [p for p in listed if isinstance(p, str)] if isinstance(listed, list) else []


def _listed_under(pointer: str, listed: list[str]) -> str | None:
    """The entry of ``listed`` that ``pointer`` equals or lies inside, if any."""
    for entry in listed:
        if pointer == entry or pointer.startswith(entry.rstrip("/") + "/"):
            return entry
    return None
