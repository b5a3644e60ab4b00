"""Which environment and library produced each benchmark report, and which reports are stale.

Every report's JSON carries ``environment`` (skillmotion_io.environment_stamp: package versions, CPU, lock
hash) and ``library_sha256`` (the content hash of the library it ran on); every episode record carries
``environment`` too. ``skillmotion bench stale`` lists the committed reports the current checkout would
not reproduce: made under another lock or other versions, on another library, or before stamping.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skillmotion_io.core.records import JsonRecord
from skillmotion_io.environment_stamp import differences, library_content_hash, stamp_dict


def library_sha256(lib: Path | None) -> str | None:
    """The content hash of the library at ``lib`` (None when there is none)."""
    if lib is None or not Path(lib).exists():
        return None
    from skillmotion_io.library.store import Library

    with Library(lib) as library:  # the index's checksum column: no metadata document is read
        ids, cols = library.entries.columns(("content_sha256",))
    return library_content_hash(dict(zip(ids, cols["content_sha256"])))


def report_stamp(lib: Path | None) -> dict[str, Any]:
    """The keys every report's JSON carries."""
    return {"environment": stamp_dict(), "library_sha256": library_sha256(lib)}


def stamp_record(record: dict[str, Any]) -> dict[str, Any]:
    """An episode record with this process's environment (kept when it already names one)."""
    record.setdefault("environment", stamp_dict())
    return record


def environment_markdown(records: list[dict[str, Any]]) -> str:
    """One paragraph: the versions the report ran under, and how many records came from other versions
    (records are reused when a run resumes, so a re-rendered report may mix environments)."""
    now = stamp_dict()
    pkgs = ", ".join(f"{d} {v}" for d, v in now["packages"].items() if v)
    line = f"Environment: Python {now['python']}, {pkgs}; {now['cpu']} x{now['cores']}; lock " \
           f"`{(now['lock_sha256'] or 'none')[:12]}`.\n"
    other: Counter[str] = Counter()
    for r in records:
        diff = differences(r.get("environment"))
        if diff:
            other["; ".join(diff)] += 1
    for what, n in other.most_common():
        line += f"\n**{n} of {len(records)} records were made under other versions:** {what}.\n"
    return line


@dataclass(frozen=True)
class StaleReport(JsonRecord):
    report: str
    reasons: tuple[str, ...]


def stale_reports(results: Path, lib: Path | None) -> list[StaleReport]:
    """Each report JSON under ``results`` that was made under another environment (lock, versions, CPU) or
    on another library than ``lib`` (skipped when ``lib`` does not exist), with the reasons."""
    current_lib = library_sha256(lib)
    out = []
    for path in sorted(Path(results).rglob("*.json")):
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if not isinstance(doc, dict):
            continue
        meta: dict[str, Any] = doc["meta"] if isinstance(doc.get("meta"), dict) else doc
        reasons = differences(meta.get("environment"))
        recorded_lib = meta.get("library_sha256")
        if current_lib is not None and recorded_lib != current_lib:
            reasons.append("another library" if recorded_lib else "no library hash recorded")
        if reasons:
            out.append(StaleReport(str(path.relative_to(results)), tuple(reasons)))
    return out
