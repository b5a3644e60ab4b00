"""Codec behaviour a user relies on: atomic writes, readable by the format's own tools, cuts."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
import zarr
from mcap.reader import make_reader

from skillmotion_io.codecs import load_raw, write_asset, zarr_asset
from skillmotion_io.codecs.mcap_asset import TOPIC, scan_mcap, write_mcap
from skillmotion_io.core.errors import ContainerError, InvalidAssetError, UsageError
from skillmotion_io.io import read_asset
from skillmotion_io.validation.validator import validate_path


@pytest.mark.parametrize("suffix", [".skm.zarr", ".skm.zip", ".mcap"])
def test_round_trip_is_bit_identical(wave, tmp_path, suffix):
    path = write_asset(wave, tmp_path / f"w{suffix}")
    back = read_asset(path, check="full")
    for name, arr in wave.trajectory.arrays().items():
        assert back.trajectory.arrays()[name].tobytes() == arr.tobytes()
    assert back.to_metadata() == wave.to_metadata()


def test_zarr_group_opens_with_plain_zarr(wave, tmp_path):
    path = write_asset(wave, tmp_path / "w.skm.zarr")
    group = zarr.open_group(path, mode="r")
    assert group.attrs["skillmotion"]["id"] == wave.id
    assert np.array_equal(group["joint_pos"][...], wave.trajectory.joint_pos)
    assert group["root_pos"].attrs["unit"] == "m"


def test_mcap_opens_with_mcap_reader(wave, tmp_path):
    path = write_asset(wave, tmp_path / "w.mcap")
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary.statistics.message_count == wave.trajectory.num_frames
        schema = next(iter(summary.schemas.values()))
        assert schema.encoding == "jsonschema" and "$ref" not in schema.data.decode()
        messages = list(reader.iter_messages(topics=[TOPIC]))
        assert len(messages) == wave.trajectory.num_frames
        first = json.loads(messages[0][2].data)
        assert first["index"] == 0 and len(first["joint_pos"]) == 29
        meta = list(reader.iter_metadata())
        assert meta[0].name == "skillmotion.asset"


@pytest.mark.parametrize("fraction", [0.3, 0.55, 0.8, 0.97])
def test_truncated_mcap_yields_every_complete_message(wave, fraction):
    buf = io.BytesIO()
    write_mcap(wave, buf)
    data = buf.getvalue()
    cut = data[: int(len(data) * fraction)]
    scan = scan_mcap(io.BytesIO(cut))
    assert not scan.complete and scan.cut_reason
    full = scan_mcap(io.BytesIO(data))
    assert full.complete
    # every frame message lying wholly before the cut is recovered, in order: the message after
    # the last recovered one must end beyond the cut
    n = len(scan.frames)
    if n < wave.trajectory.num_frames:
        next_msg = data.find(b'{"index":%d,' % n)
        assert next_msg == -1 or data.find(b"}", next_msg) >= len(cut) - 1
    assert [f["index"] for f in scan.frames] == list(range(len(scan.frames)))
    assert scan.frames == full.frames[: len(scan.frames)]
    assert len(scan.frames) >= int(wave.trajectory.num_frames * fraction * 0.8) - 2


def test_truncated_mcap_is_a_coded_finding_not_a_crash(wave, tmp_path):
    path = write_asset(wave, tmp_path / "w.mcap")
    path.write_bytes(path.read_bytes()[:-200])
    raw = load_raw(path)
    assert [f.code for f in raw.findings] == ["SKM106"]
    assert raw.findings[0].measured["recovered_frames"] == len(next(iter(raw.arrays.values())))
    with pytest.raises(ContainerError) as err:
        read_asset(path)
    assert err.value.code == "SKM106" and str(path) in str(err.value)


def test_failed_write_keeps_the_previous_file(wave, walk, tmp_path, monkeypatch):
    for suffix in (".skm.zarr", ".skm.zip"):
        path = write_asset(wave, tmp_path / f"a{suffix}")

        def boom(asset, root):
            (Path(root) / "zarr.json").write_text("{half")
            raise OSError("disk full")

        monkeypatch.setattr(zarr_asset, "write_group", boom)
        with pytest.raises(OSError):
            write_asset(walk, path)
        monkeypatch.undo()
        assert read_asset(path).id == wave.id  # the old asset, intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.skm.zarr", "a.skm.zip"]  # no temporaries left


def test_mcap_write_failure_keeps_previous_file(wave, walk, tmp_path, monkeypatch):
    from skillmotion_io.codecs import mcap_asset

    path = write_asset(wave, tmp_path / "a.mcap")
    monkeypatch.setattr(mcap_asset, "_frame_messages", lambda asset: iter([b"{}", 1 / 0]))
    with pytest.raises(ZeroDivisionError):
        write_asset(walk, path)
    assert read_asset(path).id == wave.id
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"]


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(UsageError):
        write_asset(None, tmp_path / "x.npz")  # type: ignore[arg-type]
    [report] = validate_path(tmp_path / "missing.skm.zarr")
    assert report.codes == ["SKM101"]
    [report] = validate_path(tmp_path / "notes.txt")
    assert report.codes == ["SKM101"]


def test_read_asset_reports_every_error(wave, tmp_path):
    path = write_asset(wave, tmp_path / "w.skm.zarr")
    doc = json.loads((path / "zarr.json").read_text())
    doc["attributes"]["skillmotion"]["semantic"].pop("label")
    doc["attributes"]["skillmotion"]["trajectory"]["fps"] = -1
    (path / "zarr.json").write_text(json.dumps(doc))
    with pytest.raises(InvalidAssetError) as err:
        read_asset(path)
    assert err.value.code == "SKM201"
    assert len(err.value.findings) == 2
    assert "and 1 more" in str(err.value)


def test_an_mcap_frame_message_that_is_json_but_not_an_object_is_skm108(wave, tmp_path):
    """Every frame message of a valid file is a JSON object; one that is valid JSON of another shape
    (a list, a number) is an undecodable frame (SKM108), never a crash of the reader."""
    from mcap.writer import CompressionType, Writer

    good = tmp_path / "good.mcap"
    write_asset(wave, good)
    bad = tmp_path / "bad.mcap"
    with open(good, "rb") as src, open(bad, "wb") as fh:
        reader = make_reader(src)
        w = Writer(fh, use_chunking=False, compression=CompressionType.NONE)
        w.start(profile="skillmotion", library="test")
        for meta in reader.iter_metadata():
            w.add_metadata(meta.name, dict(meta.metadata))
        cid = None
        for i, (schema, channel, message) in enumerate(reader.iter_messages()):
            if cid is None:
                sid = w.register_schema(name=schema.name, encoding=schema.encoding, data=schema.data)
                cid = w.register_channel(topic=channel.topic, message_encoding=channel.message_encoding, schema_id=sid)
            data = b"[1, 2, 3]" if i == 2 else message.data
            w.add_message(cid, log_time=message.log_time, data=data, publish_time=message.publish_time,
                          sequence=message.sequence)
        w.finish()
    [copied] = validate_path(good)
    assert "SKM108" not in copied.codes
    [report] = validate_path(bad)
    assert "SKM108" in report.codes, report.codes
