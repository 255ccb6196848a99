"""Signals and messages (issue 25, section 4), through the installed ``quadturn`` command: SIGINT or SIGTERM in
each phase (start-up imports, set-up, report writing, a sweep, a parallel compare's set-up, an FMU build) ends it
with exactly one line and exit 130, leaving no file, staging, scratch folder or process; a bad option is one line
naming it, exit 2, no usage block."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from reliability import (
    FLAT,
    command_line,
    descendants,
    env_for,
    handles_sigterm,
    none_left,
    one_line,
    run,
    scratch,
    start,
    wait_for,
)
from test_cli import QUADTURN
from test_interrupts import built_fmu  # noqa: F401  (fixture)

LONG = ["--set", "duration=300", "-q"]
INTERRUPTED = "quadturn: interrupted (nothing written)"


def _listing(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if "tmpdir" not in p.relative_to(folder).parts)


def _interrupt(proc: subprocess.Popen, sig: signal.Signals, folder: Path, before: list[str],
               timeout: float = 10) -> tuple[str, str]:
    """Send ``sig``; check exit 130 within ``timeout`` s with one line on stderr, nothing left in ``folder`` (its
    listing ``before``) or in its scratch, no process left; returns (stdout, the stderr line)."""
    kids = descendants(proc.pid)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 130, (proc.returncode, err)
    line = one_line(err)
    assert _listing(folder) == before and scratch(folder) == []
    assert none_left(kids, folder)
    return out, line


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_start_up_is_one_line(tmp_path, sig):
    """Sent as soon as the console script's handler is in (its first lines; the imports follow)."""
    proc = start(["run", FLAT, *LONG, "--out", "out"], tmp_path)
    assert wait_for(lambda: handles_sigterm(proc.pid), timeout=20, every=0.0005)
    out, line = _interrupt(proc, sig, tmp_path, [])
    assert line == INTERRUPTED and out == ""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_set_up_is_one_line(tmp_path, built_fmu, sig):  # noqa: F811
    """The output staged, the FMUs being loaded and the plant built: nothing to keep yet."""
    proc = start(["run", FLAT, *LONG, "--out", "out"], tmp_path)
    assert wait_for(lambda: list(tmp_path.glob(".out.*.tmp")), every=0.001)
    out, line = _interrupt(proc, sig, tmp_path, [])
    assert line == INTERRUPTED and out == ""


