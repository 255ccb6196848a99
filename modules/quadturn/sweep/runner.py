"""Running a sweep on dask.distributed: one task per run, results appended to ``runs.jsonl`` as they finish.

Nothing a task needs is a path of the client's machine, so any cluster runs it (workers that share no
filesystem with the client and have only the installed package):

- each task carries its run's fully resolved scenario (the base chain merged, the overrides applied) as data;
- every FMU the runs use (the controller FMU built once here, or the scenario's own files) is read by the
  client and scattered to every worker once, keyed by its SHA-256; a worker writes it into its local folder
  on first use and runs from that copy (:class:`~quadturn.master.Execution`'s ``fmu_files``);
- rows and, with ``timeseries``, each run's files (``timeseries.csv``, ``columns.json``, ``summary.json``,
  ``replay.npz``) come back zlib-compressed as the task's result; only the client writes the output folder.

A worker whose quadturn code differs from the client's (another version installed) answers with an error row
instead of numbers from other code. A run that falls or diverges is a row with that status; a run that raises
(bad value, FMU error, a worker that died) is a row with status ``error`` and the message. Rows are appended
(one JSON object per line, flushed) in the order runs finish, so an interrupted sweep loses only the runs in
flight; rerunning it into the same folder skips the ids already there.
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import os
import signal
import socket
import sys
import tempfile
import time
import traceback
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quadturn.files import scratch_dir
from quadturn.metrics import ROUTE_KEYS
from quadturn.resources import package_fingerprint, write_atomic
from quadturn.sweep.cluster import DEFAULT_TIMEOUT, explain, probe
from quadturn.sweep.results import RUNS_FILE, append_row, read_rows
from quadturn.sweep.spec import Run, Sweep

STATUSES = ("completed", "stuck", "fell", "diverged", "error")

SUMMARY_KEYS = (
    "turn_radius_m", "desired_radius_m", "turn_radius_error_pct", "roll_rms_deg", "roll_max_deg", "pitch_rms_deg",
    "pitch_max_deg", "distance_m", "yaw_rate_mean_deg_s", "heading_drift_deg", "lateral_drift_m", "sim_time_s",
    "wall_time_s", "real_time_factor", "duration_s", *ROUTE_KEYS, "analysis_window_s", "swept_arc_deg", "not_measured",
)
"""Copied from the master's run summary into each row."""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _mode_of(data: dict[str, Any]) -> Any:
    """The controller mode a run asked for, read from its raw scenario (for rows of runs that raised)."""
    from quadturn.controller.variables import MODE_PROPOSED

    try:
        return ((data.get("fmus") or {}).get("ctrl") or {}).get("parameters", {}).get("mode", MODE_PROPOSED)
    except AttributeError:
        return None


def _local_fmu(digest: str, blob: bytes) -> Path:
    """This worker's copy of an FMU sent as bytes, written once (atomically) into its local folder."""
    path = _local_root() / "quadturn-fmus" / f"{digest}.fmu"
    if not path.is_file():
        if hashlib.sha256(blob).hexdigest() != digest:
            raise RuntimeError(f"the FMU bytes received do not match their hash {digest[:12]}")
        write_atomic(path, blob)
    return path


def _local_root() -> Path:
    try:
        from distributed import get_worker

        return Path(get_worker().local_directory)
    except (ImportError, ValueError):
        return Path(tempfile.gettempdir())


