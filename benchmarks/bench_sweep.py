"""Sweep throughput (runs/s) on an embedded LocalCluster with 1 and 2 process workers, and their ratio.

Not a test. Each configuration gets a fresh cluster whose workers are warmed up (imports, FMU load, one short
run) before the clock starts; the clock covers submitting the runs to the last row appended to runs.jsonl.
Configurations alternate ``--repeat`` times; the best throughput of each is reported (other load on the machine
only slows runs down). Goal: ratio >= 1.8 on 2 cores.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 24] [--duration 4] [--repeat 2]
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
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
    from quadturn.sweep.runner import run_task

    row = run_task({"id": "warmup", "scenario": str(ROOT / "scenarios" / "flat_turn.yaml"),
                    "overrides": ["duration=0.2"], "timeseries_dir": None})
    assert row["status"] == "completed", row
    return os.getpid()


def measure(sweep_path: Path, workers: int, work: Path) -> tuple[float, int]:
    """Runs/s of the whole sweep on a fresh, warmed-up cluster of ``workers`` workers."""
    from distributed import Client, LocalCluster

    from quadturn.sweep.runner import run_sweep
    from quadturn.sweep.spec import load_sweep

    sweep = load_sweep(sweep_path)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.run(_warm)
        out = Path(tempfile.mkdtemp(dir=work, prefix=f"w{workers}-"))
        t0 = time.perf_counter()
        outcome = run_sweep(sweep, out, client=client, progress=False)
        wall = time.perf_counter() - t0
    assert outcome.ran == len(sweep.runs) and outcome.counts.get("error", 0) == 0, outcome
    return len(sweep.runs) / wall, outcome.ran


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    from quadturn.master import controller_fmu

    controller_fmu()
    print(f"sweep benchmark: {args.runs} runs of {args.duration:g} s (flat, modes 0-2), cores {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    best = {1: 0.0, 2: 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        path = _sweep_file(work, args.runs, args.duration)
        for rep in range(args.repeat):
            for w in (1, 2):
                rate, n = measure(path, w, work)
                best[w] = max(best[w], rate)
                print(f"  repeat {rep + 1}: {w} worker{'s' if w > 1 else ' '}: {n} runs, {rate:.3f} runs/s "
                      f"({n / rate:.2f} s)", flush=True)
    ratio = best[2] / best[1]
    print(f"best: 1 worker {best[1]:.3f} runs/s, 2 workers {best[2]:.3f} runs/s, ratio {ratio:.2f}x "
          f"(goal >= 1.8x on 2 cores){'' if ratio >= 1.8 else '  BELOW GOAL'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
