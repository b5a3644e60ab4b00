"""Boundary profiles: each asset's candidate profile, stored in the library when the asset is added.

A composer screens every asset of a label as a successor. Reading their frames to do so
cost seconds for a few thousand assets, though the ranking reads only the state at each
entry candidate (:class:`~skillmotion_io.motion.motion_state.CandidateProfile`). Those states
are stored per partition as one float64 array, so that the profiles of every asset are one
read (SPEC.md section 8.3):

    LIB.skm-lib/parts/<pid>/profiles[-<g>]   (rows, W) float64: one row per entry candidate

``index.json`` names the array, its committed row count and its columns in the partition's
``profiles``, and each profiled asset's rows in its ``profile`` record, with the checksum of
the arrays they were computed from and the checksum of the rows themselves. A record whose
content checksum differs from the asset's (the asset changed) is stale; rows whose checksum
or frames do not match are damaged: readers then load that asset's frames instead.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import zarr

from skillmotion_io.library.entries import EntryMap
from skillmotion_io.library.index import IndexEntry, Partition, ProfileArray, ProfileRecord
from skillmotion_io.model import SkillAsset
from skillmotion_io.motion.motion_state import CandidateProfile, candidate_profile

__all__ = ["ProfileArray", "ProfileRecord", "ProfileStore", "append_profiles", "read_profiles"]

CHUNK_ROWS = 1024  # appending one asset rewrites its chunk: 4,096 rows cost ~20 ms CPU a commit, 1,024 ~7
SPAN_ROWS = 32 * CHUNK_ROWS  # rows per read of many (~26 MB): the whole of 100,000 assets' rows at once was 1.8x slower
DTYPE = np.dtype("<f8")


def profile_columns(n_joints: int) -> dict[str, tuple[int, int]]:
    """Column layout of a partition's profile rows (``name -> [start, stop)``)."""
    widths = (("frame", 1), ("joint_pos", n_joints), ("joint_vel", n_joints), ("joint_acc", n_joints),
              ("root_height", 1), ("root_lin_vel_heading", 3), ("contacts", 2), ("contact_confidence", 2),
              ("root_vertical_vel", 1), ("root_speed", 1), ("mean_joint_speed", 1), ("speed_p95", 2))
    out, start = {}, 0
    for name, width in widths:
        out[name] = (start, start + width)
        start += width
    return out


_FIELDS = {"frame": "frames", "joint_pos": "q", "joint_vel": "qd", "joint_acc": "qdd", "root_height": "height",
           "root_lin_vel_heading": "v_heading", "contacts": "contacts", "contact_confidence": "confidence",
           "root_vertical_vel": "vertical", "root_speed": "root_speed", "mean_joint_speed": "joint_speed"}


def to_rows(p: CandidateProfile, columns: dict[str, tuple[int, int]]) -> np.ndarray:
    rows = np.empty((len(p.frames), max(stop for _, stop in columns.values())), dtype=DTYPE)
    for name, (start, stop) in columns.items():
        if name == "speed_p95":  # the asset's, on each of its rows
            rows[:, start:stop] = p.speed_p95[None, :]
        else:
            rows[:, start:stop] = np.asarray(getattr(p, _FIELDS[name]), dtype=np.float64).reshape(len(p.frames), -1)
    return rows


def field_views(rows: np.ndarray, columns: dict[str, tuple[int, int]]) -> dict[str, np.ndarray]:
    """Each profile field over ``rows`` (views; the frames as integers), for :func:`profile_at` to cut per asset:
    one split of a read span serves every asset in it."""
    views = {attr: rows[:, columns[name][0]] if columns[name][1] - columns[name][0] == 1
             else rows[:, columns[name][0]:columns[name][1]] for name, attr in _FIELDS.items()}
    views["frames"] = views["frames"].astype(np.int64)
    start, stop = columns["speed_p95"]
    views["speed_p95"] = rows[:, start:stop]
    return views