def robot_files(sc, blobs: dict[str, bytes], digests: dict[Path, str]) -> dict[str, Any] | None:
    """A run's robot as data for a worker that shares no files with the client: its URDF and every mesh it uses
    ({relative path: digest}, the bytes in ``blobs``), laid out as ``robot/<file>`` and ``packages/<name>/...``.
    None for the default robot (it ships with quadturn). ValueError for a mesh outside the URDF's folder and every
    package root."""
    from quadturn import models

    if sc.robot.model == models.DEFAULT:
        return None
    desc = sc.robot_description()
    urdf = Path(desc.urdf_path)
    files = {f"robot/{urdf.name}": _blob_digest(urdf, blobs, digests)}
    roots = {name: Path(folder) for name, folder in desc.packages}
    for mesh in map(Path, desc.meshes):
        for name, root in [("", urdf.parent), *roots.items()]:
            try:
                rel = mesh.resolve().relative_to(root.resolve())
            except ValueError:
                continue
            key = f"robot/{rel}" if not name else f"packages/{name}/{rel}"
            files[key] = _blob_digest(mesh, blobs, digests)
            break
        else:
            raise ValueError(f"{urdf}: mesh {mesh} is outside the URDF's folder and every package root")
    return {"files": files, "urdf": f"robot/{urdf.name}", "packages": {n: f"packages/{n}" for n in roots}}


def _local_robot(robot: dict[str, Any], blobs: dict[str, bytes]) -> tuple[Path, dict[str, str]]:
    """This worker's copy of a robot sent as data (:func:`robot_files`), written once into its local folder:
    the URDF's path and its package roots."""
    key = hashlib.sha256(json.dumps(robot["files"], sort_keys=True).encode()).hexdigest()[:16]
    root = _local_root() / "quadturn-robots" / key
    for rel, digest in robot["files"].items():
        path = root / rel
        if not path.is_file():
            blob = blobs[digest]
            if hashlib.sha256(blob).hexdigest() != digest:
                raise RuntimeError(f"the robot file bytes received for {rel} do not match their hash {digest[:12]}")
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, blob)
    return root / robot["urdf"], {n: str(root / rel) for n, rel in robot["packages"].items()}


def run_task(task: dict[str, Any], blobs: dict[str, bytes]) -> dict[str, Any]:
    """Run one sweep run in this process and return its row. Never raises for a failing run.

    ``task``: ``id``, ``name`` and ``file`` (the base scenario's name and file name, for messages),
    ``scenario`` (the resolved raw scenario mapping), ``fmus`` ({FMU name: SHA-256 of its bytes}),
    ``package`` (the client's :func:`package_fingerprint`), ``timeseries`` (send the run's files back) and
    ``checkpoint`` (SHA-256 of the checkpoint the run starts from, or None).
    ``blobs``: {SHA-256: FMU or checkpoint bytes} (scattered futures, resolved by dask)."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"id": task["id"], "started_at": _now(),
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        if task["package"] != package_fingerprint():
            raise RuntimeError(f"this worker's quadturn code ({package_fingerprint()}) differs from the client's "
                               f"({task['package']}): install the same quadturn on the client and the workers")
        from quadturn import scenario
        from quadturn.master import Execution
        from quadturn.master.checkpoint import Checkpoint
        from quadturn.master.outputs import summary, write_run

        data = copy.deepcopy(task["scenario"])
        if task.get("robot"):
            urdf, roots = _local_robot(task["robot"], blobs)
            data["robot"]["model"], data["robot"]["packages"] = str(urdf), roots
        sc = scenario.from_dict(data, task["file"], task["name"])
        files = {name: _local_fmu(digest, blobs[digest]) for name, digest in task["fmus"].items()}
        ck = task.get("checkpoint")
        ck = Checkpoint.from_bytes(blobs[ck], task["file"]) if ck else None
        result = Execution(sc, fmu_files=files, resume=ck).run()
        if task.get("timeseries"):
            with tempfile.TemporaryDirectory(prefix="run-", dir=scratch_dir()) as tmp:
                s = write_run(result, Path(tmp), None)
                row["files"] = {p.name: zlib.compress(p.read_bytes(), 6) for p in sorted(Path(tmp).iterdir())}
        else:
            s = summary(result)
        row.update(status=s["status"], reason=s["end_reason"], error="", mode=s.get("mode"),
                   terrain_seed=(s.get("terrain") or {}).get("spec", {}).get("seed"),
                   **{k: s.get(k) for k in SUMMARY_KEYS})
        if result.warnings:
            row["warnings"] = list(result.warnings)
    except Exception as e:
        row.pop("files", None)
        msg = " ".join(str(e).split())
        row.update(status="error", reason="raised", error=f"{type(e).__name__}: {msg}"[:2000],
                   mode=_mode_of(task["scenario"]), traceback=traceback.format_exc(limit=6)[-4000:])
    row["finished_at"] = _now()
    row["task_time_s"] = round(time.perf_counter() - t0, 3)
    return row


def _error_row(run: Run, data: dict[str, Any], error: Exception, reason: str) -> dict[str, Any]:
    msg = " ".join(str(error).split())
    return {"id": run.id, "status": "error", "reason": reason, "error": f"{type(error).__name__}: {msg}"[:2000],
            "mode": _mode_of(data), "finished_at": _now()}


@dataclass
class _Prepared:
    """The client's side of a sweep: per run a task or, when the run cannot start, its error row."""

    tasks: dict[str, dict[str, Any]]
    errors: dict[str, dict[str, Any]]
    blobs: dict[str, bytes]


