"""Data loss and stray processes (issue 25, section 1), through the installed ``quadturn`` command: a single file
is replaced only when quadturn wrote it (exit 2 and one line otherwise, the file untouched); workers of ``compare``
and of a sweep's LocalCluster die with a SIGKILLed CLI and free its pipes; what a killed writer left beside its
``--out`` and in ``$TMPDIR`` is removed by the next command, and only that."""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from pathlib import Path

import pytest
import yaml
from reliability import FLAT, end, kill_and_read, none_left, one_line, run, scratch, start, wait_for
from test_interrupts import built_fmu  # noqa: F401  (fixture)

from quadturn import files
from quadturn.master import outputs

SHORT = ["--set", "duration=0.3", "-q"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, built_fmu):  # noqa: F811
    folder = tmp_path_factory.mktemp("files")
    res = run(["run", FLAT, *SHORT, "--out", "run"], folder)
    assert res.returncode == 0, res.stderr
    return folder / "run"


def _tree(folder: Path) -> dict[str, bytes | None]:
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*")) if "tmpdir" not in p.relative_to(folder).parts}


def _refused(res, *words) -> str:
    assert res.returncode == 2 and res.stdout == "", res.stderr
    line = one_line(res.stderr)
    assert line.startswith("quadturn: error: ") and all(w in line for w in words), line
    return line


# ----------------------------------------------------------------------------------------- single files
@pytest.mark.slow
def test_report_out_replaces_only_a_file_quadturn_wrote(tmp_path, run_dir):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    before = _tree(tmp_path)
    _refused(run(["report", run_dir, "--out", notes], tmp_path), "--out", str(notes), "quadturn did not write it")
    assert _tree(tmp_path) == before  # notes untouched, no staging or lock left
    # a file of the run itself is not a report to replace: the run's numbers stay
    csv = run_dir / "timeseries.csv"
    data = csv.read_bytes()
    _refused(run(["report", run_dir, "--out", csv], tmp_path), str(csv), "quadturn did not write it")
    assert csv.read_bytes() == data
    # new, empty, and quadturn's own (its generator marker) are written, each atomically
    empty = tmp_path / "empty.html"
    empty.touch()
    for out in (tmp_path / "new.html", empty, tmp_path / "new.html"):
        res = run(["report", run_dir, "--out", out], tmp_path)
        assert res.returncode == 0 and res.stdout == f"wrote {out}\n", res.stderr
        assert files.HTML_GENERATOR in out.read_text()[:400]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.html", "new.html", "notes.txt", "tmpdir"]


@pytest.mark.slow
def test_report_out_refuses_links_folders_and_special_files(tmp_path, run_dir):
    (tmp_path / "mine.html").write_text("<html>mine</html>")
    os.symlink(tmp_path / "mine.html", tmp_path / "link.html")
    os.mkfifo(tmp_path / "fifo.html")
    before = _tree(tmp_path)
    for name, words in (("link.html", "symbolic link"), ("tmpdir", "is a folder"),
                        ("fifo.html", "not a regular file"), ("mine.html", "quadturn did not write it")):
        _refused(run(["report", run_dir, "--out", tmp_path / name], tmp_path, timeout=20), name, words)
    assert _tree(tmp_path) == before


def test_a_legacy_report_in_a_run_folder_is_still_replaced(tmp_path, run_dir):
    """A report.html from before the marker is recognised by the run folder's marker listing it."""
    folder = tmp_path / "run"
    shutil.copytree(run_dir, folder)
    (folder / "report.html").write_text("<html>old report</html>")
    res = run(["report", folder], tmp_path)
    assert res.returncode == 0, res.stderr
    assert files.HTML_GENERATOR in (folder / "report.html").read_text()[:400]


def _fake_fmu(path: Path, model: str, tool: str) -> bytes:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", f'<fmiModelDescription modelName="{model}" generationTool="{tool}"/>')
    return path.read_bytes()


def test_fmu_build_out_replaces_only_a_controller_fmu_quadturn_built(tmp_path, built_fmu):  # noqa: F811
    other = tmp_path / "other.fmu"
    theirs = _fake_fmu(other, "quadturn_ctrl", "SomeTool")  # the same name, not quadturn's
    (tmp_path / "notes.fmu").write_text("not an FMU")
    before = _tree(tmp_path)
    for name in ("other.fmu", "notes.fmu"):
        _refused(run(["fmu", "build", "--out", tmp_path / name], tmp_path, timeout=20), name,
                 "quadturn did not write it")
    assert _tree(tmp_path) == before and other.read_bytes() == theirs
    out = tmp_path / "mine.fmu"
    for _ in range(2):  # new, then its own
        res = run(["fmu", "build", "--out", out], tmp_path)
        assert res.returncode == 0 and res.stdout.splitlines()[-1] == str(out), res.stderr
        assert out.read_bytes() == built_fmu.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.fmu", "notes.fmu", "other.fmu", "tmpdir"]


