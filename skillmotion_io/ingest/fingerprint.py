"""One clip, one asset: fingerprints of normalised trajectories, and merging duplicates on conversion.

Datasets ship one clip in several files (g1_moves has each of 12 clips as a Unitree CSV and as a
BeyondMimic NPZ, at 60 Hz with the NPZ one frame shorter). Conversion normalises every file to
the canonical rate, frame and floor, so two files of one clip become the same trajectory within
float rounding and resampling (measured on those 12 pairs: joints agree to 7.3e-5 rad, the root
to 1.9e-4 m, frame counts to one frame). Two assets are **duplicates** when they have the same
rate and joints, frame counts within :data:`MAX_FRAME_DIFF`, and over their common frames every
joint within :data:`JOINT_TOL_RAD` and the root within :data:`ROOT_TOL_M`: far below what tells
two takes of a motion apart, far above what conversion adds. File names play no part.

A fingerprint (kept in ``provenance.details.fingerprint``) holds the rate, the frame count and the
joint positions at a few fixed frames; it finds the candidates cheaply, and the full comparison
decides. :func:`add_deduplicated` adds converted assets to a library so that a duplicate becomes
another entry of the kept asset's ``provenance.also_from`` (SPEC.md section 5) instead of a second
asset; of duplicates converted in one job the asset with the smaller id is kept, so the result
does not depend on the order files finish in; an asset converted by an earlier job is never
renamed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from skillmotion_io.library.store import Library
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.model.trajectory import Trajectory

FINGERPRINT_VERSION = 1
JOINT_TOL_RAD = 1e-3
ROOT_TOL_M = 5e-3
MAX_FRAME_DIFF = 2
PROBE_FRAMES = (0, 8, 32, 128, 512, 2048, 8192)
DECIMALS = 5
ALIAS_LIMIT = 64


def _names_key(names: tuple[str, ...]) -> str:
    return hashlib.sha256("\n".join(names).encode()).hexdigest()[:16]


def fingerprint(traj: Trajectory) -> dict[str, Any]:
    """Rate, frame count, joint set and the joint positions at :data:`PROBE_FRAMES` (those every
    duplicate has: below ``frames - MAX_FRAME_DIFF``)."""
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    T = traj.num_frames
    probes = {str(i): np.round(q[i], DECIMALS).tolist() for i in PROBE_FRAMES if i < T - MAX_FRAME_DIFF}
    return {"version": FINGERPRINT_VERSION, "fps": float(traj.fps), "frames": T,
            "joints": _names_key(traj.joint_names), "probes": probes}


def may_match(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two fingerprints could belong to duplicates (the full comparison decides)."""
    if a.get("version") != b.get("version") or a["joints"] != b["joints"] or a["fps"] != b["fps"]:
        return False
    if abs(int(a["frames"]) - int(b["frames"])) > MAX_FRAME_DIFF:
        return False
    bound = JOINT_TOL_RAD + 10.0 ** -DECIMALS
    for key in a["probes"].keys() & b["probes"].keys():
        if np.abs(np.subtract(a["probes"][key], b["probes"][key])).max() > bound:
            return False
    return True


@dataclass(frozen=True)
class Match:
    max_joint_diff_rad: float
    max_root_diff_m: float
    frames_diff: int


def compare(a: Trajectory, b: Trajectory) -> Match | None:
    """The measured agreement of two duplicate trajectories, or None when they are not duplicates."""
    if a.fps != b.fps or a.joint_names != b.joint_names or abs(a.num_frames - b.num_frames) > MAX_FRAME_DIFF:
        return None
    n = min(a.num_frames, b.num_frames)
    dq = float(np.abs(np.asarray(a.joint_pos[:n], dtype=np.float64) - np.asarray(b.joint_pos[:n])).max())
    dp = float(np.abs(np.asarray(a.root_pos[:n], dtype=np.float64) - np.asarray(b.root_pos[:n])).max())
    if dq > JOINT_TOL_RAD or dp > ROOT_TOL_M:
        return None
    return Match(dq, dp, a.num_frames - b.num_frames)


def source_record(asset: SkillAsset, match: Match) -> dict[str, Any]:
    """What ``also_from`` keeps of a duplicate: its source file and how closely it agreed."""
    prov = asset.semantic.provenance
    record: dict[str, Any] = {"asset_id": asset.id, "converter": prov.converter,
                              "converter_version": prov.converter_version}
    for key in ("dataset", "original_file", "original_sha256", "licence", "source_fps"):
        value = getattr(prov, key)
        if value is not None:
            record[key] = value
    if prov.source_frame_range is not None:
        record["source_frame_range"] = list(prov.source_frame_range)
    record.update(num_frames=asset.trajectory.num_frames, max_joint_diff_rad=round(match.max_joint_diff_rad, 9),
                  max_root_diff_m=round(match.max_root_diff_m, 9))
    return record


