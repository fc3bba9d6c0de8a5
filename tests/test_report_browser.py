"""The report page in a real headless browser (Debian's chromium), driven over the DevTools protocol.

Checks: the page loads with no console errors or uncaught exceptions; WebGL works and the
plotly 3-D scene draws a non-empty canvas (screenshot pixel statistics of the canvas region)
with nothing drawn at its bottom edge; all animation frames reach the browser; Play advances
the frames (index, slider, backbone data), Pause stops them, the slider shows a frame and the
picture changes; the whole-scene view widens the axes; no network request other than
``file:``/``data:``/``blob:`` is made (every other request is intercepted with ``Fetch`` and
failed, and the test fails). ``launch_chromium`` is also what bench/bench_cli.py --browser uses.

Chromium is launched with ``--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
--disable-background-networking --disable-component-update --disable-sync
--user-data-dir=<fresh tmp dir>`` and, for WebGL without a GPU, SwiftShader through ANGLE:
``--use-gl=angle --use-angle=swiftshader --enable-unsafe-swiftshader``.

Without chromium the test is skipped, unless ``TENDRIL_REQUIRE_BROWSER=1`` (CI), then it fails.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import shutil
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.output.plots import write_plots
from planner.output.report import MAX_FRAMES, write_report

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-extensions", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
    "--window-size=1280,1000", "--remote-debugging-port=0", "--remote-allow-origins=*",
)
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:", "chrome-error:", "devtools:")




def _chromium() -> str | None:
    for c in CHROMIUM_CANDIDATES:
        if os.path.exists(c) and os.access(c, os.X_OK):
            return c
    return shutil.which("chromium")


class DevTools:
    """Minimal Chrome DevTools Protocol client over one page's websocket (websocket-client)."""

    def __init__(self, ws_url: str) -> None:
        import websocket

        self.ws = websocket.create_connection(ws_url, timeout=60, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict[str, Any]] = []

    def _handle_event(self, msg: dict[str, Any]) -> None:
        self.events.append(msg)
        if msg.get("method") == "Fetch.requestPaused":  # a non-local request: record (done) and fail it
            self.send_nowait("Fetch.failRequest", requestId=msg["params"]["requestId"],
                             errorReason="BlockedByClient")

    def send_nowait(self, method: str, **params: Any) -> int:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        return self.next_id

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        mid = self.send_nowait(method, **params)
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == mid:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if "method" in msg:
                self._handle_event(msg)

    def pump(self, seconds: float) -> None:
        """Collect events for ``seconds``."""
        import websocket

        end = time.monotonic() + seconds
        self.ws.settimeout(0.1)
        try:
            while time.monotonic() < end:
                try:
                    msg = json.loads(self.ws.recv())
                except websocket.WebSocketTimeoutException:
                    continue
                if "method" in msg:
                    self._handle_event(msg)
        finally:
            self.ws.settimeout(60)

    def evaluate(self, expression: str, await_promise: bool = False) -> Any:
        res = self.call("Runtime.evaluate", expression=expression, returnByValue=True,
                        awaitPromise=await_promise)
        if "exceptionDetails" in res:
            raise RuntimeError(f"JS error in {expression!r}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float = 60.0) -> Any:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            value = self.evaluate(expression)
            if value:
                return value
            self.pump(0.25)
        raise TimeoutError(f"timed out waiting for {expression}")

    def close(self) -> None:
        self.ws.close()


@contextlib.contextmanager
def launch_chromium(exe: str, workdir: Path) -> Iterator[DevTools]:
    """Start ``exe`` headless (CHROMIUM_FLAGS, a fresh profile under ``workdir``) and yield a
    DevTools client of its first page; the browser is stopped on exit."""
    profile = workdir / "chromium-profile"
    profile.mkdir()
    log = open(workdir / "chromium.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
                            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    dt = None
    try:
        port_file = profile / "DevToolsActivePort"
        end = time.monotonic() + 60
        while not (port_file.exists() and port_file.read_text().strip()):
            if proc.poll() is not None or time.monotonic() > end:
                tail = (workdir / "chromium.log").read_text(errors="replace")[-2000:]
                raise RuntimeError(f"chromium did not start: {tail}")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        # the local DevTools endpoint of the browser just started (loopback only)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30) as r:
            pages = [p for p in json.load(r) if p.get("type") == "page"]
        dt = DevTools(pages[0]["webSocketDebuggerUrl"])
        yield dt
    finally:
        if dt is not None:
            dt.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@pytest.fixture
def browser(tmp_path: Path):  # noqa: ANN201 - yields DevTools
    exe = _chromium()
    if exe is None:
        if os.environ.get("TENDRIL_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium is not installed (/usr/bin/chromium) but TENDRIL_REQUIRE_BROWSER=1")
        pytest.skip("chromium is not installed (/usr/bin/chromium); `apt-get install chromium` to run it")
    with launch_chromium(exe, tmp_path) as dt:
        yield dt


def console_errors(events: list[dict[str, Any]]) -> list[str]:
    """Console errors, failed asserts, uncaught exceptions and error log entries among CDP events."""
    errors = []
    for ev in events:
        m, p = ev.get("method"), ev.get("params", {})
        if m == "Runtime.exceptionThrown":
            d = p["exceptionDetails"]
            errors.append(f"{d.get('text', '')} {d.get('exception', {}).get('description', '')}")
        elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
            errors.append(f"{p['entry'].get('text', '')} {p['entry'].get('url', '')}")
    return errors


def requested_urls(events: list[dict[str, Any]]) -> list[str]:
    """URLs the page requested (seen by the network domain or paused by the fetch interception)."""
    return [ev["params"]["request"]["url"] for ev in events
            if ev.get("method") in ("Network.requestWillBeSent", "Fetch.requestPaused")]


def remote_requests(events: list[dict[str, Any]]) -> list[str]:
    """Requested URLs other than file:, data:, blob: (and about: / internal pages)."""
    return [u for u in requested_urls(events) if not u.startswith(LOCAL_SCHEMES)]


def _canvas_stats(png: bytes) -> dict[str, float]:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    non_white = np.any(img < 235, axis=2)
    return {"std": float(img.std()), "non_white_fraction": float(non_white.mean()),
            "colours": int(len(np.unique(img.reshape(-1, 3).astype(np.uint8), axis=0)))}


def _open_report(dt: DevTools, report: Path) -> None:
    """Navigate to ``report`` with every non-local request intercepted and failed; wait until
    report.js says the figure is drawn."""
    for domain in ("Runtime", "Log", "Network", "Page"):
        dt.call(f"{domain}.enable")
    # intercept every non-local request (any scheme other than file/data/blob): the handler fails it
    dt.call("Fetch.enable", patterns=[{"urlPattern": "http*"}, {"urlPattern": "ws*"}, {"urlPattern": "ftp*"}])
    dt.call("Page.navigate", url=report.resolve().as_uri())
    dt.wait_for("document.readyState === 'complete'")
    dt.wait_for("window.tendrilReport && window.tendrilReport.ready "
                "&& document.querySelectorAll('#tendril-3d canvas').length > 0")


def _canvas_png(dt: DevTools) -> tuple[bytes, dict[str, float]]:
    """Screenshot of the 3-D canvas region and its rectangle (CSS px, page coordinates)."""
    rect = dt.evaluate(f"(() => {{const c = {GD}.querySelector('.gl-container canvas') "
                       f"|| {GD}.querySelector('canvas'); const r = c.getBoundingClientRect(); "
                       "return {x: r.x + window.scrollX, y: r.y + window.scrollY, "
                       "w: r.width, h: r.height};})()")
    shot = dt.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                   clip={"x": rect["x"], "y": rect["y"], "width": rect["w"], "height": rect["h"], "scale": 1})
    return base64.b64decode(shot["data"]), rect


def _click(dt: DevTools, element_id: str) -> None:
    dt.evaluate(f"document.getElementById('{element_id}').dispatchEvent(new MouseEvent('click', {{bubbles: true}}))")


GD = "document.getElementById('tendril-3d')"
STATE = "window.tendrilReport"


def test_report_in_headless_chromium(browser: DevTools, tmp_path: Path, report_synth) -> None:
    synth = report_synth
    plan = synth.make_plan(K=400, attach=True)
    out = tmp_path / "plan"
    meshes, features = synth.scene_meshes_world(), synth.features_world()
    pngs = write_plots(plan, out, meshes, features)
    report = write_report(plan, out / "report.html", meshes, features, pngs)
    expected_frames = min(400, MAX_FRAMES)
    dt = browser
    _open_report(dt, report)
    dt.pump(1.0)  # let the scene render

    webgl = dt.evaluate("!!document.createElement('canvas').getContext('webgl')")
    assert webgl, "WebGL is not available in headless chromium (SwiftShader flags?)"
    assert dt.evaluate(f"{STATE}.frames") == expected_frames
    meta = dt.evaluate("JSON.parse(document.getElementById('tendril-meta').textContent)")
    assert meta["frames"] == expected_frames
    assert dt.evaluate("document.getElementById('status-banner').className") == "banner ok"
    assert dt.evaluate(f"{GD}.data.filter(t => t.type === 'mesh3d').length") <= 3  # the scene merged

    # non-empty 3-D canvas, and nothing drawn touches its bottom edge (no clipped tick labels)
    png, rect = _canvas_png(dt)
    assert rect["w"] > 200 and rect["h"] > 200, rect
    (tmp_path / "report_3d.png").write_bytes(png)
    stats = _canvas_stats(png)
    assert stats["non_white_fraction"] > 0.02 and stats["colours"] > 50 and stats["std"] > 5, stats
    assert _bottom_band_blank(png), "something is drawn at the bottom edge of the 3-D view (clipped?)"
    full = dt.call("Page.captureScreenshot", format="png", captureBeyondViewport=True)
    (tmp_path / "report_page.png").write_bytes(base64.b64decode(full["data"]))
    # the controls sit inside the page, under the plot, fully visible
    box = dt.evaluate("(() => {const p = document.getElementById('tendril-3d').getBoundingClientRect(); "
                      "const t = document.getElementById('tendril-time').getBoundingClientRect(); "
                      "return {plotBottom: p.bottom, top: t.top, bottom: t.bottom, width: t.width, "
                      "pageWidth: document.documentElement.clientWidth, right: t.right};})()")
    assert box["top"] >= box["plotBottom"] - 1 and box["width"] > 0 and box["right"] <= box["pageWidth"], box

    # Play: frames advance (the index grows, the backbone trace changes, the picture changes); Pause stops
    x0 = dt.evaluate(f"JSON.stringify({GD}.data[{GD}.data.length - 3].x)")
    _click(dt, "tendril-play")
    dt.wait_for(f"{STATE}.frame > 5", timeout_s=60)
    _click(dt, "tendril-pause")
    dt.pump(0.5)
    stopped = dt.evaluate(f"{STATE}.frame")
    assert not dt.evaluate(f"{STATE}.playing") and stopped > 5
    assert dt.evaluate("document.getElementById('tendril-slider').value") == str(stopped)
    assert dt.evaluate(f"JSON.stringify({GD}.data[{GD}.data.length - 3].x)") != x0
    dt.pump(0.5)
    assert dt.evaluate(f"{STATE}.frame") == stopped
    # the slider shows a frame; the picture differs from the playing one
    png_stopped, _ = _canvas_png(dt)
    dt.evaluate("(() => {const s = document.getElementById('tendril-slider'); "
                f"s.value = String({expected_frames - 1}); s.dispatchEvent(new Event('input'));}})()")
    dt.wait_for(f"{STATE}.frame === {expected_frames - 1}", timeout_s=30)
    dt.pump(0.3)
    assert _canvas_png(dt)[0] != png_stopped
    last_t = dt.evaluate("document.getElementById('tendril-time').textContent")
    assert last_t == f"t = {plan['t_s'][-1]:.2f} s", last_t

    # the whole-scene view is one click away and widens the axes
    def x_range() -> list[float]:
        return dt.evaluate(f"{GD}._fullLayout.scene.xaxis.range.slice()")

    work = x_range()
    _click(dt, "tendril-view-scene")
    dt.wait_for(f"{STATE}.view === 'scene'")
    dt.pump(0.5)
    wide = x_range()
    assert wide[1] - wide[0] > work[1] - work[0]
    _click(dt, "tendril-view-workspace")
    dt.pump(0.5)
    assert np.allclose(x_range(), work)

    assert not console_errors(dt.events), f"console errors: {console_errors(dt.events)}"
    assert not remote_requests(dt.events), f"the report made network requests: {remote_requests(dt.events)}"
    assert any(u.startswith("file:") for u in requested_urls(dt.events)), "the report was not seen loading"


def _bottom_band_blank(png: bytes, rows: int = 3) -> bool:
    """True if the last ``rows`` pixel rows of the screenshot are background (near white)."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    return bool(np.all(img[-rows:] > 235))


def test_checks_catch_errors_and_network(browser: DevTools, tmp_path: Path) -> None:
    """The detectors above are not blind: a page with a console error, an uncaught exception and
    remote fetches is caught (the fetches are blocked by the interception, nothing leaves)."""
    page = tmp_path / "bad.html"
    page.write_text("<!DOCTYPE html><html><body><img src='http://192.0.2.1/x.png'>"
                    "<script src='https://192.0.2.1/lib.js'></script>"
                    "<script>console.error('deliberate'); setTimeout(() => { throw new Error('boom'); }, 0);"
                    "</script></body></html>")
    dt = browser
    for domain in ("Runtime", "Log", "Network", "Page"):
        dt.call(f"{domain}.enable")
    dt.call("Fetch.enable", patterns=[{"urlPattern": "http*"}, {"urlPattern": "ws*"}, {"urlPattern": "ftp*"}])
    dt.call("Page.navigate", url=page.as_uri())
    dt.wait_for("document.readyState === 'complete'")
    dt.pump(1.0)
    errors = console_errors(dt.events)
    assert any("deliberate" in e for e in errors) and any("boom" in e for e in errors), errors
    remote = remote_requests(dt.events)
    assert any("192.0.2.1/x.png" in u for u in remote) and any("lib.js" in u for u in remote), remote


def test_default_view_shows_the_scene_of_an_attach_plan(browser: DevTools, tmp_path: Path) -> None:
    """Issue 22: an attach report's default (tip workspace) view shows the rack around the tip.
    The built-in rack 7, planned: the page's scene trace near the workspace is visible in the
    default view, and hiding it changes the picture (it is drawn, inside the axis ranges)."""
    from planner.cli.main import main

    out = tmp_path / "attach"
    assert main(["plan", "--scene", "builtin:iss-rack?seed=7", "--task", "attach", "--plots", "none", "--quiet",
                 "--out", str(out)]) == 0
    dt = browser
    _open_report(dt, out / "report.html")
    dt.pump(1.0)
    assert dt.evaluate(f"{STATE}.view") == "workspace"
    near = dt.evaluate(f"{GD}.data.map((t, i) => [t.meta, t.visible === false ? 0 : 1, (t.i || []).length])"
                       ".filter(x => x[0] === 'scene-near')")
    assert near and near[0][1] == 1 and near[0][2] > 0, near
    with_scene, _ = _canvas_png(dt)
    (tmp_path / "with_scene.png").write_bytes(with_scene)
    dt.evaluate(f"Plotly.restyle({GD}, {{visible: false}}, {GD}.data.map((t, i) => i)"
                ".filter(i => document.getElementById('tendril-3d').data[i].meta === 'scene-near'))")
    dt.pump(1.0)
    without, _ = _canvas_png(dt)
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(with_scene)).convert("RGB"), dtype=float)
    b = np.asarray(Image.open(io.BytesIO(without)).convert("RGB"), dtype=float)
    changed = float(np.mean(np.abs(a - b).max(axis=2) > 8))
    assert changed > 0.02, f"the scene changes only {changed:.1%} of the default view"
    assert not console_errors(dt.events), console_errors(dt.events)
