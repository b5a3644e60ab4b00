"""Render a recording to PNG in Rerun's own viewer, headless: what the user would see.

How: start ``rerun --headless`` (an offscreen viewer, no window, no X server) on a free port
with a fixed window size, drive it with ``rerun.experimental.ViewerClient``: open the ``.rrd``,
wait until it has loaded and its blueprint's views exist, hide the top bar (menus and the
"software rasterizer" badge are not part of the picture), put the time cursor on the asked-for
time, paused, aim the camera at the robot there, wait until the start-up notifications
have faded and take the screenshot, of the whole layout or of the 3D view alone.

Limits: the viewer needs a Vulkan adapter. Without a GPU that is Mesa's software rasterizer
(llvmpipe, Debian packages ``mesa-vulkan-drivers`` and ``libvulkan1``); one picture takes about
4-6 s of wall time, 3 of them waiting for the toasts. Without Vulkan, wgpu falls back to GL and the
viewer panics after answering its first calls ("Failed to get render context"):
``ScreenshotUnavailable`` (SKM902) carries its last words. A stuck viewer is killed at
``timeout_s``. The hidden top bar leaves a blank strip (36 px at 1280x720) at the top. The
viewer is ours: started and ended by its process id, never by name.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skillmotion_io.core.errors import SkillMotionError
from skillmotion_viewer.blueprints import XY, eye
from skillmotion_viewer.recorder import TIME, to_ns

DEFAULT_SIZE = (1280, 720)  # logical points; a full layout's PNG is 250-300 KB
DEFAULT_TIMEOUT_S = 60.0
_POLL_S = 0.1
TOAST_S = 3.0  # s after start: the viewer's start-up toasts are gone by then (measured: < 2.3 s)


class ScreenshotUnavailable(SkillMotionError):
    """The headless viewer could not start or render here (no Vulkan adapter, no rerun binary)."""

    code = "SKM902"  # SKM9xx: the environment (SPEC.md section 11)


@dataclass(frozen=True)
class Shot:
    path: Path
    width: int
    height: int
    time_s: float
    view: str  # "layout" or the 3D view's name
    wall_s: float


def rerun_executable() -> str:
    """The ``rerun`` next to this interpreter (the venv's), else the one on PATH."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file():
        return str(here)
    found = shutil.which("rerun")
    if not found:
        raise ScreenshotUnavailable("no 'rerun' executable (it comes with rerun-sdk)")
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _png_size(data: bytes) -> tuple[int, int]:
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ScreenshotUnavailable("the viewer returned something that is not a PNG")
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


class HeadlessViewer:
    """A private headless viewer process and a client connected to it (a context manager)."""

    def __init__(self, size: tuple[int, int] = DEFAULT_SIZE, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.size = size
        self.started = time.monotonic()
        self.deadline = self.started + timeout_s
        self.port = _free_port()
        self._log = tempfile.TemporaryFile()
        env = dict(os.environ)
        env.setdefault("RUST_LOG", "warn")
        env.setdefault("RERUN_ANALYTICS", "0")
        self.proc = subprocess.Popen(
            [rerun_executable(), "--headless", "--port", str(self.port), "--window-size", f"{size[0]}x{size[1]}",
             "--hide-welcome-screen", "--memory-limit", "2GB"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._log, env=env)
        self.client = self._connect()

    def __enter__(self) -> HeadlessViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _last_words(self) -> str:
        self._log.seek(0)
        lines = [ln.strip() for ln in self._log.read().decode(errors="replace").splitlines() if ln.strip()]
        lines = [ln for ln in lines if not re.match(r"(\d+: |at )", ln)]  # no backtrace frames
        useful = [ln for ln in lines if "rror" in ln or "panic" in ln or "adapter" in ln] or lines
        return " | ".join(useful[-3:])[-600:] or "no output"

    def _check_alive(self) -> None:
        if self.proc.poll() is not None:
            raise ScreenshotUnavailable(f"the headless Rerun viewer exited with code {self.proc.returncode}: "
                                        f"{self._last_words()}")
        if time.monotonic() > self.deadline:
            raise ScreenshotUnavailable(f"the headless Rerun viewer did not answer in time: {self._last_words()}")

    def call(self, method: str, *args: object, **kwargs: object) -> Any:
        """``client.<method>(...)``; a failure becomes ScreenshotUnavailable with the viewer's last words.

        A viewer without a usable adapter answers its first calls and then panics ("Failed to get
        render context"), so any call can be the one that finds it gone.
        """
        try:
            return getattr(self.client, method)(*args, **kwargs)
        except Exception as exc:
            try:
                self.proc.wait(timeout=2)  # let a dying viewer finish writing its reason
            except subprocess.TimeoutExpired:
                pass
            state = "exited" if self.proc.poll() is not None else "failed"
            raise ScreenshotUnavailable(f"the headless Rerun viewer {state} ({method}: {exc}): "
                                        f"{self._last_words()}") from exc

    def probe(self) -> None:
        """Render one small picture of the empty viewer: proves the renderer works here."""
        _png_size(self.call("take_screenshot", max_size=64))

    def _connect(self):  # -> rerun.experimental.ViewerClient, imported lazily
        from rerun.experimental import ViewerClient

        url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        while True:
            self._check_alive()
            try:
                client = ViewerClient(url)
                client.get_state()
                return client
            except Exception:  # not listening yet
                time.sleep(_POLL_S)

    def load(self, rrd: Path) -> list:
        """Open ``rrd`` and wait until it is the active recording and its views exist; returns the views."""
        self.call("open", str(Path(rrd).resolve()))
        while True:
            self._check_alive()
            state = self.call("get_state")
            if not state.loading and state.active_recording is not None and state.views:
                return list(state.views)
            time.sleep(_POLL_S)

    def frame_for_picture(self, look_xy: XY | None) -> None:
        """Hide the top bar and, given ``look_xy``, aim every 3D view's camera at that spot.

        The stored blueprint is read back, changed in these two places and written again, so the
        picture keeps the layout the recording opens with.
        """
        bp = self.call("get_blueprint")
        layout = dict(bp.blueprint)
        layout["/top_panel"] = {"PanelBlueprint": {"state": "Hidden"}}
        if look_xy is not None:
            position, target = eye(look_xy)
            for key in [k for k in layout if k.endswith("/EyeControls3D")]:
                layout[key] = {"EyeControls3D": {**layout[key].get("EyeControls3D", {}), "position": position,
                                                 "look_target": target}}
        self.call("set_blueprint", layout, store_id=bp.store_id)

    def settle(self) -> None:
        """Wait until start-up notifications have faded (they are toasts over the top right)."""
        while time.monotonic() - self.started < TOAST_S:
            self._check_alive()
            time.sleep(_POLL_S)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._log.close()


def render(rrd: Path, out: Path, *, time_s: float = 0.0, look_xy: XY | None = None,
           size: tuple[int, int] = DEFAULT_SIZE, scene_only: bool = False,
           timeout_s: float = DEFAULT_TIMEOUT_S) -> Shot:
    """Write a PNG of ``rrd`` at ``time_s`` on the ``time`` timeline; the whole layout or the 3D view.

    ``look_xy``: where the robot stands at that time, for the camera (default: the stored one).
    """
    t0 = time.monotonic()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        data, name = _capture(rrd, time_s, look_xy, size, scene_only, timeout_s)
    except ScreenshotUnavailable as exc:
        exc.path = str(rrd)
        raise
    width, height = _png_size(data)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, out)
    return Shot(path=out, width=width, height=height, time_s=float(time_s), view=name,
                wall_s=time.monotonic() - t0)


def _capture(rrd: Path, time_s: float, look_xy: XY | None, size: tuple[int, int], scene_only: bool,
             timeout_s: float) -> tuple[bytes, str]:
    with HeadlessViewer(size, timeout_s) as viewer:
        views = viewer.load(rrd)
        viewer.frame_for_picture(look_xy)
        # the cursor on the very nanosecond the frame was logged at (recorder.to_ns), not before it
        viewer.call("set_time", TIME, duration=to_ns(time_s)[()], play_state="paused")
        viewer.settle()
        view_id, name = None, "layout"
        if scene_only:
            scene = [v for v in views if v.view_class == "3D"]
            if not scene:
                raise ScreenshotUnavailable("the recording's layout has no 3D view")
            view_id, name = scene[0].view_id, scene[0].name
        return viewer.call("take_screenshot", view_id), name
