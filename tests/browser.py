"""Test helpers: open meshcat HTML in headless Chromium, read what it rendered and decode the
scene commands embedded in an exported file."""

from __future__ import annotations

import base64
import html
import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import umsgpack

CHROMIUM = shutil.which("chromium")

#: Flags that render meshcat's WebGL here: SwiftShader (no GPU), no network or first-run traffic,
#: a virtual time budget so the screenshot is taken after the scene is drawn.
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=800,600",
    "--enable-logging=stderr",
    "--v=0",
]

_HEAD_JS = """<script>
window.__isstrack_errors = [];
window.addEventListener("error", function (e) {
  window.__isstrack_errors.push(String(e.message));
});
window.addEventListener("unhandledrejection", function (e) {
  window.__isstrack_errors.push("unhandled rejection: " + String(e.reason));
});
(function () {
  var error = console.error;
  console.error = function () {
    window.__isstrack_errors.push(Array.prototype.join.call(arguments, " "));
    error.apply(console, arguments);
  };
})();
</script>"""

#: Walks viewer.scene for the robot, the ghost, lines and jump markers and writes the counts into
#: <pre id="isstrack-check"> (read back with --dump-dom).
_CHECK_JS = """<script>
(function () {
  var root = ["meshcat", "isstrack"];
  function node(path) {
    var n = viewer.scene_tree;
    for (var i = 0; i < path.length; i++) { n = n.children[path[i]]; if (!n) return null; }
    return n;
  }
  function objects(path, test) {
    var n = node(path), out = [];
    if (n) n.object.traverse(function (o) { if (test(o)) out.push(o); });
    return out;
  }
  function isMesh(o) { return o.isMesh === true; }
  var pre = document.createElement("pre");
  pre.id = "isstrack-check";
  pre.style.display = "none";
  document.body.appendChild(pre);
  %(hide)s
  function report() {
    try {
      var robot = objects(root.concat(["robot"]), isMesh);
      var ghost = objects(root.concat(["ghost"]), isMesh);
      var geometries = new Set(robot.map(function (m) { return m.geometry; }));
      pre.textContent = JSON.stringify({
        errors: window.__isstrack_errors,
        robot: robot.length,
        ghost: ghost.length,
        shared: ghost.filter(function (m) { return geometries.has(m.geometry); }).length,
        translucent: ghost.filter(function (m) { return m.material.opacity < 1; }).length,
        lines: objects(root, function (o) { return o.isLine === true; }).length,
        jumps: objects(root.concat(["jumps"]), isMesh).length,
        actions: viewer.animator.actions.length,
        duration: viewer.animator.duration
      });
    } catch (e) {
      window.__isstrack_errors.push("checker: " + String(e));
    }
  }
  report();
  setInterval(report, 200);
})();
</script>"""

_HIDE_JS = "viewer.scene_tree.find(root).object.visible = false;"


def instrument(page: str, *, hide_scene: bool = False) -> str:
    """``page`` with an error collector first and the scene checker last (optionally hiding
    everything under ``isstrack``, for a same-camera baseline screenshot)."""
    page = page.replace("<head>", "<head>" + _HEAD_JS, 1)
    check = _CHECK_JS % {"hide": _HIDE_JS if hide_scene else ""}
    cut = page.rfind("</body>")
    return page[:cut] + check + page[cut:]


@dataclass
class Run:
    """One headless Chromium run: a screenshot and the DOM after the virtual time budget."""

    html: Path
    png: Path
    proc: subprocess.Popen
    profile: tempfile.TemporaryDirectory
    dom: str = ""
    log: str = ""
    check: dict = field(default_factory=dict)

    def finish(self, timeout: float = 120.0) -> Run:
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        finally:
            self.profile.cleanup()
        self.dom, self.log = out.decode("utf-8", "replace"), err.decode("utf-8", "replace")
        match = re.search(r'<pre id="isstrack-check"[^>]*>(.*?)</pre>', self.dom, re.S)
        self.check = json.loads(html.unescape(match.group(1))) if match and match.group(1) else {}
        return self