def _blob_digest(path: Path, blobs: dict[str, bytes], digests: dict[Path, str]) -> str:
    """SHA-256 of a file the workers need (an FMU, a checkpoint), its bytes put in ``blobs`` once."""
    from quadturn.files import read_bytes

    key = path.resolve()
    if key not in digests:
        data = read_bytes(key)
        digests[key] = hashlib.sha256(data).hexdigest()
        blobs[digests[key]] = data
    return digests[key]


def prepare(sweep: Sweep, runs: list[Run], timeseries: bool) -> _Prepared:
    """Resolve each run's scenario and FMU files here, on the client, into self-contained tasks."""
    from quadturn.fmu.controller_fmu import controller_fmu
    from quadturn.scenario import CTRL, ScenarioError, apply_override

    raw = sweep.raw()
    default_fmu: dict[tuple[str, str, str], Path] = {}
    blobs: dict[str, bytes] = {}
    digests: dict[Path, str] = {}
    ck = _blob_digest(sweep.scenario, blobs, digests) if sweep.checkpoint is not None else None
    if ck is not None and ck != sweep.checkpoint.digest:
        raise ScenarioError(sweep.file, "from", f"{sweep.scenario} changed after the sweep was planned")
    tasks: dict[str, dict[str, Any]] = {}
    errors: dict[str, dict[str, Any]] = {}
    for run in runs:
        data = copy.deepcopy(raw)
        try:
            for o in run.overrides:
                apply_override(data, o)
            sc = sweep.validate(copy.deepcopy(data))
            fmus = {}
            for name in sc.fmus:
                path = sc.fmu_path(name)
                if path is None and name == CTRL:
                    robot = (sc.robot.model, repr(sc.robot.packages), repr(sc.robot.legs))
                    if robot not in default_fmu:
                        default_fmu[robot] = controller_fmu(robot=sc.robot_or_default())
                    path = default_fmu[robot]
                if path is None:
                    continue  # an extra FMU without a file: the worker's Execution reports it
                if not path.is_file():
                    raise ScenarioError(sc.file, f"fmus.{name}.path", f"FMU file not found: {path}")
                fmus[name] = _blob_digest(path, blobs, digests)
            robot = robot_files(sc, blobs, digests)
        except (ScenarioError, ValueError, OSError) as e:
            errors[run.id] = _error_row(run, data, e, "raised")
            continue
        tasks[run.id] = {"id": run.id, "name": sweep.base_name, "file": sweep.scenario.name, "scenario": data,
                         "fmus": fmus, "package": package_fingerprint(), "timeseries": timeseries,
                         "checkpoint": ck, "robot": robot}
    return _Prepared(tasks, errors, blobs)


