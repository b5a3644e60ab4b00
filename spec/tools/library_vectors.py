"""Library index vectors (SPEC.md section 8.3): a torn commit, a damaged chunk, a commit record of the wrong
shape, and a format-0.2 library.

- ``library_torn_commit.skm-lib`` (valid): two commits, the second's record torn (cut short, as a copy
  or a file system without atomic writes leaves it). A reader passes over it: the snapshot is the first
  commit's, one asset, which validates.
- ``SKM601_damaged_chunk.skm-lib``: the chunk the newest record names is cut short; the snapshot cannot
  be read and the reader says which file.
- ``SKM601_record_wrong_shape.skm-lib``: the newest record parses but its ``generation`` is ``"two"``.
- ``library_format_0_2.skm-lib`` (valid): the same asset in a format-0.2 library (one ``index.json``),
  which a 0.3 reader reads.

Each is written with the generator's deterministic library writes, so it regenerates byte for byte.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from generate_vectors import clip, deterministic_library

from skillmotion_io.library.legacy import legacy_document
from skillmotion_io.library.store import Library

LOG = "index/log"


def _library(p: Path, ids: tuple[str, ...]) -> None:
    with deterministic_library():
        for i, aid in enumerate(ids):
            with Library(p, mode="a") as lib:
                lib.add(clip(("wave", "squat")[i % 2]).replace(id=aid))


def _newest_record(p: Path) -> Path:
    return sorted((p / LOG).glob("*.json"))[-1]


def _as_0_2(src: Path, dest: Path) -> None:
    dest.mkdir()
    shutil.copytree(src / "parts", dest / "parts")
    shutil.copy(src / "zarr.json", dest / "zarr.json")
    with Library(src) as lib:
        doc = legacy_document(lib.generation, lib.partitions, lib.entries.values())
    (dest / "index.json").write_text(json.dumps(doc, sort_keys=True) + "\n")


def write(out: Path, result: dict[str, dict[str, list[str]]]) -> None:
    """Write the vectors under ``out``/valid and ``out``/invalid with their expected codes, adding them to
    ``result`` (by kind)."""
    torn = out / "valid" / "library_torn_commit.skm-lib"
    _library(torn, ("lib/wave", "lib/squat"))
    record = _newest_record(torn)
    record.write_bytes(record.read_bytes()[:40])

    damaged = out / "invalid" / "SKM601_damaged_chunk.skm-lib"
    _library(damaged, ("lib/wave", "lib/squat"))
    chunk = out / "invalid" / damaged.name / json.loads(_newest_record(damaged).read_text())["chunks"][-1]
    chunk.write_bytes(chunk.read_bytes()[:64])

    shape = out / "invalid" / "SKM601_record_wrong_shape.skm-lib"
    _library(shape, ("lib/wave",))
    record = _newest_record(shape)
    doc = json.loads(record.read_text())
    doc["generation"] = "two"
    record.write_text(json.dumps(doc))

    legacy = out / "valid" / "library_format_0_2.skm-lib"
    _as_0_2(torn, legacy)

    vectors: tuple[tuple[str, Path, list[str]], ...] = (("valid", torn, []), ("invalid", damaged, ["SKM601"]), ("invalid", shape, ["SKM601"]),
               ("valid", legacy, []))
    for kind, p, codes in vectors:
        for lock in p.rglob(".lock"):
            lock.unlink()
        (out / kind / f"{p.name}.expected.json").write_text(json.dumps(sorted(set(codes))) + "\n")
        result[kind][p.name] = codes
