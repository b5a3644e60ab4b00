"""The exporter interface: a SkillMotion asset written in one of the field's motion formats.

This module knows no concrete format. An exporter is a :class:`MotionExporter` subclass
registered under the ``skillmotion.exporters`` entry-point group (the entry point's name
is the format id, as for converters); :mod:`skillmotion_io.exporters.registry` builds the
table of them. Exporters sample the asset at the rate asked (the built-ins through
:class:`.sampling.SampledExporter`) and write what their format holds; what it cannot hold
is named in :attr:`MotionExporter.drops`, said in ``skillmotion export --help`` and in
every export report, and left out.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from pathlib import Path

from skillmotion_io.core.errors import ConversionError, UsageError
from skillmotion_io.core.records import JsonRecord, codec
from skillmotion_io.model.asset import SkillAsset

ENTRY_POINT_GROUP = "skillmotion.exporters"

MIN_FPS, MAX_FPS = 1.0, 1000.0  # the plausible range of SPEC.md's SKM306

# what no field format holds: every exporter drops these (each may name more)
COMMON_DROPS = ("labels and aliases", "provenance (a composed asset's segment table included)",
                "boundary descriptors", "admission status and evidence", "foot contacts and their confidence")


@dataclass(frozen=True)
class ExportedFile(JsonRecord, coerce=False):
    """What one asset became: the motion file, and any file written beside it."""

    asset_id: str = field(metadata=codec(key="id"))
    path: Path
    format_id: str = field(metadata=codec(key="format"))
    fps: float
    frames: int
    extra_files: tuple[Path, ...] = ()


class MotionExporter(abc.ABC):
    """Writes one format. Subclasses set ``format_id``, ``description``, ``suffix`` and ``drops``."""

    format_id: str
    description: str
    suffix: str  # the file-name ending the format's readers expect (".npz")
    version: str = "0.1.0"
    default_fps: float | None = None  # None: the asset's own rate
    rates: tuple[float, ...] | None = None  # the only rates the format is used at; None: any plausible rate
    drops: tuple[str, ...] = COMMON_DROPS  # what the format cannot hold
    sidecar_suffixes: tuple[str, ...] = ()  # files written beside the motion file (NAME.json), checked as outputs too

    def files_for(self, path: Path) -> tuple[Path, ...]:
        """Every file that writing to ``path`` creates or replaces: the motion file and its sidecars."""
        return (path, *(path.with_suffix(s) for s in self.sidecar_suffixes))

    def rate(self, asset: SkillAsset, fps: float | None) -> float:
        """The rate to write ``asset`` at: ``fps``, else the format's default, else the asset's own."""
        rate = float(fps if fps is not None else self.default_fps or asset.trajectory.fps)
        if not MIN_FPS <= rate <= MAX_FPS:
            raise UsageError(f"--fps {rate:g}: a frame rate must lie in [{MIN_FPS:g}, {MAX_FPS:g}] Hz", field="--fps")
        if self.rates is not None and not any(abs(rate - r) < 1e-9 for r in self.rates):
            raise UsageError(f"{self.format_id} is written at {' or '.join(f'{r:g}' for r in self.rates)} Hz, "
                             f"not {rate:g}", field="--fps")
        return rate

    def check_path(self, path: Path) -> None:
        """The output must end with the format's suffix: its readers go by it."""
        if not path.name.lower().endswith(self.suffix):
            raise UsageError(f"a {self.format_id} file must end with {self.suffix} (its readers look at the "
                             "suffix)", path=path, field="-o")

    @abc.abstractmethod
    def write(self, asset: SkillAsset, path: Path, *, fps: float) -> ExportedFile:
        """Write ``asset`` sampled at ``fps`` to ``path`` atomically; raise a SkillMotionError."""


def unsupported(asset: SkillAsset, format_id: str, why: str) -> ConversionError:
    """The error for an asset a format cannot take at all (another robot, missing joints)."""
    return ConversionError(f"cannot write {format_id}: {why}", path=asset.id, field="execution.embodiment")