@pytest.fixture(scope="module")
def long_run(tmp_path_factory, built_fmu):  # noqa: F811
    """A 60 s run, so that its report takes a while to build."""
    folder = tmp_path_factory.mktemp("signals")
    res = run(["run", FLAT, "--set", "duration=60", "--out", "run", "-q", "--no-report"], folder)
    assert res.returncode == 0, res.stderr
    return folder / "run"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_a_report_is_written_leaves_no_file(tmp_path, long_run, sig):
    before = _listing(tmp_path)
    run_before = _listing(long_run)
    proc = start(["report", long_run, "--out", tmp_path / "r.html"], tmp_path)
    assert wait_for(lambda: (tmp_path / ".r.html.lock").exists(), timeout=60, every=0.001)
    time.sleep(0.02)  # inside the write: a report takes about 0.1 s since issue 30's plain-JSON figures
    out, line = _interrupt(proc, sig, tmp_path, before)
    assert line == INTERRUPTED and out == "" and _listing(long_run) == run_before


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_parallel_compare_set_up_leaves_nothing(tmp_path, built_fmu, sig):  # noqa: F811
    files = []
    for name in ("a", "b"):
        files.append(tmp_path / f"{name}.yaml")
        files[-1].write_text(yaml.safe_dump({"base": str(FLAT), "duration": 300}))
    before = _listing(tmp_path)
    proc = start(["compare", *files, "--out", "cmp", "--workers", "2", "-q"], tmp_path)
    assert wait_for(lambda: list(tmp_path.glob(".cmp.*.tmp")), every=0.001)
    out, line = _interrupt(proc, sig, tmp_path, before)
    assert line == INTERRUPTED and out == ""


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_sweep_with_one_line(tmp_path, built_fmu, sig):  # noqa: F811
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(yaml.safe_dump({"description": "signals", "scenario": str(FLAT), "set": {"duration": 300},
                                     "grid": {"fmus.ctrl.parameters.mode": [1, 2]}}))
    proc = start(["sweep", sweep, "--out", "sw", "--workers", "2", "-q"], tmp_path)
    assert wait_for(lambda: len(scratch(tmp_path)) >= 2)  # the workers are running
    time.sleep(0.5)
    kids = descendants(proc.pid)
    assert kids
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert one_line(err) == "quadturn sweep: interrupted after 0 runs; rerun the same command to resume"
    assert none_left(kids, tmp_path)
    assert sorted(p.name for p in (tmp_path / "sw").iterdir()) == [".quadturn", "report.html", "results.csv",
                                                                  "summary.md", "sweep.json"]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_a_sweeps_local_cluster_starts_is_one_line(tmp_path, built_fmu, sig):  # noqa: F811
    """Sent when the worker processes exist but are still starting: not lost (SIGINT was ignored while they were
    spawned), not a traceback from distributed's half-built cluster; the cluster is closed once up."""
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(yaml.safe_dump({"description": "signals", "scenario": str(FLAT), "set": {"duration": 300},
                                     "grid": {"fmus.ctrl.parameters.mode": [1, 2]}}))
    proc = start(["sweep", sweep, "--out", "sw", "--workers", "2", "-q"], tmp_path)
    assert wait_for(lambda: len([k for k in descendants(proc.pid) if "spawn_main" in command_line(k)]) == 2)
    kids = descendants(proc.pid)
    t0 = time.monotonic()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    print(f"sweep start-up {sig.name}: exit after {time.monotonic() - t0:.2f} s")
    assert proc.returncode == 130, err
    assert one_line(err) == "quadturn sweep: interrupted after 0 runs; rerun the same command to resume"
    assert none_left(kids, tmp_path) and scratch(tmp_path) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_an_fmu_build_leaves_no_build_folder(tmp_path, sig):
    """A fresh cache: the controller FMU is being generated and compiled. The signal takes effect when CasADi's
    code generation (C++, a few seconds) returns to Python."""
    env_cache = tmp_path / "cache"
    proc = subprocess.Popen([QUADTURN, "fmu", "build"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**env_for(tmp_path), "QUADTURN_CACHE_DIR": str(env_cache)})
    assert wait_for(lambda: any((tmp_path / "tmpdir").rglob("quadturn_ctrl_*")), timeout=60, every=0.01)
    t0 = time.monotonic()
    out, line = _interrupt(proc, sig, tmp_path, ["cache", "cache/fmu"], timeout=120)  # no half-built FMU folder
    print(f"fmu build {sig.name}: exit after {time.monotonic() - t0:.2f} s")
    assert line == INTERRUPTED and out == ""


@pytest.mark.parametrize("args,words", [
    (["run", "flat_turn", "--checkpoint-at", "abc"], "argument --checkpoint-at: invalid float value: 'abc'"),
    (["run", "flat_turn", "--duration"], "argument --duration: expected one argument"),
    (["run", "flat_turn", "--bogus"], "unrecognized arguments: --bogus"),
    (["compare", "flat_turn", "--out", "o", "--workers", "two"], "argument --workers/-j: invalid int value: 'two'"),
    (["compare", "flat_turn"], "the following arguments are required: --out"),
    (["sweep", "smoke", "--limit", "x"], "argument --limit: invalid int value: 'x'"),
    (["fmu", "build", "--fmi", "4"], "argument --fmi: invalid choice: 4"),
    (["fmu"], "the following arguments are required: fmu_command"),
    (["report"], "the following arguments are required: runs"),
    ([], "the following arguments are required: COMMAND"),
    (["nosuchcommand"], "argument COMMAND: invalid choice: 'nosuchcommand'"),
])
def test_an_option_error_is_one_line_naming_it(tmp_path, args, words):
    res = run(args, tmp_path, timeout=20)
    assert res.returncode == 2 and res.stdout == "", res.stderr
    line = one_line(res.stderr)
    assert line.startswith("quadturn: error: ") and words in line and "usage:" not in line, line
    assert _listing(tmp_path) == []


def test_help_still_shows_the_usage(tmp_path):
    for args in (["--help"], ["run", "--help"], ["fmu", "build", "--help"]):
        res = run(args, tmp_path, timeout=20)
        assert res.returncode == 0 and res.stdout.startswith("usage: quadturn") and res.stderr == "", res.stderr