def profile_at(views: dict[str, np.ndarray], a: int, b: int) -> CandidateProfile:
    """The candidate profile of rows ``a:b`` of :func:`field_views` (no copies)."""
    return CandidateProfile(**{attr: views[attr][a:b] for attr in _FIELDS.values()},
                            speed_p95=views["speed_p95"][a] if b > a else np.zeros(2))


def from_rows(rows: np.ndarray, columns: dict[str, tuple[int, int]]) -> CandidateProfile:
    """A candidate profile viewing ``rows`` (no copies)."""
    return profile_at(field_views(rows, columns), 0, len(rows))


def rows_sha256(rows: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(rows, dtype=DTYPE).data).hexdigest()


def profile_of(asset: SkillAsset) -> CandidateProfile:
    """The candidate profile of an asset: the state at each of its entry candidates."""
    return candidate_profile(asset.trajectory, asset.boundary.entry.candidates)


class ProfileStore(Protocol):
    """What profile reading and writing needs of a library: its entries, partitions and arrays."""

    @property
    def entries(self) -> EntryMap: ...

    @property
    def partitions(self) -> dict[str, Partition]: ...

    def entry(self, asset_id: str) -> IndexEntry: ...

    def open_rows(self, path: str, *, write: bool = False) -> zarr.Array: ...

    def create_rows(self, path: str, shape: tuple[int, int], dtype: np.dtype, chunk_rows: int) -> zarr.Array: ...


def default_profile_path(pid: str) -> str:
    return f"parts/{pid}/profiles"


def write_rows(lib: ProfileStore, path: str, start: int, block: np.ndarray, *, fresh: bool) -> None:
    """Write ``block`` at row ``start`` of the profile array ``path`` (created anew when ``fresh``)."""
    width = block.shape[1]
    if fresh:
        arr = lib.create_rows(path, (start + len(block), width), DTYPE, CHUNK_ROWS)
    else:
        arr = lib.open_rows(path, write=True)
        if arr.shape[0] < start + len(block):
            arr.resize((start + len(block), width))
    if len(block):
        arr[start:start + len(block)] = block


def append_profiles(lib: ProfileStore, pid: str, assets: list[SkillAsset], current: ProfileArray | None
                    ) -> tuple[ProfileArray, dict[str, ProfileRecord]]:
    """Compute the assets' profiles and append them to the partition's profile rows (uncommitted)."""
    n_joints = assets[0].trajectory.num_joints
    columns = current.columns if current is not None else profile_columns(n_joints)
    blocks = [to_rows(profile_of(a), columns) for a in assets]
    start = current.num_rows if current is not None else 0
    path = current.array if current is not None else default_profile_path(pid)
    write_rows(lib, path, start, np.concatenate(blocks), fresh=current is None)
    records, offset = {}, start
    for asset, block in zip(assets, blocks):
        records[asset.id] = ProfileRecord(offset=offset, count=len(block),
                                          content_sha256=asset.trajectory.content_sha256(), sha256=rows_sha256(block))
        offset += len(block)
    return ProfileArray(array=path, num_rows=offset, columns=columns), records


@dataclass
class ProfileRead:
    """The profiles read for some assets, and the assets that have none to trust."""

    profiles: dict[str, CandidateProfile] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)  # no profile recorded (written before profiles existed)
    stale: list[str] = field(default_factory=list)  # the asset changed since its profile was computed
    damaged: list[str] = field(default_factory=list)  # rows unreadable, or not what the record says

    @property
    def unusable(self) -> list[str]:
        return self.missing + self.stale + self.damaged

    def note(self, library: object) -> str | None:
        """One line for a reader that loaded frames instead, suggesting the fix."""
        if not self.unusable:
            return None
        why = ", ".join(f"{len(ids)} {name}" for name, ids in (("missing", self.missing), ("stale", self.stale),
                                                               ("damaged", self.damaged)) if ids)
        return (f"{len(self.unusable)} assets have no usable boundary profile ({why}): their clips were loaded "
                f"instead; 'skillmotion library reindex {library}' stores them")


