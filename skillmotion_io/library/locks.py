"""The locks a library's users hold: readers share its directory, compaction deletes arrays only without them.

Writers serialise on ``LIB/.lock`` (an exclusive ``flock``, :class:`~skillmotion_io.library.store.Library`); a copy holds
them off with a shared one (:func:`writers_held_off`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path


def reader_lock(path: Path) -> int | None:
    """A shared lock on the library's directory, held while a reader has it open.

    Compaction deletes superseded arrays only when it can take this lock exclusively, so a
    reader holding an index from before a compaction never finds its arrays gone (Zarr would
    read a deleted chunk as fill values). A directory needs no write access to be locked.
    """
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
    except OSError:  # a file system without flock: no protection, as before
        os.close(fd)
        return None
    return fd


@contextlib.contextmanager
def no_readers(path: Path) -> Iterator[bool]:
    """Whether no reader holds the library open; while True, none can open it (they wait)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)


@contextlib.contextmanager
def writers_held_off(path: Path) -> Iterator[None]:
    """A shared hold on the library's writer lock (``LIB/.lock``): writers wait, so nothing in the library is
    written to meanwhile (a copy of it is whole)."""
    lock = path / ".lock"
    if not lock.is_file():
        yield
        return
    with open(lock) as fh:
        fcntl.flock(fh, fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