def start(page: Path, png: Path, *, budget_ms: int = 6000) -> Run:
    """Start Chromium on ``page`` (in a fresh profile) writing a screenshot to ``png``."""
    assert CHROMIUM is not None
    profile = tempfile.TemporaryDirectory(prefix="isstrack-chromium-")
    cmd = [
        CHROMIUM,
        *FLAGS,
        f"--user-data-dir={profile.name}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={png}",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return Run(page, png, proc, profile)


def console_errors(log: str) -> list[str]:
    """Console lines of a Chromium log reporting uncaught exceptions or errors."""
    return [ln for ln in log.splitlines() if "CONSOLE" in ln and re.search(r"Uncaught|Error", ln)]


def read_png(path: Path) -> np.ndarray:
    """RGB pixels (H, W, 3) as int16 (differences do not wrap)."""
    from PIL import Image

    with Image.open(path) as img:
        return np.asarray(img.convert("RGB"), dtype=np.int16)


def changed_fraction(a: np.ndarray, b: np.ndarray, threshold: int = 24) -> float:
    """Fraction of pixels whose largest channel difference exceeds ``threshold``."""
    return float((np.abs(a - b).max(axis=2) > threshold).mean())


def commands(page: str) -> list[dict]:
    """The meshcat commands embedded in a static HTML export, decoded."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


class DevTools:
    """Headless Chromium driven over the DevTools protocol (tornado's websocket client, no
    extra package): open a page, wait in real time, evaluate JavaScript, take screenshots.

    Used for the live viewer, whose scene arrives over a websocket after the page has loaded
    (``--screenshot`` would capture the page before it).
    """

    def __init__(self, width: int = 800, height: int = 600) -> None:
        import asyncio
        import time
        import urllib.request

        from tornado.websocket import websocket_connect

        assert CHROMIUM is not None
        self.profile = tempfile.TemporaryDirectory(
            prefix="isstrack-devtools-", ignore_cleanup_errors=True
        )
        flags = [
            f for f in FLAGS if not f.startswith(("--window-size", "--enable-logging", "--v="))
        ]
        cmd = [
            CHROMIUM,
            *flags,
            f"--window-size={width},{height}",
            f"--user-data-dir={self.profile.name}",
            "--remote-debugging-port=0",
            "about:blank",
        ]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.loop = asyncio.new_event_loop()
        self._id = 0
        try:
            port_file = Path(self.profile.name) / "DevToolsActivePort"  # "<port>\n<path>"
            deadline = time.monotonic() + 60
            while not (port_file.exists() and port_file.read_text().strip()):
                if self.proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("chromium did not open its DevTools port")
                time.sleep(0.05)
            port = int(port_file.read_text().split()[0])
            url = None
            for _ in range(100):
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=5) as r:
                    pages = [p for p in json.load(r) if p["type"] == "page"]
                if pages:
                    url = pages[0]["webSocketDebuggerUrl"]
                    break
                time.sleep(0.05)
            assert url, "chromium opened no page"

            async def connect():
                return await websocket_connect(url, max_message_size=1 << 28)

            self.ws = self.loop.run_until_complete(connect())
            self.call(  # the page's viewport, not the window with its (headless) frame
                "Emulation.setDeviceMetricsOverride",
                width=width,
                height=height,
                deviceScaleFactor=1,
                mobile=False,
            )
        except BaseException:
            self.close()
            raise

    def call(self, method: str, **params: object) -> dict:
        """Send one DevTools command and return its result."""
        self._id += 1
        ident = self._id

        async def go() -> dict:
            await self.ws.write_message(
                json.dumps({"id": ident, "method": method, "params": params})
            )
            while True:
                message = await self.ws.read_message()
                if message is None:
                    raise RuntimeError("the DevTools connection closed")
                reply = json.loads(message)
                if reply.get("id") == ident:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]

        return self.loop.run_until_complete(go())

    def open(self, url: str) -> None:
        self.call("Page.navigate", url=url)

    def evaluate(self, expression: str) -> object:
        """The JSON value of ``expression`` in the page (None if it threw)."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return None if "exceptionDetails" in result else result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 30.0, interval: float = 0.1) -> float:
        """Seconds until ``expression`` is truthy in the page (raises TimeoutError)."""
        import time

        start = time.perf_counter()
        while not self.evaluate(expression):
            if time.perf_counter() - start > timeout:
                raise TimeoutError(f"{expression!r} still false after {timeout} s")
            time.sleep(interval)
        return time.perf_counter() - start

    def screenshot(self, path: Path) -> np.ndarray:
        """Write a PNG of the page to ``path`` and return its RGB pixels (:func:`read_png`)."""
        data = self.call("Page.captureScreenshot", format="png")["data"]
        Path(path).write_bytes(base64.b64decode(data))
        return read_png(Path(path))

    def close(self) -> None:
        """Close the connection and terminate Chromium (idempotent)."""
        ws = getattr(self, "ws", None)
        if ws is not None:
            ws.close()
            self.ws = None
        if not self.loop.is_closed():
            self.loop.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.profile.cleanup()

    def __enter__(self) -> DevTools:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: JavaScript: a JSON summary of the tracking scene in a meshcat page (robot and ghost meshes,
#: shared geometry, lines, jump markers, camera position, background colour, legend).
SCENE_STATE_JS = """(function () {
  function child(n, k) { return n ? n.children[k] : undefined; }
  var root = child(child(viewer.scene_tree, "meshcat"), "isstrack");
  function meshes(which) {
    var out = [], n = child(root, which);
    if (n) n.object.traverse(function (o) { if (o.isMesh) out.push(o); });
    return out;
  }
  var robot = meshes("robot"), ghost = meshes("ghost"), lines = 0, jumps = meshes("jumps");
  var geometries = new Set(robot.map(function (m) { return m.geometry; }));
  if (root) root.object.traverse(function (o) { if (o.isLine) lines++; });
  var bg = child(viewer.scene_tree, "Background");
  var legend = document.getElementById("isstrack-legend");
  return {
    robot: robot.length,
    ghost: ghost.length,
    shared: ghost.filter(function (m) { return geometries.has(m.geometry); }).length,
    lines: lines,
    jumps: jumps.length,
    camera: viewer.camera.position.toArray(),
    top_color: bg ? bg.object.top_color : null,
    legend: legend ? legend.innerText : null,
    actions: viewer.animator.actions.length
  };
})()"""
