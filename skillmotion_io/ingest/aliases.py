"""A user's alias file: their own labels and aliases on top of those guessed from file names.

JSON, two optional tables::

    {"labels":  {"*Salsa*": "dance", "0807_yanjie_walk_*": "walk"},
     "aliases": {"dance": ["boogie"], "walk": ["stroll", "amble"]}}

``labels`` maps a file-name glob (matched against the source file's name and stem)
to the label its clips get; the guessed label stays as an alias. ``aliases`` adds
aliases to every asset with that label. The first matching glob wins.
"""

from __future__ import annotations

import fnmatch
import json
import re
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

from skillmotion_io.core.errors import UsageError
from skillmotion_io.model import SkillAsset

LABEL_RE = re.compile(r"^[a-z0-9][a-z0-9 _-]{0,63}$")  # the spec's label pattern


@dataclass(frozen=True)
class AliasFile:
    path: str
    labels: tuple[tuple[str, str], ...]  # (glob, label), in file order
    aliases: dict[str, tuple[str, ...]]

    @classmethod
    def load(cls, path: str | Path) -> AliasFile:
        try:
            doc = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise UsageError(f"cannot read the alias file: {exc}", path=str(path)) from None
        if not isinstance(doc, dict) or set(doc) - {"labels", "aliases"}:
            raise UsageError("an alias file is an object with 'labels' and/or 'aliases'", path=str(path))
        labels = doc.get("labels", {})
        aliases = doc.get("aliases", {})
        if not isinstance(labels, dict) or not isinstance(aliases, dict):
            raise UsageError("'labels' and 'aliases' must be objects", path=str(path))
        for where, value in [*((f"labels/{k}", v) for k, v in labels.items()),
                             *((f"aliases/{k}/{i}", a) for k, vs in aliases.items()
                               for i, a in enumerate(vs if isinstance(vs, list) else [vs]))]:
            if not isinstance(value, str) or not LABEL_RE.match(value):
                raise UsageError(f"{value!r} is not a valid label (lowercase letters, digits, spaces, _ and -, "
                                 "at most 64)", path=str(path), field=where)
        return cls(str(path), tuple(labels.items()),
                   {k.lower(): tuple(v if isinstance(v, list) else [v]) for k, v in aliases.items()})

    def apply(self, asset: SkillAsset, source: Path) -> SkillAsset:
        sem = asset.semantic
        label, aliases = sem.label, list(sem.aliases)
        for pattern, new in self.labels:
            if fnmatch.fnmatch(source.name, pattern) or fnmatch.fnmatch(source.stem, pattern):
                if new != label:
                    aliases.insert(0, label)
                    label = new
                break
        aliases += self.aliases.get(label, ())
        aliases = [a for a in dict.fromkeys(aliases) if a != label]
        if (label, tuple(aliases)) == (sem.label, sem.aliases):
            return asset
        return asset.replace(semantic=replace(sem, label=label, aliases=tuple(aliases)))


@lru_cache(maxsize=4)
def load_alias_file(path: str) -> AliasFile:
    return AliasFile.load(path)
