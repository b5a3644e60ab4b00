"""The lock file as data: what requirements/lock.txt pins, and where the installed environment departs from it.

Used by the lock's own tests (tests/test_lock.py) and by the golden-figure marker (tests/conftest.py): figures
measured under the locked versions hold for those versions only.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

from packaging.utils import canonicalize_name

from skillmotion_io.environment_stamp import STAMPED_DISTRIBUTIONS, installed_version

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "requirements" / "lock.txt"
# the distributions whose versions decide recorded figures: those every result's stamp names
FIGURE_DISTRIBUTIONS = STAMPED_DISTRIBUTIONS
installed = installed_version

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


@cache
def pins() -> dict[str, str]:
    """Canonical distribution name -> the locked version."""
    out = {}
    for line in LOCK.read_text().splitlines():
        m = _PIN.match(line)
        if m:
            out[canonicalize_name(m.group(1))] = m.group(2)
    return out


def drift(dists: tuple[str, ...] = FIGURE_DISTRIBUTIONS) -> list[str]:
    """'name locked -> installed' for each of ``dists`` installed at another version than the lock's."""
    locked = pins()
    out = []
    for d in dists:
        want, have = locked.get(canonicalize_name(d)), installed(d)
        if want is not None and have is not None and want != have:
            out.append(f"{d} {want} -> {have}")
    return out