PROFILE_FIELDS = ("partition", "content_sha256", "entry_candidates", "profile_offset", "profile_count",
                  "profile_content_sha256", "profile_sha256")


def read_profiles(lib: ProfileStore, ids: Iterable[str]) -> ProfileRead:
    """The verified profiles of ``ids``: their index columns taken at once, one read of the spans of each
    partition's profile rows that hold them, and each asset's rows checked against its record (its content
    checksum, its rows' checksum, its entry candidates) before a profile views them."""
    ids = list(ids)
    for aid in ids:
        if aid not in lib.entries:
            lib.entry(aid)  # SKM602, naming it
    out = ProfileRead()
    cols = lib.entries.rows_of(ids, PROFILE_FIELDS)
    by_part: dict[str, list[int]] = {}
    for k, (aid, pid, offset) in enumerate(zip(ids, cols["partition"], cols["profile_offset"])):
        if offset is None or lib.partitions[pid].profiles is None:
            out.missing.append(aid)
        else:
            by_part.setdefault(pid, []).append(k)
    for pid, ks in by_part.items():
        arr = lib.partitions[pid].profiles
        assert arr is not None
        width = max(stop for _, stop in arr.columns.values())
        offsets = np.array([cols["profile_offset"][k] for k in ks], dtype=np.int64)
        counts = np.array([cols["profile_count"][k] for k in ks], dtype=np.int64)
        try:
            spans, where = _read_spans(lib.open_rows(arr.array), offsets, counts, arr.num_rows, width)
        except Exception:  # a missing or damaged array: every asset it holds is read from its frames
            out.damaged.extend(ids[k] for k in ks)
            continue
        views = [field_views(span, arr.columns) for span in spans]
        for k, (si, a, b) in zip(ks, where):
            aid = ids[k]
            if cols["profile_content_sha256"][k] != cols["content_sha256"][k]:
                out.stale.append(aid)
            elif b - a != cols["profile_count"][k] or rows_sha256(spans[si][a:b]) != cols["profile_sha256"][k]:
                out.damaged.append(aid)
            elif views[si]["frames"][a:b].tolist() != (cols["entry_candidates"][k] or []):
                out.stale.append(aid)
            else:
                out.profiles[aid] = profile_at(views[si], a, b)
    return out


def _read_spans(array: zarr.Array, offsets: np.ndarray, counts: np.ndarray, num_rows: int, width: int
                ) -> tuple[list[np.ndarray], list[tuple[int, int, int]]]:
    """The rows of each record (``offsets[i]``, ``counts[i]`` rows; cut at ``num_rows``), reading only the
    spans that hold them (gaps under a chunk are read through; a span ends after ``SPAN_ROWS`` rows, since Zarr
    reads many moderate spans faster than one of hundreds of megabytes): screening a few labels of a large
    library reads their rows, not the whole array. Returns the spans read and, per record, its span and rows
    in it."""
    if array.shape[1] != width or array.shape[0] < num_rows:
        raise ValueError(f"shape {array.shape}")
    order = np.argsort(offsets, kind="stable")
    ends = np.minimum(offsets + counts, num_rows)
    spans: list[np.ndarray] = []
    where: list[tuple[int, int, int]] = [(0, 0, 0)] * len(offsets)
    start = 0
    while start < len(order):
        lo, hi, stop = int(offsets[order[start]]), int(ends[order[start]]), start + 1
        while stop < len(order) and offsets[order[stop]] - hi < CHUNK_ROWS and hi - lo < SPAN_ROWS:
            hi = max(hi, int(ends[order[stop]]))
            stop += 1
        spans.append(np.ascontiguousarray(array[lo:hi], dtype=DTYPE))
        for i in order[start:stop]:
            a = int(offsets[i]) - lo
            where[i] = (len(spans) - 1, a, max(a, int(ends[i]) - lo))
        start = stop
    return spans, where
