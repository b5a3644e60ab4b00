"""Atomic writes: a reader sees the old file or the new one, never half of either.

Everything is written under a temporary sibling name and renamed into place, so a
crash (or a full disk) leaves at most a stray ``.tmp-*`` entry, which readers ignore.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _tmp_sibling(path: Path, *, directory: bool) -> Path:
    """A temporary sibling with the permissions a plain ``open``/``mkdir`` would give (mkstemp and
    mkdtemp make them owner-only, which would leave a shared library unreadable to others)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    prefix = f".{path.name}.tmp-"
    if directory:
        tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=path.parent))
        tmp.chmod(0o777 & ~_umask())
        return tmp
    fd, name = tempfile.mkstemp(prefix=prefix, dir=path.parent)
    os.close(fd)
    os.chmod(name, 0o666 & ~_umask())
    return Path(name)


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_file(path: str | Path, *, fsync: bool = False) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` in one rename."""
    target = Path(path)
    tmp = _tmp_sibling(target, directory=False)
    try:
        yield tmp
        if fsync:
            _fsync_file(tmp)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | Path, data: bytes, *, fsync: bool = False) -> None:
    with atomic_file(path, fsync=fsync) as tmp:
        tmp.write_bytes(data)


@contextlib.contextmanager
def atomic_directory(path: str | Path) -> Iterator[Path]:
    """Yield a temporary directory; on success it takes the place of ``path``.

    A directory cannot be swapped in one rename when the target exists, so the old
    one is first renamed aside and removed only after the new one is in place.
    """
    target = Path(path)
    tmp = _tmp_sibling(target, directory=True)
    try:
        yield tmp
        if target.exists():
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def zip_directory_atomic(src_dir: Path, path: str | Path) -> None:
    """Pack ``src_dir`` into an uncompressed zip at ``path`` with fixed timestamps.

    Stored (not deflated) members keep Zarr chunk reads cheap; sorted names and the
    1980 epoch make the bytes reproducible.
    """
    with atomic_file(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as zf:
            for file in sorted(p for p in src_dir.rglob("*") if p.is_file()):
                info = zipfile.ZipInfo(file.relative_to(src_dir).as_posix(), date_time=ZIP_EPOCH)
                info.external_attr = 0o644 << 16
                zf.writestr(info, file.read_bytes())
