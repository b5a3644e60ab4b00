"""What a library offers the composer: admitted assets by label, and the standing bridge asset.

Candidates are screened from the index alone: each asset's boundary profile (the state at
its entry candidates, stored when it was added: ``skillmotion_io.library.boundary_profiles``) is all
that ranking it reads, so the profiles of every candidate are read at once and only the
clips that are spliced read their frames, on first use. An asset without a usable profile
(a library written before profiles, or one that changed since) is loaded instead, and the
source says so in a note.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

import orjson

from skillmotion_composer.clip import Clip
from skillmotion_composer.errors import CompositionError
from skillmotion_io.library.boundary_profiles import read_profiles
from skillmotion_io.library.store import IndexEntry, Library
from skillmotion_io.standing import STANDING_LABEL

RUNNABLE = ("admitted", "repaired")  # quarantined assets are never returned to composition


class IndexedMetadata(Mapping[str, Any]):
    """What a clip ranked from its boundary profile reads of its metadata, from the index columns: id, label,
    trajectory (rate, frames, joint names, checksum), execution; the boundary's entry candidates too. The
    rest of the boundary (exits, feasibility) is read from the full metadata document when first asked for,
    which only the clips a composition goes through need."""

    def __init__(self, lib: Library, entry: IndexEntry) -> None:
        self._entry = entry
        part = lib.partitions[entry.partition]
        names = (part.shared or {}).get("joint_names")
        row = entry.row
        self._light: dict[str, Any] = {
            "id": entry.id, "semantic": {"label": entry.label, "aliases": list(entry.aliases)},
            "trajectory": {"fps": row["fps"], "num_frames": row["num_frames"], "content_sha256": row["content_sha256"],
                           "joint_names": names if names is not None else entry.metadata["trajectory"]["joint_names"]},
            "execution": orjson.loads(row["execution"]) if row.get("execution") else None,
            "boundary": _Boundary(entry)}

    def __getitem__(self, key: str) -> Any:
        value = self._light.get(key)
        return value if value is not None else self._entry.metadata[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entry.metadata)

    def __len__(self) -> int:
        return len(self._entry.metadata)


class _Boundary(Mapping[str, Any]):
    """An entry's boundary: its entry candidates from the index, anything else from the metadata document."""

    def __init__(self, entry: IndexEntry) -> None:
        self._entry = entry

    def __getitem__(self, key: str) -> Any:
        if key == "entry":
            return _EntryCandidates(self._entry)
        return self._entry.metadata["boundary"][key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entry.metadata["boundary"])

    def __len__(self) -> int:
        return len(self._entry.metadata["boundary"])


class _EntryCandidates(Mapping[str, Any]):
    def __init__(self, entry: IndexEntry) -> None:
        self._entry = entry

    def __getitem__(self, key: str) -> Any:
        if key == "candidates":
            return list(self._entry.entry_candidates)
        return self._entry.metadata["boundary"]["entry"][key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entry.metadata["boundary"]["entry"])

    def __len__(self) -> int:
        return len(self._entry.metadata["boundary"]["entry"])


@dataclass
class SkillSource:
    clips: dict[str, list[Clip]]  # label -> clips (aliases resolve to labels in the planner)
    standing: Clip | None
    embodiment: str
    entries: list[tuple[str, tuple[str, ...]]]  # (label, aliases) per admitted asset, for the vocabulary
    other_embodiments: dict[str, set[str]]  # label -> embodiments of assets left out
    notes: tuple[str, ...] = ()  # e.g. assets loaded because the index holds no usable profile for them

    def clips_for(self, label: str) -> list[Clip]:
        clips = self.clips.get(label, [])
        if not clips and label in self.other_embodiments:
            raise CompositionError(f"the assets labelled {label!r} are for {', '.join(sorted(self.other_embodiments[label]))}"
                                   f", not {self.embodiment}", field="embodiment")
        return clips

    @classmethod
    def from_library(cls, lib: Library, labels: set[str] | None = None, *, embodiment: str | None = None,
                     stand_label: str = STANDING_LABEL) -> SkillSource:
        """The admitted assets of ``labels`` (all when None) and the standing asset, screened from the index.

        The vocabulary and the embodiment come from the index (every admitted asset), so
        that ``labels=set()`` reads no arrays and needs no standing asset. Clips read their
        frames from ``lib`` when they are spliced: keep it open while composing.
        """
        ids, cols = lib.entries.columns(("status", "label", "aliases", "embodiment"))
        entries, wanted = [], defaultdict(list)
        embodiment_of: dict[str, str] = {}
        for aid, status, label, aliases, emb_of in zip(ids, cols["status"], cols["label"], cols["aliases"],
                                                       cols["embodiment"]):
            if status not in RUNNABLE:
                continue
            if label != "composed":  # composed references are not skills to compose from
                entries.append((label, tuple(aliases or ())))
            embodiment_of[aid] = emb_of
            if label == "composed" or labels == set():
                continue
            if labels is None or label in labels or label == stand_label:
                wanted[label].append(aid)
        clips: dict[str, list[Clip]] = {}
        others: dict[str, set[str]] = defaultdict(set)
        # the embodiment most of the requested skills are for (of the whole library when none are requested)
        asked = [embodiment_of[a] for lab, ids in wanted.items() if lab != stand_label for a in ids]
        counts = Counter(asked or list(embodiment_of.values()))
        emb = embodiment or (counts.most_common(1)[0][0] if counts else None)
        if emb is None:
            raise CompositionError("the library holds no admitted assets (convert motion files into it with "
                                   "'skillmotion convert FILES -o LIB')", path=str(lib.path))
        for label, ids in wanted.items():
            for aid in ids:
                if embodiment_of[aid] != emb:
                    others[label].add(embodiment_of[aid])  # cannot share a reference
        usable = {label: [a for a in ids if embodiment_of[a] == emb] for label, ids in wanted.items()}
        read = read_profiles(lib, [a for ids in usable.values() for a in ids])
        loaded = {a.id: Clip(a) for a in lib.get_many(read.unusable)}
        for label, ids in usable.items():
            for aid in ids:
                profile = read.profiles.get(aid)
                clip = loaded[aid] if profile is None else \
                    Clip.indexed(IndexedMetadata(lib, lib.entry(aid)), profile, partial(lib.get, aid))
                clips.setdefault(label, []).append(clip)
        stands = sorted(clips.get(stand_label, []), key=lambda c: c.id)
        note = read.note(lib.path)
        return cls(clips=clips, standing=stands[0] if stands else None, embodiment=emb, entries=entries,
                   other_embodiments=dict(others), notes=(note,) if note else ())
