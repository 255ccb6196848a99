"""Closed-loop cost per communication step against the bare DART ``world.step()`` of the same world, one run.

Run: ``.venv/bin/python benchmarks/bench_closed_loop.py [--scenario FILE] [--warmup S] [--seconds S]``.

1. The master runs the scenario (controller FMU through fmpy's raw fmi2 calls + DART plant + observer) for
   ``warmup + seconds`` of simulated time, untouched; the last ``seconds`` are timed (``closed loop``).
2. On that same trajectory, every 10th step is preceded by one bare ``skeleton.setForces`` + ``world.step()``
   (``bare DART``) and one ``plant.step()`` (``plant``: DART + sensor/contact refresh) from the same state, each
   undone with ``plant.restore_state``; medians are reported.
3. The controller FMU alone is timed on the recorded plant outputs (set 37 inputs, doStep, get 12 torques).

Prints µs per step and the ratio closed loop / bare DART, with the breakdown (bare DART, plant refresh, FMU
calls, master remainder: gathers, events, recording checks, loop).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quadturn import scenario
from quadturn.master import Execution

ROOT = Path(__file__).resolve().parents[1]
EVERY = 10


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "flat_turn.yaml")
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    args = ap.parse_args()
    h = 0.001
    n_warm, n = round(args.warmup / h), round(args.seconds / h)

    sc = scenario.load(args.scenario, [f"duration={args.warmup + args.seconds}", "outputs.interval=0.01"])
    # Pass 1, sampling: inside the window, every EVERY-th step is preceded by one bare world.step() and one
    # plant.step() from the same state (each restored afterwards), so DART is timed on the real trajectory.
    ex = Execution(sc)
    plant = ex.plant
    skel, world = plant.skeleton, plant.world
    orig_step = plant.step
    outs = np.zeros((n, plant.outputs.size))
    bare, full = [], []
    counter = {"k": 0}

    def sampling_step():
        k = counter["k"] - n_warm
        counter["k"] += 1
        if 0 <= k < n:
            outs[k] = plant.outputs
            if k % EVERY == 0:
                st = plant.save_state()
                skel.setForces(st.forces)
                t0 = time.perf_counter()
                world.step()
                bare.append(time.perf_counter() - t0)
                plant.restore_state(st)
                t0 = time.perf_counter()
                orig_step()
                full.append(time.perf_counter() - t0)
                plant.restore_state(st)
        return orig_step()

    plant.step = sampling_step
    ex.run()
    t_bare, t_plant = float(np.median(bare)), float(np.median(full))
    # Pass 2, the closed loop untouched, timed between two progress calls (the warm-up excluded).
    ex2 = Execution(sc)
    stamps: dict[int, float] = {}

    def progress(t: float) -> None:
        stamps.setdefault(round(t / h), time.perf_counter())

    ex2.run(progress=progress, progress_every=args.warmup)
    k0, k1 = n_warm, max(stamps)
    t_closed = (stamps[k1] - stamps[k0]) / (k1 - k0)

    # The controller FMU alone on the recorded plant outputs.
    from quadturn.master.slave import RealBuffer, Slave

    plan = ex.plans["ctrl"]
    slave = Slave(plan.model, "bench")
    slave.write([s for s, _ in plan.start], [v for _, v in plan.start])
    slave.initialize(0.0, 1e3)
    ib, ob = RealBuffer([s.vr for s in plan.inputs]), RealBuffer([s.vr for s in plan.outputs])
    ((_, gidx, _, _),) = plan.gathers
    c, sr, ds, gr = slave.c, slave.set_real, slave.do_step, slave.get_real
    t0 = time.perf_counter()
    for k in range(n):
        np.take(outs[k], gidx, out=ib.array)
        sr(c, ib.vr, ib.n, ib.values)
        ds(c, k * h, h, 1)
        gr(c, ob.vr, ob.n, ob.values)
    t_fmu = (time.perf_counter() - t0) / n
    slave.close()

    us = 1e6
    print(f"scenario {args.scenario.name}: {n} steps timed after {args.warmup:g} s warm-up (h = {h * 1e3:g} ms)")
    print(f"  bare DART world.step()          {t_bare * us:8.1f} µs/step  (median of {len(bare)} samples)")
    print(f"  plant.set_input + plant.step()  {t_plant * us:8.1f} µs/step  (sensor/contact refresh "
          f"{(t_plant - t_bare) * us:+.1f})")
    print(f"  controller FMU set/doStep/get   {t_fmu * us:8.1f} µs/step")
    print(f"  closed loop (master)            {t_closed * us:8.1f} µs/step  (master remainder "
          f"{(t_closed - t_plant - t_fmu) * us:+.1f})")
    print(f"ratio closed loop / bare DART = {t_closed / t_bare:.2f}  (goal <= 1.5, push toward 1.25)")


if __name__ == "__main__":
    main()
