"""A headless Chromium driven through chromedriver's W3C WebDriver HTTP API (the standard
library's urllib only): open a page, run scripts, read the console and network logs, take
a screenshot. Debian's ``chromium`` and ``chromium-driver`` are installed when missing.

The replay tests use it, and so does the measurement of a page's load::

    python -m locoadapt.replay.browser runs/course-dil/replay.html

prints the file size and the time to the first frame (ms after navigation start, the page's
``performance.now()`` when its first 3D frame is drawn) and to the end of decoding (three.js
imported, frames inflated), over 3 fresh browsers.
"""

from __future__ import annotations

import base64
import json
import shutil
import socket
import subprocess
import threading
import urllib.request
from pathlib import Path
from typing import Any

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")
"""With a fresh ``--user-data-dir`` per browser; WebGL runs on Chromium's SwiftShader."""
START_TIMEOUT_S = 120.0
"""Failsafe for chromedriver's "started successfully" line (idle: well under a second)."""
COMMAND_TIMEOUT_S = 300.0
"""Failsafe for one WebDriver command (idle: a page load is about a second)."""


def find_or_install() -> tuple[str, str] | str:
    """(chromium, chromedriver) paths, installing the Debian packages when missing; a
    string saying why when they cannot be had."""
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium and driver:
        return chromium, driver
    if not shutil.which("apt-get"):
        return "no chromium/chromedriver and no apt-get to install them"
    install = ["apt-get", "install", "-y", "chromium", "chromium-driver"]
    res = subprocess.run(install, capture_output=True, text=True, timeout=1800)
    if res.returncode:              # a fresh machine: no package lists yet
        subprocess.run(["apt-get", "update"], capture_output=True, text=True, timeout=1800)
        res = subprocess.run(install, capture_output=True, text=True, timeout=1800)
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if res.returncode or not (chromium and driver):
        return f"apt-get install chromium chromium-driver failed: {res.stderr.strip()[-300:]}"
    return chromium, driver


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Browser:
    """One chromedriver + Chromium session with a fresh profile in ``profile_dir``."""

    def __init__(self, chromium: str, driver: str, profile_dir: Path,
                 width: int = 1400, height: int = 820):
        port = _free_port()
        self.base = f"http://127.0.0.1:{port}"
        self.proc = subprocess.Popen([driver, f"--port={port}"], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        started = threading.Event()

        def watch() -> None:
            for line in self.proc.stdout:
                if "started successfully" in line:
                    started.set()
            started.set()

        self._watch = threading.Thread(target=watch, daemon=True)
        self._watch.start()
        if not started.wait(START_TIMEOUT_S) or self.proc.poll() is not None:
            self.proc.kill()
            raise RuntimeError("chromedriver did not report 'started successfully'")
        caps = {"browserName": "chrome",
                "goog:chromeOptions": {"binary": chromium, "args": [
                    *CHROMIUM_FLAGS, f"--user-data-dir={profile_dir}",
                    f"--window-size={width},{height}"]},
                "goog:loggingPrefs": {"browser": "ALL", "performance": "ALL"}}
        try:
            self.session = self._call("POST", "/session",
                                      {"capabilities": {"alwaysMatch": caps}})["sessionId"]
        except Exception:
            self.proc.kill()
            raise

    def _call(self, method: str, path: str, body: Any = None) -> Any:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=COMMAND_TIMEOUT_S) as r:
                out = json.loads(r.read())
        except urllib.error.HTTPError as err:
            raise RuntimeError(f"webdriver {method} {path}: {err.read()[:500]!r}") from None
        return out.get("value", out)

    def _s(self, path: str) -> str:
        return f"/session/{self.session}{path}"

    def open(self, url: str) -> None:
        self._call("POST", self._s("/url"), {"url": url})

    def run(self, script: str, *args: Any) -> Any:
        """``script`` is a function body; ``return`` gives its value."""
        return self._call("POST", self._s("/execute/sync"), {"script": script, "args": list(args)})

    def run_async(self, script: str, *args: Any) -> Any:
        """``script`` calls ``arguments[arguments.length - 1](value)`` when done."""
        self._call("POST", self._s("/timeouts"), {"script": int(COMMAND_TIMEOUT_S * 1000)})
        return self._call("POST", self._s("/execute/async"),
                          {"script": script, "args": list(args)})

    def log(self, kind: str) -> list[dict[str, Any]]:
        """The ``browser`` (console) or ``performance`` (DevTools events) log since the
        last call."""
        return self._call("POST", self._s("/se/log"), {"type": kind})

    def requested_urls(self) -> list[str]:
        """Every URL that a web page requested since the last call (DevTools
        Network.requestWillBeSent; Chromium's own start page, chrome:// and
        chrome-untrusted://, left out)."""
        urls = []
        for entry in self.log("performance"):
            msg = json.loads(entry["message"])["message"]
            if msg.get("method") == "Network.requestWillBeSent":
                params = msg["params"]
                if not str(params.get("documentURL", "")).startswith("chrome"):
                    urls.append(params["request"]["url"])
        return urls

    def screenshot(self, path: Path) -> Path:
        path.write_bytes(base64.b64decode(self._call("GET", self._s("/screenshot"))))
        return path

    def close(self) -> None:
        try:
            self._call("DELETE", self._s(""))
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self._watch.join(30)
            self.proc.stdout.close()


WAIT_READY = """
const done = arguments[arguments.length - 1];
const poll = () => {
  const r = window.__replay;
  if (r && (r.ready || r.errors.length)) done({ready: r.ready, errors: r.errors,
      firstFrameMs: r.firstFrameMs, decodeMs: r.decodeMs});
  else setTimeout(poll, 10);
};
poll();
"""
"""Waits for the page's ``__replay.ready`` (or its first error) and returns its timings."""


def open_replay(browser: Browser, page: Path) -> dict[str, Any]:
    """Load ``page`` and wait for it (see :data:`WAIT_READY`)."""
    browser.open("about:blank")
    browser.log("performance")          # drop the start page's events
    browser.log("browser")
    browser.open(Path(page).resolve().as_uri())
    return browser.run_async(WAIT_READY)


def measure(page: Path, loads: int = 3) -> dict[str, Any]:
    """Size and time to the first frame of ``page`` over ``loads`` fresh browsers."""
    import tempfile

    found = find_or_install()
    if isinstance(found, str):
        raise RuntimeError(found)
    times, decode = [], []
    for _ in range(loads):
        with tempfile.TemporaryDirectory() as profile:
            b = Browser(*found, Path(profile))
            try:
                r = open_replay(b, page)
            finally:
                b.close()
        if not r["ready"]:
            raise RuntimeError(f"{page}: the page failed: {r['errors']}")
        times.append(r["firstFrameMs"])
        decode.append(r["decodeMs"])
    return {"bytes": Path(page).stat().st_size, "first_frame_ms": times, "decode_ms": decode}


if __name__ == "__main__":
    import sys

    for arg in sys.argv[1:]:
        m = measure(Path(arg))
        ms = ", ".join(f"{t:.0f}" for t in m["first_frame_ms"])
        dec = ", ".join(f"{t:.0f}" for t in m["decode_ms"])
        print(f"{arg}: {m['bytes'] / 1e6:.2f} MB, first frame after {ms} ms "
              f"(of which three.js and data decoded after {dec} ms)")
