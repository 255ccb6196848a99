"""Output folders: quadturn replaces only folders it wrote (its marker, or a run's files from before markers),
refuses anything else, the working folder and folders holding the run's inputs before computing anything (exit 2,
one line), refuses a folder another quadturn command is writing, and leaves nothing behind on any exit."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
from test_cli import QUADTURN, SCEN
from test_interrupts import built_fmu, started  # noqa: F401  (fixture)

from quadturn.master import outputs
from quadturn.master.outputs import MARKER, OutputError, check_out, staging

SHORT = ["--set", "duration=0.2", "--no-report", "-q"]


def _run(*args, cwd):
    return subprocess.run([QUADTURN, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300)


def _tree(folder: Path) -> dict[str, bytes | None]:
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def _refused(res, folder) -> str:
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr and res.stdout == ""
    assert lines[0].startswith(f"quadturn: error: --out {folder}: ")
    return lines[0]


@pytest.fixture
def user(tmp_path):
    """A folder of the user's: a file and a sub-folder of notes."""
    d = tmp_path / "user"
    (d / "notes").mkdir(parents=True)
    (d / "thesis.txt").write_text("chapter 1\n")
    (d / "notes" / "n.md").write_text("n\n")
    return d


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_folder_quadturn_did_not_write_is_refused_untouched(tmp_path, user, command):
    before = _tree(tmp_path)
    line = _refused(_run(command, SCEN, "--out", "user", *SHORT, cwd=tmp_path), "user")
    assert "thesis.txt" in line and "quadturn did not write" in line
    assert _tree(tmp_path) == before


def test_inputs_and_the_working_folder_are_refused_before_running(tmp_path):
    scen = tmp_path / "o" / "x" / "flat_turn.yaml"
    scen.parent.mkdir(parents=True)
    shutil.copy(SCEN, scen)
    before = _tree(tmp_path)
    for out in ("o/x", "o"):
        assert "flat_turn.yaml, which this run reads" in _refused(_run("run", scen, "--out", out, *SHORT,
                                                                       cwd=tmp_path), out)
    for out in (".", "..", str(tmp_path)):
        t0 = time.perf_counter()
        assert "working folder" in _refused(_run("run", scen, "--out", out, *SHORT, cwd=tmp_path / "o"), out)
        assert time.perf_counter() - t0 < 20  # refused up front, not after the run
    assert _tree(tmp_path) == before


def test_a_quadturn_folder_is_replaced_until_the_user_adds_to_it(tmp_path):
    assert _run("run", SCEN, "--out", "a/b", *SHORT, cwd=tmp_path).returncode == 0
    marker = json.loads((tmp_path / "a" / "b" / MARKER).read_text())
    assert marker["kind"] == "run" and MARKER in marker["files"] and "timeseries.csv" in marker["files"]
    res = _run("run", SCEN, "--out", "a/b", *SHORT, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]  # no temporary, old or lock file
    (tmp_path / "a" / "b" / "notes.txt").write_text("mine\n")
    assert "notes.txt" in _refused(_run("run", SCEN, "--out", "a/b", *SHORT, cwd=tmp_path), "a/b")
    assert (tmp_path / "a" / "b" / "notes.txt").read_text() == "mine\n"


@pytest.mark.slow
def test_compare_folder_lists_its_runs_and_replaces_a_run_folder(tmp_path):
    assert _run("run", SCEN, "--out", "c", *SHORT, cwd=tmp_path).returncode == 0
    res = _run("compare", SCEN, SCEN, "--out", "c", *SHORT, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    marker = json.loads((tmp_path / "c" / MARKER).read_text())
    assert marker["kind"] == "compare" and "paper_proposed-2/timeseries.csv" in marker["files"]
    assert json.loads((tmp_path / "c" / "paper_proposed" / MARKER).read_text())["kind"] == "run"
    (tmp_path / "c" / "paper_proposed" / "extra.csv").write_text("1\n")
    assert "paper_proposed/extra.csv" in _refused(_run("compare", SCEN, "--out", "c", *SHORT, cwd=tmp_path), "c")


def test_a_folder_from_before_markers_is_recognised(tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    for name in ("timeseries.csv", "columns.json", "summary.json", "report.html"):
        (old / name).write_text("{}\n")
    res = _run("run", SCEN, "--out", "old", *SHORT, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads((old / "summary.json").read_text())["status"] == "completed"


def test_a_folder_being_written_is_refused_and_nothing_is_left(tmp_path):
    fd = os.open(tmp_path / ".busy.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # what another quadturn command writing tmp_path/busy holds
    try:
        line = _refused(_run("run", SCEN, "--out", "busy", *SHORT, cwd=tmp_path), "busy")
    finally:
        os.close(fd)
    assert "another quadturn command is writing it" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == [".busy.lock"]


def test_two_runs_into_one_folder_at_once(tmp_path):
    args = [QUADTURN, "run", str(SCEN), "--set", "duration=4", "--out", "same", "--no-report", "-q"]
    procs = [subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for rc, err in results:
        if rc == 2:
            assert "another quadturn command is writing it" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same"]
    assert json.loads((tmp_path / "same" / "summary.json").read_text())["status"] == "completed"


def test_an_abort_removes_the_temporary_folder_and_the_parents_it_made(tmp_path, built_fmu):  # noqa: F811
    proc = subprocess.Popen([QUADTURN, "run", str(SCEN), "--set", "duration=300", "--set", "outputs.interval=0.001",
                             "--out", "new/deep/run", "-q"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert started(tmp_path / "new" / "deep")
    proc.send_signal(signal.SIGTERM)  # stops the run (within 0.1 s), which then writes its folder
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)  # the second one aborts the writing
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and err.strip() == "quadturn: interrupted (nothing written)", err
    assert list(tmp_path.iterdir()) == []


def test_staging_cleans_up_on_error_and_respects_other_kinds(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    dest = tmp_path / "x" / "y"
    with pytest.raises(RuntimeError), staging(dest) as tmp:
        (tmp / "f.txt").write_text("1")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with staging(dest, kind="sweep") as tmp:
        (tmp / "runs.jsonl").write_text("{}\n")
    assert json.loads((dest / MARKER).read_text())["kind"] == "sweep"
    with pytest.raises(OutputError, match="holds a quadturn sweep"):
        check_out(dest)
    assert check_out(dest, replaces=("sweep",)) == dest.resolve()
    link = tmp_path / "link"
    link.symlink_to(dest)
    with pytest.raises(OutputError, match="symbolic link"):
        check_out(link)
    assert outputs._refusal(tmp_path / "x", outputs.REPLACES).startswith("holds y/, which quadturn did not write")


def test_atomic_writes_from_concurrent_writers_leave_one_whole_file(tmp_path):
    """resources.write_atomic (results.csv, sweep.json, the sweep report, FMU zips): writers racing on one path
    each go through their own temporary file, so the file is always one writer's whole payload, and nothing else
    is left beside it, also after a write that fails."""
    from concurrent.futures import ThreadPoolExecutor

    from quadturn.resources import write_atomic

    target = tmp_path / "results.csv"
    payloads = [bytes([65 + k]) * 200_000 for k in range(8)]
    seen = set()

    def write(k):
        for _ in range(20):
            write_atomic(target, payloads[k])
            seen.add(target.read_bytes())

    with ThreadPoolExecutor(8) as pool:
        list(pool.map(write, range(8)))
    assert seen <= set(payloads) and target.read_bytes() in payloads
    with pytest.raises(TypeError):
        write_atomic(target, "not bytes")
    assert [p.name for p in tmp_path.iterdir()] == ["results.csv"]
