"""The catalogue in a real browser: headless Chromium opens the site from disk and from a static server.

Skipped with the reason where Chromium is absent (``make test`` installs Debian's where it can).
"""

from __future__ import annotations

import io
import shlex
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from catalogue_fixtures import QUARANTINED, TRACKED, add_composed, build_library

from skillmotion.cli import build_parser
from skillmotion_viewer.catalogue.build import build_catalogue
from skillmotion_viewer.catalogue.headless import LOADED, Browser, find_chromium

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (make chromium, or apt-get install "
                                                          "chromium; SKILLMOTION_CHROMIUM names another)")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    lib = build_library(tmp_path_factory.mktemp("lib") / "lib.skm-lib")
    add_composed(lib)
    out = tmp_path_factory.mktemp("site") / "catalogue"
    build_catalogue(lib, out, workers=1)
    return out


@pytest.fixture(scope="module")
def page(site):
    assert CHROMIUM is not None
    with Browser(CHROMIUM, width=1400, height=900) as b:
        b.open((site / "index.html").as_uri(), LOADED)
        yield b
        assert b.errors == []  # the page threw nothing


def cards(b: Browser) -> int:
    return b.evaluate("document.querySelectorAll('#cards .card').length")


@pytest.mark.slow
def test_cards_render_with_evidence_and_flags(page):
    assert cards(page) == 10
    assert page.evaluate("document.getElementById('count').textContent") == "10 of 10 assets"
    text = page.evaluate(f"document.querySelector('.card[data-id=\"{TRACKED}\"]').innerText")
    assert "squat" in text and "twist2" in text and "0.071" in text and "0.293" in text and "frame 100" in text
    broken = page.evaluate(f"document.querySelector('.card[data-id=\"{QUARANTINED}\"]').innerText")
    assert "quarantined" in broken and "SKM403" in broken
    composed = page.evaluate("document.querySelector('.card[data-id^=\"composed/\"] details').innerText")
    assert "segments" in composed


def test_a_filter_changes_the_count_and_the_facet_counts(page):
    page.evaluate("SKM.toggleFacet('status', 'quarantined', true)")
    assert cards(page) == 1
    assert page.evaluate("document.getElementById('count').textContent") == "1 of 10 assets"
    page.evaluate("SKM.toggleFacet('status', 'quarantined', false)")
    page.evaluate("(() => { const s = document.getElementById('search'); s.value = 'squat'; "
                  "s.dispatchEvent(new Event('input')); })()")
    squats = cards(page)
    counts = page.evaluate("[...document.querySelectorAll('.facet[data-facet=status] label')]"
                           ".map(l => l.innerText.replace(/\\s+/g, ' ').trim())")
    page.evaluate("(() => { const s = document.getElementById('search'); s.value = ''; "
                  "s.dispatchEvent(new Event('input')); })()")
    assert 0 < squats < 10
    assert sum(int(c.rsplit(" ", 1)[1]) for c in counts) == squats  # the status counts follow the search
    box = page.evaluate("(() => { const i = [...document.querySelectorAll('.facet[data-facet=flags] input')]"
                        ".find(x => x.dataset.value === 'floating'); i.click(); return SKM.state.matches.length; })()")
    assert 0 < box < 10
    page.evaluate("SKM.toggleFacet('flags', 'floating', false)")
    assert cards(page) == 10


def _canvas_clip(page: Browser, asset_id: str) -> dict:
    page.evaluate(f"document.querySelector('.card[data-id=\"{asset_id}\"]').scrollIntoView()")
    r = page.evaluate(f"(() => {{ const c = document.querySelector('.card[data-id=\"{asset_id}\"] canvas')"
                      ".getBoundingClientRect(); return {x: c.x, y: c.y, width: c.width, height: c.height, "
                      "sx: window.scrollX, sy: window.scrollY}; })()")
    return r


def _shot(page: Browser, clip: dict) -> np.ndarray:
    """The canvas on screen (the clip is in page coordinates: the viewport's plus the scroll)."""
    return _pixels(page.screenshot({"x": clip["x"] + clip["sx"], "y": clip["y"] + clip["sy"],
                                    "width": clip["width"], "height": clip["height"]}))


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


