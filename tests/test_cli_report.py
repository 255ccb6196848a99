"""``quadturn report``: rebuild report.html from run folders, overlay several, refuse non-run folders."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
QUADTURN = str(Path(sys.executable).parent / "quadturn")


def _q(*args):
    return subprocess.run([QUADTURN, *args], capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "run"
    res = _q("run", "scenarios/flat_turn.yaml", "--set", "duration=2", "--no-report", "-q", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert not (out / "report.html").exists()
    return out


def test_report_rebuilds_into_the_run_folder(run_folder):
    res = _q("report", str(run_folder))
    assert res.returncode == 0, res.stderr
    html = (run_folder / "report.html").read_text()
    assert "Fig. 18" in html and "flat_turn" in html
    assert "<script src=" not in html  # plotly.js inlined: opens offline
    assert not list(run_folder.glob(".*partial"))


def test_report_overlays_several_folders(run_folder, tmp_path):
    out = tmp_path / "both.html"
    res = _q("report", str(run_folder), str(run_folder), "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert out.stat().st_size > 100_000


@pytest.mark.parametrize("args,fragment", [(["/nonexistent/run"], "not a run folder"),
                                           (["scenarios", "scenarios"], "not a run folder")])
def test_report_refuses_bad_folders(args, fragment):
    res = _q("report", *args)
    assert res.returncode == 2
    assert fragment in res.stderr and "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_report_needs_out_for_several(run_folder):
    res = _q("report", str(run_folder), str(run_folder))
    assert res.returncode == 2 and "--out" in res.stderr


@pytest.mark.slow
def test_replay_only_and_runs_without_frames(run_folder, tmp_path):
    res = _q("report", str(run_folder), "--replay-only")
    assert res.returncode == 0, res.stderr
    html = (run_folder / "replay.html").read_text()
    assert "qt-replay-data" in html and "plotly.js" not in html and "Plotly.newPlot" not in html
    assert "replay.html" in json.loads((run_folder / ".quadturn").read_text())["files"]  # still quadturn's folder
    bare = tmp_path / "bare"
    res = _q("run", "scenarios/flat_turn.yaml", "--set", "duration=1", "--set", "outputs.replay_rate=0", "-q",
             "--out", str(bare))
    assert res.returncode == 0 and not (bare / "replay.npz").exists(), res.stderr
    res = _q("report", str(bare), "--replay-only")
    assert res.returncode == 2 and "no replay.npz" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "No 3D replay" in (bare / "report.html").read_text()
    res = _q("run", "scenarios/flat_turn.yaml", "--set", "duration=1", "--set", "outputs.replay_rate=0", "-q",
             "--out", str(bare))
    assert res.returncode == 0, res.stderr  # a folder quadturn wrote is replaced
    (bare / "replay.npz").write_bytes(b"not a zip")  # unreadable: the report still builds, saying so
    res = _q("report", str(bare), "--out", str(tmp_path / "r.html"))
    assert res.returncode == 0, res.stderr
    assert "no 3D replay" in (tmp_path / "r.html").read_text()
