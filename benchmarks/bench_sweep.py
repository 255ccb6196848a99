"""Sweep throughput (runs/s) with 1 and 2 process workers, and their ratio, on an embedded LocalCluster and
through a separately started ``dask scheduler`` + ``dask worker --nworkers N`` (subprocesses, as on a cluster:
the tasks carry the scenario and the FMU bytes).

Not a test. Each configuration gets a fresh cluster whose workers are warmed up (imports, FMU load, one short
run) before the clock starts; the clock covers submitting the runs to the last row appended to runs.jsonl.
Configurations alternate ``--repeat`` times; the best throughput of each is reported (other load on the machine
only slows runs down). Goal: ratio >= 1.8 on 2 cores.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 16] [--duration 20] [--repeat 2]

With ``--study NAME`` (a shipped sweep or a sweep file; ``--limit N`` its first N runs, ``--set KEY=VALUE`` as for
``quadturn sweep``): the study against its floor (issue 30), measured in one run. First the bare DART
``world.step()`` of the study's own worlds: ``--sample`` runs spread over the plan (their terrains, solver and
robot), each run through its closed loop and probed every ``--probe-every`` simulated seconds with
``BARE`` bare steps from the current state (held torques; the state restored after), in wall and thread CPU time.
Then the study on ``--workers`` workers of a fresh LocalCluster and of a separately started ``dask scheduler`` +
``dask worker`` (``--cluster localcluster`` or ``dask`` for one of them; the clock from submitting to the last
row, the workers' start-up imports and FMU copy included; the cluster's own start printed beside).
Floor = simulated seconds of all runs (from their rows) / (workers x the bare step's real-time factor); ratio =
study / floor, in wall time and in the workers' CPU time (the sum of their processes' user + system time against
the bare steps' CPU cost), the latter being what load from other processes distorts least.

    .venv/bin/python benchmarks/bench_sweep.py --study robustness --limit 120 [--set duration=60] [--workers 2]

Runs of 20 s (about 0.6 s of work each) stand for a real study's 30-60 s runs; with very short runs the client and
the scheduler, which share the 2 cores with the workers, weigh on the 2-worker figure.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BARE = 10
"""Bare steps per probe of the study's worlds."""


def _sweep_file(folder: Path, runs: int, duration: float) -> Path:
    p = folder / "bench.yaml"
    p.write_text(f"scenario: {ROOT / 'scenarios' / 'flat_turn.yaml'}\n"
                 f"set: {{duration: {duration}, outputs.interval: 0.02}}\n"
                 "grid: {fmus.ctrl.parameters.mode: [0, 1, 2]}\n"
                 f"seeds: {{start: 0, count: {-(-runs // 3)}}}\n"
                 f"limit: {runs}\n")
    return p


def _warm(_: int = 0) -> int:
    from quadturn.master import Execution
    from quadturn.scenario import load

    result = Execution(load(ROOT / "scenarios" / "flat_turn.yaml", ["duration=0.2"])).run()
    assert result.status == "completed", result.reason
    return os.getpid()


@contextmanager
def _local(workers: int):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


@contextmanager
def _remote(workers: int):
    """``dask scheduler`` and ``dask worker`` started as separate processes, stopped by their process ids."""
    from distributed import Client

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    dask = str(Path(sys.executable).with_name("dask"))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address",
                               ":0"], **quiet)]
    with tempfile.TemporaryDirectory() as wd:
        procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", str(workers),
                                       "--nthreads", "1", "--no-dashboard", "--local-directory", wd], cwd=wd, **quiet))
        try:
            with Client(f"tcp://127.0.0.1:{port}", timeout="60s") as client:
                client.wait_for_workers(workers, timeout=120)
                yield client
        finally:
            for p in procs[::-1]:
                p.send_signal(signal.SIGTERM)
                p.wait(timeout=60)


CLUSTERS = {"LocalCluster": _local, "dask scheduler + worker": _remote}


def measure(sweep_path: Path, workers: int, work: Path, cluster) -> tuple[float, int]:
    """Runs/s of the whole sweep on a fresh, warmed-up cluster of ``workers`` workers."""
    from quadturn.sweep.runner import run_sweep
    from quadturn.sweep.spec import load_sweep

    sweep = load_sweep(sweep_path)
    with cluster(workers) as client:
        client.run(_warm)
        out = Path(tempfile.mkdtemp(dir=work, prefix=f"w{workers}-"))
        t0 = time.perf_counter()
        outcome = run_sweep(sweep, out, client=client, progress=False)
        wall = time.perf_counter() - t0
    assert outcome.ran == len(sweep.runs) and outcome.counts.get("error", 0) == 0, outcome
    return len(sweep.runs) / wall, outcome.ran


def _cpu(_: int = 0) -> float:
    t = os.times()
    return t.user + t.system


def bare_step(sweep, sample: int, probe_every: float) -> tuple[float, float, int]:
    """(wall, thread CPU) seconds per bare ``world.step()`` (means over every probe) of ``sample`` of the sweep's
    runs spread over its plan, and the number of probes."""
    import copy

    from quadturn import scenario
    from quadturn.master import Execution
    from quadturn.sweep.runner import prepare

    n = len(sweep.runs)
    picks = [sweep.runs[round(i * (n - 1) / max(1, sample - 1))] for i in range(min(sample, n))]
    tasks = prepare(sweep, picks, False).tasks.values()
    wall, cpu = [], []
    for task in tasks:
        sc = scenario.from_dict(copy.deepcopy(task["scenario"]), task["file"], task["name"])
        ex = Execution(sc)
        plant = ex.plant
        cold = plant._cold_start if plant.contact_solver == "nsgs" else None

        def probe(t: float, plant=plant, cold=cold) -> None:
            if t < probe_every / 2:
                return
            st = plant.save_state()
            plant.skeleton.setForces(st.forces)
            w0, c0 = time.perf_counter(), time.thread_time()
            for _ in range(BARE):
                if cold:
                    cold()
                plant.world.step()
            wall.append((time.perf_counter() - w0) / BARE)
            cpu.append((time.thread_time() - c0) / BARE)
            plant.restore_state(st)

        ex.run(progress=probe, progress_every=probe_every)
    return sum(wall) / len(wall), sum(cpu) / len(cpu), len(wall)


