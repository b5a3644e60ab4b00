"""Several plans composed from one open library: ``compose --plans FILE`` and ``LibrarySkills`` in the API.

Each composition of a batch equals the one ``compose`` makes alone; a plan that cannot be
composed is reported in its place; a label is screened once for every plan that uses it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skillmotion_composer import library_source
from skillmotion_composer.api import plan_and_compose
from skillmotion_composer.library_source import LibrarySkills
from skillmotion_io.cli.main import main
from skillmotion_io.library.store import Library

CLIPS = ("gmt/motions/walk_stand.pkl", "gmt/motions/squat.pkl")


@pytest.fixture(scope="module")
def library(shared_motions, tmp_path_factory) -> Path:
    lib = tmp_path_factory.mktemp("planslib") / "lib.skm-lib"
    assert main(["convert", *(str(shared_motions / c) for c in CLIPS), "-o", str(lib)]) == 0
    assert main(["library", "add-standing", str(lib)]) == 0
    return lib


def _json(capsys, *argv: str) -> tuple[int, dict]:
    capsys.readouterr()
    code = main(["compose", *argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_plans_compose_as_alone_in_one_document(library, capsys, tmp_path):
    plans = tmp_path / "plans.json"
    plans.write_text(json.dumps([{"name": "ws", "instruction": "walk, then squat"}, {"plan": ["no such skill"]},
                                 {"name": "sw", "plan": "squat,walk"}, "squat, then walk, then squat"]))
    code, doc = _json(capsys, "-L", str(library), "--plans", str(plans))
    assert code == 1  # one plan failed
    assert (doc["plans"], doc["composed"], doc["failed"]) == (4, 3, 1)
    names = [r["name"] for r in doc["results"]]
    assert names == ["ws", "1", "sw", "3"]
    bad = doc["results"][1]
    assert not bad["ok"] and bad["error"]["code"] == "SKM801" and "no such skill" in bad["error"]["message"]
    for result, alone in zip([doc["results"][i] for i in (0, 2, 3)],
                             (["walk, then squat"], ["--plan", "squat,walk"], ["squat, then walk, then squat"])):
        code, single = _json(capsys, *alone, "-L", str(library))
        assert code == 0 and result["ok"]
        assert result["asset"] == single["asset"] and result["plan"] == single["plan"]
        assert result["composition"] == single["composition"] and result["metrics"] == single["metrics"]


def test_plans_from_lines_into_a_library(library, capsys, tmp_path):
    plans = tmp_path / "plans.txt"
    plans.write_text("# one instruction a line\nwalk, then squat\n\nsquat, then walk\n")
    out = tmp_path / "out.skm-lib"
    code, doc = _json(capsys, "-L", str(library), "--plans", str(plans), "-o", str(out))
    assert code == 0 and doc["composed"] == 2
    with Library(out) as lib:
        assert sorted(lib.ids()) == ["composed/choreo/squat+walk", "composed/choreo/walk+squat"]


@pytest.mark.parametrize("extra, field", [(["walk"], "plans"), (["--plan", "walk"], "plans"), (["--run"], "plans"),
                                          (["-o", "one.skm.zip"], "output")])
def test_plans_refuse_what_one_composition_means(library, capsys, tmp_path, extra, field):
    plans = tmp_path / "plans.json"
    plans.write_text('["walk"]')
    code, doc = _json(capsys, "-L", str(library), "--plans", str(plans), *extra)
    assert code == 2 and doc["field"] == field and not (tmp_path / "one.skm.zip").exists()


@pytest.mark.parametrize("text", ["[]", '[{"instruction": "walk", "plan": ["walk"]}]', "[3]", "{not json"])
def test_a_malformed_plans_file_is_a_usage_error(library, capsys, tmp_path, text):
    plans = tmp_path / "plans.json"
    plans.write_text(text)
    code, doc = _json(capsys, "-L", str(library), "--plans", str(plans))
    assert code == 2 and doc["code"] == "SKM000" and doc["field"].startswith("plans")


def test_one_open_library_serves_many_compositions(library, monkeypatch):
    reads: list[int] = []
    real = library_source.read_profiles

    def counting(lib, ids):
        ids = list(ids)
        reads.append(len(ids))
        return real(lib, ids)

    monkeypatch.setattr(library_source, "read_profiles", counting)
    with Library(library) as lib:
        skills = LibrarySkills(lib)
        first = plan_and_compose(skills, instruction="walk, then squat")
        screened = len(reads)
        again = plan_and_compose(skills, labels=["squat", "walk", "squat"])
        assert len(reads) == screened  # every label was screened by the first composition
        alone = plan_and_compose(library, labels=["squat", "walk", "squat"])
    assert again.composed.result.boundaries == alone.composed.result.boundaries
    assert again.composed.asset.trajectory.content_sha256() == alone.composed.asset.trajectory.content_sha256()
    assert first.composed.asset.id == "composed/choreo/walk+squat"
