"""Interrupts: a run checks its stop about every 0.1 s of wall time whatever the output (the stretches of C cut
to match, which changes no byte); SIGINT or SIGTERM stops ``run`` and ``compare`` within a second keeping what
they computed (exit 130), on both backends; a second one aborts and leaves nothing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from test_cli import QUADTURN, SCEN

from quadturn import scenario
from quadturn.master import Execution
from quadturn.master import execution as execution_module

STEADY = ["--set", "duration=300", "--set", "outputs.interval=0.01"]


@pytest.fixture(scope="module")
def built_fmu():
    """The controller FMU, built before a test times a command (a rebuild would count as the command's set-up)."""
    from quadturn.master import controller_fmu

    return controller_fmu()


def started(folder: Path, settle: float = 1.5, timeout: float = 120) -> bool:
    """Wait until a command has staged its output in ``folder`` (a ``.*.tmp`` folder), then ``settle`` s more."""
    deadline = time.monotonic() + timeout
    while not (folder.is_dir() and list(folder.glob(".*.tmp"))):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    time.sleep(settle)
    return True


def _start(args, cwd, **kw):
    err = open(cwd / "stderr.txt", "w")  # not a terminal: no progress bar, as in scripts and CI
    return subprocess.Popen([QUADTURN, *map(str, args)], cwd=cwd, stdout=subprocess.PIPE, stderr=err, text=True,
                            **kw)


def _finish(proc, sig, cwd: Path, group: bool = False) -> tuple[float, str, str]:
    """Send ``sig`` (to the process group, as a terminal does, when ``group``); (seconds to exit, stdout, stderr)."""
    t0 = time.perf_counter()
    if group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    return time.perf_counter() - t0, out, (cwd / "stderr.txt").read_text()


def _none_left(cwd: Path, timeout: float = 5) -> bool:
    """Whether no process is left working in ``cwd`` (the command and its workers; exited workers may linger a
    moment as zombies)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        left = []
        for d in Path("/proc").iterdir():
            try:
                if d.name.isdigit() and Path(os.readlink(d / "cwd")) == cwd:
                    left.append(d.name)
            except OSError:
                pass
        if not left:
            return True
        time.sleep(0.1)
    return False


def _rows(folder: Path) -> list[float]:
    lines = (folder / "timeseries.csv").read_text().splitlines()
    return [float(line.split(",", 1)[0]) for line in lines[1:]]


def test_a_stopped_run_keeps_a_prefix_of_the_full_run(monkeypatch):
    sc = scenario.load(SCEN, ["duration=4"])
    monkeypatch.setattr(execution_module, "STRETCH_WALL_S", 1e-4)
    for native in (True, False):
        full = Execution(sc, native=native).run()
        calls = iter(range(41))
        part = Execution(sc, native=native).run(stop=lambda calls=calls: next(calls, None) is None)
        assert part.status == "interrupted" and 0 < part.steps < full.steps, native
        assert part.reason == f"stopped at t = {part.steps * 1e-3:.3f} s" and part.sim_time == part.steps * 1e-3
        a, b = full.recorder.table(), part.recorder.table()
        assert len(b) == -(-part.steps // 10) and a[:len(b)].tobytes() == b.tobytes()


def test_stretches_cut_by_wall_time_change_no_byte(monkeypatch):
    sc = scenario.load(SCEN, ["duration=3", "outputs.interval=0.05",
                              "events=[{time: 1.0, target: plant, action: push, force: [0, 60, 0], duration: 0.05}]"])
    reference = Execution(sc, native=True).run().recorder.table().tobytes()
    monkeypatch.setattr(execution_module, "STRETCH_WALL_S", 2e-5)  # a few steps per stretch
    checks = []
    for native in (True, False):
        res = Execution(sc, native=native).run(stop=lambda: checks.append(None) or False)
        assert res.status == "completed" and res.recorder.table().tobytes() == reference, native
    assert len(checks) > 200


@pytest.mark.parametrize(("sig", "native"), [(signal.SIGINT, "1"), (signal.SIGTERM, "1"), (signal.SIGINT, "0")],
                         ids=["SIGINT", "SIGTERM", "SIGINT-python"])
def test_quiet_run_stops_within_a_second_and_keeps_its_results(tmp_path, built_fmu, sig, native):
    env = {**os.environ, "QUADTURN_NATIVE": native}
    proc = _start(["run", SCEN, *STEADY, "--out", "out", "-q", "--no-report"], tmp_path, env=env)
    assert started(tmp_path)
    took, out, err = _finish(proc, sig, tmp_path)
    assert proc.returncode == 130, err
    assert took < 1.0, took
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["backend"] == ("native" if native == "1" else "python")
    # stopped mid-run: after some steps (a loaded machine's Python backend may step 0.36 s in the 1.5 s settle)
    assert s["end_reason"] == f"stopped at t = {s['sim_time_s']:.3f} s" and 0.05 < s["sim_time_s"] < 300
    t = _rows(tmp_path / "out")
    assert t[0] == 0 and s["sim_time_s"] - 0.011 < t[-1] < s["sim_time_s"] and s["samples"] == len(t)
    assert err == f"quadturn: interrupted by {sig.name}: kept the run up to t = {s['sim_time_s']:.3f} s in out/\n"
    assert "interrupted" in out and sorted(p.name for p in tmp_path.iterdir()) == ["out", "stderr.txt"]


def _scenarios(tmp_path: Path, durations: dict[str, float]) -> list[Path]:
    files = []
    for name, duration in durations.items():
        f = tmp_path / f"{name}.yaml"
        f.write_text(yaml.safe_dump({"base": str(SCEN), "duration": duration, "outputs": {"interval": 0.01}}))
        files.append(f)
    return files


def test_compare_keeps_the_finished_runs_and_the_partial_one(tmp_path, built_fmu):
    files = _scenarios(tmp_path, {"a": 1.0, "b": 300.0, "c": 1.0})
    proc = _start(["compare", *files, "--out", "cmp", "-q"], tmp_path)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".cmp.*.tmp/a/.quadturn")) and time.monotonic() < deadline:  # a and its report
        time.sleep(0.05)
    time.sleep(1.0)
    took, _, err = _finish(proc, signal.SIGINT, tmp_path)
    assert proc.returncode == 130 and took < 5, err
    assert err == "quadturn: interrupted by SIGINT: kept a, b in cmp/ (b partial); not run: c\n"
    cmp = tmp_path / "cmp"
    assert sorted(p.name for p in cmp.iterdir()) == [".quadturn", "a", "b", "report.html", "summary.csv",
                                                     "summary.json"]
    s = json.loads((cmp / "summary.json").read_text())
    assert list(s) == ["a", "b"] and s["a"]["status"] == "completed" and s["b"]["status"] == "interrupted"
    assert (cmp / "b" / "report.html").is_file() and _rows(cmp / "b")[-1] < s["b"]["sim_time_s"]


@pytest.mark.slow
def test_parallel_compare_stops_its_workers_with_a_terminal_ctrl_c(tmp_path, built_fmu):
    files = _scenarios(tmp_path, {"a": 300.0, "b": 300.0})
    proc = _start(["compare", *files, "--out", "cmp", "-q", "--no-report", "--workers", "2"], tmp_path,
                  start_new_session=True)
    assert started(tmp_path, settle=6.0)  # the workers start and import, then run
    took, _, err = _finish(proc, signal.SIGINT, tmp_path, group=True)
    assert proc.returncode == 130 and took < 5, err
    assert err == "quadturn: interrupted by SIGINT: kept a, b in cmp/ (a, b partial)\n"
    s = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    assert [r["status"] for r in s.values()] == ["interrupted", "interrupted"]
    assert _none_left(tmp_path)  # no worker left behind


@pytest.mark.slow
def test_a_second_ctrl_c_aborts_a_parallel_compare(tmp_path, built_fmu):
    files = _scenarios(tmp_path, {"a": 300.0, "b": 300.0})
    proc = _start(["compare", *files, "--out", "cmp", "-q", "--workers", "2"], tmp_path, start_new_session=True)
    assert started(tmp_path, settle=6.0)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.2)  # a person's second Ctrl-C; the workers are writing their folders by then
    took, out, err = _finish(proc, signal.SIGINT, tmp_path, group=True)
    assert proc.returncode == 130 and took < 5 and out == "", err
    assert err == "quadturn: interrupted (nothing written)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.yaml", "b.yaml", "stderr.txt"]
    assert _none_left(tmp_path)
