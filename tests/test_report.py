"""report.html renders in headless Chromium (driven through chromedriver's WebDriver HTTP API, no selenium): no
console errors, every figure drawn, a non-blank screenshot; plus the metrics table and the self-containment."""

from __future__ import annotations

import base64
import json
import shutil
import socket
import struct
import subprocess
import time
import urllib.request
import zlib
from pathlib import Path

import pytest

from quadturn import report
from quadturn.cli import main

ROOT = Path(__file__).resolve().parents[1]
CHROME_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--disable-quic", "--window-size=1400,1000"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "run"
    assert main(["run", str(ROOT / "scenarios" / "paper_proposed.yaml"), "--set", "duration=2.5", "--out", str(out),
                 "--quiet"]) == 0
    return out


def test_report_is_self_contained_with_metrics_and_all_figures(run_dir):
    html = (run_dir / "report.html").read_text()
    assert "<script src=" not in html and "Plotly.newPlot" in html
    for title in ("Fig. 18", "Fig. 19", "Fig. 20", "Fig. 21", "Fig. 22", "fitted turning radius", "roll about"):
        assert title in html
    rebuilt = report.build_from_folders([run_dir], run_dir.parent / "again.html")
    assert rebuilt.stat().st_size > 1_000_000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wd(port: int, method: str, path: str, body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())["value"]


def _png_stats(png: bytes) -> tuple[int, int, int]:
    """(width, height, number of distinct RGB(A) byte rows patterns) of an 8-bit PNG: a blank page has one."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(png):
        n, typ = struct.unpack(">I4s", png[pos:pos + 8])
        chunk = png[pos + 8:pos + 8 + n]
        if typ == b"IHDR":
            w, h = struct.unpack(">II", chunk[:8])
        elif typ == b"IDAT":
            idat += chunk
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = len(raw) // h
    rows = {raw[i * stride + 1:(i + 1) * stride] for i in range(h)}
    return w, h, len(rows)


def test_report_renders_in_headless_chromium(run_dir, tmp_path):
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if not chromium or not driver:
        pytest.skip("chromium/chromium-driver not installed (scripts/setup.sh installs them where apt is available)")
    port = _free_port()
    proc = subprocess.Popen([driver, f"--port={port}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                _wd(port, "GET", "/status")
                break
            except OSError:
                time.sleep(0.1)
        caps = {"capabilities": {"alwaysMatch": {
            "browserName": "chrome", "goog:loggingPrefs": {"browser": "ALL"},
            "goog:chromeOptions": {"binary": chromium,
                                   "args": [*CHROME_ARGS, f"--user-data-dir={tmp_path / 'profile'}"]}}}}
        sid = _wd(port, "POST", "/session", caps)["sessionId"]
        try:
            _wd(port, "POST", f"/session/{sid}/url", {"url": (run_dir / "report.html").resolve().as_uri()})
            count = None
            for _ in range(100):
                count = _wd(port, "POST", f"/session/{sid}/execute/sync", {"script": """
                    const divs = [...document.querySelectorAll('.plotly-graph-div')];
                    return {divs: divs.length,
                            drawn: divs.filter(d => d.querySelector('.main-svg') && d._fullData &&
                                                    d._fullData.length > 0).length,
                            traces: divs.map(d => (d.querySelectorAll('.scatterlayer .trace').length))};""",
                                                                            "args": []})
                if count["divs"] and count["drawn"] == count["divs"]:
                    break
                time.sleep(0.2)
            assert count["divs"] == len(report.FIGURES) and count["drawn"] == count["divs"], count
            assert all(n > 0 for n in count["traces"]), count
            logs = _wd(port, "POST", f"/session/{sid}/se/log", {"type": "browser"})
            errors = [e for e in logs if e.get("level") == "SEVERE"]
            assert not errors, errors
            png = base64.b64decode(_wd(port, "GET", f"/session/{sid}/screenshot"))
            (tmp_path / "shot.png").write_bytes(png)
            w, h, distinct = _png_stats(png)
            assert w >= 1000 and h >= 600 and distinct > 50, (w, h, distinct)
        finally:
            _wd(port, "DELETE", f"/session/{sid}")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
