"""What a library offers the composer: admitted assets by label, and the standing bridge asset."""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass

from composer.clip import Clip
from composer.errors import CompositionError
from skillmotion_io.library.store import Library

RUNNABLE = ("admitted", "repaired")  # quarantined assets are never returned to composition


@dataclass
class SkillSource:
    clips: dict[str, list[Clip]]  # label -> clips (aliases resolve to labels in the planner)
    standing: Clip | None
    embodiment: str
    entries: list[tuple[str, tuple[str, ...]]]  # (label, aliases) per admitted asset, for the vocabulary
    other_embodiments: dict[str, set[str]]  # label -> embodiments of assets left out

    def clips_for(self, label: str) -> list[Clip]:
        clips = self.clips.get(label, [])
        if not clips and label in self.other_embodiments:
            raise CompositionError(f"the assets labelled {label!r} are for {', '.join(sorted(self.other_embodiments[label]))}"
                                   f", not {self.embodiment}", field="embodiment")
        return clips

    @classmethod
    def from_library(cls, lib: Library, labels: set[str] | None = None, *, embodiment: str | None = None,
                     stand_label: str = "stand") -> SkillSource:
        """Load the admitted assets of ``labels`` (all when None) and the standing asset.

        The vocabulary and the embodiment come from the index (every admitted asset), so
        that ``labels=set()`` reads no arrays and needs no standing asset.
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
            if sem["label"] == "composed":
                continue
            if labels is None or sem["label"] in labels or sem["label"] == stand_label:
                wanted[sem["label"]].append(aid)
        clips: dict[str, list[Clip]] = {}
        others: dict[str, set[str]] = defaultdict(set)
        # the embodiment most of the requested skills are for (of the whole library when none are requested)
        asked = [embodiment_of[a] for lab, ids in wanted.items() if lab != stand_label for a in ids]
        counts = Counter(asked or list(embodiment_of.values()))
        emb = embodiment or (counts.most_common(1)[0][0] if counts else None)
        for label, ids in wanted.items():
            for asset in lib.get_many(ids):
                emb = emb or asset.execution.embodiment
                if asset.execution.embodiment != emb:
                    others[label].add(asset.execution.embodiment)  # cannot share a reference
                    continue
                clips.setdefault(label, []).append(Clip(asset))
        stands = sorted(clips.get(stand_label, []), key=lambda c: c.id)
        if emb is None:
            raise CompositionError("the library holds no admitted assets (convert motion files into it with "
                                   "'skillmotion convert FILES -o LIB')", path=str(lib.path))
        return cls(clips=clips, standing=stands[0] if stands else None, embodiment=emb, entries=entries,
                   other_embodiments=dict(others))
