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
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property, partial
from typing import Any

import orjson

from skillmotion_composer.clip import Clip
from skillmotion_composer.errors import CompositionError
from skillmotion_composer.vocabulary import Vocabulary
from skillmotion_io.library.boundary_profiles import ProfileRead, read_profiles
from skillmotion_io.library.store import IndexEntry, Library
from skillmotion_io.motion.standing import STANDING_LABEL

RUNNABLE = ("admitted", "repaired")  # quarantined assets are never returned to composition


SCREENED = ("fps", "num_frames", "content_sha256", "execution", "entry_candidates", "partition")  # what a clip reads


class IndexedMetadata(Mapping[str, Any]):
    """What a clip ranked from its boundary profile reads of its metadata, from its index row: id, label,
    trajectory (rate, frames, joint names, checksum), execution (parsed when first asked for); the
    boundary's entry candidates too. The rest (the boundary's exits and feasibility, provenance) is read
    from the full metadata document when first asked for, which only the clips a composition goes
    through need."""

    def __init__(self, lib: Library, aid: str, label: str, aliases: tuple[str, ...], row: Mapping[str, Any]) -> None:
        self._entry: Callable[[], IndexEntry] = partial(lib.entry, aid)
        self._row = row
        names = (lib.partitions[row["partition"]].shared or {}).get("joint_names")
        self._light: dict[str, Any] = {
            "id": aid, "semantic": {"label": label, "aliases": list(aliases)},
            "trajectory": {"fps": row["fps"], "num_frames": row["num_frames"], "content_sha256": row["content_sha256"],
                           "joint_names": names if names is not None else self._metadata["trajectory"]["joint_names"]},
            "boundary": _Boundary(self._entry, row["entry_candidates"] or [])}

    @property
    def _metadata(self) -> dict[str, Any]:
        return self._entry().metadata

    def __getitem__(self, key: str) -> Any:
        value = self._light.get(key)
        if value is None and key == "execution" and self._row.get("execution"):
            value = self._light[key] = orjson.loads(self._row["execution"])
        return value if value is not None else self._metadata[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._metadata)

    def __len__(self) -> int:
        return len(self._metadata)


class _Boundary(Mapping[str, Any]):
    """An entry's boundary: its entry candidates from the index, anything else from the metadata document."""

    def __init__(self, entry: Callable[[], IndexEntry], candidates: list[int]) -> None:
        self._entry, self._candidates = entry, candidates

    def _doc(self) -> dict[str, Any]:
        return self._entry().metadata["boundary"]

    def __getitem__(self, key: str) -> Any:
        if key == "entry":
            return _EntryCandidates(self._entry, self._candidates)
        return self._doc()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._doc())

    def __len__(self) -> int:
        return len(self._doc())


class _EntryCandidates(Mapping[str, Any]):
    def __init__(self, entry: Callable[[], IndexEntry], candidates: list[int]) -> None:
        self._entry, self._candidates = entry, candidates

    def _doc(self) -> dict[str, Any]:
        return self._entry().metadata["boundary"]["entry"]

    def __getitem__(self, key: str) -> Any:
        if key == "candidates":
            return list(self._candidates)
        return self._doc()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._doc())

    def __len__(self) -> int:
        return len(self._doc())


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
        """The admitted assets of ``labels`` (all when None) and the standing asset, screened from the index
        (:meth:`LibrarySkills.source`; keep ``lib`` open while composing)."""
        return LibrarySkills(lib, stand_label=stand_label).source(labels, embodiment=embodiment)


