"""Running a sweep on dask.distributed: one task per run, results appended to ``runs.jsonl`` as they finish.

The client builds the controller FMU once (so workers never race to build it), then submits every run not yet in
``runs.jsonl`` as a task of :func:`run_task`, which loads the scenario and its FMUs inside the worker process. A
run that falls or diverges is a row with that status; a run that raises (bad value, FMU error, a worker that
died) is a row with status ``error`` and the message. Rows are appended (one JSON object per line, flushed) in
the order runs finish, so an interrupted sweep loses only the runs in flight; rerunning it into the same folder
skips the ids already there.

Workers write ``runs/<id>/`` themselves with ``timeseries=True``: with a remote scheduler the output folder must
be on a filesystem the workers share.
"""

from __future__ import annotations

import hashlib
import logging
import os
import socket
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quadturn.sweep.results import RUNS_FILE, append_row, read_rows
from quadturn.sweep.spec import Run, Sweep

STATUSES = ("completed", "fell", "diverged", "error")

SUMMARY_KEYS = (
    "turn_radius_m", "desired_radius_m", "turn_radius_error_pct", "roll_rms_deg", "roll_max_deg", "pitch_rms_deg",
    "pitch_max_deg", "distance_m", "yaw_rate_mean_deg_s", "heading_drift_deg", "lateral_drift_m", "sim_time_s",
    "wall_time_s", "real_time_factor", "duration_s",
)
"""Copied from the master's run summary into each row."""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _mode_of(scenario: str, overrides: list[str]) -> Any:
    """The controller mode a run asked for, read without validation (for rows of runs that raised)."""
    from quadturn.controller.variables import MODE_PROPOSED
    from quadturn.scenario import apply_override, read_yaml

    try:
        data = read_yaml(Path(scenario))
        for o in overrides:
            apply_override(data, o)
        return ((data.get("fmus") or {}).get("ctrl") or {}).get("parameters", {}).get("mode", MODE_PROPOSED)
    except Exception:
        return None


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one sweep run in this process and return its row. Never raises for a failing run.

    ``task``: ``id``, ``scenario`` (absolute path), ``overrides`` (list of ``key=value``), ``timeseries_dir``
    (folder for ``runs/<id>/`` or None)."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"id": task["id"], "started_at": _now(),
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        from quadturn import scenario
        from quadturn.master import Execution
        from quadturn.master.outputs import summary

        sc = scenario.load(task["scenario"], task["overrides"])
        result = Execution(sc).run()
        if task.get("timeseries_dir"):
            from quadturn.master.outputs import staging, write_run

            with staging(Path(task["timeseries_dir"]) / task["id"]) as tmp:
                s = write_run(result, tmp, None)
        else:
            s = summary(result)
        row.update(status=s["status"], reason=s["end_reason"], error="", mode=s.get("mode"),
                   terrain_seed=(s.get("terrain") or {}).get("spec", {}).get("seed"),
                   **{k: s.get(k) for k in SUMMARY_KEYS})
        if result.warnings:
            row["warnings"] = list(result.warnings)
    except Exception as e:
        msg = " ".join(str(e).split())
        row.update(status="error", reason="raised", error=f"{type(e).__name__}: {msg}"[:2000],
                   mode=_mode_of(task["scenario"], task["overrides"]),
                   traceback=traceback.format_exc(limit=6)[-4000:])
    row["finished_at"] = _now()
    row["task_time_s"] = round(time.perf_counter() - t0, 3)
    return row


def _plan_row(run: Run) -> dict[str, Any]:
    return {"index": run.index, "values": run.values, "seed": run.seed, "overrides": list(run.overrides),
            "command": run.command}


def stale(sweep: Sweep, rows: list[dict[str, Any]], code_hash: str | None = None) -> int:
    """How many of this sweep's recorded rows were made from a different version of the base scenario or (when
    ``code_hash`` is given) of the code that computes a run (:func:`code_fingerprint`). Rows without a hash
    (older sweeps) are not counted."""
    ids = {r.id for r in sweep.runs}
    return sum(1 for r in rows if r["id"] in ids and (r.get("base_hash") not in (None, sweep.base_hash)
                                                        or (code_hash is not None
                                                            and r.get("code_hash") not in (None, code_hash))))


def code_fingerprint(sweep: Sweep) -> str:
    """Hash of what decides a run's numbers besides the scenario: the controller FMU file the base scenario uses
    (built first if it is the default one; its archive is deterministic) and quadturn's plant, master, metrics
    and robot description sources."""
    import quadturn
    from quadturn.scenario import load

    sc = load(sweep.scenario, sweep.fixed)
    fmu = sc.fmu_path("ctrl")
    if fmu is None:
        from quadturn.master import controller_fmu

        fmu = controller_fmu()
    pkg = Path(quadturn.__file__).parent
    files = [Path(fmu), *sorted(pkg.glob("plant/*.[pc]*")), *sorted(pkg.glob("master/*.[pc]*")),
             pkg / "metrics.py", *sorted(pkg.glob("data/*"))]
    h = hashlib.sha1()
    for f in files:
        if f.is_file():
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


@dataclass
class Outcome:
    """What :func:`run_sweep` did: runs submitted now, runs skipped (already in runs.jsonl), status counts."""

    ran: int
    skipped: int
    counts: dict[str, int]
    interrupted: bool = False