def _sweep_file(folder: Path, duration: float = 0.3, modes=(2,)) -> Path:
    f = folder / "sw.yaml"
    f.write_text(yaml.safe_dump({"description": "reliability", "scenario": str(FLAT),
                                 "set": {"duration": duration, "outputs.interval": 0.05},
                                 "grid": {"fmus.ctrl.parameters.mode": list(modes)}}))
    return f


@pytest.mark.slow
def test_sweep_summary_md_replaces_only_a_file_quadturn_wrote(tmp_path, built_fmu):  # noqa: F811
    sweep = _sweep_file(tmp_path)
    notes = tmp_path / "notes.md"
    notes.write_text("# my notes\n")
    before = _tree(tmp_path)
    res = run(["sweep", sweep, "--out", "sw", "--summary-md", notes, "-q"], tmp_path, timeout=30)
    _refused(res, "--summary-md", str(notes), "quadturn did not write it")
    assert _tree(tmp_path) == before  # refused before anything ran: no sweep folder
    md = tmp_path / "summary.md"
    for _ in range(2):  # new, then its own (the second run skips the done runs and rewrites the summary)
        res = run(["sweep", sweep, "--out", "sw", "--summary-md", md, "--workers", "1", "-q"], tmp_path)
        assert res.returncode == 0, res.stderr
        text = md.read_text()
        assert text.startswith(files.TEXT_MARKER + "\n") and text[len(files.TEXT_MARKER) + 1:] == \
            (tmp_path / "sw" / "summary.md").read_text()
    assert notes.read_text() == "# my notes\n"


# ---------------------------------------------------------------------------------- stale staging, locks
def test_stale_staging_is_removed_only_when_its_writer_is_dead(tmp_path):
    """The lock's flock, not the pid it records, tells a dead writer: a record naming this (live) process with the
    lock free is stale; a held lock is not, whatever it records; a record can only name its own staging."""
    folder = tmp_path / "out"
    folder.mkdir()
    stale = folder / ".a.123-dead.tmp"
    stale.mkdir()
    (stale / "timeseries.csv").write_text("partial\n")
    (folder / ".a.lock").write_text(json.dumps({"written_by": "quadturn", "pid": os.getpid(), "dest": "a",
                                                "staging": stale.name}))
    live = folder / ".b.456-live.tmp"
    live.mkdir()
    fd = files.lock(folder / ".b.lock")
    files.record(fd, dest="b", staging=live.name)
    forged = folder / "precious.txt"
    forged.write_text("keep")
    (folder / ".c.lock").write_text(json.dumps({"written_by": "quadturn", "dest": "c", "staging": "precious.txt"}))
    (folder / ".f.lock").write_text(json.dumps({"written_by": "quadturn", "dest": "b", "staging": live.name}))
    (folder / ".d.lock").write_text(json.dumps({"written_by": "someone", "dest": "d", "staging": ".d.x.tmp"}))
    (folder / ".d.x.tmp").mkdir()
    (folder / ".e.lock").touch()
    try:
        removed = outputs.remove_stale(folder)
        assert removed == [stale]
        assert sorted(p.name for p in folder.iterdir()) == [".b.456-live.tmp", ".b.lock", ".d.lock", ".d.x.tmp",
                                                           ".e.lock", ".f.lock", "precious.txt"]
    finally:
        os.close(fd)
    assert outputs.remove_stale(folder) == [live]  # its writer gone (the lock released)


def test_a_destination_moved_aside_by_a_killed_writer_is_put_back(tmp_path):
    """Killed between its two renames, a writer leaves the old folder aside and the new one staged: the next
    writer puts the old one back (nothing a run computed is lost) and removes the staging."""
    old = tmp_path / ".a.old-99"
    old.mkdir()
    (old / "summary.json").write_text("{}")
    (tmp_path / ".a.99-x.tmp").mkdir()
    (tmp_path / ".a.lock").write_text(json.dumps({"written_by": "quadturn", "pid": 99, "dest": "a",
                                                  "staging": ".a.99-x.tmp", "old": ".a.old-99"}))
    assert outputs.remove_stale(tmp_path) == [tmp_path / ".a.99-x.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"] and (tmp_path / "a" / "summary.json").is_file()


