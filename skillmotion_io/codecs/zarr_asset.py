"""Zarr v3 codec: one asset as a group (``*.skm.zarr`` directory or ``*.skm.zip`` file).

Layout (SPEC.md section 5): group attributes ``{"skillmotion": <metadata>}``; one
array per spec array, a single chunk each (assets are small; one read per array).
"""

from __future__ import annotations

import asyncio
import json
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import zarr
import zarr.api.asynchronous as zarr_async
import zarr.storage
from zarr.core.buffer import cpu
from zarr.core.sync import sync

from skillmotion_io.atomic import atomic_directory, zip_directory_atomic
from skillmotion_io.codecs.base import METADATA_KEY, AssetCodec, RawAsset
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.spec_resources import array_specs


def write_group(asset: SkillAsset, root: Path) -> None:
    """Write ``asset`` as a Zarr v3 group into the (empty) directory ``root``."""
    store = zarr.storage.LocalStore(root)
    zarr.create_group(store, attributes={METADATA_KEY: asset.to_metadata()}, zarr_format=3)
    units = {a.name: a.unit for a in array_specs()}
    for name, arr in asset.trajectory.arrays().items():
        data = np.ascontiguousarray(arr)
        zarr.create_array(store, name=name, data=data, chunks=data.shape,
                          attributes={"unit": units[name]}, zarr_format=3)


class _Members:
    """Read access to the files of a Zarr group, in a directory or a zip."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.zip: zipfile.ZipFile | None = None
        if path.is_file():
            self.zip = zipfile.ZipFile(path)  # raises BadZipFile for garbage

    def read(self, key: str) -> bytes | None:
        if self.zip is not None:
            try:
                return self.zip.read(key)
            except KeyError:
                return None
        p = self.path / key
        return p.read_bytes() if p.is_file() else None

    def memory_store(self) -> zarr.storage.MemoryStore:
        """All files of the group in a read-only in-memory store.

        An asset is small; reading its few files at once and decoding them in one
        event-loop round trip was measured 2-3x faster than a file store per array.
        """
        if self.zip is not None:
            files = {name: self.zip.read(name) for name in self.zip.namelist() if not name.endswith("/")}
        else:
            files = {p.relative_to(self.path).as_posix(): p.read_bytes()
                     for p in self.path.rglob("*") if p.is_file()}
        return zarr.storage.MemoryStore({k: cpu.Buffer.from_bytes(v) for k, v in files.items()}, read_only=True)

    def close(self) -> None:
        if self.zip is not None:
            self.zip.close()


async def _read_arrays(store: zarr.storage.MemoryStore, names: list[str]) -> list[Any]:
    async def one(name: str) -> Any:
        arr = await zarr_async.open_array(store=store, path=name, mode="r")
        return await arr.getitem(...)

    return await asyncio.gather(*(one(n) for n in names), return_exceptions=True)


def _parse_json(raw: RawAsset, data: bytes, key: str) -> dict[str, Any] | None:
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raw.fail("SKM102", key, f"{key} is not valid JSON: {exc}")
        return None
    if not isinstance(doc, dict):
        raw.fail("SKM102", key, f"{key} holds {type(doc).__name__}, not a JSON object")
        return None
    return doc


class ZarrAssetCodec(AssetCodec):
    name = "zarr"
    suffixes = (".skm.zarr", ".skm.zip")

    def write(self, asset: SkillAsset, path: Path) -> None:
        path = Path(path)
        if path.name.endswith(".skm.zip"):
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(prefix=".skm-", dir=path.parent) as tmp:
                write_group(asset, Path(tmp))
                zip_directory_atomic(Path(tmp), path)
        else:
            with atomic_directory(path) as tmp:
                write_group(asset, tmp)

    def load_raw(self, path: Path) -> RawAsset:
        path = Path(path)
        container = "zarr-zip" if path.name.endswith(".zip") else "zarr"
        raw = RawAsset(path=str(path), container=container)
        if not path.exists():
            raw.fail("SKM101", "", "no such file or directory")
            return raw
        try:
            members = _Members(path)
        except (zipfile.BadZipFile, OSError) as exc:
            raw.fail("SKM101", "", f"not a readable zip store: {exc}")
            return raw
        try:
            self._load(raw, members)
        finally:
            members.close()
        return raw

    def _load(self, raw: RawAsset, members: _Members) -> None:
        group_json = members.read("zarr.json")
        if group_json is None:
            raw.fail("SKM101", "zarr.json", "not a Zarr v3 group: zarr.json missing")
            return
        group_meta = _parse_json(raw, group_json, "zarr.json")
        if group_meta is None:
            return
        if group_meta.get("zarr_format") != 3 or group_meta.get("node_type") != "group":
            raw.fail("SKM101", "zarr.json", "zarr.json does not describe a Zarr v3 group",
                     {"zarr_format": group_meta.get("zarr_format"), "node_type": group_meta.get("node_type")})
            return
        meta = (group_meta.get("attributes") or {}).get(METADATA_KEY)
        if not isinstance(meta, dict):
            raw.fail("SKM103", f"zarr.json/attributes/{METADATA_KEY}", "group has no SkillMotion metadata")
            return
        raw.metadata = meta
        present = []
        for spec in array_specs():
            key = f"{spec.name}/zarr.json"
            array_json = members.read(key)
            if array_json is None:
                continue  # absence is judged by validation, which knows what is required
            if _parse_json(raw, array_json, key) is None:
                raw.unreadable.add(spec.name)
                continue
            present.append(spec.name)
        if not present:
            return
        results = sync(_read_arrays(members.memory_store(), present))
        for name, result in zip(present, results):
            if isinstance(result, BaseException):  # any decode failure of stored bytes is a finding
                raw.unreadable.add(name)
                raw.fail("SKM105", f"trajectory.{name}", f"array data unreadable: {type(result).__name__}: {result}")
            else:
                raw.arrays[name] = np.asarray(result)
