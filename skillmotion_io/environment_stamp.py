"""What produced a result: package versions, the CPU, the lock file, and the library it ran on.

Benchmark figures and episode records are only reproducible under the same simulator, policy runtime
and array stack; this stamp is written into every benchmark report, its JSON and every episode record,
so a reader can tell which committed figures the current environment reproduces (``differences``).
"""

from __future__ import annotations

import hashlib
import os
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from skillmotion_io.core.records import JsonRecord, codec

# The distributions whose versions decide the figures: the simulator, the policy runtime, the arrays and the logs.
STAMPED_DISTRIBUTIONS = ("numpy", "mujoco", "onnxruntime", "zarr", "mcap", "rerun-sdk", "torch")
LOCK_FILE = Path(__file__).resolve().parents[1] / "requirements" / "lock.txt"


@dataclass(frozen=True, kw_only=True)
class EnvironmentStamp(JsonRecord, coerce=False):
    """The software and hardware a result was produced with."""

    python: str
    packages: dict[str, str | None]  # distribution -> installed version (None: not installed)
    cpu: str
    cores: int
    lock_sha256: str | None  # of requirements/lock.txt (None: not run from a checkout holding it)
    extra: dict[str, Any] = field(default_factory=dict, metadata=codec(omit="empty"))


def installed_version(dist: str) -> str | None:
    """The installed version of distribution ``dist`` (None: not installed)."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def lock_sha256(path: Path = LOCK_FILE) -> str | None:
    from skillmotion_io.checksums import file_sha256

    return file_sha256(path) if path.is_file() else None


@cache
def current() -> EnvironmentStamp:
    """This process's stamp (computed once)."""
    return EnvironmentStamp(python=platform.python_version(),
                            packages={d: installed_version(d) for d in STAMPED_DISTRIBUTIONS},
                            cpu=cpu_model(), cores=os.cpu_count() or 1, lock_sha256=lock_sha256())


def stamp_dict() -> dict[str, Any]:
    return current().to_dict()


def differences(recorded: dict[str, Any] | None, now: EnvironmentStamp | None = None) -> list[str]:
    """How a recorded stamp differs from ``now`` (default: this process), one phrase each; a missing stamp
    is one difference ("no versions recorded"). The CPU and core count are compared too: speed figures
    depend on them."""
    now = now or current()
    if not recorded:
        return ["no versions recorded"]
    out = []
    if recorded.get("python") != now.python:
        out.append(f"Python {recorded.get('python')} (now {now.python})")
    for dist, version in now.packages.items():
        was = (recorded.get("packages") or {}).get(dist)
        if was != version:
            out.append(f"{dist} {was} (now {version})")
    if recorded.get("lock_sha256") != now.lock_sha256:
        out.append("another lock file")
    if recorded.get("cpu") != now.cpu or recorded.get("cores") != now.cores:
        out.append(f"CPU {recorded.get('cpu')} x{recorded.get('cores')} (now {now.cpu} x{now.cores})")
    return out


def library_content_hash(checksums: Mapping[str, str | None]) -> str:
    """A library's content hash: SHA-256 over its asset ids and their content checksums (``checksums``: id ->
    content_sha256, as the index's column holds them), in id order. Two libraries holding the same assets hash
    the same whatever their layout or history."""
    h = hashlib.sha256()
    for asset_id in sorted(checksums):
        h.update(f"{asset_id}\0{checksums[asset_id] or ''}\n".encode())
    return h.hexdigest()
