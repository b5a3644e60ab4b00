"""The sources' shared job, result and report (skillmotion_sources.source_intake), without running a source."""

from __future__ import annotations

import pickle
from types import SimpleNamespace

from skillmotion_sources.source_intake import Job, Report, Result, status_counts


def _result(name: str, status: str | None) -> Result:
    asset = SimpleNamespace(status=status) if status else None
    return Result(name=name, asset=asset, error=None if status else "SKM701 boom")  # type: ignore[arg-type]


def test_a_job_pickles_with_its_work():
    job = Job(("spec", 3), trackability="twist2")
    assert pickle.loads(pickle.dumps(job)) == job


def test_results_count_by_status_and_a_missing_asset_as_failed():
    results = [_result("a", "admitted"), _result("b", "quarantined"), _result("c", None), _result("d", "admitted")]
    assert status_counts(results) == {"admitted": 2, "quarantined": 1, "failed": 1}


def test_the_report_document_keeps_its_order():
    results = (_result("a", "admitted"), _result("b", None), _result("c", "repaired"))
    doc = Report(library="lib", seconds=1.23456, counted_as="rollouts", results=results,
                 sections={"reasons": {}, "assets": ["rows"]}).to_dict()
    assert list(doc) == ["library", "seconds", "rollouts", "admitted", "repaired", "quarantined", "failed",
                         "reasons", "assets"]
    assert (doc["seconds"], doc["rollouts"], doc["admitted"], doc["repaired"], doc["failed"]) == (1.235, 3, 1, 1, 1)


def test_work_that_failed_before_its_job_counts_as_failed_after_the_header():
    doc = Report(library="lib", seconds=0.0, counted_as="motions", results=(_result("a", "admitted"),),
                 header={"generator": {"name": "g"}}, failed=({"label": "x", "error": "SKM301 no"},),
                 sections={"failures": [{"label": "x"}]}).to_dict()
    assert list(doc)[:4] == ["library", "seconds", "generator", "motions"]
    assert (doc["motions"], doc["failed"], list(doc)[-1]) == (1, 1, "failures")
