"""The converter interface, and helpers the format modules share.

The registry of converters is ``converters.registry`` (built from the entry-point group);
this module imports no format.
"""

from __future__ import annotations

import abc
import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from skillmotion_io.checksums import file_sha256  # noqa: F401 - re-exported for converters
from skillmotion_io.core.errors import ConversionError

ENTRY_POINT_GROUP = "skillmotion.converters"
DEFAULT_PRIORITY = 100


@dataclass(frozen=True, kw_only=True, eq=False)
class ConvertedClip:
    """A source clip read into canonical conventions, before resampling and assembly.

    Quaternions are w,x,y,z; joint positions follow ``joint_names``; ``fps`` is the
    source's own rate (any positive float).
    """

    source_path: Path
    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    root_pos: np.ndarray
    root_quat_wxyz: np.ndarray
    facts: dict[str, object] = field(default_factory=dict)
    name: str | None = None  # the clip's name when a file holds several
    label: str | None = None  # the clip's label when the source records one (else derived from its name)
    aliases: tuple[str, ...] = ()  # with ``label``: the aliases the source records
    body_names: tuple[str, ...] | None = None
    body_pos: np.ndarray | None = None
    body_quat_wxyz: np.ndarray | None = None
    contacts: np.ndarray | None = None  # (T, 2) foot contacts in [0, 1] when the source records them


class SourceConverter(abc.ABC):
    """Reads one source format. Subclasses set ``format_id`` and ``description``."""

    format_id: str
    description: str
    version: str = "0.1.0"
    suffixes: tuple[str, ...] = ()  # file-name endings of the format, lower case (".csv")
    # detection order when several converters sniff one file: lower first; a format that refines
    # another goes before it (the built-ins use 10 to 70)
    priority: int = DEFAULT_PRIORITY

    @abc.abstractmethod
    def sniff(self, path: Path) -> bool:
        """Cheap content check: could ``path`` be in this format?"""

    def is_companion(self, path: Path) -> bool:
        """Whether ``path`` is a companion file that this format's reader reads beside a source file (a
        sidecar holding the rate): a directory walk neither converts it nor reports it. Default: none."""
        return False

    def claims(self, path: Path, head: bytes) -> bool:
        """Whether the file's name or its leading bytes ``head`` say it is meant to be in this format.

        A file that a converter claims but does not ``sniff`` is a damaged file of the
        format, not an unknown one: a directory walk reports it as failed instead of
        skipping it. The default claims the format's ``suffixes``.
        """
        return path.suffix.lower() in self.suffixes

    @abc.abstractmethod
    def read(self, path: Path, *, fps: float | None = None) -> list[ConvertedClip]:
        """Read the clips of ``path`` (a file may hold several); raise ConversionError."""


class SignedFormatConverter(SourceConverter):
    """A binary format known by its file suffix and, for a damaged file, its leading bytes.

    ``claims`` is either the suffix (any case) or ``signature(head)``; ``sniff`` is the exact
    suffix and then :meth:`sniff_content`, so a subclass names its suffix and signature and
    says only what its content must hold.
    """

    signature: staticmethod[[bytes], bool] | None = None  # e.g. ``staticmethod(npz_signature)``

    def claims(self, path: Path, head: bytes) -> bool:
        return super().claims(path, head) or (self.signature is not None and self.signature(head))

    def sniff(self, path: Path) -> bool:
        return path.suffix in self.suffixes and self.sniff_content(path)

    @abc.abstractmethod
    def sniff_content(self, path: Path) -> bool:
        """Cheap content check of a file with the format's suffix."""


ZIP_MAGIC = b"PK\x03\x04"


def npz_signature(head: bytes) -> bool:
    """Leading bytes of a zip whose first member is a ``.npy`` array (what ``numpy.savez`` writes).

    The first local header sits at the start of the file, so a cut or a damaged central
    directory keeps it; a torch ``.motion`` zip or a ``.skm.zip`` asset starts with other names.
    """
    if len(head) < 30 or not head.startswith(ZIP_MAGIC):
        return False
    n = int.from_bytes(head[26:28], "little")
    return head[30:30 + n].endswith(b".npy")


