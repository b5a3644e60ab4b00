"""MCAP codec: an asset as a stream of per-frame JSON messages (``*.mcap``).

Layout (SPEC.md section 6): a metadata record ``skillmotion.asset`` first, then one
``skillmotion.Frame`` message per frame on ``/skillmotion/frame`` (jsonschema schema,
json encoding). Written unchunked so that a cut file still yields every complete
message; a summary section keeps it indexable by MCAP tools.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import orjson
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from skillmotion_io.atomic import atomic_file
from skillmotion_io.codecs.base import AssetCodec, RawAsset
from skillmotion_io.model.asset import SkillAsset
from skillmotion_io.spec_resources import array_names, schema
from skillmotion_io.version import LIBRARY_VERSION

TOPIC = "/skillmotion/frame"
SCHEMA_NAME = "skillmotion.Frame"
METADATA_NAME = "skillmotion.asset"
PROFILE = "skillmotion"


@cache
def standalone_frame_schema() -> bytes:
    """frame.schema.json with its $refs to common.schema.json inlined.

    MCAP tools see only the bytes in the file, so the schema must stand alone.
    """
    common = schema("common")["$defs"]
    doc = copy.deepcopy(schema("frame"))

    def inline(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("common.schema.json#/$defs/"):
                return inline(copy.deepcopy(common[ref.rsplit("/", 1)[1]]))
            return {k: inline(v) for k, v in node.items()}
        if isinstance(node, list):
            return [inline(v) for v in node]
        return node

    doc = inline(doc)
    doc.pop("$id", None)
    return json.dumps(doc, sort_keys=True).encode()


def _frame_messages(asset: SkillAsset) -> Iterator[bytes]:
    traj = asset.trajectory
    # float32 is widened exactly to float64 so the JSON text parses back bit-identically
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in traj.arrays().items()}
    fps = traj.fps
    for i in range(traj.num_frames):
        frame: dict[str, Any] = {"index": i, "t": i / fps}
        for name, arr in arrays.items():
            frame[name] = arr[i]
        yield orjson.dumps(frame, option=orjson.OPT_SERIALIZE_NUMPY)


def write_mcap(asset: SkillAsset, stream: BinaryIO) -> None:
    traj = asset.trajectory
    writer = Writer(stream, use_chunking=False, compression=CompressionType.NONE)
    writer.start(profile=PROFILE, library=f"skillmotion {LIBRARY_VERSION}")
    meta = asset.to_metadata()
    writer.add_metadata(METADATA_NAME, {"format_version": meta["format_version"],
                                        "metadata": json.dumps(meta, sort_keys=True)})
    schema_id = writer.register_schema(name=SCHEMA_NAME, encoding="jsonschema", data=standalone_frame_schema())
    channel_id = writer.register_channel(topic=TOPIC, message_encoding="json", schema_id=schema_id,
                                         metadata={"asset_id": asset.id, "fps": repr(float(traj.fps))})
    ns_per_frame = 1e9 / traj.fps
    for i, data in enumerate(_frame_messages(asset)):
        t = int(round(i * ns_per_frame))
        writer.add_message(channel_id, log_time=t, data=data, publish_time=t, sequence=i)
    writer.finish()


@dataclass
class McapScan:
    """Everything recovered from an MCAP stream, and where it stopped."""

    metadata_text: str | None = None
    metadata_records: int = 0
    frames: list[dict[str, Any]] = field(default_factory=list)
    complete: bool = False
    cut_reason: str | None = None
    bad_messages: int = 0


RUN_LOG_METADATA = "skillmotion.episode_header"  # the runner's execution logs carry this, not an asset


def is_run_log(path: str | Path) -> bool:
    """An MCAP execution log written by the runner (its header record comes first, in the first KB)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(16384)
    except OSError:
        return False
    return head[:5] == b"\x89MCAP" and RUN_LOG_METADATA.encode() in head