@pytest.mark.slow
def test_a_preview_animates_on_hover(page):
    walk = "generated/walk-0"
    clip = _canvas_clip(page, walk)
    page.hover(clip["x"] + clip["width"] / 2, clip["y"] + clip["height"] / 2)
    n = page.evaluate(f"SKM.state.assets.find(a => a.id === {walk!r}).n")
    page.wait_for(f"SKM.state.previews.has({n})")
    time.sleep(0.3)
    first = _shot(page, clip)
    time.sleep(0.6)
    second = _shot(page, clip)
    changed = (np.abs(first - second).sum(axis=2) > 30).mean()
    assert changed > 0.002, f"only {changed:.4%} of the preview's pixels changed"
    label = page.evaluate(f"document.querySelector('.card[data-id=\"{walk}\"] .t').textContent")
    assert label.endswith("s / 4.00 s") and not label.startswith("0.00")
    page.hover(1, 1)  # leaving the canvas pauses it


def _select(page: Browser, *ids: str) -> None:
    for i in ids:
        page.evaluate(f"(() => {{ const a = SKM.state.assets.find(x => x.id === {i!r}); SKM.select(a, true); }})()")


def _command(page: Browser, kind: str) -> list[str]:
    page.evaluate(f"(() => {{ const k = document.getElementById('command-kind'); k.value = '{kind}'; "
                  "k.dispatchEvent(new Event('change')); })()")
    page.evaluate("document.getElementById('copy').click()")
    copied = page.wait_for("SKM.state.copied")
    assert copied == page.evaluate("document.getElementById('command').value")
    return shlex.split(copied)


def test_the_copied_command_selects_exactly_the_chosen_assets(page, site):
    from skillmotion_runner.cli import _library_ids

    page.evaluate("document.getElementById('select-none').click()")
    _select(page, "generated/walk-1", TRACKED, QUARANTINED)
    parser = build_parser()
    lib = page.evaluate("SKM.state.doc.library")

    run = parser.parse_args(_command(page, "run")[1:])
    assert run.command == "run" and run.assets == [lib]
    assert _library_ids(Path(lib), run.select, None) == ["generated/squat-1", "generated/walk-1"]
    assert "not admitted left out" in page.evaluate("document.getElementById('command-note').textContent")

    compose = parser.parse_args(_command(page, "compose")[1:])
    assert compose.command == "compose" and compose.plan == "walk forward,squat,wave"
    assert str(compose.library) == lib

    export = parser.parse_args(_command(page, "export")[1:])
    assert export.command == "export" and str(export.library) == lib
    assert export.sources == ["generated/walk-1", TRACKED, QUARANTINED]

    page.evaluate("document.getElementById('select-none').click()")
    page.evaluate("SKM.state.search = 'generated/walk'; SKM.apply()")
    page.evaluate("document.getElementById('select-all').click()")
    run = parser.parse_args(_command(page, "run")[1:])
    assert run.select == ["generated/walk-*"]  # the whole selection as one glob when it is exactly that
    assert _library_ids(Path(lib), run.select, None) == ["generated/walk-0", "generated/walk-1"]
    page.evaluate("document.getElementById('select-none').click(); SKM.state.search = ''; SKM.apply()")


@pytest.mark.slow
def test_the_site_works_from_a_static_server(site):
    import functools
    import http.server

    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    server.RequestHandlerClass.log_message = lambda *a: None  # type: ignore[method-assign]
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        assert CHROMIUM is not None
        with Browser(CHROMIUM) as b:
            b.open(f"http://127.0.0.1:{server.server_address[1]}/index.html", LOADED)
            assert cards(b) == 10
            n = b.evaluate("SKM.state.assets[0].n")
            assert b.evaluate(f"SKM.loadPreview({n}).then(p => p.length)") > 0
            assert b.errors == []
    finally:
        server.shutdown()
        server.server_close()