def _same_source(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return a.get("original_file") == b.get("original_file") and a.get("original_sha256") == b.get("original_sha256")


def with_fingerprint(asset: SkillAsset) -> SkillAsset:
    prov = asset.semantic.provenance
    details = {**prov.details, "fingerprint": fingerprint(asset.trajectory)}
    return asset.replace(semantic=replace(asset.semantic, provenance=replace(prov, details=details)))


def merged(kept: SkillAsset, duplicate: SkillAsset, match: Match) -> SkillAsset | None:
    """``kept`` with ``duplicate``'s source (and the sources merged into it) in ``also_from``, and its
    label and aliases among the aliases; None when nothing new would be recorded."""
    prov = kept.semantic.provenance
    known = [dict(r) for r in prov.also_from]
    own = {"original_file": prov.original_file, "original_sha256": prov.original_sha256}
    incoming = [source_record(duplicate, match), *duplicate.semantic.provenance.also_from]
    new = [r for r in incoming if not _same_source(r, own) and not any(_same_source(r, k) for k in known)]
    if not new:
        return None
    sem = kept.semantic
    names = [sem.label, *sem.aliases]
    extra = [a for a in (duplicate.semantic.label, *duplicate.semantic.aliases)
             if len(a) <= ALIAS_LIMIT and a.lower() not in {n.lower() for n in names}]
    provenance = replace(prov, also_from=(*prov.also_from, *new))
    return kept.replace(semantic=replace(sem, aliases=tuple(dict.fromkeys((*sem.aliases, *extra))),
                                         provenance=provenance))


def duplicates_merged(entries: Mapping[str, Any]) -> int:
    """How many source files a library's assets hold beyond their own (``also_from`` entries)."""
    return sum(len(e.metadata["semantic"]["provenance"].get("also_from", ())) for e in entries.values())


class Deduplicator:
    """Adds converted assets to a library one batch at a time, merging duplicates (see the module).

    ``merges`` lists what was merged: the kept id, the duplicate's id and file, the agreement.
    """

    def __init__(self, lib: Library) -> None:
        self.lib = lib
        self.session: set[str] = set()  # ids this job added: one of them may give way to a smaller id
        self.merges: list[dict[str, Any]] = []
        self._fps: dict[str, dict[str, Any]] = {}

    def _fingerprint_of(self, asset_id: str) -> dict[str, Any] | None:
        if asset_id in self._fps:
            return self._fps[asset_id]
        entry = self.lib.entries[asset_id]
        fp = entry.metadata["semantic"]["provenance"].get("details", {}).get("fingerprint")
        if not isinstance(fp, dict) or fp.get("version") != FINGERPRINT_VERSION:
            fp = fingerprint(self.lib.get(asset_id).trajectory)  # an asset added before fingerprints
        self._fps[asset_id] = fp
        return fp

    def _keep_merged_sources(self, asset: SkillAsset) -> SkillAsset:
        """A file converted again under its id keeps the sources merged into its earlier version,
        as long as it is still the same clip."""
        entry = self.lib.entries.get(asset.id)
        if entry is None or asset.id in self.session or \
                not entry.metadata["semantic"]["provenance"].get("also_from"):
            return asset
        old = self.lib.get(asset.id)
        match = compare(old.trajectory, asset.trajectory)
        if match is None:
            return asset
        prov = asset.semantic.provenance
        kept = tuple(r for r in old.semantic.provenance.also_from
                     if not _same_source(r, {"original_file": prov.original_file,
                                             "original_sha256": prov.original_sha256}))
        return asset.replace(semantic=replace(asset.semantic, provenance=replace(prov, also_from=kept)))

    def add(self, assets: list[SkillAsset]) -> int:
        """Add ``assets`` (one commit, plus one for assets that gave way); returns how many were written."""
        staged: dict[str, SkillAsset] = {}
        replaced: dict[str, SkillAsset] = {}  # library assets given a new also_from entry
        drop: set[str] = set()  # library ids that gave way to a smaller id of this job
        by_frames: dict[int, list[str]] = {}
        for aid, entry in self.lib.entries.items():
            by_frames.setdefault(entry.length, []).append(aid)
        for asset in sorted(assets, key=lambda a: a.id):
            asset = self._keep_merged_sources(with_fingerprint(asset))
            fp = asset.semantic.provenance.details["fingerprint"]
            T = asset.trajectory.num_frames
            candidates = [aid for d in range(-MAX_FRAME_DIFF, MAX_FRAME_DIFF + 1) for aid in by_frames.get(T + d, ())
                          if aid not in drop and aid != asset.id]
            for aid in candidates:
                cand_fp = staged[aid].semantic.provenance.details["fingerprint"] if aid in staged \
                    else replaced[aid].semantic.provenance.details.get("fingerprint") if aid in replaced \
                    else self._fingerprint_of(aid)
                if cand_fp is None or not may_match(fp, cand_fp):
                    continue
                other = staged.get(aid) or replaced.get(aid) or self.lib.get(aid)
                match = compare(other.trajectory, asset.trajectory)
                if match is None:
                    continue
                if aid in self.session | staged.keys() and asset.id < aid:  # the smaller id of this job stays
                    swapped = Match(match.max_joint_diff_rad, match.max_root_diff_m, -match.frames_diff)
                    asset = merged(asset, other, swapped) or asset
                    self._record(asset, other, swapped)
                    if aid in staged:
                        del staged[aid]
                    else:
                        replaced.pop(aid, None)
                        drop.add(aid)
                    by_frames[other.trajectory.num_frames].remove(aid)
                    continue  # it may duplicate others too
                updated = merged(other, asset, match)
                if updated is not None:
                    (staged if aid in staged else replaced)[aid] = updated
                    self._record(other, asset, match)
                break
            else:
                staged[asset.id] = asset
                by_frames.setdefault(T, []).append(asset.id)
        written = self.lib.add_many([*staged.values(), *replaced.values()], replace=True)
        if drop:
            self.lib.remove(sorted(drop))
        self.session.update(staged)
        self.session.difference_update(drop)
        return written

    def _record(self, kept: SkillAsset, duplicate: SkillAsset, match: Match) -> None:
        self.merges.append({"id": kept.id, "duplicate": duplicate.id,
                            "source": duplicate.semantic.provenance.original_file,
                            "max_joint_diff_rad": match.max_joint_diff_rad, "max_root_diff_m": match.max_root_diff_m,
                            "frames_diff": match.frames_diff})
