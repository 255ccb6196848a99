"""Checkpoints: the time to write one (capture every FMU's serialized state, the plant, the master, the rows so
far, then the file, flushed to disk) and to load one (read, check, and restore FMUs, plant, recorder), and the
wall time the push-recovery sweep saves by starting every run from one checkpoint instead of from t = 0.

Not a test. Goal: write and load under 20 ms each. The sweep figures come from one LocalCluster for both sweeps
(warmed up first); the checkpoint sweep's time includes making its checkpoint (the 20 s run up to it).

    .venv/bin/python benchmarks/bench_checkpoint.py [--scenario paper_proposed] [--at 40] [--repeat 5]
        [--workers 2] [--no-sweep]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "scenarios" / "sweeps" / "push_recovery.yaml"


def write_and_load(name: str, at: float, repeat: int) -> None:
    from quadturn import scenario
    from quadturn.master import Execution
    from quadturn.master import execution as execution_module
    from quadturn.master.checkpoint import Checkpoint

    sc = scenario.load(scenario.find(name), [f"duration={at + 1}"])
    writes, loads, restores, size = [], [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            path = Path(tmp) / f"c{i}.ckpt"
            res = Execution(sc, checkpoint_at=[at]).run(on_checkpoint=lambda ck, p=path: ck.write(p))
            writes.append(res.checkpoints[0]["seconds"])
            size = path.stat().st_size
            t0 = time.perf_counter()
            ck = Checkpoint.read(path)
            fork = ck.scenario()
            loads.append(time.perf_counter() - t0)
            ex = Execution(fork, resume=ck)
            restore = execution_module.Execution._restore

            def timed(self, slaves, _r=restore):
                t = time.perf_counter()
                _r(self, slaves)
                restores.append(time.perf_counter() - t)

            execution_module.Execution._restore = timed
            try:
                ex.run()
            finally:
                execution_module.Execution._restore = restore
    rows = ck.sections["recorder/rows"].shape
    print(f"{name} at t = {at:g} s: {size / 1e6:.2f} MB ({rows[0]} rows x {rows[1]} columns recorded so far)")
    print(f"  write (capture + file + fsync): median {1e3 * statistics.median(writes):.1f} ms, "
          f"best {1e3 * min(writes):.1f} ms")
    load = [a + b for a, b in zip(loads, restores, strict=True)]
    print(f"  load (read + check + restore):  median {1e3 * statistics.median(load):.1f} ms, "
          f"best {1e3 * min(load):.1f} ms (restore alone {1e3 * statistics.median(restores):.1f} ms; the run's "
          "set-up around it, FMU instantiation and plant build, not counted)")


def sweep_saving(workers: int) -> None:
    import yaml

    from quadturn.resources import cache_dir
    from quadturn.sweep.runner import connect, run_sweep
    from quadturn.sweep.spec import load_sweep

    spec = yaml.safe_load(SWEEP.read_text())
    src = spec["from"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scratch = dict(spec, scenario=str((SWEEP.parent / src["scenario"]).resolve()))
        del scratch["from"]
        (tmp / "scratch.yaml").write_text(yaml.safe_dump(scratch))
        for old in (cache_dir() / "checkpoints").glob("flat_turn-*-checkpoint-20s.ckpt"):
            old.unlink()  # made again inside the clock
        client, cluster = connect(workers)
        try:
            client.run(_warm)
            t0 = time.perf_counter()
            from_ck = load_sweep(SWEEP)
            run_sweep(from_ck, tmp / "from", client=client, progress=False)
            t_ck = time.perf_counter() - t0
            t0 = time.perf_counter()
            run_sweep(load_sweep(tmp / "scratch.yaml"), tmp / "scratch", client=client, progress=False)
            t_scratch = time.perf_counter() - t0
        finally:
            client.close()
            cluster.close()
    n = len(from_ck.runs)
    print(f"push_recovery ({n} runs of {spec['set']['duration'] - src['at']:g} s after t = {src['at']:g} s, "
          f"{workers} workers): from the checkpoint {t_ck:.1f} s (making it included), each from t = 0 "
          f"{t_scratch:.1f} s: {t_scratch - t_ck:.1f} s saved ({t_scratch / t_ck:.1f}x)")


def _warm() -> None:
    from quadturn.master import Execution
    from quadturn.scenario import load

    Execution(load(ROOT / "scenarios" / "flat_turn.yaml", ["duration=0.2"])).run()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper_proposed")
    ap.add_argument("--at", type=float, default=40.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-sweep", action="store_true")
    args = ap.parse_args()
    logging.getLogger("distributed").setLevel(logging.ERROR)
    write_and_load(args.scenario, args.at, args.repeat)
    if not args.no_sweep:
        sweep_saving(args.workers)


if __name__ == "__main__":
    main()
