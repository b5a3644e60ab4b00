"""Loading an entry-point group where this distribution's registrations come first.

Converters and exporters are both registered in entry-point groups: this distribution's
``pyproject.toml`` lists the built-ins, and third-party packages may add their own. One rule
serves both: a name this distribution registers is never replaced by a plug-in's, a built-in
that fails to load raises (a broken install must be seen), and a plug-in that fails to load,
or is not of the expected kind, is left out (it must not take the built-ins down with it).
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points
from typing import Any

DISTRIBUTION = "skillmotion"


def is_own(ep: EntryPoint) -> bool:
    """Whether this distribution registered ``ep``."""
    dist = getattr(ep, "dist", None)
    return dist is not None and dist.name == DISTRIBUTION


def load_group(group: str, kind: type | None = None) -> dict[str, Any]:
    """The loaded objects of ``group`` by entry-point name, built-ins first, then plug-ins under other
    names; a plug-in whose object is not a subclass of ``kind`` (when given) is left out."""
    found: dict[str, Any] = {}
    for ep in sorted(entry_points(group=group), key=lambda ep: not is_own(ep)):
        if ep.name in found:
            continue
        if is_own(ep):
            found[ep.name] = ep.load()
            continue
        try:
            obj = ep.load()
        except Exception:  # a broken plug-in must not take the built-ins down with it
            continue
        if kind is not None and not (isinstance(obj, type) and issubclass(obj, kind)):
            continue
        found[ep.name] = obj
    return found
