"""Headless Chromium for the report tests, driven through chromedriver's WebDriver HTTP API (no selenium), and a
small PNG decoder for its screenshots."""

from __future__ import annotations

import base64
import json
import shutil
import socket
import struct
import subprocess
import time
import urllib.error
import urllib.request
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CHROME_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--disable-quic", "--enable-unsafe-swiftshader",
               "--window-size=1400,1000"]


def available() -> bool:
    return bool(shutil.which("chromium") and shutil.which("chromedriver"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wd(port: int, method: str, path: str, body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return json.loads(r.read())["value"]
    except urllib.error.HTTPError as e:
        raise AssertionError(f"WebDriver {method} {path}: {e.read()[:2000]!r}") from None


class Session:
    """One browser session: :meth:`open` a file, :meth:`js` to run a script, :meth:`errors`, :meth:`screenshot`."""

    def __init__(self, port: int, sid: str):
        self.port, self.sid = port, sid

    def call(self, method: str, path: str, body=None):
        return _wd(self.port, method, f"/session/{self.sid}{path}", body)

    def open(self, path: Path) -> None:
        self.call("POST", "/url", {"url": Path(path).resolve().as_uri()})

    def js(self, script: str, *args):
        return self.call("POST", "/execute/sync", {"script": script, "args": list(args)})

    def wait(self, script: str, timeout: float = 20.0):
        """The first truthy value of ``script`` (polled), or AssertionError."""
        end = time.monotonic() + timeout
        while True:
            value = self.js(script)
            if value or time.monotonic() > end:
                assert value, f"timed out waiting for: {script}"
                return value
            time.sleep(0.2)

    def errors(self) -> list[dict]:
        return [e for e in self.call("POST", "/se/log", {"type": "browser"}) if e.get("level") == "SEVERE"]

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("GET", "/screenshot"))


@contextmanager
def chromium(profile: Path, window: str = "1400,1000"):
    """A :class:`Session` of headless Chromium with its own profile folder; ended (driver and browser) on exit."""
    port = _free_port()
    proc = subprocess.Popen([shutil.which("chromedriver"), f"--port={port}"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                _wd(port, "GET", "/status")
                break
            except OSError:
                time.sleep(0.1)
        args = [a for a in CHROME_ARGS if not a.startswith("--window-size")] + [f"--window-size={window}"]
        caps = {"capabilities": {"alwaysMatch": {
            "browserName": "chrome", "goog:loggingPrefs": {"browser": "ALL"},
            "goog:chromeOptions": {"binary": shutil.which("chromium"),
                                   "args": [*args, f"--user-data-dir={profile}"]}}}}
        sid = _wd(port, "POST", "/session", caps)["sessionId"]
        try:
            yield Session(port, sid)
        finally:
            _wd(port, "DELETE", f"/session/{sid}")
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def png_rgb(png: bytes) -> np.ndarray:
    """(height, width, 3) uint8 pixels of an 8-bit, non-interlaced RGB or RGBA PNG (what Chromium writes)."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h, depth, ctype, interlace = 8, b"", 0, 0, 0, 0, 0
    while pos < len(png):
        n, typ = struct.unpack(">I4s", png[pos:pos + 8])
        chunk = png[pos + 8:pos + 8 + n]
        if typ == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", chunk)
        elif typ == b"IDAT":
            idat += chunk
        pos += 12 + n
    assert depth == 8 and ctype in (2, 6) and not interlace, (depth, ctype, interlace)
    bpp = 3 if ctype == 2 else 4
    raw = zlib.decompress(idat)
    stride = 1 + w * bpp
    prev = bytearray(w * bpp)
    rows = []
    for y in range(h):
        kind, line = raw[y * stride], raw[y * stride + 1:(y + 1) * stride]
        if kind == 0:
            cur = bytearray(line)
        elif kind == 1:
            cur = bytearray((np.cumsum(np.frombuffer(line, np.uint8).reshape(w, bpp), axis=0, dtype=np.uint32)
                             & 255).astype(np.uint8).tobytes())
        elif kind == 2:
            cur = bytearray(((np.frombuffer(line, np.uint8).astype(np.uint16) + np.frombuffer(prev, np.uint8))
                             & 255).astype(np.uint8).tobytes())
        else:
            cur = bytearray(line)
            for x in range(w * bpp):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                if kind == 3:
                    cur[x] = (cur[x] + ((a + b) >> 1)) & 255
                else:
                    c = prev[x - bpp] if x >= bpp else 0
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    cur[x] = (cur[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(cur))
        prev = cur
    return np.frombuffer(b"".join(rows), np.uint8).reshape(h, w, bpp)[:, :, :3].copy()
