"""The output policy every command follows, checked before any work is done.

- Existing user data (a file, a folder, a sidecar) is never replaced or deleted without ``--force``.
- An output is never inside a library folder (unless it is that library), never one of the inputs or
  inside one, and never inside another output of the same command.
- An output that cannot be written is refused up front with a coded error naming it, instead of a
  permission error about a temporary file after minutes of work.
- Stray files are kept out of the working directory: MuJoCo's error log goes to a temporary folder.

Codes (SPEC.md section 15): SKM002 an output exists (pass --force), SKM003 an output cannot be
written there (permission, a file in the way, inside a library or an input). Both exit 2.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from skillmotion_io.core.errors import UsageError
from skillmotion_io.library.store import is_library

CODE_OUTPUT_EXISTS = "SKM002"
CODE_CANNOT_WRITE = "SKM003"


def enclosing_library(path: Path) -> Path | None:
    """The library folder ``path`` lies inside (not ``path`` itself), if any."""
    for parent in path.resolve().parents:
        if is_library(parent):
            return parent
    return None


def _inside(path: Path, other: Path) -> bool:
    a, b = path.resolve(), other.resolve()
    return a == b or b in a.parents


def outside_library(text: str) -> Path:
    """An argparse type for an output that must not lie inside a library folder (a new library, a report)."""
    import argparse

    path = Path(text)
    lib = enclosing_library(path)
    if lib is not None:
        raise argparse.ArgumentTypeError(f"{text} is inside the library {lib}; write "
                                         "outputs outside library folders")
    return path


def cannot_write(path: Path | str, reason: str, option: str | None = None) -> UsageError:
    return UsageError(f"cannot write here: {reason}", code=CODE_CANNOT_WRITE, path=path, field=option)


def check_writable(path: Path, option: str | None = None) -> None:
    """``path`` can be created or replaced: its nearest existing ancestor is a writable folder."""
    parent = path.parent if str(path.parent) else Path(".")
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise cannot_write(path, f"{parent} is a file, not a folder", option)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise cannot_write(path, f"permission denied in {parent}", option)
    if path.exists() and not os.access(path, os.W_OK):
        raise cannot_write(path, "permission denied", option)


def check_output(path: Path, *, force: bool = False, option: str = "-o", kind: str = "file",
                 inputs: Iterable[Path | str] = (), others: Iterable[Path] = (),
                 library_ok: bool = False) -> Path:
    """Refuse ``path`` as an output unless it is safe to write; returns it.

    ``kind`` is 'file' (replaced whole), 'folder' (an asset folder such as .skm.zarr, replaced whole),
    'directory' (a folder files are written into; it may exist) or 'library' (appended to when it is
    one). ``library_ok`` allows a file inside a library folder (a library's own report).
    """
    if not library_ok:
        lib = enclosing_library(path)
        if lib is not None:
            raise cannot_write(path, f"it is inside the library {lib}; write outputs outside library folders",
                               option)
    for src in inputs:
        src = Path(src)
        if src.exists() and (_inside(path, src) or _inside(src, path)):
            raise cannot_write(path, f"it is (or holds, or lies inside) the input {src}", option)
    for other in others:
        if _inside(path, other) or _inside(other, path):
            raise cannot_write(path, f"it is (or lies inside) the output {other}", option)
    if path.exists() or path.is_symlink():
        _check_existing(path, force=force, option=option, kind=kind)
    check_writable(path, option)
    return path


def _check_existing(path: Path, *, force: bool, option: str, kind: str) -> None:
    if kind == "library":
        if not is_library(path) and path.is_dir() and any(path.iterdir()):
            raise cannot_write(path, "a folder that is not a library and not empty", option)
        if not path.is_dir():
            raise cannot_write(path, "a file is in the way of the library folder", option)
        return
    if kind == "directory":
        if not path.is_dir():
            raise cannot_write(path, "a file is in the way (several outputs go into a folder)", option)
        return
    if kind == "file" and path.is_dir():
        raise cannot_write(path, "it is a folder; name a file", option)
    if kind == "folder" and path.is_file():
        if not force:
            raise UsageError("exists (a file); pass --force to replace it", code=CODE_OUTPUT_EXISTS, path=path,
                             field=option)
        return
    if not force:
        raise UsageError("exists; pass --force to replace it", code=CODE_OUTPUT_EXISTS, path=path, field=option)


def refuse_existing(paths: Iterable[Path], *, force: bool, option: str = "-o") -> None:
    """Each of ``paths`` (files a command is about to write) is absent, or ``force`` allows replacing it."""
    for p in paths:
        if p.is_dir():
            raise cannot_write(p, "a folder is in the way of this file", option)
        if p.exists() and not force:
            raise UsageError("exists; pass --force to replace it", code=CODE_OUTPUT_EXISTS, path=p, field=option)


MUJOCO_LOG = Path(tempfile.gettempdir()) / "skillmotion-mujoco.log"
_warned: list[str] = []


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warnings go to a log under the temporary folder (not MUJOCO_LOG.TXT in the working directory,
    not stdout, where they would break a --json document); the first one is also said on stderr."""
    try:
        with open(MUJOCO_LOG, "a", encoding="utf-8") as fh:
            fh.write(f"WARNING: {message}\n")
    except OSError:
        pass
    if not _warned:
        _warned.append(message)
        sys.stderr.write(f"skillmotion: MuJoCo warning: {message} (further warnings go to {MUJOCO_LOG})\n")


class _MujocoHook(importlib.abc.MetaPathFinder):
    """Installs the warning handler as soon as ``mujoco`` is imported (it is too slow to import up front)."""

    def find_spec(self, name: str, path: Any, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if name != "mujoco":
            return None
        sys.meta_path.remove(self)
        try:
            spec = importlib.util.find_spec(name)
        finally:
            sys.meta_path.insert(0, self)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        original = loader.exec_module

        def exec_module(module: Any) -> None:
            original(module)
            module.set_mju_user_warning(_mujoco_warning)

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def redirect_mujoco_log() -> None:
    """Route MuJoCo's warnings away from MUJOCO_LOG.TXT in the working directory, now or when it is imported."""
    if "mujoco" in sys.modules:
        sys.modules["mujoco"].set_mju_user_warning(_mujoco_warning)
    elif not any(isinstance(f, _MujocoHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _MujocoHook())