def write_run_files(folder: Path, files: dict[str, bytes]) -> None:
    """Write a run's files sent back by a worker into ``folder`` (staged: complete or absent)."""
    from quadturn.master.outputs import staging

    with staging(folder) as tmp:
        for name, blob in files.items():
            (tmp / name).write_bytes(zlib.decompress(blob))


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
    """Hash of what decides a run's numbers besides the scenario: the controller FMU the base scenario uses
    (built first if it is the default one; its archive is deterministic), :func:`package_fingerprint` and the
    checkpoint the runs start from."""
    from quadturn.scenario import load

    ck = sweep.checkpoint
    sc = ck.scenario(sweep.fixed) if ck is not None else load(sweep.scenario, sweep.fixed)
    fmu = sc.fmu_path("ctrl")
    if fmu is None:
        from quadturn.fmu.controller_fmu import controller_fmu

        fmu = controller_fmu()
    h = hashlib.sha1(package_fingerprint().encode() + (ck.digest.encode() if ck is not None else b""))
    if fmu.is_file():
        h.update(b"\0" + fmu.read_bytes())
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


def connect(workers: int | None = None, scheduler: str | None = None, security=None,
            timeout: float = DEFAULT_TIMEOUT):
    """A (client, cluster) pair: an embedded LocalCluster of ``workers`` single-threaded process workers, or a
    client of the scheduler at ``scheduler`` (cluster None), both with ``security`` (a
    :class:`distributed.Security`; None: dask's configuration decides, see :mod:`quadturn.sweep.cluster`). A
    scheduler that cannot be reached within ``timeout`` seconds or refuses the client raises
    :class:`~quadturn.sweep.cluster.ClusterError`. The LocalCluster's processes ignore SIGINT, so a
    Ctrl-C reaches only this process, which stops the sweep (no traceback from each worker).

    The cluster is built in a thread of its own: SIGINT is ignored (so that the workers are born ignoring it)
    only until their processes exist, and a SIGINT or SIGTERM while they start raises KeyboardInterrupt here at
    once, instead of being lost or interrupting distributed half-way; the cluster is then closed as soon as it
    is up. Its workers log only CRITICAL records: a run's error is its row, and a worker closed while the
    scheduler goes printed heartbeat errors into the command's stderr.

    The LocalCluster's workers run without distributed's statistical profiler
    (``distributed.worker.profile.enabled``, passed on by each nanny): every second it stores the running task's
    call tree twice (all tasks, per task prefix), keeping ``distributed.admin.low-level-log-length`` (1000) of
    each: about 58 kB a second for quadturn's runs, so a worker grew by up to about 55 MB over its first 1000 s
    (issue 30). Workers of a separately started cluster keep their own configuration."""
    import multiprocessing
    import threading

    import dask
    from distributed import Client, LocalCluster
    from distributed.security import Security

    if scheduler:
        if security is not None or not dask.config.get("distributed.client.security-loader"):
            probe(scheduler, security, timeout)
        try:
            return Client(scheduler, security=security, timeout=f"{timeout}s"), None
        except (OSError, TypeError, RuntimeError, AssertionError) as e:
            raise explain(e, scheduler, security if security is not None else Security(), timeout) from e
    n = workers or default_workers()
    built: dict[str, Any] = {}

    def build() -> None:
        try:
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                built["cluster"] = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                dashboard_address=":0", silence_logs=logging.CRITICAL,
                                                security=security)
        except BaseException as e:  # handed to the caller
            built["error"] = e

    before = len(multiprocessing.active_children())
    # Ignored, SIGINT is inherited as ignored by the worker processes; blocked in this thread meanwhile (and in the
    # build thread, which inherits the mask), a SIGINT sent in the window stays pending instead of being discarded
    # (Linux keeps a blocked signal even while its action is to ignore it) and is delivered once it is unblocked.
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    thread = threading.Thread(target=build, name="quadturn-local-cluster", daemon=True)
    try:
        thread.start()
        while thread.is_alive() and len(multiprocessing.active_children()) < before + n:
            time.sleep(0.005)
    except BaseException:
        signal.signal(signal.SIGINT, previous)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        raise
    signal.signal(signal.SIGINT, previous)
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a SIGINT held back above is delivered here
        while thread.is_alive():
            thread.join(0.05)
    except KeyboardInterrupt:
        with_signals_ignored(thread.join)
        if "cluster" in built:
            with_signals_ignored(built["cluster"].close)
        raise
    if "error" in built:
        raise built["error"]
    return Client(built["cluster"]), built["cluster"]


