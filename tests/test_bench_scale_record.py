"""``bench scale``'s figures recorded per size (scale.json, scale.md) and shown under ``bench speed``'s compose."""

from __future__ import annotations

import json

from skillmotion_bench.scale_record import record_result
from skillmotion_bench.speed import recorded_scale, summary


def _result(n: int, compose_ms: float) -> dict:
    return {"assets": n, "real_clips": 352, "build_s": 2.0, "index_bytes": 2000 * n, "index_bytes_per_asset": 2000.0,
            "open_ms": 10.0, "open_cpu_ms": 5.0, "ls_select_ms": 20.0, "ls_select_cpu_ms": 9.0, "ls_select_rows": 40,
            "compose_ms": compose_ms, "compose_cpu_ms": 150.0, "compose_again_ms": 90.0, "compose_again_cpu_ms": 80.0,
            "compose_parts_ms": {"open_ms": 10.0, "screen_ms": 30.0, "compose_ms": 120.0, "candidates": 380.0},
            "peak_rss_mib": 400.0, "add_1_ms": 40.0, "add_1_cpu_ms": 30.0, "add_1_max_ms": 45.0,
            "add_1000_ms": 3000.0, "targets": {"compose_ms": f"missed by {compose_ms - 100:.1f}"},
            "load_avg_1min": [1.0, 1.2]}


def test_each_size_is_recorded_and_replaced_and_speed_reads_them(tmp_path):
    record_result(_result(3000, 400.0), tmp_path)
    record_result(_result(500, 300.0), tmp_path)
    record_result(_result(500, 200.0), tmp_path)  # a later run of a size replaces it
    doc = json.loads((tmp_path / "scale.json").read_text())
    assert list(doc["sizes"]) == ["500", "3000"] and doc["sizes"]["500"]["compose_ms"] == 200.0
    md = (tmp_path / "scale.md").read_text()
    assert "| | 500 | 3,000 |" in md and "| compose 8 skills incl. open (ms; CPU) | 200 (150) | 400 (150) |" in md
    assert "- 3,000 assets, compose_ms: missed by 300.0" in md
    at_scale = recorded_scale(tmp_path / "scale.json")
    assert at_scale["3000"]["compose_ms"] == 400.0 and at_scale["500"]["measured"]
    text = summary({"compose": {"ms_8_skills_500_assets_incl_load": 1.0, "sizes": [], "at_scale": at_scale}})
    assert "at 3,000 assets (recorded" in text and "compose 8 skills 400.0 ms" in text
    assert recorded_scale(tmp_path / "none.json") == {}
