from __future__ import annotations

import json
from pathlib import Path

from skillmotion_spec import CONFORMANCE_DIR


def vectors(kind: str) -> list[tuple[Path, list[str]]]:
    d = CONFORMANCE_DIR / kind
    out = []
    for expected in sorted(d.glob("*.expected.json")):
        vector = d / expected.name.removesuffix(".expected.json")
        out.append((vector, json.loads(expected.read_text())))
    return out
