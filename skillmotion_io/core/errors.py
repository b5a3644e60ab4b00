"""One error hierarchy for everything skillmotion_io raises.

Every error carries a stable finding code (see ``core.codes``), the file and
the field it concerns, so the CLI can print one readable line and scripts can match
on the code instead of the message.
"""

from __future__ import annotations

from pathlib import Path


class SkillMotionError(Exception):
    """Base of all SkillMotion errors."""

    code: str = "SKM100"

    def __init__(
        self,
        message: str,
        *,
        code: str | None = None,
        path: str | Path | None = None,
        field: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code
        self.path = str(path) if path is not None else None
        self.field = field
        self.findings: list = []  # validation findings behind this error, when there are any

    def __str__(self) -> str:
        """``PATH [FIELD]: CODE message``; an error about no file (an asset in memory) names none."""
        where = f"{self.path or ''}{f' [{self.field}]' if self.field else ''}"
        return f"{where}: {self.code} {self.message}" if where else f"{self.code} {self.message}"


class ContainerError(SkillMotionError):
    """The container (Zarr store, zip, MCAP file) cannot be read."""

    code = "SKM101"


class FormatVersionError(SkillMotionError):
    """The asset declares a format version this reader does not implement."""

    code = "SKM202"


class InvalidAssetError(SkillMotionError):
    """The asset was read but violates the specification.

    ``findings`` holds every error-level finding, not only the first.
    """

    code = "SKM201"

    def __init__(self, message: str, *, findings: list | None = None, code: str | None = None,
                 path: str | Path | None = None, field: str | None = None) -> None:
        super().__init__(message, code=code, path=path, field=field)
        self.findings = list(findings or [])


class ProfileError(SkillMotionError):
    """An embodiment profile is unknown or malformed."""

    code = "SKM401"


class LibraryError(SkillMotionError):
    """A library store is inconsistent or an asset id is unknown."""

    code = "SKM601"


class ConversionError(SkillMotionError):
    """A source file could not be converted into an asset."""

    code = "SKM701"


class UsageError(SkillMotionError):
    """The caller asked for something impossible (exit code 2 in the CLI)."""

    code = "SKM000"


class AssetError(SkillMotionError):
    """A pinned third-party asset (robot model, policy) is missing, unreachable or fails its checksum."""

    code = "SKM901"