class LibrarySkills:
    """An open library serving many compositions: its index columns read once, and each label's assets
    screened (profiles read and checked, clips made) the first time a composition asks for the label, then
    kept, so a later composition reads only the labels and frames no earlier one did.

    The vocabulary and the embodiment come from the index (every admitted asset), so that
    ``source(set())`` reads no arrays and needs no standing asset. Clips read their frames from
    ``lib`` when they are spliced: keep it open while composing. A reader sees one snapshot,
    so what is kept stays true while the library is open.
    """

    def __init__(self, lib: Library, *, stand_label: str = STANDING_LABEL) -> None:
        self.lib, self.stand_label = lib, stand_label
        ids, cols = lib.entries.columns(("status", "label", "aliases", "embodiment"))
        self.entries: list[tuple[str, tuple[str, ...]]] = []  # (label, aliases) per admitted asset
        self._ids_of: dict[str, list[str]] = defaultdict(list)  # label -> its runnable assets, in index order
        self._embodiment_of: dict[str, str] = {}
        self._aliases_of: dict[str, tuple[str, ...]] = {}
        for aid, status, label, aliases, emb_of in zip(ids, cols["status"], cols["label"], cols["aliases"],
                                                       cols["embodiment"]):
            if status not in RUNNABLE:
                continue
            self._embodiment_of[aid] = emb_of
            if label == "composed":  # composed references are not skills to compose from
                continue
            self.entries.append((label, tuple(aliases or ())))
            self._aliases_of[aid] = tuple(aliases or ())
            self._ids_of[label].append(aid)
        self._screened: dict[tuple[str, str], tuple[list[Clip], ProfileRead]] = {}  # (label, embodiment) ->

    @cached_property
    def vocabulary(self) -> Vocabulary:
        """The planner's vocabulary: every admitted skill's label and aliases (an error saying what to do when
        the library holds no admitted assets)."""
        if not self._embodiment_of:
            raise self._empty()
        return Vocabulary.from_entries(self.entries)

    def _empty(self) -> CompositionError:
        return CompositionError("the library holds no admitted assets (convert motion files into it with "
                                "'skillmotion convert FILES -o LIB')", path=str(self.lib.path))

    def source(self, labels: set[str] | None = None, *, embodiment: str | None = None) -> SkillSource:
        """The admitted assets of ``labels`` (all when None) and the standing asset, screened from the index."""
        stand = self.stand_label
        wanted = {} if labels == set() else \
            {lab: ids for lab, ids in self._ids_of.items() if labels is None or lab in labels or lab == stand}
        of = self._embodiment_of
        # the embodiment most of the requested skills are for (of the whole library when none are requested)
        asked = [of[a] for lab, ids in wanted.items() if lab != stand for a in ids]
        counts = Counter(asked or list(of.values()))
        emb = embodiment or (counts.most_common(1)[0][0] if counts else None)
        if emb is None:
            raise self._empty()
        others: dict[str, set[str]] = defaultdict(set)
        for label, ids in wanted.items():
            others[label].update(of[a] for a in ids if of[a] != emb)  # cannot share a reference
        self._screen([lab for lab in wanted if (lab, emb) not in self._screened], emb)
        clips = {lab: self._screened[(lab, emb)][0] for lab in wanted if self._screened[(lab, emb)][0]}
        reads = [self._screened[(lab, emb)][1] for lab in wanted]
        unusable = ProfileRead(missing=[a for r in reads for a in r.missing], stale=[a for r in reads for a in r.stale],
                               damaged=[a for r in reads for a in r.damaged])
        stands = sorted(clips.get(stand, []), key=lambda c: c.id)
        note = unusable.note(self.lib.path)
        return SkillSource(clips=clips, standing=stands[0] if stands else None, embodiment=emb,
                           entries=list(self.entries), other_embodiments={k: v for k, v in others.items() if v},
                           notes=(note,) if note else ())

    def _screen(self, labels: list[str], emb: str) -> None:
        """Screen the assets of ``labels`` for ``emb`` at once: their profiles, their index rows, their clips."""
        if not labels:
            return
        lib = self.lib
        usable = {lab: [a for a in self._ids_of[lab] if self._embodiment_of[a] == emb] for lab in labels}
        screened = [a for ids in usable.values() for a in ids]
        with lib.resident():  # a clip each: kept out of the collector's way while the library is open
            self._make_clips(usable, screened, emb)

    def _make_clips(self, usable: dict[str, list[str]], screened: list[str], emb: str) -> None:
        lib = self.lib
        read = read_profiles(lib, screened)
        loaded = {a.id: Clip(a) for a in lib.get_many(read.unusable)}
        rows = lib.entries.rows_of(screened, SCREENED)
        k = 0
        for label, ids in usable.items():
            clips, mine = [], set(ids)
            for aid in ids:
                profile = read.profiles.get(aid)
                row = {name: rows[name][k] for name in SCREENED}
                k += 1
                clips.append(loaded[aid] if profile is None else Clip.indexed(
                    IndexedMetadata(lib, aid, label, self._aliases_of[aid], row), profile, partial(lib.get, aid)))
            part = ProfileRead(missing=[a for a in read.missing if a in mine], stale=[a for a in read.stale if a in mine],
                               damaged=[a for a in read.damaged if a in mine])
            self._screened[(label, emb)] = (clips, part)
