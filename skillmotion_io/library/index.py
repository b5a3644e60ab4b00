"""The index's records: a partition's layout, an asset's entry, and where its boundary profile is (SPEC.md 8.3)."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from skillmotion_io.core.errors import LibraryError


@dataclass(frozen=True, kw_only=True)
class ProfileArray:
    """A partition's profile rows: the array, its committed row count and column layout."""

    array: str
    num_rows: int
    columns: dict[str, tuple[int, int]]

    def to_dict(self) -> dict[str, Any]:
        return {"array": self.array, "num_rows": self.num_rows, "columns": {k: list(v) for k, v in self.columns.items()}}

    @classmethod
    def from_dict(cls, pid: str, d: Any) -> ProfileArray:
        field_name = f"partitions.{pid}.profiles"
        try:
            array = str(d["array"])
            out = cls(array=array, num_rows=int(d["num_rows"]),
                      columns={k: (int(v[0]), int(v[1])) for k, v in d["columns"].items()})
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise LibraryError(f"partition {pid}: malformed profiles record ({exc})", code="SKM601",
                               field=field_name) from None
        if not re.fullmatch(rf"parts/{re.escape(pid)}/profiles(-\d+)?", array):
            raise LibraryError(f"partition {pid}: profiles array {array!r} is not parts/{pid}/profiles[-N]",
                               code="SKM601", field=f"{field_name}.array")
        return out


@dataclass(frozen=True, kw_only=True)
class ProfileRecord:
    """Where an asset's profile rows are, what they were computed from, and their own checksum."""

    offset: int
    count: int
    content_sha256: str  # of the asset's arrays when the profile was computed
    sha256: str  # of the rows (little-endian float64, C order)

    def to_dict(self) -> dict[str, Any]:
        return {"offset": self.offset, "count": self.count, "content_sha256": self.content_sha256,
                "sha256": self.sha256}

    @classmethod
    def from_dict(cls, d: Any) -> ProfileRecord | None:
        """The record, or None when absent or malformed (the asset is then read as unprofiled)."""
        try:
            return None if d is None else cls(offset=int(d["offset"]), count=int(d["count"]),
                                              content_sha256=str(d["content_sha256"]), sha256=str(d["sha256"]))
        except (KeyError, TypeError, ValueError):
            return None


@dataclass(frozen=True, kw_only=True)
class Partition:
    """Column layout of one partition: name -> [start, stop) within a row."""

    pid: str
    dtype: str
    columns: dict[str, tuple[int, int]]
    num_rows: int
    array: str | None = None  # the rows' Zarr array, relative to the library (default parts/<pid>/frames)
    profiles: ProfileArray | None = None  # the boundary profiles of its assets (None: none stored)
    shared: dict[str, Any] | None = None  # its assets' embodiment-level trajectory fields (format 0.3)

    @property
    def width(self) -> int:
        return max(stop for _, stop in self.columns.values())

    @property
    def array_path(self) -> str:
        return self.array or default_array_path(self.pid)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"dtype": self.dtype, "num_rows": self.num_rows,
                             "columns": {k: list(v) for k, v in self.columns.items()}}
        if self.array is not None and self.array != default_array_path(self.pid):
            d["array"] = self.array
        if self.profiles is not None:
            d["profiles"] = self.profiles.to_dict()
        return d

    @classmethod
    def from_dict(cls, pid: str, d: Any, shared: dict[str, Any] | None = None) -> Partition:
        if not isinstance(d, dict):
            raise LibraryError(f"partition {pid}: not an object", code="SKM601", field=f"partitions.{pid}")
        array = d.get("array")
        if array is not None and not re.fullmatch(rf"parts/{re.escape(pid)}/frames(-\d+)?", str(array)):
            raise LibraryError(f"partition {pid}: array {array!r} is not parts/{pid}/frames[-N]", code="SKM601",
                               field=f"partitions.{pid}.array")
        profiles = d.get("profiles")
        try:
            columns = {str(k): (int(v[0]), int(v[1])) for k, v in d["columns"].items()}
            if not columns:
                raise ValueError("no columns")
            return cls(pid=pid, dtype=str(d["dtype"]), num_rows=int(d["num_rows"]), array=array, columns=columns,
                       profiles=ProfileArray.from_dict(pid, profiles) if profiles is not None else None,
                       shared=shared)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise LibraryError(f"partition {pid}: malformed ({type(exc).__name__}: {exc})", code="SKM601",
                               field=f"partitions.{pid}") from None


def default_array_path(pid: str) -> str:
    return f"parts/{pid}/frames"


@dataclass(frozen=True, kw_only=True, eq=False)
class IndexEntry:
    """An asset's index entry: where its rows are, its columnar fields, and its metadata read on demand."""

    id: str
    partition: str
    offset: int
    length: int
    row: Mapping[str, Any]  # the index row (table.SCHEMA): label, status, checksums, ...
    profile: ProfileRecord | None = None  # where its boundary profile rows are (None: not profiled)
    loader: Callable[[], dict[str, Any]] | None = field(default=None, repr=False)
    document: dict[str, Any] | None = field(default=None, repr=False)  # the metadata, once read

    @classmethod
    def of(cls, metadata: dict[str, Any], *, partition: str, offset: int, length: int,
           profile: ProfileRecord | None, generation: int = 0, checksum: bool = True) -> IndexEntry:
        """An entry for a metadata document held in memory (written, or read from a 0.2 index)."""
        from skillmotion_io.library.table import asset_row

        row = asset_row(metadata, generation=generation, partition=partition, offset=offset, length=length,
                        profile=profile.to_dict() if profile else None, meta_file="", meta_row=-1,
                        checksum=checksum)
        return cls(id=str(metadata["id"]), partition=partition, offset=offset, length=length, row=row,
                   profile=profile, document=metadata)

    @property
    def metadata(self) -> dict[str, Any]:
        if self.document is None:
            assert self.loader is not None
            object.__setattr__(self, "document", self.loader())
        assert self.document is not None
        return self.document

    @property
    def label(self) -> str:
        return str(self.row["label"])

    @property
    def aliases(self) -> tuple[str, ...]:
        return tuple(self.row["aliases"] or ())

    @property
    def status(self) -> str:
        return str(self.row["status"])

    @property
    def embodiment(self) -> str | None:
        return self.row["embodiment"]

    @property
    def content_sha256(self) -> str | None:
        return self.row["content_sha256"]

    @property
    def entry_candidates(self) -> tuple[int, ...]:
        return tuple(self.row["entry_candidates"] or ())

    def current_row(self) -> dict[str, Any]:
        """Its index row with its current rows and profile record (the row of an entry held in memory may
        predate them)."""
        p = self.profile
        return {**self.row, "partition": self.partition, "offset": self.offset, "length": self.length,
                "profile_offset": p and p.offset, "profile_count": p and p.count,
                "profile_content_sha256": p and p.content_sha256, "profile_sha256": p and p.sha256}

    def to_row(self, *, generation: int | None = None) -> dict[str, Any]:
        """Its index row with its current rows and profile record (``generation`` given: restamped)."""
        row = self.current_row()
        if generation is not None:
            row["generation"] = generation
        if row["metadata_sha256"] is None:
            from skillmotion_io.library.table import metadata_sha256

            row["metadata_sha256"] = metadata_sha256(self.metadata)
        return row

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "partition": self.partition, "offset": self.offset, "length": self.length,
                             "metadata": self.metadata}
        if self.profile is not None:
            d["profile"] = self.profile.to_dict()
        return d
