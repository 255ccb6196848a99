"""Sweep throughput (runs/s) with 1 and 2 process workers, and their ratio, on an embedded LocalCluster and
through a separately started ``dask scheduler`` + ``dask worker --nworkers N`` (subprocesses, as on a cluster:
the tasks carry the scenario and the FMU bytes).

Not a test. Each configuration gets a fresh cluster whose workers are warmed up (imports, FMU load, one short
run) before the clock starts; the clock covers submitting the runs to the last row appended to runs.jsonl.
Configurations alternate ``--repeat`` times; the best throughput of each is reported (other load on the machine
only slows runs down). Goal: ratio >= 1.8 on 2 cores.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 16] [--duration 20] [--repeat 2]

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    from quadturn.master import controller_fmu

    controller_fmu()
    print(f"sweep benchmark: {args.runs} runs of {args.duration:g} s (flat, modes 0-2), cores {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    clusters = {"LocalCluster": _local, "dask scheduler + worker": _remote}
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
