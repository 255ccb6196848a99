"""Memory against duration: peak RSS of the installed ``quadturn`` command (the venv's console script) for a 60 s
and a 600 s run of a shipped scenario (``quadturn run NAME --set duration=D --quiet --out DIR``: the run, its
folder and ``report.html``), and their ratio. Each child's own peak (``os.wait4``), not the benchmark's.

Not a test. Goal (issue 30): the 600 s run within 1.2x of the 60 s run. A 600 s run takes about 30 s of CPU.
``--command`` measures another install of quadturn (e.g. an older checkout's) with the same options, in the same
run.

    .venv/bin/python benchmarks/bench_memory.py [--scenario flat_turn] [--short 60] [--long 600]
        [--no-report] [--command PATH ...]

With ``--sweep STUDY`` (a shipped sweep or a sweep file): a study's workers over many runs (issue 30: "a 2-worker
study's workers stay flat over 1200 runs"). Its first ``--runs`` runs (short ones, ``--set duration=2`` unless a
``--set duration=`` is given: the point is what a run leaves behind, not the physics) on a fresh LocalCluster of
``--workers`` workers made by quadturn's own :func:`~quadturn.sweep.runner.connect` and run by
:func:`~quadturn.sweep.runner.run_sweep`, the code ``quadturn sweep`` runs (``--scheduler``: also through a
separately started ``dask scheduler`` + ``dask worker``, as in ``bench_sweep.py``). Every ``--every`` finished runs
each worker process's RSS and open file descriptors (psutil, from outside the worker) are sampled, its Python
objects (``gc.get_objects()``) at the end; the table ends with per worker the growth from the first 100 runs to the
last 100, from the 100 runs before run ``--warmup`` to the last 100, a least-squares slope over the second half (MB
per 100 runs) and the peak (the kernel's ``VmHWM``).

Goal: flat = every worker's RSS over the last 100 runs within 5 % of its RSS in the 100 runs before run 200 (the
last 1000 of 1200 runs). A worker holds about 200-250 MB (dartpy, numpy, fmpy, dask); a run holds a few MB while
it runs (the recorder's 2.8 MB block, its world and FMU instance), so a leak of as little as 10 kB a run (0.5 %
of a run's own memory) crosses 5 % over 1000 runs, while the in-flight run and the allocator's arenas move a
sample by a few MB.

    .venv/bin/python benchmarks/bench_memory.py --sweep robustness [--runs 1200] [--workers 2] [--every 50]
        [--set duration=2] [--timeseries] [--scheduler]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from installed import add_option
from installed import commands as installed_commands


def peak_rss_mb(argv: list[str]) -> float:
    """Peak resident set size of the process running ``argv`` (MB); exits when it fails."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        sys.exit(f"bench_memory: {' '.join(argv)} exited {proc.returncode}: {err.strip()[-500:]}")
    return usage.ru_maxrss / 1024  # kB on Linux


GOAL_PCT = 5.0
"""Flat: growth over the last 1000 runs (after ``--warmup``) within this percentage of a worker's RSS."""


def _objects(_: int = 0) -> int:
    """Python objects the garbage collector tracks in this process (run in a worker by ``client.run``)."""
    return len(gc.get_objects())


