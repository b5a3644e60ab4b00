"""Shared by the CLI robustness tests: a small real library, digests of trees, running the CLI."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from skillmotion_io.cli.main import main

CLIPS = ("gmt/motions/squat.pkl", "gmt/motions/walk_stand.pkl", "gmt/motions/basic_walk.pkl")  # 1173 frames: 
# more than two chunks of rows, so that some chunk holds one asset's rows alone
EXIT_CODES = {0, 1, 2, 130}  # SPEC.md section 15


def build_library(shared_motions: Path, where: Path) -> Path:
    """Two real clips converted, with the standing asset: what compose and run need."""
    lib = where / "lib.skm-lib"
    assert main(["convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib)]) == 0
    assert main(["library", "add-standing", str(lib)]) == 0
    return lib


def digest(path: Path) -> str:
    """SHA-256 over every file's relative name and bytes under ``path`` (a file: its bytes)."""
    h = hashlib.sha256()
    if path.is_file():
        h.update(path.read_bytes())
        return h.hexdigest()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(path)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def call(capsys: Any, *argv: str) -> tuple[int, str, str]:
    """``skillmotion ARGV`` in process: exit code (argparse's SystemExit included), stdout, stderr."""
    capsys.readouterr()
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def json_document(out: str) -> Any:
    """stdout as exactly one JSON document (raises when it is none, or more than one)."""
    return json.loads(out)


def run_command(*argv: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    """The installed command in a child process (for signals and the working directory)."""
    exe = Path(sys.executable).with_name("skillmotion")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([str(exe), *argv], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)
