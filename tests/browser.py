"""Open a page in headless Chromium and run a script in it, over the DevTools protocol.

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it). Tests that need it skip
only outside CI when it is absent; in CI (``CI`` set) a missing Chromium fails them.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

NAMES = ("chromium", "chromium-browser", "google-chrome")

#: Waits for every image to decode and plays every video to its end (muted, at 16x); returns
#: what it saw. A failure is reported in the result, never thrown.
CHECK_MEDIA = """
(async () => {
  const images = [];
  for (const img of document.images) {
    let decoded = true;
    try { await img.decode(); } catch (e) { decoded = false; }
    images.push({src: img.getAttribute('src'), decoded, width: img.naturalWidth});
  }
  const videos = [];
  for (const v of document.querySelectorAll('video')) {
    const seen = {src: v.getAttribute('src')};
    v.muted = true;
    const waitFor = (event, ms) => new Promise(resolve => {
      const timer = setTimeout(() => resolve(false), ms);
      v.addEventListener(event, () => { clearTimeout(timer); resolve(true); }, {once: true});
      v.addEventListener('error', () => { clearTimeout(timer); resolve(false); }, {once: true});
    });
    if (v.readyState < 1) { v.load(); await waitFor('loadedmetadata', 20000); }
    seen.duration = v.duration;
    seen.width = v.videoWidth;
    v.playbackRate = 16;
    const ended = waitFor('ended', 60000);
    try { await v.play(); seen.played = true; } catch (e) { seen.played = String(e); }
    seen.ended = await ended;
    seen.currentTime = v.currentTime;
    seen.error = v.error ? v.error.code : null;
    videos.push(seen);
  }
  return {title: document.title, images, videos};
})()
"""


def chromium() -> str:
    """The Chromium executable; skips the test where there is none, unless in CI."""
    for name in NAMES:
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("Chromium is not installed; .ci/run installs Debian's chromium package.")
    pytest.skip("Chromium is not installed (apt-get install chromium)")


#: Flags that give headless Chromium WebGL without a GPU (SwiftShader's software renderer), as
#: Rerun's web viewer needs.
SOFTWARE_WEBGL = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader")


def run_in_page(
    url: str,
    script: str,
    timeout: float = 120.0,
    flags: tuple[str, ...] = ("--disable-gpu",),
    screenshot: Path | None = None,
    console: list | None = None,
    size: tuple[int, int] = (1280, 800),
) -> dict:
    """Load ``url`` in headless Chromium, evaluate ``script`` (a promise) and return its value.

    ``flags``: Chromium's further flags; ``screenshot``: a PNG of the page after the script;
    ``console``: filled with the page's console messages and uncaught exceptions, as
    ``(level, text)``; ``size``: the window, px."""
    from websockets.sync.client import connect

    exe = chromium()
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen(
            [
                exe,
                "--headless=new",
                "--no-sandbox",
                *flags,
                f"--window-size={size[0]},{size[1]}",
                "--no-first-run",
                "--mute-audio",
                "--autoplay-policy=no-user-gesture-required",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
                f"--user-data-dir={profile}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            port = _devtools_port(Path(profile), proc, time.monotonic() + 30)
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                page = next(t for t in json.load(r) if t["type"] == "page")
            with connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=10) as ws:
                session = _Session(ws, time.monotonic() + timeout)
                session.call("Page.enable")
                if console is not None:
                    session.call("Runtime.enable")
                session.call("Page.navigate", url=url)
                session.wait_event("Page.loadEventFired")
                reply = session.call(
                    "Runtime.evaluate", expression=script, awaitPromise=True, returnByValue=True
                )
                if screenshot is not None:
                    shot = session.call("Page.captureScreenshot", format="png")
                    Path(screenshot).write_bytes(base64.b64decode(shot["data"]))
                if console is not None:
                    console.extend(_console_messages(session.events))
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    if "exceptionDetails" in reply:
        raise AssertionError(f"page script failed: {reply['exceptionDetails']}")
    return reply["result"]["value"]


def _console_messages(events: list[dict]) -> list[tuple[str, str]]:
    """The console messages and uncaught exceptions among DevTools ``events``: (level, text)."""
    out = []
    for msg in events:
        params = msg.get("params", {})
        if msg.get("method") == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in params["args"])
            out.append((params.get("type", "log"), text))
        elif msg.get("method") == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            out.append(("exception", str(details.get("exception", {}).get("description", details))))
    return out


def _devtools_port(profile: Path, proc: subprocess.Popen, deadline: float) -> int:
    """The port Chromium chose, from the DevToolsActivePort file in its profile."""
    marker = profile / "DevToolsActivePort"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"Chromium exited with status {proc.returncode}")
        if marker.is_file():
            text = marker.read_text().split()
            if text and re.fullmatch(r"\d+", text[0]):
                return int(text[0])
        time.sleep(0.1)
    raise AssertionError("Chromium did not open its DevTools port within 30 s")


class _Session:
    """Minimal DevTools-protocol client: numbered calls, events read in order."""

    def __init__(self, ws, deadline: float):
        self.ws, self.deadline, self.next_id, self.events = ws, deadline, 0, []

    def _receive(self) -> dict:
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise AssertionError("the page did not answer in time")
        return json.loads(self.ws.recv(timeout=left))

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = self._receive()
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise AssertionError(f"{method}: {msg['error']}")
                return msg["result"]
            self.events.append(msg)

    def wait_event(self, method: str) -> dict:
        while True:
            for i, msg in enumerate(self.events):
                if msg.get("method") == method:
                    return self.events.pop(i)
            self.events.append(self._receive())


#: The script of :func:`rerun_viewer_state`: waits (up to 150 s) for Rerun's web viewer to
#: start and to hold a recording that has stopped growing for 3 s, lets it draw for ``WAIT`` ms
#: more, then returns whether it panicked and the recording it holds (its .rrd bytes, base64):
#: what the viewer loaded, to read back. (Under Chromium's software renderer the viewer takes
#: half a minute or more to load.)
_RERUN_VIEWER_STATE = """
(async () => {
  const sleep = ms => new Promise(resolve => setTimeout(resolve, ms));
  const until = Date.now() + 150000;
  let bytes = null, error = null, size = 0, stable = 0;
  while (Date.now() < until && stable < 6) {
    const handle = window._handle;
    if (handle) {
      try { bytes = handle.save_recording(); } catch (e) { error = String(e); }
      const now = bytes ? bytes.length : 0;
      stable = now > 0 && now === size ? stable + 1 : 0;
      size = now;
    }
    await sleep(500);
  }
  await sleep(WAIT);
  const handle = window._handle;
  let text = '';
  if (bytes) {
    for (let i = 0; i < bytes.length; i += 0x8000) {
      text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    }
  }
  return {
    started: Boolean(handle),
    panicked: handle ? handle.has_panicked() : null,
    panic: handle && handle.has_panicked() ? handle.panic_message() : null,
    error,
    recording: btoa(text),
    canvas: Boolean(document.getElementById('the_canvas_id')),
  };
})()
"""


def rerun_viewer_state(wait_ms: int = 2000) -> str:
    """The page script of :data:`_RERUN_VIEWER_STATE`, drawing ``wait_ms`` after loading."""
    return _RERUN_VIEWER_STATE.replace("WAIT", str(int(wait_ms)))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RerunWebViewer:
    """Rerun's bundled web viewer serving a recording (``rerun --web-viewer FILE``, the program
    of the Rerun SDK's package) on this machine's loopback, while the ``with`` block runs;
    ``url`` opens it."""

    def __init__(self, recording: Path):
        self.recording = Path(recording)

    def __enter__(self) -> RerunWebViewer:
        import importlib
        import urllib.parse

        web, grpc = _free_port(), _free_port()
        self.log = tempfile.TemporaryFile()
        env = dict(os.environ, RERUN_ANALYTICS="0")
        # The program itself, not `python -m rerun_cli` (a wrapper whose child would outlive
        # it), in a process group of its own, which __exit__ ends whole.
        program = Path(importlib.import_module("rerun_cli").__file__).parent / "rerun"
        self.proc = subprocess.Popen(
            [
                str(program), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port",
                str(web), "--port", str(grpc), "--hide-welcome-screen", str(self.recording),
            ],
            stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
            start_new_session=True,
        )  # fmt: skip
        relay = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc}/relay", safe="")
        self.url = f"http://127.0.0.1:{web}/?url={relay}"
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=5):
                    break
            except OSError as exc:
                if self.proc.poll() is not None or time.monotonic() > deadline:
                    failure = f"Rerun's web viewer did not start: {self.output()}"
                    self.__exit__(None, None, None)
                    raise AssertionError(failure) from exc
                time.sleep(0.2)
        return self

    def output(self) -> str:
        """What the viewer's program printed so far."""
        self.log.seek(0)
        return self.log.read().decode(errors="replace")

    def __exit__(self, *exc) -> None:
        import signal

        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(self.proc.pid, sig)  # its own group: the program and any child
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=10)
                break
            except subprocess.TimeoutExpired:
                continue
        self.proc.wait()
        self.log.close()
