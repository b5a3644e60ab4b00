"""Drive headless Chromium over the DevTools protocol: the catalogue's browser tests and timings.

The system's Chromium (Debian's ``chromium``) is started with a private profile and a
DevTools port; one page is driven through its WebSocket (the ``websockets`` package, a dev
dependency). ``python -m skillmotion_viewer.catalogue.headless SITE`` prints the page's own timings
(``performance.now()``): load to first cards, and three filters chosen and cleared.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


def find_chromium() -> str | None:
    """The browser executable: $SKILLMOTION_CHROMIUM, else the first of :data:`CHROMIUM_NAMES` on PATH."""
    explicit = os.environ.get("SKILLMOTION_CHROMIUM")
    if explicit:
        return explicit if Path(explicit).is_file() else None
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


class BrowserError(RuntimeError):
    pass


class Browser:
    """One headless Chromium with one page; use as a context manager."""

    def __init__(self, executable: str, *, width: int = 1400, height: int = 900) -> None:
        self.profile = tempfile.mkdtemp(prefix="skm-chromium-")
        args = [executable, "--headless=new", "--remote-debugging-port=0", f"--user-data-dir={self.profile}",
                "--no-first-run", "--no-default-browser-check", "--disable-gpu", "--disable-extensions",
                f"--window-size={width},{height}", "--allow-file-access-from-files", "about:blank"]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            args.insert(1, "--no-sandbox")  # Chromium refuses to run as root with its sandbox
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self._next = 0
        self._stack = contextlib.ExitStack()
        self.errors: list[str] = []  # exceptions the page threw
        try:
            self.ws = self._connect()
            self.call("Page.enable")
            self.call("Runtime.enable")
            self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                      mobile=False)
        except BaseException:
            self.close()
            raise

    def _connect(self) -> Any:
        from websockets.sync.client import connect

        assert self.proc.stderr is not None
        deadline = time.monotonic() + 30
        port = None
        while port is None and time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line and self.proc.poll() is not None:
                raise BrowserError(f"chromium exited with {self.proc.returncode} before DevTools listened")
            m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            port = int(m.group(1)) if m else None
        if port is None:
            raise BrowserError("chromium did not open its DevTools port within 30 s")
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            pages = [t for t in json.loads(r.read()) if t.get("type") == "page"]
        if not pages:
            raise BrowserError("chromium has no page to drive")
        return self._stack.enter_context(connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=10))

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stack.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        shutil.rmtree(self.profile, ignore_errors=True)

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self._next += 1
        self.ws.send(json.dumps({"id": self._next, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=60))
            if msg.get("method") == "Runtime.exceptionThrown":
                detail = msg["params"]["exceptionDetails"]
                self.errors.append(str(detail.get("exception", {}).get("description", detail.get("text"))))
            if msg.get("id") == self._next:
                if "error" in msg:
                    raise BrowserError(f"{method}: {msg['error'].get('message')}")
                return msg.get("result", {})

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression (awaited when it is a promise); a thrown error raises."""
        res = self.call("Runtime.evaluate", expression=expression, awaitPromise=True, returnByValue=True)
        if "exceptionDetails" in res:
            detail = res["exceptionDetails"]
            raise BrowserError(f"{expression[:60]}: {detail.get('exception', {}).get('description', detail)}")
        return res["result"].get("value")

    def open(self, url: str, ready: str, timeout_s: float = 30.0) -> None:
        """Navigate to ``url`` and wait until the expression ``ready`` is truthy."""
        self.call("Page.navigate", url=url)
        self.wait_for(ready, timeout_s)

    def wait_for(self, expression: str, timeout_s: float = 10.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                value = self.evaluate(expression)
            except BrowserError:
                value = None
            if value:
                return value
            time.sleep(0.05)
        raise BrowserError(f"timed out waiting for {expression}" + (f"; the page threw: {self.errors[0]}"
                                                                      if self.errors else ""))

    def screenshot(self, clip: dict[str, float] | None = None) -> bytes:
        params: dict[str, Any] = {"format": "png"}
        if clip is not None:
            params["clip"] = {**clip, "scale": 1}
        return base64.b64decode(self.call("Page.captureScreenshot", **params)["data"])

    def hover(self, x: float, y: float) -> None:
        self.call("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)


LOADED = "typeof SKM !== 'undefined' && SKM.state.timing.loaded_ms"


def _task_ms(b: Browser) -> float:
    """The page's main-thread busy time so far in CPU milliseconds (DevTools' TaskDuration in thread ticks):
    what the page's work costs whatever else the machine runs."""
    metrics = {m["name"]: m["value"] for m in b.call("Performance.getMetrics")["metrics"]}
    return float(metrics["TaskDuration"]) * 1000.0


def _filters(b: Browser, search: str | None) -> dict[str, tuple[str, str]]:
    """The filters timed, each as the JavaScript that chooses it and the one that clears it: the first asset's
    status, the library's most frequent quality flag, and a search (``search``, else the first asset's label)."""
    status = b.evaluate("SKM.state.assets[0].status")
    flag = b.evaluate("(() => { const n = {}; SKM.state.assets.forEach(a => a.flags.forEach(f => n[f] = (n[f] || 0) + 1));"
                      " return Object.keys(n).sort((x, y) => n[y] - n[x])[0] || null; })()")
    words = search if search is not None else b.evaluate("SKM.state.assets[0].label.toLowerCase()")
    out = {"status": (f"SKM.toggleFacet('status', {json.dumps(status)}, true)",
                      f"SKM.toggleFacet('status', {json.dumps(status)}, false)")}
    if flag:
        out["flag"] = (f"SKM.toggleFacet('flags', {json.dumps(flag)}, true)",
                       f"SKM.toggleFacet('flags', {json.dumps(flag)}, false)")
    out["search"] = (f"SKM.state.search = {json.dumps(words)}; SKM.apply()", "SKM.state.search = ''; SKM.apply()")
    return out


def _timed(b: Browser, change: str) -> tuple[float, float]:
    """Wall ms (``performance.now()`` in the page, the layout of what it shows included) and main-thread CPU ms."""
    before = _task_ms(b)
    ms = b.evaluate(f"(() => {{ const t0 = performance.now(); {change}; document.body.offsetHeight; "
                    "return performance.now() - t0; })()")
    return float(ms), _task_ms(b) - before


def _median(xs: list[float]) -> float:
    return round(statistics.median(xs), 1)


def _filter_timings(b: Browser, search: str | None, repeats: int) -> dict[str, Any]:
    out = {}
    for name, (on, off) in _filters(b, search).items():
        wall, cpu, matches = [], [], 0
        for _ in range(repeats):
            for change in (on, off):
                ms, c = _timed(b, change)
                wall.append(ms)
                cpu.append(c)
                if change == on:
                    matches = b.evaluate("SKM.state.matches.length")
        out[name] = {"filter": on, "wall_ms": _median(wall), "wall_ms_max": round(max(wall), 1),
                     "cpu_ms": _median(cpu), "matches": matches}
    return out


def page_timings(site: Path, executable: str, search: str | None = None, *, loads: int = 3,
                 repeats: int = 5) -> dict[str, Any]:
    """The page's own timings for ``site``, each measured with ``performance.now()`` in the page (wall) and as
    main-thread CPU time: navigation to the first cards in ``loads`` fresh browsers, and each filter of
    :func:`_filters` chosen and cleared ``repeats`` times with the layout of the cards it shows (medians and
    the largest; ``filter_ms`` is the slowest filter's median)."""
    url = (site.resolve() / "index.html").as_uri()
    loaded, rendered, load_cpu = [], [], []
    filters: dict[str, Any] = {}
    total = 0
    for i in range(max(1, loads)):
        with Browser(executable) as b:
            b.call("Performance.enable", timeDomain="threadTicks")
            b.open(url, LOADED, timeout_s=60)
            timing = b.evaluate("SKM.state.timing")
            loaded.append(timing["loaded_ms"])
            rendered.append(timing["render_ms"])
            load_cpu.append(_task_ms(b))
            if i == max(1, loads) - 1:
                total = b.evaluate("SKM.state.assets.length")
                filters = _filter_timings(b, search, repeats)
    slowest = max(filters.values(), key=lambda f: f["wall_ms"])
    return {"assets": total, "loaded_ms": _median(loaded), "loaded_ms_max": round(max(loaded), 1),
            "render_ms": _median(rendered), "load_cpu_ms": _median(load_cpu), "filter_ms": slowest["wall_ms"],
            "filter_ms_max": max(f["wall_ms_max"] for f in filters.values()),
            "filter_cpu_ms": max(f["cpu_ms"] for f in filters.values()), "filters": filters,
            "load_average": round(os.getloadavg()[0], 2) if hasattr(os, "getloadavg") else None}


def screenshot(site: Path, executable: str, out: Path, *, search: str | None = None, sort: str | None = None,
               select: tuple[str, ...] = (), hover: int = 0) -> None:
    """A PNG of the page as a user sees it: after ``search``, sorted by ``sort``, with ``select`` ids selected
    (the run command shown) and the ``hover``-th card's preview playing for a second."""
    with Browser(executable, width=1400, height=860) as b:
        b.open((site.resolve() / "index.html").as_uri(), LOADED, timeout_s=60)
        if sort:
            b.evaluate(f"(() => {{ const s = document.getElementById('sort'); s.value = {json.dumps(sort)}; "
                       "s.dispatchEvent(new Event('change')); })()")
        if search:
            b.evaluate(f"(() => {{ const s = document.getElementById('search'); s.value = {json.dumps(search)}; "
                       "s.dispatchEvent(new Event('input')); })()")
        for asset_id in select:
            b.evaluate(f"(() => {{ const a = SKM.state.assets.find(x => x.id === {json.dumps(asset_id)}); "
                       "if (a) SKM.select(a, true); })()")
        time.sleep(1.0)  # the visible previews load and draw their first frame
        x, y = b.evaluate(f"(() => {{ const c = document.querySelectorAll('.card canvas')[{hover}]"
                          ".getBoundingClientRect(); return [c.x + c.width / 2, c.y + c.height / 2]; })()")
        b.hover(x, y)
        time.sleep(1.0)
        out.write_bytes(b.screenshot())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="time a catalogue site in headless Chromium, or take a screenshot")
    p.add_argument("site", type=Path)
    p.add_argument("--search", help="the search timed (default: the first asset's label; with --screenshot: search first)")
    p.add_argument("--loads", type=int, default=3, help="page loads timed, each in a fresh browser (default 3)")
    p.add_argument("--repeats", type=int, default=5, help="times each filter is chosen and cleared (default 5)")
    p.add_argument("--screenshot", type=Path, metavar="OUT.png", help="write a screenshot instead of timing")
    p.add_argument("--sort", help="with --screenshot: sort by this (id, label, duration, error, status, flags)")
    p.add_argument("--select", action="append", default=[], metavar="ID", help="with --screenshot: select this id")
    p.add_argument("--hover", type=int, default=0, metavar="N", help="with --screenshot: play the N-th card")
    args = p.parse_args(argv)
    exe = find_chromium()
    if exe is None:
        print("no chromium on PATH (apt-get install chromium)", file=sys.stderr)
        return 2
    if args.screenshot is not None:
        screenshot(args.site, exe, args.screenshot, search=args.search, sort=args.sort, select=tuple(args.select), hover=args.hover)
        return 0
    print(json.dumps(page_timings(args.site, exe, args.search, loads=args.loads, repeats=args.repeats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
