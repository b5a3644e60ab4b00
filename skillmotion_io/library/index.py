"""The index's records: a partition's column layout and an asset's entry (SPEC.md section 8.3)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from skillmotion_io.errors import LibraryError
from skillmotion_io.library.profiles import ProfileArray, ProfileRecord


@dataclass(frozen=True, kw_only=True)
class Partition:
    """Column layout of one partition: name -> [start, stop) within a row."""

    pid: str
    dtype: str
    columns: dict[str, tuple[int, int]]
    num_rows: int
    array: str | None = None  # the rows' Zarr array, relative to the library (default parts/<pid>/frames)
    profiles: ProfileArray | None = None  # the boundary profiles of its assets (None: none stored)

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
    def from_dict(cls, pid: str, d: dict[str, Any]) -> Partition:
        array = d.get("array")
        if array is not None and not re.fullmatch(rf"parts/{re.escape(pid)}/frames(-\d+)?", str(array)):
            raise LibraryError(f"partition {pid}: array {array!r} is not parts/{pid}/frames[-N]", code="SKM601",
                               field=f"partitions.{pid}.array")
        profiles = d.get("profiles")
        return cls(pid=pid, dtype=d["dtype"], num_rows=int(d["num_rows"]), array=array,
                   columns={k: (int(v[0]), int(v[1])) for k, v in d["columns"].items()},
                   profiles=ProfileArray.from_dict(pid, profiles) if profiles is not None else None)


def default_array_path(pid: str) -> str:
    return f"parts/{pid}/frames"


@dataclass(frozen=True, kw_only=True)
class IndexEntry:
    id: str
    partition: str
    offset: int
    length: int
    metadata: dict[str, Any]
    profile: ProfileRecord | None = None  # where its boundary profile rows are (None: not profiled)

    @property
    def label(self) -> str:
        return self.metadata["semantic"]["label"]

    @property
    def status(self) -> str:
        return self.metadata["execution"]["admission"]["status"]

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "partition": self.partition, "offset": self.offset, "length": self.length,
             "metadata": self.metadata}
        if self.profile is not None:
            d["profile"] = self.profile.to_dict()
        return d