def _peak_mb(pid: int) -> float:
    """The process's peak RSS so far (``VmHWM``, MB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs) if xs else float("nan")


def _slope(points: list[tuple[int, float]]) -> float:
    """Least-squares slope of (run, MB) points, in MB per 100 runs."""
    if len(points) < 2:
        return float("nan")
    mx, my = _mean([x for x, _ in points]), _mean([y for _, y in points])
    sxx = sum((x - mx) ** 2 for x, _ in points)
    return 100 * sum((x - mx) * (y - my) for x, y in points) / sxx if sxx else float("nan")


def growth(samples: list[tuple[int, float]], total: int, warmup: int) -> dict[str, float]:
    """One worker's figures from its (runs done, RSS MB) samples of a ``total``-run sweep: the means over the
    first 100 runs, the 100 runs up to ``warmup`` and the last 100 runs, the growth from the warm window to the
    last in %, the slope over the second half (MB per 100 runs)."""
    def window(lo: int, hi: int) -> float:
        return _mean([mb for n, mb in samples if lo < n <= hi])

    first, warm, last = window(0, 100), window(warmup - 100, warmup), window(total - 100, total)
    return {"first": first, "warm": warm, "last": last, "growth_pct": 100 * (last - warm) / warm,
            "slope": _slope([(n, mb) for n, mb in samples if n >= total / 2])}


@contextmanager
def _quadturn_local(workers: int):
    """The LocalCluster ``quadturn sweep --workers N`` makes (:func:`~quadturn.sweep.runner.connect`)."""
    from quadturn.sweep.runner import connect

    client, cluster = connect(workers)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


class _Sampler:
    """Each worker's RSS and open fds (psutil, from outside: a worker running a run's C loop holds the GIL and
    answers no ``client.run``), printed as a table row every ``every`` finished runs."""

    def __init__(self, client, total: int, every: int):
        import psutil

        self.client, self.total, self.every = client, total, every
        self.pids = dict(sorted(client.run(os.getpid).items()))
        self.procs = {w: psutil.Process(pid) for w, pid in self.pids.items()}
        self.names = [f"w{i} ({pid})" for i, pid in enumerate(self.pids.values())]
        self.rss: dict[str, list[tuple[int, float]]] = {w: [] for w in self.pids}
        self.loads: list[float] = []
        self.done = 0
        self.status: dict[str, int] = {}

    def header(self) -> None:
        print("  " + "runs".rjust(5) + "".join(f"  {n:>16}" for n in self.names) + "  load")

    def sample(self) -> None:
        cells = []
        for w, p in self.procs.items():
            mb = p.memory_info().rss / 2**20
            self.rss[w].append((self.done, mb))
            cells.append(f"{mb:7.1f} / {p.num_fds():4d}")
        self.loads.append(os.getloadavg()[0])
        print("  " + f"{self.done:5d}" + "".join(f"  {c:>16}" for c in cells) + f"  {self.loads[-1]:.2f}", flush=True)

    def on_row(self, row: dict) -> None:
        self.done += 1
        self.status[row["status"]] = self.status.get(row["status"], 0) + 1
        if self.done % self.every == 0 or self.done == self.total:
            self.sample()


def sweep_memory(args) -> int:
    """A study's workers' memory over its runs (see the module's docstring)."""
    from bench_sweep import _remote

    from quadturn.scenario import find
    from quadturn.sweep.runner import run_sweep
    from quadturn.sweep.spec import load_sweep

    sets = args.sets if any(s.startswith("duration=") for s in args.sets) else ["duration=2", *args.sets]
    sweep = load_sweep(find(args.sweep, kind="sweep"), sets, args.runs)
    total = len(sweep.runs)
    if total < args.runs:
        print(f"  note: {sweep.name} has {total} runs, not {args.runs}")
    warmup = min(args.warmup, total // 2)
    clusters = {"LocalCluster (quadturn.sweep.runner.connect)": _quadturn_local}
    if args.scheduler:
        clusters["dask scheduler + worker"] = _remote
    print(f"{sweep.name}: {total} runs ({', '.join(sets)}), {args.workers} workers, every {args.every} runs, "
          f"{'timeseries, ' if args.timeseries else ''}cores {os.cpu_count()}, load average "
          f"{os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}", flush=True)
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for name, cluster in clusters.items():
            with cluster(args.workers) as client:
                s = _Sampler(client, total, args.every)
                print(f"\n{name}: runs done, per worker RSS MB / open fds, load average")
                s.header()
                s.sample()
                t0 = time.perf_counter()
                run_sweep(sweep, Path(tmp) / name.split()[0], client=client, timeseries=args.timeseries,
                          progress=False, on_row=s.on_row)
                wall = time.perf_counter() - t0
                peaks = {w: _peak_mb(pid) for w, pid in s.pids.items()}
                objects = client.run(_objects)
            print(f"  {total} runs in {wall:.0f} s ({', '.join(f'{n} {k}' for k, n in s.status.items())}), "
                  f"load average {min(s.loads):.2f}-{max(s.loads):.2f}")
            if s.status.get("error"):
                print(f"  warning: {s.status['error']} runs raised")
            for label, w in zip(s.names, s.pids, strict=True):
                g = growth([x for x in s.rss[w] if x[0] > 0], total, warmup)
                ok = abs(g["growth_pct"]) <= GOAL_PCT
                failed |= not ok
                print(f"  {label}: first 100 runs {g['first']:.1f} MB, last 100 {g['last']:.1f} MB "
                      f"({g['last'] - g['first']:+.1f} MB, {100 * (g['last'] / g['first'] - 1):+.1f} %); runs "
                      f"{warmup - 100}-{warmup} {g['warm']:.1f} MB -> last 100: {g['growth_pct']:+.1f} % (goal "
                      f"within {GOAL_PCT:g} %{'' if ok else ', MISSED'}); slope over the second half "
                      f"{g['slope']:+.2f} MB per 100 runs; peak {peaks[w]:.1f} MB; {objects[w]} Python objects "
                      "at the end")
    return 1 if failed else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="flat_turn", help="the shipped scenario run (it must not fall before --long)")
    ap.add_argument("--short", type=float, default=60.0, help="duration of the short run (s)")
    ap.add_argument("--long", type=float, default=600.0, help="duration of the long run (s)")
    ap.add_argument("--no-report", action="store_true", help="runs without report.html (the run and its files)")
    ap.add_argument("--sweep", metavar="STUDY", help="a shipped sweep or sweep file: its workers' memory over runs")
    ap.add_argument("--runs", type=int, default=1200, help="with --sweep: its first N runs")
    ap.add_argument("--workers", type=int, default=2, help="with --sweep: workers of the cluster")
    ap.add_argument("--every", type=int, default=50, help="with --sweep: finished runs between samples")
    ap.add_argument("--warmup", type=int, default=200, help="with --sweep: the goal's growth counts from this run")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="with --sweep: an override of every run (default duration=2)")
    ap.add_argument("--timeseries", action="store_true", help="with --sweep: runs send their files back")
    ap.add_argument("--scheduler", action="store_true",
                    help="with --sweep: also through a separately started dask scheduler + worker")
    add_option(ap)
    args = ap.parse_args()
    if args.sweep:
        sys.exit(sweep_memory(args))
    commands = installed_commands(args, "bench_memory")
    extra = ["--no-report"] if args.no_report else []
    print(f"peak RSS of `quadturn run {args.scenario}{' --no-report' if extra else ''}` for {args.short:g} s and "
          f"{args.long:g} s:")
    with tempfile.TemporaryDirectory() as tmp:
        for i, c in enumerate(commands):
            mb = {}
            for d in (args.short, args.long):
                out = Path(tmp) / f"run{i}-{d:g}"
                mb[d] = peak_rss_mb([str(c), "run", args.scenario, "--set", f"duration={d!r}", "--quiet",
                                     "--out", str(out), *extra])
                sim = json.loads((out / "summary.json").read_text())["sim_time_s"]
                if sim < d - 1e-6:
                    print(f"  warning: {c}: the {d:g} s run ended at {sim:g} s (choose a scenario that lasts)")
            print(f"  {c}: {mb[args.short]:.0f} MB / {mb[args.long]:.0f} MB, ratio "
                  f"{mb[args.long] / mb[args.short]:.2f}x (goal <= 1.2x)")


if __name__ == "__main__":
    main()
