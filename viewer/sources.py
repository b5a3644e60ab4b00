"""What ``skillmotion view PATH`` can show, told apart by content rather than by name.

An ``.mcap`` is either an asset (the codecs read it) or a runner's episode log (header
metadata ``skillmotion.episode_header``); a composed sequence is an asset whose provenance
carries a composition. Everything else follows ``load_asset``: a path, ``LIB#ID``, or an id
with ``--library``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skillmotion_io.cli.common import load_asset
from skillmotion_io.core.errors import UsageError
from skillmotion_io.library.store import is_library
from skillmotion_io.model.asset import SkillAsset
from skillmotion_runner.logs.mcap_log import McapEpisode
from skillmotion_viewer.run_view import is_run_mcap, read_run


@dataclass(frozen=True)
class Source:
    kind: str  # asset | composed | run
    where: str  # how the user named it
    asset: SkillAsset | None = None
    episode: McapEpisode | None = None

    @property
    def stem(self) -> str:
        """A file-name stem for the default output: the file's, or the asset id's last part."""
        name = self.where.split("#", 1)[-1]
        base = Path(name).name
        for suffix in (".skm.zarr", ".skm.zip", ".mcap"):
            if base.endswith(suffix):
                return base[: -len(suffix)]
        return Path(base).stem if Path(self.where).exists() else base.replace(".", "_")


def resolve(spec: str, library: Path | None) -> Source:
    path = Path(spec)
    if path.suffix == ".rrd":
        raise UsageError("this is already a Rerun recording: open it with 'rerun FILE.rrd'", path=spec)
    if path.exists() and is_run_mcap(path):
        return Source(kind="run", where=spec, episode=read_run(path))
    if library is None and path.exists() and is_library(path):
        raise UsageError("a library holds many assets: name one as LIB#ID, or an id with --library LIB", path=spec)
    where, asset = load_asset(spec, library)
    kind = "composed" if asset.semantic.provenance.composition is not None else "asset"
    return Source(kind=kind, where=where, asset=asset)