class _Bar:
    """A rich progress bar over runs on stderr; on a non-TTY a line every tenth of the runs (off with quiet)."""

    def __init__(self, total: int, skipped: int, enabled: bool):
        self.total, self.done, self.enabled = total, 0, enabled
        self.counts = dict.fromkeys(STATUSES, 0)
        self.tty = enabled and sys.stderr.isatty()
        self._p = None
        self._every = max(1, total // 10)
        if self.enabled and skipped:
            print(f"sweep: skipping {skipped} run{'s' if skipped != 1 else ''} already in {RUNS_FILE}",
                  file=sys.stderr, flush=True)

    def __enter__(self):
        if self.tty:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._p = Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                               TextColumn("{task.fields[counts]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                               console=Console(stderr=True))
            self._p.__enter__()
            self._task = self._p.add_task("runs", total=self.total, counts="")
        return self

    def __exit__(self, *exc):
        if self._p is not None:
            self._p.__exit__(*exc)

    def _counts(self) -> str:
        return ", ".join(f"{n} {k}" for k, n in self.counts.items() if n)

    def update(self, status: str) -> None:
        self.done += 1
        self.counts[status] = self.counts.get(status, 0) + 1
        if self._p is not None:
            self._p.update(self._task, advance=1, counts=self._counts())
        elif self.enabled and (self.done % self._every == 0 or self.done == self.total):
            print(f"sweep: {self.done}/{self.total} runs ({self._counts()})", file=sys.stderr, flush=True)


def default_workers() -> int:
    """One worker per usable core."""
    from dask.system import CPU_COUNT

    return max(1, int(CPU_COUNT))


def connect(workers: int | None = None, scheduler: str | None = None):
    """A (client, cluster) pair: an embedded LocalCluster of ``workers`` single-threaded process workers, or a
    client of the scheduler at ``scheduler`` (cluster None)."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="20s"), None
    cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_sweep(sweep: Sweep, out: Path, *, client=None, workers: int | None = None, scheduler: str | None = None,
              timeseries: bool = False, progress: bool = True, retry_errors: bool = False,
              on_row: Callable[[dict[str, Any]], None] | None = None) -> Outcome:
    """Run the sweep's runs missing from ``out/runs.jsonl`` and append their rows.

    Uses ``client`` if given, else connects (see :func:`connect`) and closes what it opened. Rows with status
    ``error`` count as done unless ``retry_errors``. A KeyboardInterrupt stops the sweep (rows written so far
    stay) and returns with ``interrupted`` set."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = read_rows(out / RUNS_FILE)
    done = {r["id"]: r for r in rows}
    code_hash = code_fingerprint(sweep)  # also builds the default controller FMU here, once, before any task
    n_stale = stale(sweep, rows, code_hash)
    if n_stale:
        print(f"sweep: warning: {n_stale} recorded run{'s were' if n_stale != 1 else ' was'} made with a different "
              f"version of {sweep.scenario.name} or of quadturn's code / controller FMU (skipped all the same; use "
              "a new --out to redo them)", file=sys.stderr)
    if retry_errors:
        done = {k: r for k, r in done.items() if r.get("status") != "error"}
    todo = [r for r in sweep.runs if r.id not in done]
    skipped = len(sweep.runs) - len(todo)
    counts = dict.fromkeys(STATUSES, 0)
    if not todo:
        if progress:
            print(f"sweep: all {len(sweep.runs)} runs already in {out / RUNS_FILE}; nothing to run", file=sys.stderr)
        return Outcome(0, skipped, counts)
    opened = None
    if client is None:
        n = workers or default_workers()
        client, cluster = connect(min(n, len(todo)) if not scheduler else None, scheduler)
        opened = (client, cluster)
    from distributed import as_completed

    by_key: dict[str, Run] = {}
    futures = []
    ts_dir = str((out / "runs").resolve()) if timeseries else None
    try:
        for run in todo:
            task = {"id": run.id, "scenario": str(sweep.scenario), "overrides": list(run.overrides),
                    "timeseries_dir": ts_dir}
            fut = client.submit(run_task, task, key=f"quadturn-run-{run.id}-{os.getpid()}", pure=False,
                                priority=-run.index)
            by_key[fut.key] = run
            futures.append(fut)
        with _Bar(len(todo), skipped, progress) as bar:
            for fut, result in as_completed(futures, with_results=True, raise_errors=False):
                run = by_key.pop(fut.key)
                if isinstance(result, dict):
                    row = result
                else:
                    msg = " ".join(str(result).split())
                    row = {"id": run.id, "status": "error", "reason": "task failed",
                           "error": f"{type(result).__name__}: {msg}"[:2000],
                           "mode": _mode_of(str(sweep.scenario), list(run.overrides)), "finished_at": _now()}
                row = {**row, **_plan_row(run), "base_hash": sweep.base_hash, "code_hash": code_hash}
                append_row(out / RUNS_FILE, row)
                counts[row["status"]] = counts.get(row["status"], 0) + 1
                bar.update(row["status"])
                if on_row is not None:
                    on_row(row)
                fut.release()
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        todo_ids = {r.id for r in todo}
        counts = dict.fromkeys(STATUSES, 0)
        for row in read_rows(out / RUNS_FILE):
            if row["id"] in todo_ids:
                counts[row["status"]] = counts.get(row["status"], 0) + 1
        return Outcome(sum(counts.values()), skipped, counts, interrupted=True)
    finally:
        if opened is not None:
            client, cluster = opened
            client.close()
            if cluster is not None:
                cluster.close()
    return Outcome(len(todo), skipped, counts)
