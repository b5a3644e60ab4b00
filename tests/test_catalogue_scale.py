"""The catalogue page at the issue's scale, in headless Chromium: 3,000 cards, of which only those that fill
the window are in the page, filters and facet counts that agree with the records, and a filter's
main-thread CPU time within the 100 ms the page is held to (CPU, not wall: the machine may be shared).

The records are made here rather than by building a 3,000-asset library (minutes); the page is written
by the catalogue's own writer.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from skillmotion_io.kinematics import kinematics_for
from skillmotion_viewer.catalogue.build import DEFAULT_PROFILE, write_page
from skillmotion_viewer.catalogue.headless import LOADED, Browser, _task_ms, _timed, find_chromium
from skillmotion_viewer.catalogue.preview import skeleton_for

CHROMIUM = find_chromium()
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (make chromium, or apt-get install "
                                                           "chromium; SKILLMOTION_CHROMIUM names another)")]
N = 3000
STATUSES = ("admitted", "admitted", "admitted", "repaired", "quarantined")
FLAGS = ("floating", "ground_penetration", "foot_skating", "joint_limit", "glitch")


def record(n: int) -> dict:
    label = f"skill {n % 40}"
    flags = [f for k, f in enumerate(FLAGS) if n % (k + 3) == 0]
    tracker = [{"tracker": "twist2", "result": "pass" if n % 9 else "fail", "mean": 0.05 + n % 7 / 100,
                "peak": 0.2, "exit": 90, "fall": None}] if n % 2 else []
    return {"id": f"set-{n % 6}/clip-{n:05d}", "label": label, "aliases": [f"alias {n % 13}"],
            "dataset": f"set-{n % 6}", "licence": "MIT", "source": ("motion_library", "generative")[n % 2],
            "duration": 1.0 + n % 17, "fps": 30.0, "frames": 30 + n % 510, "status": STATUSES[n % 5],
            "codes": ["SKM403"] if n % 5 == 4 else [], "reasons": "too fast" if n % 5 == 4 else "",
            "trackers": tracker, "n": n, "flags": flags, "flag_notes": [f"{f} here" for f in flags]}


@pytest.fixture(scope="module")
def records() -> list[dict]:
    return [record(n) for n in range(N)]


@pytest.fixture(scope="module")
def page(records, tmp_path_factory):
    site = tmp_path_factory.mktemp("scale") / "catalogue"
    site.mkdir()
    write_page(site, Path("scale.skm-lib"), records, skeleton_for(kinematics_for(DEFAULT_PROFILE)).to_dict())
    assert CHROMIUM is not None
    with Browser(CHROMIUM, width=1400, height=900) as b:
        b.call("Performance.enable", timeDomain="threadTicks")
        b.open((site / "index.html").as_uri(), LOADED, timeout_s=60)
        yield b
        assert b.errors == []


def cards(b: Browser) -> int:
    return b.evaluate("document.querySelectorAll('#cards .card').length")


def facet_counts(b: Browser, key: str) -> dict[str, int]:
    rows = b.evaluate(f"[...document.querySelectorAll('.facet[data-facet={key}] label')]"
                      ".map(l => [l.querySelector('input').dataset.value, l.querySelector('.n').textContent])")
    return {v: int(n) for v, n in rows if int(n)}  # a value no asset would match shows 0


def test_only_the_cards_that_fill_the_window_are_in_the_page(page):
    assert page.evaluate("document.getElementById('count').textContent") == f"{N} of {N} assets"
    first = cards(page)
    assert 0 < first <= 40
    page.evaluate("window.scrollTo(0, document.body.scrollHeight)")
    page.wait_for(f"document.querySelectorAll('#cards .card').length > {first}")
    page.evaluate("window.scrollTo(0, 0)")


def test_filters_and_counts_agree_with_the_records(page, records):
    assert facet_counts(page, "status") == Counter(r["status"] for r in records)
    page.evaluate("SKM.toggleFacet('status', 'quarantined', true)")
    quarantined = [r for r in records if r["status"] == "quarantined"]
    assert page.evaluate("SKM.state.matches.length") == len(quarantined)
    assert facet_counts(page, "status")["admitted"] == sum(r["status"] == "admitted" for r in records)
    assert facet_counts(page, "label") == Counter(r["label"] for r in quarantined)  # counts follow the choice
    page.evaluate("SKM.toggleFacet('flags', 'joint_limit', true)")
    both = [r for r in quarantined if "joint_limit" in r["flags"]]
    assert page.evaluate("SKM.state.matches.length") == len(both)
    page.evaluate("SKM.toggleFacet('status', 'quarantined', false); SKM.toggleFacet('flags', 'joint_limit', false)")
    page.evaluate("SKM.state.search = 'skill 7 alias'; SKM.apply()")  # every word, anywhere in the card's keys
    keys = [f"{r['id']} {r['label']} {' '.join(r['aliases'])} {r['dataset']} {r['source']}".lower() for r in records]
    assert page.evaluate("SKM.state.matches.length") == sum(all(w in k for w in ("skill", "7", "alias")) for k in keys)
    page.evaluate("SKM.state.sort = 'duration'; SKM.apply()")
    shown = page.evaluate("SKM.state.matches.slice(0, 5).map(a => a.duration)")
    assert shown == sorted(shown, reverse=True)
    page.evaluate("SKM.state.search = ''; SKM.state.sort = 'id'; SKM.apply()")
    ids = page.evaluate("SKM.state.matches.map(a => a.id)")
    assert ids == sorted(r["id"] for r in records)


def test_a_filter_costs_the_page_under_100_ms_of_cpu(page):
    cpu = []
    for value in ("quarantined", "repaired", "admitted"):
        for on in ("true", "false"):
            cpu.append(_timed(page, f"SKM.toggleFacet('status', {json.dumps(value)}, {on})")[1])
    assert sorted(cpu)[len(cpu) // 2] < 100.0, cpu
    assert _task_ms(page) > 0