def scan_mcap(stream: BinaryIO) -> McapScan:
    """Read records until the footer or the first damaged record.

    Unlike MCAP's own readers this never raises: a cut stream returns the complete
    messages before the cut and says why it stopped.
    """
    scan = McapScan()
    channel_ids: set[int] = set()
    try:
        for record in StreamReader(stream, skip_magic=False).records:
            if isinstance(record, Metadata) and record.name == METADATA_NAME:
                scan.metadata_records += 1
                scan.metadata_text = record.metadata.get("metadata")
            elif isinstance(record, Schema):
                pass
            elif isinstance(record, Channel) and record.topic == TOPIC:
                channel_ids.add(record.id)
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                try:
                    frame = orjson.loads(record.data)
                except orjson.JSONDecodeError:
                    scan.bad_messages += 1
                    continue
                if isinstance(frame, dict):
                    scan.frames.append(frame)
                else:  # valid JSON that is not a frame object: as undecodable as a broken message (SKM108)
                    scan.bad_messages += 1
            elif isinstance(record, Footer):
                scan.complete = True
    except Exception as exc:  # the mcap reader signals a cut with assorted exception types
        scan.cut_reason = f"{type(exc).__name__}: {exc}".strip()
    if not scan.complete and scan.cut_reason is None:
        scan.cut_reason = "stream ends without a footer"
    return scan


class McapAssetCodec(AssetCodec):
    name = "mcap"
    suffixes = (".mcap",)

    def write(self, asset: SkillAsset, path: Path) -> None:
        with atomic_file(path) as tmp, open(tmp, "wb") as fh:
            write_mcap(asset, fh)

    def load_raw(self, path: Path) -> RawAsset:
        path = Path(path)
        raw = RawAsset(path=str(path), container="mcap")
        try:
            fh = open(path, "rb")
        except OSError as exc:
            raw.fail("SKM101", "", f"cannot open: {exc.strerror or exc}")
            return raw
        with fh:
            magic = fh.read(8)
            fh.seek(0)
            if magic[:5] != b"\x89MCAP":
                raw.fail("SKM101", "", "not an MCAP file (bad magic bytes)")
                return raw
            scan = scan_mcap(fh)
        self._fill(raw, scan)
        return raw

    def _fill(self, raw: RawAsset, scan: McapScan) -> None:
        frames = scan.frames
        if not scan.complete:
            raw.fail("SKM106", "", f"MCAP stream cut after {len(frames)} complete frame messages "
                     f"({scan.cut_reason})", {"recovered_frames": len(frames)})
        if scan.metadata_text is None:
            hint = (" (this is a SkillMotion run log, not an asset: open it with 'skillmotion view')"
                    if is_run_log(raw.path) else "")
            raw.fail("SKM103", f"metadata/{METADATA_NAME}", f"no skillmotion.asset metadata record{hint}")
            return
        try:
            meta = json.loads(scan.metadata_text)
        except json.JSONDecodeError as exc:
            raw.fail("SKM102", f"metadata/{METADATA_NAME}", f"metadata is not valid JSON: {exc}")
            return
        if not isinstance(meta, dict):
            raw.fail("SKM102", f"metadata/{METADATA_NAME}", "metadata is not a JSON object")
            return
        raw.metadata = meta
        indices = [f.get("index") for f in frames]
        if scan.bad_messages or indices != list(range(len(frames))):
            raw.fail("SKM108", TOPIC, "frame messages are not the indices 0..N-1 in order",
                     {"messages": len(frames), "undecodable": scan.bad_messages})
            return
        traj = meta.get("trajectory")
        declared = traj.get("dtype") if isinstance(traj, dict) else None
        dtype = declared if declared in ("float32", "float64") else "float64"
        for name in array_names():
            if not frames or name not in frames[0]:
                continue
            try:
                raw.arrays[name] = np.asarray([f[name] for f in frames], dtype=np.float64).astype(dtype)
            except (KeyError, ValueError, TypeError) as exc:
                raw.unreadable.add(name)
                raw.fail("SKM105", f"trajectory.{name}", f"frame messages hold malformed {name}: {exc}")