def pickle_signature(head: bytes) -> bool:
    """Leading bytes of a binary pickle (protocol 2 to 5: PROTO opcode 0x80 and the protocol)."""
    return len(head) >= 2 and head[0] == 0x80 and 2 <= head[1] <= 5


@cache
def _manifest(path: str) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return doc if isinstance(doc, dict) else {}


def manifest_clip(path: Path) -> dict | None:
    """The entry for ``path`` in the nearest dataset ``manifest.json`` (``clips.NAME``), if any.

    g1_moves stores each clip's fps and category there; the file is parsed once per process.
    """
    for parent in list(path.parents)[:4]:
        manifest = parent / "manifest.json"
        if manifest.is_file():
            clips = _manifest(str(manifest)).get("clips")
            clip = clips.get(path.stem) if isinstance(clips, dict) else None
            return clip if isinstance(clip, dict) else None
    return None


DOF_TO_PROFILE = {29: "unitree_g1_29dof", 23: "unitree_g1_23dof"}


def joint_names_for_dof(path: Path, dof: int) -> tuple[str, ...]:
    """The G1 joint order for a clip that stores ``dof`` joints without names."""
    from skillmotion_io.embodiment_profiles import get_profile

    if dof not in DOF_TO_PROFILE:
        raise ConversionError(f"{dof} joints; expected 29 or 23 (Unitree G1)", path=path, field="dof")
    return get_profile(DOF_TO_PROFILE[dof]).joint_names


def require_keys(path: Path, data: object, keys: tuple[str, ...]) -> None:
    missing = [k for k in keys if k not in data]  # type: ignore[operator]
    if missing:
        raise ConversionError(f"missing {', '.join(missing)}", path=path, field=missing[0])


def check_finite(path: Path, **arrays: np.ndarray) -> None:
    for name, arr in arrays.items():
        arr = np.asarray(arr, dtype=np.float64)
        if not np.isfinite(arr).all():
            frame = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ConversionError(f"non-finite values in {name}, first at frame {frame}", path=path, field=name)


def check_frames(path: Path, n: int, **arrays: np.ndarray) -> None:
    if n < 2:
        raise ConversionError(f"{n} frames; a clip needs at least 2", path=path)
    for name, arr in arrays.items():
        if arr.shape[0] != n:
            raise ConversionError(f"{name} has {arr.shape[0]} frames, others {n}", path=path, field=name)


QUAT_NORM_REJECT = 0.5  # |norm - 1| beyond this is not a rotation with rounding error, it is garbage


def unit_quaternions(path: Path, quat: np.ndarray, field: str) -> np.ndarray:
    """Normalised quaternions; slightly off-norm sources (gmt's reach 0.947) are normalised, not rejected.

    The deviation is recorded by ``quat_norm_deviation`` in the clip's facts.
    """
    norms = np.linalg.norm(quat, axis=-1)
    if np.abs(norms - 1).max() > QUAT_NORM_REJECT:
        raise ConversionError(f"not unit quaternions (norm {norms.min():.3f}..{norms.max():.3f})", path=path,
                              field=field)
    return quat / norms[..., None]


def quat_norm_deviation(quat: np.ndarray) -> float:
    return float(np.abs(np.linalg.norm(np.asarray(quat, dtype=np.float64), axis=-1) - 1.0).max())


def conversion_error(path: Path, message: str, field: str | None = None) -> ConversionError:
    return ConversionError(message, path=path, field=field)


def source_rate(path: Path, stored: object, given: float | None) -> float | None:
    """The clip's frame rate: the one the file stores, else ``--fps`` (``given``). ``--fps`` is for files
    that store none: one that contradicts a stored rate fails the file rather than retiming the motion."""
    try:
        rate = float(stored) if stored is not None else None  # type: ignore[arg-type]
    except (TypeError, ValueError):
        rate = None
    if rate is None or not np.isfinite(rate) or rate <= 0:
        return given
    if given is not None and abs(given - rate) > 1e-6 * rate:
        raise conversion_error(path, f"the file stores {rate:g} Hz and --fps says {given:g}: --fps is for files "
                               "that store no rate (drop it, or convert this file apart)", field="fps")
    return rate