def study(args) -> int:
    """The study against its floor (see the module's docstring)."""
    from quadturn.scenario import find
    from quadturn.sweep.results import RUNS_FILE, read_rows
    from quadturn.sweep.runner import code_fingerprint, run_sweep
    from quadturn.sweep.spec import load_sweep

    sweep = load_sweep(find(args.study, kind="sweep"), args.sets, args.limit)
    code_fingerprint(sweep)  # builds the controller FMU if the cache has none, before any clock runs
    print(f"study {sweep.name}: {len(sweep.runs)} runs, {args.workers} workers, cores {os.cpu_count()}, load "
          f"average {os.getloadavg()[0]:.2f}", flush=True)
    h = sweep.validate(sweep.raw()).steps.plant
    bare_wall, bare_cpu, probes = bare_step(sweep, args.sample, args.probe_every)
    print(f"  bare DART world.step() of {min(args.sample, len(sweep.runs))} of its worlds ({probes} probes of "
          f"{BARE} steps, h = {h * 1e3:g} ms): {bare_wall * 1e6:.1f} µs wall, {bare_cpu * 1e6:.1f} µs CPU per step "
          f"(real-time factor {h / bare_wall:.1f} wall, {h / bare_cpu:.1f} CPU)", flush=True)
    clusters = {name: c for name, c in CLUSTERS.items() if args.cluster in ("both", name.split()[0].lower())}
    with tempfile.TemporaryDirectory() as tmp:
        for name, cluster in clusters.items():
            t_start = time.perf_counter()
            with cluster(args.workers) as client:
                started = time.perf_counter() - t_start
                cpu0 = client.run(_cpu)
                out = Path(tmp) / name.split()[0]
                t0 = time.perf_counter()
                outcome = run_sweep(sweep, out, client=client, progress=False)
                wall = time.perf_counter() - t0
                cpu = sum(c - cpu0.get(w, 0.0) for w, c in client.run(_cpu).items())
            rows = read_rows(out / RUNS_FILE)
            errors = [r for r in rows if r["status"] == "error"]
            if errors:
                raise SystemExit(f"bench_sweep: {len(errors)} runs raised, e.g. {errors[0]['error']}")
            sim = sum(r.get("sim_time_s") or 0.0 for r in rows)
            floor_wall = sim / h * bare_wall / args.workers
            floor_cpu = sim / h * bare_cpu
            print(f"  {name}: {outcome.ran} runs ({', '.join(f'{n} {k}' for k, n in outcome.counts.items() if n)}), "
                  f"{sim:.0f} s simulated in {wall:.1f} s wall (cluster start {started:.1f} s beside), workers' CPU "
                  f"{cpu:.1f} s; floor {floor_wall:.1f} s wall, {floor_cpu:.1f} s CPU; ratio to the floor "
                  f"{wall / floor_wall:.2f} wall, {cpu / floor_cpu:.2f} CPU (goal <= 1.3), load average "
                  f"{os.getloadavg()[0]:.2f}", flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--study", help="a shipped sweep's name or a sweep file: its ratio to its floor")
    ap.add_argument("--limit", type=int, help="with --study: its first N runs")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="with --study: an extra override of every run (e.g. duration=20)")
    ap.add_argument("--workers", type=int, default=2, help="with --study: workers of each cluster")
    ap.add_argument("--sample", type=int, default=3, help="with --study: runs whose worlds' bare step is measured")
    ap.add_argument("--cluster", choices=("both", "localcluster", "dask"), default="both",
                    help="with --study: time the LocalCluster, the separately started scheduler, or both")
    ap.add_argument("--probe-every", type=float, default=1.0, help="with --study: simulated s between probes")
    args = ap.parse_args()
    if args.study:
        return study(args)
    from quadturn.master import controller_fmu

    controller_fmu()
    print(f"sweep benchmark: {args.runs} runs of {args.duration:g} s (flat, modes 0-2), cores {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    clusters = CLUSTERS
    best = {(c, w): 0.0 for c in clusters for w in (1, 2)}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        path = _sweep_file(work, args.runs, args.duration)
        for rep in range(args.repeat):
            for name, cluster in clusters.items():
                for w in (1, 2):
                    rate, n = measure(path, w, work, cluster)
                    best[name, w] = max(best[name, w], rate)
                    print(f"  repeat {rep + 1}: {name}, {w} worker{'s' if w > 1 else ' '}: {n} runs, "
                          f"{rate:.3f} runs/s ({n / rate:.2f} s)", flush=True)
    for name in clusters:
        ratio = best[name, 2] / best[name, 1]
        print(f"best on {name}: 1 worker {best[name, 1]:.3f} runs/s, 2 workers {best[name, 2]:.3f} runs/s, ratio "
              f"{ratio:.2f}x (goal >= 1.8x on 2 cores){'' if ratio >= 1.8 else '  BELOW GOAL'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
