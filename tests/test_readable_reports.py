"""Issue 32's acceptance: the reports a person reads at a glance. Headless Chromium at 1280 x 900 on the report of
the ``smoke`` sweep, of ``robustness --limit 24`` (3 s runs: ``--set duration=3``, the cheapest run that still
goes through the whole sweep, its 24 runs and 6 groups) and of a ``compare`` of the three paper scenarios (60 s):
no horizontal scrolling and every metrics column in the window; the same for the shipped sweeps with the longest
labels and the most runs, on made-up rows. Plus what the tables say: labels in words,
radius n/a with the reason for 3 s runs, unchanged for 60 s runs, the percentiles' counts."""

from __future__ import annotations

import json
import logging
import math
import re
from pathlib import Path

import browser
import numpy as np
import pandas as pd
import pytest

from quadturn import cli, metrics
from quadturn.sweep.results import METRIC_COLUMNS, write_outputs
from quadturn.sweep.spec import load_sweep

pytestmark = pytest.mark.slow  # sweeps, a 60 s compare and Chromium: scripts/test.sh --all, .ci/run

ROOT = Path(__file__).resolve().parents[1]
PAPER = [ROOT / "scenarios" / f"paper_{m}.yaml" for m in ("fixed_impedance", "variable_impedance", "proposed")]
needs_browser = pytest.mark.skipif(not browser.available(), reason="chromium/chromium-driver not installed "
                                   "(scripts/setup.sh installs them where apt is available)")


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """The smoke and robustness --limit 24 (3 s) sweeps, on one LocalCluster of 2 workers."""
    from distributed import LocalCluster

    base = tmp_path_factory.mktemp("readable")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        for name, extra in (("smoke", []), ("robustness", ["--limit", "24", "--set", "duration=3"])):
            assert cli.main(["sweep", name, *extra, "--out", str(base / name), "--scheduler",
                             cluster.scheduler_address, "-q"]) == 0
    return base


@pytest.fixture(scope="module")
def compare(tmp_path_factory):
    out = tmp_path_factory.mktemp("readable") / "paper"
    assert cli.main(["compare", *map(str, PAPER), "--out", str(out), "--workers", "2", "--no-report", "-q"]) == 0
    return out


def _series(folder: Path) -> pd.DataFrame:
    df = pd.read_csv(folder / "timeseries.csv")
    df.columns = [c.rsplit(" [", 1)[0] for c in df.columns]
    return df


LAYOUT = """
    document.querySelectorAll('details').forEach(d => d.open = true);
    const win = document.documentElement.clientWidth;
    const out = [...document.querySelectorAll('th, td')].filter(c => c.getBoundingClientRect().right > win + 0.5)
        .map(c => c.textContent.slice(0, 40));
    return {doc: document.documentElement.scrollWidth, win: win, inner: window.innerWidth, outside: out,
            heads: [...document.querySelectorAll('table')].map(t => [...t.querySelectorAll('thead th')]
                .map(h => h.textContent)),
            tables: document.querySelectorAll('table').length};"""


@needs_browser
@pytest.mark.parametrize("which", ["smoke", "robustness", pytest.param("compare", marks=pytest.mark.slow)])
def test_reports_fit_a_1280_px_window(which, sweeps, compare, tmp_path):
    page = compare / "report.html" if which == "compare" else sweeps / which / "report.html"
    with browser.chromium(tmp_path / "profile", window="1280,900") as s:
        s.open(page)
        s.wait("return document.readyState === 'complete' && [...document.querySelectorAll('.plotly-graph-div')]"
               ".every(d => d.querySelector('.main-svg'))")
        got = s.js(LAYOUT)
        assert not s.errors(), s.errors()
    assert got["inner"] == 1280 and got["tables"] >= 1, got
    assert got["doc"] <= got["win"], got  # no horizontal scroll bar
    assert got["outside"] == [], got  # every cell, every metrics column, inside the window
    heads = [h for table in got["heads"] for h in table]
    if which == "compare":
        assert [h.split("paper_")[-1] for h in got["heads"][0][1:]] == [
            "fixed_impedancefixed impedance (mode 0)", "variable_impedancevariable impedance (mode 1)",
            "proposedproposed (mode 2)"]
    else:
        for h in ("group", "roll RMS p50 / p90 (°)", "progress p50 (m)", "run", "roll RMS (°)", "foot slip (m/m)"):
            assert h in heads, (h, heads)


