"""Sweeps on a dask LocalCluster: the smoke table, failing runs as rows, resume after a partial and an
interrupted sweep."""

from __future__ import annotations

import json
import logging
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from quadturn import cli, metrics
from quadturn.sweep.results import METRIC_COLUMNS, read_rows
from quadturn.sweep.runner import code_fingerprint
from quadturn.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "scenarios" / "sweeps" / "smoke.yaml"
FLAT = ROOT / "scenarios" / "flat_turn.yaml"
STATUSES = {"completed", "fell", "diverged", "error"}


@pytest.fixture(scope="module")
def scheduler():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


def _sweep(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "sweep.yaml"
    p.write_text(text.replace("BASE", str(FLAT)))
    return p


@pytest.mark.slow
def test_smoke_sweep_on_a_local_cluster(tmp_path, capsys):
    out = tmp_path / "smoke"
    code = cli.main(["sweep", str(SMOKE), "--out", str(out), "--workers", "2", "-q"])
    stdout = capsys.readouterr().out
    assert code == 0, stdout
    plan = load_sweep(SMOKE)
    df = pd.read_csv(out / "results.csv")
    assert len(df) == len(plan.runs) >= 4
    assert list(df["id"]) == [r.id for r in plan.runs]
    for col in ("id", "fmus.ctrl.parameters.mode", "terrain", "seed", "status", "error", "mode", "command",
                *METRIC_COLUMNS):
        assert col in df.columns
    assert set(df["status"]) <= STATUSES
    assert (df["status"] == "completed").all(), df[["id", "status", "reason", "error"]]
    for k in ("roll_rms_deg", "roll_max_deg", "pitch_rms_deg", "distance_m", "sim_time_s", "wall_time_s"):
        assert df[k].map(math.isfinite).all(), k
    # 3 s runs: a 1 s window, too short for a radius; the table says why (quadturn.metrics)
    assert df["turn_radius_m"].isna().all() and df["turn_radius_error_pct"].isna().all()
    why = [json.loads(n)["turn_radius_error_pct"] for n in df["not_measured"]]
    assert why == [f"window {w:.3g} s < {metrics.MIN_WINDOW_PERIODS} s" for w in df["analysis_window_s"]]
    assert list(df["label"][:2]) == ["fixed impedance (mode 0), flat",
                                     "fixed impedance (mode 0), random, seed 5, bumps ≤ 3 cm, 4 boxes/m², flat "
                                     "within 0.3 m"]
    assert (df["sim_time_s"] == 3.0).all()
    assert sorted(df["mode"].unique()) == [0, 1, 2]
    assert df["worker"].nunique() == 2  # both process workers ran runs
    # the random terrain changes the runs: the two terrains of a mode differ
    for _, g in df.groupby("mode"):
        assert g["distance_m"].nunique() == 2
    rows = read_rows(out / "runs.jsonl")
    assert len(rows) == len(plan.runs) and all(r["command"].startswith("quadturn run ") for r in rows)
    html = (out / "report.html").read_text()
    assert not re.search(r"<script[^>]*\bsrc=", html) and len(html) > 1_000_000  # plotly.js inlined, no CDN
    assert "Worst runs" in html and "quadturn run " in html and "success" in html
    md = (out / "summary.md").read_text().splitlines()
    assert len(md) == 2 + 2 + 6 and md[2].startswith("| group |") and md[4].startswith("| fixed impedance (mode 0)")
    assert "success: 100.0 %" in md[0] and "n/a (window" in md[0]  # the same in every group: above the table
    assert "ran 6 runs, skipped 0" in stdout


def test_failing_runs_are_rows_and_the_others_complete(tmp_path, capsys, scheduler):
    p = _sweep(tmp_path, """
scenario: BASE
set: {duration: 1.5, outputs.interval: 0.05}
grid:
  fmus.ctrl.parameters.imp_K: [8000, 9000]
  fmus.ctrl.path: [null, no_such_controller.fmu]
""")
    out = tmp_path / "out"
    code = cli.main(["sweep", str(p), "--out", str(out), "--scheduler", scheduler, "--timeseries", "-q"])
    stdout = capsys.readouterr().out
    assert code == 0, stdout
    df = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert len(df) == 4
    ok = df[df["status"] == "completed"]
    assert len(ok) == 2 and set(ok["fmus.ctrl.parameters.imp_K"]) == {8000, 9000}
    assert ok["distance_m"].map(lambda v: math.isfinite(float(v))).all()
    bad = df[df["status"] == "error"]
    assert len(bad) == 2
    assert all(e.startswith("ScenarioError: ") for e in bad["error"])
    assert bad["error"].str.contains("FMU file not found").sum() == 2
    assert all(m == 2 for m in bad["mode"])  # the mode asked for, even when the run raised
    # --timeseries: each completed run has its folder, sent back by the worker and written by the client
    for rid in ok["id"]:
        assert (out / "runs" / rid / "timeseries.csv").is_file() and (out / "runs" / rid / "replay.npz").is_file()
        assert json.loads((out / "runs" / rid / "summary.json").read_text())["status"] == "completed"
    assert not any((out / "runs" / i).exists() for i in bad["id"])
    html = (out / "report.html").read_text()
    assert "FMU file not found" in html and "2 error" in stdout


def test_resume_runs_only_the_missing_runs(tmp_path, capsys, scheduler):
    base = tmp_path / "base.yaml"
    base.write_text(f"base: {ROOT / 'scenarios' / '_base.yaml'}\nterrain: {{kind: flat}}\n")
    p = _sweep(tmp_path, """
scenario: base.yaml
set: {duration: 1.5, outputs.interval: 0.05}
grid: {fmus.ctrl.parameters.mode: [0, 1, 2]}
seeds: [0, 1]
""")
    out = tmp_path / "out"
    args = ["sweep", str(p), "--out", str(out), "--scheduler", scheduler, "-q"]
    assert cli.main([*args, "--limit", "2"]) == 0
    first = (out / "runs.jsonl").read_text()
    assert len(first.splitlines()) == 2
    capsys.readouterr()
    assert cli.main(args) == 0
    stdout = capsys.readouterr().out
    assert "ran 4 runs, skipped 2 already done" in stdout
    text = (out / "runs.jsonl").read_text()
    assert text.startswith(first)  # the finished runs were not redone or rewritten
    rows = [json.loads(line) for line in text.splitlines()]
    plan = load_sweep(p)
    assert sorted(r["id"] for r in rows) == sorted(r.id for r in plan.runs)  # each run exactly once
    assert {r["id"] for r in rows[2:]} == {r.id for r in plan.runs[2:]}
    assert len(pd.read_csv(out / "results.csv")) == 6
    # a torn last line (killed mid-write) is ignored; a third pass runs nothing
    with open(out / "runs.jsonl", "a") as f:
        f.write('{"id": "deadbeef", "sta')
    assert cli.main(args) == 0
    assert "ran 0 runs, skipped 6" in capsys.readouterr().out
    # --retry-errors reruns only runs recorded as errors
    rows[0]["status"] = "error"
    with open(out / "runs.jsonl", "a") as f:
        f.write("\n" + json.dumps(rows[0]) + "\n")
    assert cli.main([*args, "--retry-errors"]) == 0
    assert "ran 1 run, skipped 5" in capsys.readouterr().out
    final = {r["id"]: r for r in read_rows(out / "runs.jsonl")}
    assert final[rows[0]["id"]]["status"] == "completed"
    # a changed base scenario keeps the ids (they hash the overrides) but the resume warns about it
    base.write_text(base.read_text() + "description: changed\n")
    assert cli.main(args) == 0
    cap = capsys.readouterr()
    assert "ran 0 runs, skipped 6" in cap.out and "6 recorded runs were made with a different version" in cap.err
    # so does a change of the code behind the numbers (plant, master, metrics, controller FMU), seen by its hash
    base.write_text(base.read_text().replace("description: changed\n", ""))
    rows = read_rows(out / "runs.jsonl")
    assert {r["code_hash"] for r in rows} == {code_fingerprint(load_sweep(p))}
    for r in rows[:2]:
        r["code_hash"] = "000000000000"
    (out / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert cli.main(args) == 0
    cap = capsys.readouterr()
    assert "ran 0 runs, skipped 6" in cap.out and "2 recorded runs were made with a different version" in cap.err
    assert "controller FMU" in cap.err


@pytest.mark.slow
def test_interrupted_sweep_resumes(tmp_path):
    p = _sweep(tmp_path, """
scenario: BASE
set: {duration: 8, outputs.interval: 0.05}
grid: {fmus.ctrl.parameters.mode: [0, 1, 2]}
seeds: [0, 1, 2]
""")
    out = tmp_path / "out"
    runs = out / "runs.jsonl"
    cmd = [sys.executable, "-m", "quadturn.cli", "sweep", str(p), "--out", str(out), "--workers", "1", "-q"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not runs.is_file() or not runs.read_text().count("\n")):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the client and its worker processes
        output, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, output
    assert "Traceback" not in output and output.count("interrupted after") == 1, output
    done = [json.loads(line)["id"] for line in runs.read_text().splitlines()]
    assert 1 <= len(done) < 9
    assert len(pd.read_csv(out / "results.csv")) == len(done)  # the table of what finished is written
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"ran {9 - len(done)} run" in res.stdout and f"skipped {len(done)} already done" in res.stdout
    ids = [json.loads(line)["id"] for line in runs.read_text().splitlines()]
    assert ids[: len(done)] == done and len(ids) == len(set(ids)) == 9


def test_sweep_out_must_be_new_empty_or_a_sweeps_own_folder(tmp_path, capsys):
    user = tmp_path / "user"
    user.mkdir()
    (user / "results.csv").write_text("my data\n")
    run = tmp_path / "run"
    assert cli.main(["run", str(FLAT), "--set", "duration=0.2", "--out", str(run), "--no-report", "-q"]) == 0
    before = {p: p.read_bytes() for p in [*user.rglob("*"), *run.rglob("*")] if p.is_file()}
    for folder in (user, run):
        capsys.readouterr()
        assert cli.main(["sweep", str(SMOKE), "--out", str(folder), "-q", "--limit", "1"]) == 2
        err = capsys.readouterr().err
        assert "--out" in err and str(folder) in err and len(err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in [*user.rglob("*"), *run.rglob("*")] if p.is_file()} == before


def test_quiet_shutdown_silences_distributed_loggers_with_their_own_level():
    """After an interrupt no logger of distributed, tornado or asyncio may print an ERROR (a traceback), including
    those distributed's config gives their own level (tornado.application at ERROR)."""
    import logging

    import distributed  # noqa: F401  (configures its loggers)

    from quadturn.sweep.runner import _quiet_shutdown

    names = ["distributed", "tornado", "asyncio", "tornado.application", "distributed.client"]
    saved = {n: logging.getLogger(n).level for n in names}
    assert logging.getLogger("tornado.application").isEnabledFor(logging.ERROR)
    try:
        _quiet_shutdown()
        assert not any(logging.getLogger(n).isEnabledFor(logging.ERROR) for n in names)
    finally:
        for n, level in saved.items():
            logging.getLogger(n).setLevel(level)


def test_a_run_gives_the_same_bytes_first_and_after_other_runs_in_one_worker(tmp_path):
    """What a worker keeps between runs (imports, caches, the FMU's local copy, the self-test's verdict) leaves
    a run's bytes alone: the same task run first and again after a run of another mode on another random terrain,
    in one process, gives the same timeseries.csv bytes and summary.json (its wall time apart). Seed 3's terrain
    has a bump under a foot from 2.98 s on, so the terrain's contacts are in the bytes."""
    import zlib

    from quadturn.sweep.runner import prepare, run_task

    spec = _sweep(tmp_path, "description: reuse\nscenario: BASE\nset: {duration: 4, terrain: {kind: random, "
                            "extent: 2.0, density: 4.0, max_height: 0.02, clear_radius: 0.3}}\n"
                            "grid: {fmus.ctrl.parameters.mode: [2, 0]}\nseeds: {start: 3, count: 2}\n")
    sweep = load_sweep(spec)
    prep = prepare(sweep, sweep.runs, timeseries=True)
    first, other = (prep.tasks[sweep.runs[i].id] for i in (0, 3))  # seed-major: (mode 2, seed 3), (mode 0, seed 4)
    assert (first["scenario"]["terrain"]["seed"], other["scenario"]["terrain"]["seed"]) == (3, 4)
    rows = [run_task(t, prep.blobs) for t in (first, other, first)]
    assert [r["status"] for r in rows] == ["completed"] * 3, rows

    def files(row):
        out = {name: zlib.decompress(blob) for name, blob in row["files"].items()}
        s = json.loads(out.pop("summary.json"))
        return out["timeseries.csv"], {k: v for k, v in s.items() if k not in ("wall_time_s", "real_time_factor")}

    (csv_a, sum_a), (csv_b, _), (csv_c, sum_c) = map(files, rows)
    assert csv_a == csv_c and sum_a == sum_c
    assert csv_a != csv_b and len(csv_a) > 10_000


def _profile_state(dask_worker) -> tuple[bool, int]:
    import dask

    return dask.config.get("distributed.worker.profile.enabled"), len(dask_worker.profile_history)


def test_quadturns_local_cluster_runs_its_workers_without_the_profiler():
    """distributed's profiler keeps a call tree of the running task per second for 1000 s (issue 30: a study's
    workers grew by it): the workers of the LocalCluster ``connect`` makes have it off and record no profile
    over a task longer than its 1 s cycle, while this process's dask configuration stays as it was."""
    import dask
    import distributed  # noqa: F401  (adds its defaults to dask's configuration)

    from quadturn.sweep.runner import connect

    before = dask.config.get("distributed.worker.profile.enabled")
    client, cluster = connect(1)
    try:
        assert client.submit(time.sleep, 1.5, pure=False).result() is None
        assert list(client.run(_profile_state).values()) == [(False, 0)]
    finally:
        client.close()
        cluster.close()
    assert dask.config.get("distributed.worker.profile.enabled") == before
