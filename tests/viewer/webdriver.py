"""A minimal W3C WebDriver client for chromedriver (standard library only).

Starts ``chromedriver`` in its own process group with a fresh profile; :meth:`close`
ends the session and then kills the whole group, so no chromium is left behind even
when a test fails half-way.
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

CHROMIUM = os.environ.get("CTROAD_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("CTROAD_CHROMEDRIVER", shutil.which("chromedriver") or "/usr/bin/chromedriver")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1100,700"]
ELEMENT = "element-6066-11e4-a52e-4f735466cecf"   # the W3C element reference key
KEYS = {"up": "\ue013", "down": "\ue015", "left": "\ue012", "right": "\ue014"}


def available() -> str | None:
    """None if chromium and chromedriver are installed, else what is missing."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not (p and os.access(p, os.X_OK))]
    return ", ".join(missing) or None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class WebDriverError(RuntimeError):
    pass


class Browser:
    """One headless chromium session driven through chromedriver."""

    def __init__(self, profile: Path, log: Path, timeout: float = 30.0) -> None:
        self.port = free_port()
        self._log = open(log, "w")
        self.proc = subprocess.Popen([CHROMEDRIVER, f"--port={self.port}"], stdout=self._log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        self.base = f"http://127.0.0.1:{self.port}"
        self.session = None
        end = time.monotonic() + timeout
        while True:  # chromedriver answers /status once it listens
            try:
                if self._call("GET", "/status", timeout=2)["ready"]:
                    break
            except (OSError, WebDriverError):
                pass
            if time.monotonic() > end or self.proc.poll() is not None:
                self.close()
                raise WebDriverError(f"chromedriver did not start (see {log})")
            time.sleep(0.1)
        caps = {"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
            "binary": CHROMIUM, "args": [*FLAGS, f"--user-data-dir={profile}"]}}}}
        try:
            self.session = self._call("POST", "/session", caps, timeout=timeout)["sessionId"]
        except Exception:
            self.close()
            raise

    def _call(self, method: str, path: str, body: dict | None = None, timeout: float = 30.0):
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return json.loads(r.read() or b"{}").get("value")
        except urllib.error.HTTPError as exc:
            detail = json.loads(exc.read() or b"{}").get("value", {})
            raise WebDriverError(f"{method} {path}: {detail.get('error')}: {detail.get('message', '')[:300]}") from None

    def _s(self, method: str, path: str, body: dict | None = None, timeout: float = 30.0):
        return self._call(method, f"/session/{self.session}{path}", body, timeout)

    def get(self, url: str) -> None:
        self._s("POST", "/url", {"url": url})

    def script(self, js: str, *args):
        """Run `js` (a function body; `arguments` holds `args`) in the page; its return value."""
        return self._s("POST", "/execute/sync", {"script": js, "args": list(args)})

    def wait_for(self, js: str, timeout: float, step: float = 0.1):
        """Poll `js` until it returns something truthy; that value, or None on timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            v = self.script(js)
            if v:
                return v
            time.sleep(step)
        return None

    def hold_key(self, key: str, seconds: float) -> None:
        """Press `key` (up/down/left/right), hold it `seconds`, release it: real key events."""
        k = KEYS[key]
        self._s("POST", "/actions", {"actions": [{"type": "key", "id": "kbd", "actions": [
            {"type": "keyDown", "value": k}, {"type": "pause", "duration": int(seconds * 1000)},
            {"type": "keyUp", "value": k}]}]}, timeout=seconds + 30)
        self._s("DELETE", "/actions")

    def screenshot(self, element_css: str | None = None) -> bytes:
        """PNG of the viewport, or of the first element matching `element_css`."""
        if element_css is None:
            return base64.b64decode(self._s("GET", "/screenshot"))
        el = self._s("POST", "/element", {"using": "css selector", "value": element_css})[ELEMENT]
        return base64.b64decode(self._s("GET", f"/element/{el}/screenshot"))

    def close(self) -> None:
        if self.session is not None:
            try:
                self._call("DELETE", f"/session/{self.session}", timeout=10)
            except (OSError, WebDriverError):
                pass
            self.session = None
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # chromedriver and every chromium it started
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            pass
        self._log.close()
