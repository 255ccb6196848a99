"""report.html renders in headless Chromium (driven through chromedriver's WebDriver HTTP API, no selenium): no
console errors, every figure drawn, the 3D replay ready, a non-blank screenshot; plus the metrics table and the
self-containment. The replay itself: tests/test_replay.py."""

from __future__ import annotations

from pathlib import Path

import browser
import numpy as np
import pytest

from quadturn import report
from quadturn.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "run"
    assert main(["run", str(ROOT / "scenarios" / "paper_proposed.yaml"), "--set", "duration=2.5", "--out", str(out),
                 "--quiet"]) == 0
    return out


def test_report_is_self_contained_with_metrics_and_all_figures(run_dir):
    html = (run_dir / "report.html").read_text()
    assert "<script src=" not in html and "Plotly.newPlot" in html and "3D replay" in html
    for title in ("Fig. 18", "Fig. 19", "Fig. 20", "Fig. 21", "Fig. 22", "fitted turning radius", "roll about"):
        assert title in html
    rebuilt = report.build_from_folders([run_dir], run_dir.parent / "again.html")
    assert rebuilt.stat().st_size > 1_000_000
    assert rebuilt.read_text().count("class='qt-replay-data'") == 1  # the replay rebuilt from the folder's replay.npz


@pytest.mark.skipif(not browser.available(), reason="chromium/chromium-driver not installed (scripts/setup.sh "
                                                    "installs them where apt is available)")
def test_report_renders_in_headless_chromium(run_dir, tmp_path):
    with browser.chromium(tmp_path / "profile") as s:
        s.open(run_dir / "report.html")
        count = s.wait("""
            const divs = [...document.querySelectorAll('.plotly-graph-div')];
            const drawn = divs.filter(d => d.querySelector('.main-svg') && d._fullData && d._fullData.length > 0);
            return divs.length && drawn.length === divs.length && window.quadturnReplay && window.quadturnReplay.ready
                && {divs: divs.length, traces: divs.map(d => d.querySelectorAll('.scatterlayer .trace').length)};""")
        assert count["divs"] == len(report.FIGURES), count
        assert all(n > 0 for n in count["traces"]), count
        assert not s.errors(), s.errors()
        png = s.screenshot()
        (tmp_path / "shot.png").write_bytes(png)
        img = browser.png_rgb(png)
        h, w, _ = img.shape
        distinct = len({img[y].tobytes() for y in range(h)})
        assert w >= 1000 and h >= 600 and distinct > 50, (w, h, distinct)
        assert np.ptp(img.reshape(-1, 3), axis=0).max() > 100


@pytest.mark.parametrize("grid", [
    {"rows": 3, "cols": 1, "titles": ("a", "b", "c"), "shared_x": True, "vspace": 0.05},
    {"rows": 2, "cols": 1, "titles": ("a", "b"), "shared_x": True, "vspace": 0.08, "row_heights": (0.6, 0.4)},
    {"rows": 1, "cols": 4, "titles": ("a", "b", "c", "d"), "hspace": 0.05},
    {"rows": 2, "cols": 3, "titles": ("a", "", "c", "d"), "shared_x": True, "hspace": 0.1, "vspace": 0.2,
     "row_heights": (1, 3)},
])
def test_figure_grid_is_plotly_make_subplots_layout(grid):
    """The report's plain-JSON subplot grid has the axes, domains and title annotations of plotly's own
    make_subplots for the same arguments (plotly's figure objects are no longer built for a report)."""
    from plotly.subplots import make_subplots

    ours = report._Figure(**grid)
    theirs = make_subplots(rows=grid["rows"], cols=grid["cols"], subplot_titles=grid["titles"],
                           shared_xaxes=grid.get("shared_x", False), horizontal_spacing=grid.get("hspace", 0.0),
                           vertical_spacing=grid.get("vspace", 0.0), row_heights=grid.get("row_heights"))
    layout = theirs.to_dict()["layout"]
    layout.pop("template")  # plotly's default; the report sets its own
    assert ours.layout == layout


def test_figures_are_what_plotly_validates_them_into(run_dir):
    """Each figure's JSON (numpy columns as plotly.js typed arrays, int columns narrowed as plotly narrows them) is
    unchanged by plotly's validation into a Figure and back: every property is one plotly knows, with a valid
    value; two runs overlaid, one of them with an integer column."""
    import json

    import plotly.graph_objects as go
    import plotly.io

    a = report.load_run(run_dir)
    b = report.Run("b", a.summary, {**a.data, "ctrl.comp_stage": np.arange(len(a.data["time"])) % 3})
    for make in report.FIGURES:
        spec = make([a, b])
        again = go.Figure(spec).to_dict()
        assert json.loads(plotly.io.to_json(again, validate=False)) == json.loads(
            plotly.io.to_json(spec, validate=False)), make.__name__
        assert len(spec["data"]) > 2, make.__name__


class _CutShort:
    """A file whose first write stops half-way and fails, as on a full disk or at a kill."""

    def __init__(self, f):
        self.f = f

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()

    def write(self, data: bytes) -> int:
        import errno
        import os

        self.f.write(data[: len(data) // 2])
        self.f.flush()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("build", ["build", "build_replay"])
def test_a_report_write_cut_short_leaves_the_old_page_or_none(run_dir, tmp_path, monkeypatch, build):
    """report.html and a replay page go through a temporary file renamed into place: a write that fails half-way
    leaves the page that was there, or none, and no partial file beside it; a write that completes replaces it."""
    import os

    from quadturn import resources

    make = getattr(report, build)
    runs = [report.load_run(run_dir)]
    page = tmp_path / "page.html"
    real = os.fdopen
    with monkeypatch.context() as m:
        m.setattr(resources.os, "fdopen", lambda fd, *a, **k: _CutShort(real(fd, *a, **k)))
        with pytest.raises(OSError):
            make(runs, page)
        assert list(tmp_path.iterdir()) == []
        page.write_bytes(b"the old page")
        with pytest.raises(OSError):
            make(runs, page)
        assert list(tmp_path.iterdir()) == [page] and page.read_bytes() == b"the old page"
    make(runs, page)
    assert list(tmp_path.iterdir()) == [page]
    got = page.read_bytes()
    assert got.startswith(b"<!DOCTYPE html>") and got.endswith(b"</html>\n") and len(got) > 500_000
