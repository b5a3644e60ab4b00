"""Keeping an open library's parsed index out of the cyclic garbage collector's way.

The index of a 3,000-asset library parses into millions of Python objects (every
asset's metadata) that live as long as the library is open and hold no reference cycles.
Left in the collector's generations, they are traversed again by every collection that
follows: measured at about half the time of opening such a library and composing from it.
While any library is open, the objects present when its index was parsed are moved to the
collector's permanent generation (``gc.freeze``); when the last one closes they go back
(``gc.unfreeze``), so nothing that became garbage meanwhile is kept for good.
"""

from __future__ import annotations

import contextlib
import gc
import threading
from collections.abc import Iterator

_lock = threading.Lock()
_open = 0


@contextlib.contextmanager
def parsing() -> Iterator[None]:
    """Parse inside this block: no collection runs during it, and what it made is frozen afterwards."""
    global _open
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        with _lock:
            gc.freeze()
            _open += 1
        if was:
            gc.enable()


def released() -> None:
    """A library that parsed its index inside :func:`parsing` is closed."""
    global _open
    with _lock:
        _open = max(_open - 1, 0)
        if _open == 0:
            gc.unfreeze()
