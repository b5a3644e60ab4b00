"""What a library offers the composer: admitted assets by label, and the standing bridge asset.

Candidates are screened from the index alone: each asset's boundary profile (the state at
its entry candidates, stored when it was added: ``skillmotion_io.library.profiles``) is all
that ranking it reads, so the profiles of every candidate are read at once and only the
clips that are spliced read their frames, on first use. An asset without a usable profile
(a library written before profiles, or one that changed since) is loaded instead, and the
source says so in a note.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from functools import partial

from composer.clip import Clip
from composer.errors import CompositionError
from skillmotion_io.library.profiles import read_profiles
from skillmotion_io.library.store import Library
from skillmotion_io.standing import STANDING_LABEL

RUNNABLE = ("admitted", "repaired")  # quarantined assets are never returned to composition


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
        entries, wanted = [], defaultdict(list)
        embodiment_of: dict[str, str] = {}
        for aid in lib.ids():
            e = lib.entry(aid)
            if e.status not in RUNNABLE:
                continue
            sem = e.metadata["semantic"]
            if sem["label"] != "composed":  # composed references are not skills to compose from
                entries.append((sem["label"], tuple(sem.get("aliases", ()))))
            embodiment_of[aid] = e.metadata["execution"]["embodiment"]
            if sem["label"] == "composed" or labels == set():
                continue
            if labels is None or sem["label"] in labels or sem["label"] == stand_label:
                wanted[sem["label"]].append(aid)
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
                    Clip.indexed(lib.entry(aid).metadata, profile, partial(lib.get, aid))
                clips.setdefault(label, []).append(clip)
        stands = sorted(clips.get(stand_label, []), key=lambda c: c.id)
        note = read.note(lib.path)
        return cls(clips=clips, standing=stands[0] if stands else None, embodiment=emb, entries=entries,
                   other_embodiments=dict(others), notes=(note,) if note else ())