def test_sweep_tables_label_runs_and_count_what_they_measured(sweeps):
    smoke = (sweeps / "smoke" / "report.html").read_text()
    assert "random, seed 5, bumps ≤ 3 cm, 4 boxes/m², flat within 0.3 m" in smoke
    shown = re.sub(r"title='[^']*'", "", smoke)  # the text of the page, the tooltips aside
    assert "random, seed 5" in shown and "&quot;kind&quot;" not in shown.split("<h2>Summary per group")[1]
    assert re.search(r"title='run [0-9a-f]{12} \(#1\)\nfmus.ctrl.parameters.mode = 0\nterrain = \{&quot;kind&quot;: "
                     r"&quot;random&quot;, &quot;seed&quot;: 5", smoke)  # the full values in the tooltip
    df = pd.read_csv(sweeps / "robustness" / "results.csv", keep_default_na=False, na_values=[""])
    assert len(df) == 24 and (df["status"] == "completed").all()
    assert df["label"].nunique() == 24 and df["label"][7] == "fixed impedance (mode 0), bumps ≤ 3 cm, seed 1"
    md = (sweeps / "robustness" / "summary.md").read_text().splitlines()
    done = df[df["status"] == "completed"]
    for (mode, height), g in done.groupby(["mode", "terrain.max_height"]):
        name = f"{['fixed', 'variable'][mode] + ' impedance' if mode < 2 else 'proposed'} (mode {mode}), " \
               f"bumps ≤ {100 * height:g} cm"
        row = next(line for line in md if line.startswith(f"| {name} |"))
        roll = g["roll_rms_deg"].to_numpy()
        assert f"{np.percentile(roll, 50):.2f} / {np.percentile(roll, 90):.2f} (n = {len(roll)} of {len(g)})" in row
    # a 3 s run's window (1 s) supports no radius: the same reason for every group, on the line above the table
    assert df["turn_radius_error_pct"].isna().all()
    why = {json.loads(n)["turn_radius_error_pct"] for n in df["not_measured"]}
    assert len(why) == 1 and f"abs. radius error p50 / p90 (%): n/a ({why.pop()}; n = 0 of 4)" in md[0]


@pytest.mark.slow
def test_compare_keeps_a_60_s_runs_radius_and_says_why_a_fall_has_none(compare):
    table = pd.read_csv(compare / "summary.csv")
    assert list(table["label"]) == ["fixed impedance (mode 0)", "variable impedance (mode 1)", "proposed (mode 2)"]
    summaries = json.loads((compare / "summary.json").read_text())
    for path in PAPER:
        s, df = summaries[path.stem], _series(compare / path.stem)
        t = df["time"].to_numpy()
        w = t >= 2 * s["parameters"]["period"] - 1e-9
        arc = math.degrees(abs(np.unwrap(df["plant.rpy[3]"].to_numpy()[w])[[0, -1]] @ [-1, 1]))
        assert s["swept_arc_deg"] == pytest.approx(arc, abs=0.01)
        if s["sim_time_s"] == 60.0:  # the radius of a 60 s run is the fit of its whole window, as before
            r = metrics.fit_circle(df["plant.pos[1]"].to_numpy()[w], df["plant.pos[2]"].to_numpy()[w])[2]
            assert s["turn_radius_m"] == pytest.approx(r, rel=1e-5) and "turn_radius_m" not in s["not_measured"]
            assert s["turn_radius_error_pct"] == pytest.approx(100 * (s["turn_radius_m"] - 1.5) / 1.5, rel=1e-9)
        else:  # paper_fixed_impedance falls at 6.7 s having turned 17°
            assert s["status"] == "fell" and arc < metrics.MIN_ARC_DEG
            assert s["turn_radius_m"] is None and s["not_measured"]["turn_radius_m"] == \
                f"turned {arc:.0f}° < {metrics.MIN_ARC_DEG:g}°"
    assert [summaries[p.stem]["sim_time_s"] for p in PAPER][1:] == [60.0, 60.0]
    html = (compare / "report.html").read_text()
    assert f"n/a (turned {summaries['paper_fixed_impedance']['swept_arc_deg']:.0f}° &lt; 60°)" in html
    assert "n/a (not a straight trot)" in html


def _fake_rows(sweep, path: Path) -> None:
    """A results row for every planned run (no simulation): mixed statuses, an error, radii measured or not."""
    rng = np.random.default_rng(0)
    with open(path, "w") as f:
        for i, run in enumerate(sweep.runs):
            status = ["completed", "completed", "completed", "fell", "stuck", "error"][i % 6]
            row = {"id": run.id, "status": status, "reason": "ran the full 60 s", "mode": i % 3,
                   "error": "RuntimeError: a worker's long message " * 4 if status == "error" else "",
                   **{k: float(rng.uniform(-60, 60)) for k in METRIC_COLUMNS}}
            if i % 4 == 0:
                why = "turned 39° < 60°"
                row.update(turn_radius_m=None, turn_radius_error_pct=None,
                           not_measured={"turn_radius_m": why, "turn_radius_error_pct": why})
            f.write(json.dumps(row) + "\n")


@needs_browser
@pytest.mark.parametrize("name", ["sensing", "envelope"])
def test_the_longest_shipped_sweeps_tables_fit_too(name, tmp_path):
    """The sweeps with the longest labels (sensing: motor and sensor models) and the most varied paths (envelope:
    terrain, r, direction, stride, compensation; its first 112 runs, flat and one random terrain), with made-up
    rows: the tables' layout, not the runs, is under test."""
    sweep = load_sweep(ROOT / "scenarios" / "sweeps" / f"{name}.yaml", limit=112)
    _fake_rows(sweep, tmp_path / "runs.jsonl")
    write_outputs(sweep, tmp_path)
    with browser.chromium(tmp_path / "profile", window="1280,900") as s:
        s.open(tmp_path / "report.html")
        s.wait("return document.readyState === 'complete'")
        got = s.js(LAYOUT)
    assert got["doc"] <= got["win"] and got["outside"] == [], got
