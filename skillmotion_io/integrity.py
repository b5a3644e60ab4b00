"""Content checksums checked on every read of an asset from a library, before the data is used.

SPEC.md section 4.4: a reader that finds ``content_sha256`` must verify it. Asset files are checked
by :func:`skillmotion_io.io.read_asset` (layers 1-3 of validation include the checksum); a library
read goes through :func:`verify_library_rows`, which hashes the arrays with the one content
checksum helper (:func:`skillmotion_io.model.trajectory.content_sha256`) and, on a mismatch, names
the asset and the chunks of the partition's row array that are missing from the store (a deleted
chunk reads back as the fill value, so the mismatch is the only sign of it).

Cost: one SHA-256 over the asset's bytes; ``bench/bench_integrity.py`` measured bulk reads of 1,000
assets about 1.35x slower with it, single reads within noise. ``SKILLMOTION_VERIFY=0`` turns the check
off for trusted, read-mostly stores (SPEC.md section 15); it is off only when asked for, never silently.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from skillmotion_io.core.errors import ContainerError
from skillmotion_io.model.trajectory import content_sha256

CODE_CHECKSUM = "SKM107"
VERIFY_ENV = "SKILLMOTION_VERIFY"


def verification_enabled() -> bool:
    return os.environ.get(VERIFY_ENV, "1").strip().lower() not in ("0", "no", "off", "false")


def verify_arrays(asset_id: str, meta: dict[str, Any], arrays: dict[str, np.ndarray], *, where: str,
                  damaged: str = "") -> None:
    """Raise SKM107 when ``arrays`` do not hash to the checksum ``meta`` records (none recorded: nothing to
    check). ``damaged`` says which stored pieces are missing, when the caller can tell."""
    stored = (meta.get("trajectory") or {}).get("content_sha256")
    if stored is None or not verification_enabled():
        return
    if content_sha256(arrays) == stored:
        return
    detail = f"; {damaged}" if damaged else "; a stored chunk is damaged or was changed"
    raise ContainerError(f"arrays do not hash to the stored content_sha256 (not the data written for "
                         f"{asset_id}){detail}", code=CODE_CHECKSUM, path=where,
                         field="trajectory.content_sha256")


def missing_chunks(array: Any, start: int, stop: int) -> list[str]:
    """Keys of the chunks of a Zarr ``array`` covering rows [start, stop) that the store does not hold."""
    store_root = getattr(getattr(array, "store", None), "root", None)
    if store_root is None:
        return []
    rows_per_chunk = int(array.chunks[0])
    cols_chunks = -(-int(array.shape[1]) // int(array.chunks[1])) if array.ndim > 1 else 1
    base = Path(store_root) / array.path
    missing = []
    for i in range(start // rows_per_chunk, -(-stop // rows_per_chunk)):
        for j in range(cols_chunks):
            key = array.metadata.encode_chunk_key((i, j) if array.ndim > 1 else (i,))
            if not (base / key).exists():
                missing.append(f"{array.path}/{key}")
    return missing


def verify_library_rows(lib: Any, entry: Any, arrays: dict[str, np.ndarray]) -> None:
    """The check on an asset read from library ``lib`` (``entry`` names its partition and rows)."""
    meta = entry.metadata
    stored = (meta.get("trajectory") or {}).get("content_sha256")
    if stored is None or not verification_enabled() or content_sha256(arrays) == stored:
        return
    try:
        gone = missing_chunks(lib._frames(entry.partition), entry.offset, entry.offset + entry.length)
    except Exception:  # naming the chunk is a courtesy; the mismatch is reported either way
        gone = []
    damaged = f"missing chunk{'s' if len(gone) > 1 else ''} {', '.join(gone)}" if gone else ""
    verify_arrays(entry.id, meta, arrays, where=f"{lib.path}#{entry.id}", damaged=damaged)
