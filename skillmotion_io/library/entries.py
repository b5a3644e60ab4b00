"""A snapshot's entries: a read-only mapping over the columnar index rows, built lazily.

Opening a library of 100,000 assets must not build 100,000 Python objects: the entries stay
in the Parquet table they were read into (one Arrow table, the live rows only), an entry is
made when it is asked for, and label and status queries run over the columns. Entries a
writer committed after opening sit in an overlay in front of the table.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from skillmotion_io.library.index import IndexEntry, ProfileRecord
from skillmotion_io.library.table import SCHEMA

Loader = Callable[[dict[str, Any]], Callable[[], dict[str, Any]]]  # index row -> its metadata reader
MATERIALISE_AFTER = 64  # entries made one by one before the table's columns are converted at once


def profile_of_row(row: Mapping[str, Any]) -> ProfileRecord | None:
    if row.get("profile_offset") is None:
        return None
    return ProfileRecord(offset=int(row["profile_offset"]), count=int(row["profile_count"]),
                         content_sha256=str(row["profile_content_sha256"]), sha256=str(row["profile_sha256"]))


def entry_of_row(row: dict[str, Any], loader: Loader) -> IndexEntry:
    return IndexEntry(id=row["id"], partition=row["partition"], offset=int(row["offset"]), length=int(row["length"]),
                      row=row, profile=profile_of_row(row), loader=loader(row))


class EntryMap(Mapping[str, IndexEntry]):
    """id -> entry over ``table`` (live rows, unique ids), with ``overlay`` entries in front and ``dropped`` ids
    of the table hidden."""

    def __init__(self, table: pa.Table | None, loader: Loader, *, overlay: dict[str, IndexEntry] | None = None,
                 dropped: frozenset[str] = frozenset(), row_of: dict[str, int] | None = None) -> None:
        self.table = table if table is not None else SCHEMA.empty_table()
        self._loader = loader
        self._ids: list[str] = self.table.column("id").to_pylist() if row_of is None else list(row_of)
        self._row_of = row_of if row_of is not None else {aid: i for i, aid in enumerate(self._ids)}
        self.overlay = dict(overlay or {})
        self.dropped = dropped
        self._made: dict[int, IndexEntry] = {}
        self._columns: dict[str, list[Any]] | None = None

    # -- Mapping ----------------------------------------------------------------------------
    def __getitem__(self, asset_id: str) -> IndexEntry:
        hit = self.overlay.get(asset_id)
        if hit is not None:
            return hit
        if asset_id in self.dropped:
            raise KeyError(asset_id)
        return self._at(self._row_of[asset_id])

    def __contains__(self, asset_id: object) -> bool:
        return asset_id in self.overlay or (asset_id in self._row_of and asset_id not in self.dropped)

    def __iter__(self) -> Iterator[str]:
        if self.dropped or self.overlay:
            hidden = self.dropped | self.overlay.keys()
            yield from (aid for aid in self._ids if aid not in hidden)
        else:
            yield from self._ids
        yield from self.overlay

    def __len__(self) -> int:
        hidden = sum(1 for aid in self.dropped | self.overlay.keys() if aid in self._row_of)
        return len(self._ids) - hidden + len(self.overlay)

    def values(self) -> Iterator[IndexEntry]:  # type: ignore[override]
        self._materialise()
        return (self[aid] for aid in self)

    def items(self) -> Iterator[tuple[str, IndexEntry]]:  # type: ignore[override]
        self._materialise()
        return ((aid, self[aid]) for aid in self)

    # -- rows -------------------------------------------------------------------------------
    def _at(self, i: int) -> IndexEntry:
        made = self._made.get(i)
        if made is None:
            if self._columns is None and len(self._made) >= MATERIALISE_AFTER:
                self._materialise()
            if self._columns is not None:
                row = {name: col[i] for name, col in self._columns.items()}
            else:
                row = self.table.slice(i, 1).to_pylist()[0]
            made = self._made[i] = entry_of_row(row, self._loader)
        return made

    def _materialise(self) -> None:
        if self._columns is None and len(self._ids):
            self._columns = {name: self.table.column(name).to_pylist() for name in self.table.column_names}

    def select(self, *, label: str | None = None, status: tuple[str, ...] | None = None) -> list[IndexEntry]:
        """Entries whose label or alias equals ``label`` (case-insensitive) and whose status is in ``status``,
        found over the columns."""
        mask = pa.array([True] * len(self._ids), pa.bool_()) if len(self._ids) else None
        if mask is not None and label is not None:
            low = label.lower()
            by_label = pc.equal(pc.utf8_lower(self.table.column("label")), low)
            aliases = self.table.column("aliases")
            flat = pc.equal(pc.utf8_lower(pc.list_flatten(aliases)), low)
            parents = pc.list_parent_indices(aliases)
            by_alias = pc.is_in(pa.array(range(len(self._ids)), pa.int64()),
                                value_set=pc.filter(parents, flat).cast(pa.int64()))
            mask = pc.and_(mask, pc.or_(by_label, by_alias))
        if mask is not None and status is not None:
            mask = pc.and_(mask, pc.is_in(self.table.column("status"), value_set=pa.array(list(status))))
        rows = pc.indices_nonzero(mask).to_pylist() if mask is not None else []
        hidden = self.dropped | self.overlay.keys()
        out = [self._at(i) for i in rows if self._ids[i] not in hidden]
        for e in self.overlay.values():
            names = {e.label.lower(), *(a.lower() for a in e.aliases)}
            if (label is None or label.lower() in names) and (status is None or e.status in status):
                out.append(e)
        return out

    def columns(self, names: tuple[str, ...]) -> tuple[list[str], dict[str, list[Any]]]:
        """The ids of the live entries, in iteration order, and those index columns of theirs (one
        conversion per column, no entry made): what a screen over every asset reads."""
        hidden = self.dropped | self.overlay.keys()
        keep = None if not hidden else [i for i, aid in enumerate(self._ids) if aid not in hidden]
        table = self.table if keep is None else self.table.take(pa.array(keep, pa.int64()))
        ids = self._ids if keep is None else [self._ids[i] for i in keep]
        cols = {name: table.column(name).to_pylist() for name in names}
        for e in self.overlay.values():
            ids = [*ids, e.id] if ids is self._ids else ids + [e.id]
            for name in names:
                cols[name].append(e.row[name])
        return list(ids), cols

    def rows_of(self, ids: list[str], names: tuple[str, ...]) -> dict[str, list[Any]]:
        """Those index columns of the entries ``ids`` (live ids, in that order), taken from the table at once
        and converted one column at a time, no entry made: what screening a label's assets reads."""
        at = [-1 if aid in self.overlay else self._row_of[aid] for aid in ids]
        taken = self.table.select(list(names)).take(pa.array([i for i in at if i >= 0], pa.int64()))
        cols = {name: taken.column(name).to_pylist() for name in names}
        if len(taken) == len(ids):
            return cols
        out: dict[str, list[Any]] = {name: [] for name in names}
        k = 0
        for aid, i in zip(ids, at):
            row = self.overlay[aid].current_row() if i < 0 else None
            for name in names:
                out[name].append(row[name] if row is not None else cols[name][k])
            k += i >= 0
        return out

    def with_changes(self, added: dict[str, IndexEntry], removed: set[str]) -> EntryMap:
        """The entries after a commit that added (or replaced) ``added`` and removed ``removed``."""
        overlay = {aid: e for aid, e in self.overlay.items() if aid not in removed and aid not in added}
        overlay.update(added)
        dropped = frozenset(self.dropped | {a for a in removed | added.keys() if a in self._row_of})
        out = EntryMap(self.table, self._loader, overlay=overlay, dropped=dropped, row_of=self._row_of)
        out._made, out._columns = self._made, self._columns
        return out

    def live_table(self) -> pa.Table:
        """The base table's rows still live (the overlay not included)."""
        if not self.dropped:
            return self.table
        keep = [i for i, aid in enumerate(self._ids) if aid not in self.dropped and aid not in self.overlay]
        return self.table.take(pa.array(keep, pa.int64()))