def with_signals_ignored(call: Callable[[], Any]) -> Any:
    """``call()`` with SIGINT and SIGTERM ignored (clean-up that must finish once an interrupt is under way)."""
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return call()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _quiet_shutdown() -> None:
    """After an interrupt: no connection-closed noise from distributed's loggers while the client closes. Their
    children count too: distributed's logging config gives some their own level (``tornado.application`` at
    ERROR, which logged a CommClosedError traceback of a cancelled gather while a remote sweep shut down)."""
    prefixes = ("distributed", "tornado", "asyncio")
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in prefixes]
    for name in (*prefixes, *names):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def run_sweep(sweep: Sweep, out: Path, *, client=None, workers: int | None = None, scheduler: str | None = None,
              security=None, connect_timeout: float = DEFAULT_TIMEOUT, timeseries: bool = False,
              progress: bool = True, retry_errors: bool = False,
              on_row: Callable[[dict[str, Any]], None] | None = None) -> Outcome:
    """Run the sweep's runs missing from ``out/runs.jsonl`` and append their rows (and, with ``timeseries``,
    write ``out/runs/<id>/``); only this process writes ``out``.

    Uses ``client`` if given, else connects (see :func:`connect`) and closes what it opened. Rows with status
    ``error`` count as done unless ``retry_errors``. A KeyboardInterrupt stops the sweep (rows written so far
    stay, the runs in flight are cancelled) and returns with ``interrupted`` set."""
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
    prepared = prepare(sweep, todo, timeseries)
    by_id = {r.id: r for r in todo}

    def record(run: Run, row: dict[str, Any], bar: _Bar) -> None:
        files = row.pop("files", None)
        if files:
            write_run_files(out / "runs" / run.id, files)
        row = {**row, **_plan_row(run), "base_hash": sweep.base_hash, "code_hash": code_hash}
        append_row(out / RUNS_FILE, row)
        counts[row["status"]] = counts.get(row["status"], 0) + 1
        bar.update(row["status"])
        if on_row is not None:
            on_row(row)

    opened = None
    futures = []
    try:
        with _Bar(len(todo), skipped, progress) as bar:
            for rid, row in prepared.errors.items():
                record(by_id[rid], row, bar)
            if prepared.tasks:
                if client is None:
                    n = workers or default_workers()
                    local_n = min(n, len(prepared.tasks)) if not scheduler else None
                    client, cluster = connect(local_n, scheduler, security, connect_timeout)
                    opened = (client, cluster)
                futures = _submit(client, prepared, by_id)
                _collect(futures, by_id, prepared, record, bar)
    except KeyboardInterrupt:
        _quiet_shutdown()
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


def _submit(client, prepared: _Prepared, by_id: dict[str, Run]) -> list:
    """Scatter each FMU's and robot file's bytes to every worker once, then submit one task per run (in plan
    order) with the ones it needs."""
    blobs = client.scatter(prepared.blobs, broadcast=True, hash=False) if prepared.blobs else {}
    futures = []
    for rid, task in prepared.tasks.items():
        run = by_id[rid]
        robot = task["robot"]["files"].values() if task["robot"] else ()
        needed = {d: blobs[d] for d in {*task["fmus"].values(), *robot,
                                        *([task["checkpoint"]] if task["checkpoint"] else [])}}
        fut = client.submit(run_task, task, needed, key=f"quadturn-run-{rid}-{os.getpid()}", pure=False,
                            priority=-run.index)
        futures.append(fut)
    return futures


def _collect(futures: list, by_id: dict[str, Run], prepared: _Prepared, record, bar: _Bar) -> None:
    from distributed import as_completed

    keys = {fut.key: rid for fut, rid in zip(futures, prepared.tasks, strict=True)}
    for fut, result in as_completed(futures, with_results=True, raise_errors=False):
        rid = keys.pop(fut.key)
        run = by_id[rid]
        row = result if isinstance(result, dict) else _error_row(run, prepared.tasks[rid]["scenario"], result,
                                                                 "task failed")
        record(run, row, bar)
        fut.release()