# --------------------------------------------------------------------------- SIGKILL: workers and leftovers
def _compare_files(folder: Path, duration: float) -> list[Path]:
    out = []
    for name in ("a", "b"):
        f = folder / f"{name}.yaml"
        f.write_text(yaml.safe_dump({"base": str(FLAT), "duration": duration}))
        out.append(f)
    return out


def _killed_mid_run(proc, folder: Path, running) -> list:
    """Wait until ``running()``, SIGKILL the command; check that none of its processes remains and that its
    pipes reached EOF within 5 s; returns the processes it had."""
    assert wait_for(running, timeout=180), proc.stderr.read() if proc.poll() is not None else "not started"
    kids, took = kill_and_read(proc)
    try:
        assert kids, "no worker processes seen"
        assert took is not None and took < 5, took
        assert none_left(kids, folder), [(p.pid, p.cmdline()) for p in kids]
    finally:
        end(kids)
    return kids


@pytest.mark.slow
def test_sigkilled_parallel_compare_leaves_no_process_and_the_next_command_cleans_up(tmp_path, built_fmu):  # noqa: F811
    a, b = _compare_files(tmp_path, 300)
    proc = start(["compare", a, b, "--out", "cmp", "--workers", "2", "-q", "--no-report"], tmp_path)
    _killed_mid_run(proc, tmp_path, lambda: len(scratch(tmp_path)) >= 2 and len(list(tmp_path.glob(".cmp.*.tmp"))))
    stale = sorted(p.name for p in tmp_path.glob(".cmp*"))
    assert len(stale) == 2 and ".cmp.lock" in stale  # the staging and its lock
    dead_scratch = scratch(tmp_path)
    assert len(dead_scratch) >= 2  # the workers' FMU extractions
    # the next command writing beside it removes them (and the dead processes' scratch folders) ...
    live = start(["run", FLAT, "--set", "duration=300", "--out", "live", "-q", "--no-report"], tmp_path)
    try:
        assert wait_for(lambda: list(tmp_path.glob(".live.*.tmp")) and scratch(tmp_path)
                        and not set(scratch(tmp_path)) & set(dead_scratch))
        assert not list(tmp_path.glob(".cmp*"))
        mine = scratch(tmp_path)
        assert len(mine) == 1
        # ... while a live writer's staging and scratch stay whatever the next command does
        res = run(["run", FLAT, *SHORT, "--out", "next", "--no-report"], tmp_path)
        assert res.returncode == 0, res.stderr
        assert len(list(tmp_path.glob(".live.*.tmp"))) == 1 and (tmp_path / ".live.lock").is_file()
        assert scratch(tmp_path) == mine and live.poll() is None
    finally:
        kids, _ = kill_and_read(live)
        end(kids)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".live")) == \
        ["a.yaml", "b.yaml", "next", "tmpdir"]


@pytest.mark.slow
def test_sigkilled_sweep_leaves_no_worker_of_its_local_cluster(tmp_path, built_fmu):  # noqa: F811
    sweep = _sweep_file(tmp_path, duration=300, modes=(1, 2))
    proc = start(["sweep", sweep, "--out", "sw", "--workers", "2", "-q"], tmp_path)
    _killed_mid_run(proc, tmp_path, lambda: len(scratch(tmp_path)) >= 2)  # both workers extracting or running
    res = run(["list"], tmp_path)  # a command that extracts nothing still takes no scratch
    assert res.returncode == 0 and len(scratch(tmp_path)) >= 2
    res = run(["run", FLAT, *SHORT, "--out", "next", "--no-report"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert scratch(tmp_path) == []  # the dead workers' and its own, removed at its exit


@pytest.mark.slow
def test_a_command_leaves_no_scratch_behind(tmp_path, built_fmu):  # noqa: F811
    a, b = _compare_files(tmp_path, 0.3)
    for args in (["run", FLAT, *SHORT, "--out", "r"], ["compare", a, b, "--out", "c", "--workers", "2", "-q"]):
        res = run(args, tmp_path)
        assert res.returncode == 0, res.stderr
        assert scratch(tmp_path) == [] and not list(tmp_path.glob(".*"))
