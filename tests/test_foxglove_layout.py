"""The committed Foxglove layout (docs/foxglove) reads only topics, fields and frames a real run log has.

A run of the runner (kinematic tracker, generated walk) writes the MCAP; its channels are read
with the ``mcap`` package and every message path of the layout is resolved on that topic's first
message: a renamed topic, field, joint or frame in the logger breaks this test, not the layout.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import orjson
import pytest
from mcap.reader import make_reader

from skillmotion_io.codecs import write_asset
from skillmotion_io.motion.synthetic import generated_clip

LAYOUT = Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "skillmotion-run-layout.json"
# topic, then .field, [index], [:]{name=="value"} filters, as Foxglove message paths write them
PART = re.compile(r'\.(\w+)|\[(\d+)\]|\[:\]\{(\w+)=="([^"]*)"\}')


@pytest.fixture(scope="module")
def run_log(tmp_path_factory, model_path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(channels and joint names, the first message of each topic) of a real run log."""
    from skillmotion_runner.jobs import RunJob, run_job

    root = tmp_path_factory.mktemp("foxglove")
    asset = root / "walk.skm.zip"
    write_asset(generated_clip("walk_forward", seconds=1.0, seed=4, created="2026-01-01T00:00:00Z"), asset)
    mcap = root / "walk.mcap"
    record = run_job(RunJob(asset=str(asset), tracker="kinematic", mcap=str(mcap)))
    assert not record.get("error"), record
    first: dict[str, Any] = {}
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        channels = {c.topic for c in summary.channels.values()}
        for _, channel, message in reader.iter_messages():
            first.setdefault(channel.topic, orjson.loads(message.data))
    assert "/skillmotion/events" in first  # the run logs its end, so the events panel has a message to show
    return {"channels": channels, "joint_names": json.loads(_header(mcap)["joint_names"])}, first


def _header(mcap: Path) -> dict[str, str]:
    with open(mcap, "rb") as f:
        for m in make_reader(f).iter_metadata():
            if m.name == "skillmotion.episode_header":
                return m.metadata
    raise AssertionError("no episode header")


def _paths(layout: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(panel, message path, label) of every path a panel reads."""
    out = []
    for panel, config in layout["configById"].items():
        for p in config.get("paths", []):
            out.append((panel, p["value"], p.get("label", "")))
        if "topicPath" in config:
            out.append((panel, config["topicPath"], ""))
        for topic in config.get("topics", {}):
            out.append((panel, topic, ""))
    return out


def _resolve(message: Any, path: str) -> Any:
    value = message
    for field, index, key, wanted in PART.findall(path):
        if field:
            assert isinstance(value, dict) and field in value, f"no field {field!r} in {path}"
            value = value[field]
        elif index:
            value = value[int(index)]
        else:
            matches = [v for v in value if v.get(key) == wanted]
            assert len(matches) == 1, f"{path}: {len(matches)} entries with {key}=={wanted!r}"
            value = matches[0]
    return value


def test_the_layout_reads_what_a_run_log_holds(run_log):
    meta, first = run_log
    layout = json.loads(LAYOUT.read_text())
    paths = _paths(layout)
    kinds = {panel.split("!")[0] for panel, _, _ in paths}
    assert {"3D", "Plot", "StateTransitions", "RawMessages"} <= kinds  # scene, joint plots, events
    joints = meta["joint_names"]
    for panel, path, label in paths:
        topic = re.match(r"/[\w/]+", path).group(0)
        assert topic in meta["channels"], f"{panel}: no topic {topic} in the run log"
        if topic in first:
            rest = path[len(topic):]
            value = _resolve(first[topic], rest)
            assert rest == "" or isinstance(value, int | float | str), f"{panel}: {path} is not a value"
        index = re.search(r"\.(?:ref_)?q\[(\d+)\]", path)
        if index:  # an indexed joint is the one its label names
            name = joints[int(index.group(1))].removesuffix("_joint").replace("_", " ")
            assert label.startswith(name), f"{panel}: {path} is {name}, labelled {label!r}"
    # the 3D panel follows a frame /tf publishes, in the world frame the grid is drawn in
    scene = layout["configById"]["3D!robot"]
    frames = {t["child_frame_id"] for t in first["/tf"]["transforms"]}
    parents = {t["parent_frame_id"] for t in first["/tf"]["transforms"]}
    assert scene["followTf"] in frames and scene["layers"]["grid"]["frameId"] in parents


def test_the_layout_is_referenced_from_the_replay_page():
    page = (LAYOUT.parents[1] / "replay.md").read_text()  # docs/replay.md, linked from the README
    assert "(foxglove/skillmotion-run-layout.json)" in page
