"""Open a page in headless Chromium and run a script in it, over the DevTools protocol.

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it). Tests that need it skip
only outside CI when it is absent; in CI (``CI`` set) a missing Chromium fails them.
"""

from __future__ import annotations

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


def run_in_page(url: str, script: str, timeout: float = 120.0) -> dict:
    """Load ``url`` in headless Chromium, evaluate ``script`` (a promise) and return its value."""
    from websockets.sync.client import connect

    exe = chromium()
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen(
            [
                exe,
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu",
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
                session.call("Page.navigate", url=url)
                session.wait_event("Page.loadEventFired")
                reply = session.call(
                    "Runtime.evaluate", expression=script, awaitPromise=True, returnByValue=True
                )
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
