"""Closed-loop cost per communication step against the bare DART ``world.step()`` of the same world, one run.

Run: ``.venv/bin/python benchmarks/bench_closed_loop.py [--robot NAME]... [--scenario FILE] [--warmup S]
[--seconds S] [--chunk N] [--interval S] [--backend native|python|both] [--solver nsgs|dantzig|both]
[--new-objects] [--split]`` (``--new-objects``: NSGS's renewal with new collision objects, as before DART's engine
did it, to compare with a run without it).

``--robot NAME`` (repeatable; default, or ``--robot all-tuning``: the robots of the robot studies,
:data:`STUDIES`' grid, hunter, a1, solo12 and anymal_c) runs the scenario (default ``scenarios/robot_turn.yaml``,
the studies' own) with ``robot.model=NAME`` and the collision setting the studies give that robot (solo12
``primitives``, anymal_c ``feet_and_trunk``, read from the study file); ``--robot scenario`` keeps the scenario's
robot as it stands. The robots and solvers are measured one after the other in one process, robot-major (each
robot's solvers back to back), and one table per solver ends the output: bare step, plant step and closed loop
µs per step, closed loop / bare, and the 1-minute load average when that run ended.

Each backend (``native``, the default: the C algorithm over the C plant step; ``python``: the reference loop) and
contact solver (``terrain.contact_solver``: ``nsgs``, the default, or ``dantzig``, the solver of the tables before
issue 26; the friction as the scenario says, by default the paper's pair) is measured in its own run, with its own
bare-DART probes, and gets its own ratio; by default both solvers are measured, the default first (the same
scenario, one process).

One master run of the scenario (controller FMU through raw fmi2 calls + DART plant + observer), untouched except
at chunk boundaries: after the warm-up, every ``chunk`` communication steps the master's progress callback (which
it calls anyway, once per ``progress_every``) takes over and, from the current state,

1. times ``BARE`` bare steps (``bare DART``): each sets the held torques on the skeleton's dofs, with NSGS renews
   the plant's collision frames (the minimum NSGS needs to give a step that depends on the state alone: DART's
   contact warm starts dropped, ``Plant._cold_start``), and calls DART's ``World::step``; nothing else (no
   contact forces read, no sensors, no friction switch, no status). For the native backend the loop is in C
   (:data:`BARE_C`, compiled onto the plant's ``native.c``: the same calls ``qt_plant_step`` makes, through the
   same symbols, on the same ``qt_plant``), for the Python one in Python (``skeleton.setForces``,
   ``Plant._cold_start``, ``world.step()``: what ``Plant.python_step`` calls); then ``plant.restore_state``;
2. times ``BARE`` plant steps from the same state (``plant``: DART + sensor/contact refresh and status; the C
   ``qt_plant_step`` called directly for the native backend, ``plant.python_step`` for the Python one), then
   ``plant.restore_state``;

and the next ``chunk`` steps of the closed loop are timed as they run (``closed loop``). Bare, plant and closed-loop
chunks therefore alternate along the same trajectory, so load from other processes hits all of them alike. Each
chunk's cost is per step, in thread CPU time (``time.thread_time``: waiting for a busy CPU does not count; wall
time is printed too); the medians over the chunks are reported. The run is repeated without the probes and its
recorded table must be identical (the probes restore the state exactly), which the script checks.

``--split`` (native backend) adds, after the plant steps and from the same state: ``BARE`` bare steps each given
the coefficients the plant's step applied (``bare + friction``: what the static/dynamic pair costs DART's step),
``BARE`` plant steps each followed by ``fmi2DoStep`` of a second controller instance with its start inputs
(``plant + doStep``: what the controller's code does to the next plant step's caches) and that doStep alone in C;
and the thread CPU time inside ``qt_steps`` of each closed-loop chunk (the rest is Python between stretches).

The controller FMU alone is timed on the plant outputs recorded on the way (set its inputs, doStep, get its
outputs through ctypes from Python, as the Python backend calls it), in the same chunks. Prints µs per step, the
ratio closed loop / bare DART, and the breakdown: bare DART, plant refresh (plant - bare), FMU calls, and the rest
(closed - plant: FMU calls, gathers, events, recording, loop).
"""

from __future__ import annotations

import argparse
import ctypes
import functools
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from quadturn import native, scenario
from quadturn.master import Execution
from quadturn.plant import native as plant_native
from quadturn.plant.terrain import CONTACT_SOLVERS

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "sweeps" / "robots_envelope.yaml"
BARE = 10
GOAL = 1.15
BARE_C = r"""
/* The benchmark's bare step, n times: qt_plant_step's calls less the plant's own work (actuator model, friction
   switch, push, contact and sensor refresh). */
void qt_bench_bare(qt_plant *p, int n)
{
    for (int k = 0; k < n; ++k) {
        for (int i = 0; i < NDOF; ++i) p->api.dof_set_force(p->dofs[i], p->forces[i]);
        if (p->lcp_reset && p->lcp_fast) {
            renew(p);
        } else if (p->lcp_reset) {
            for (long i = 0; i < p->n_lcp_frames; ++i) p->api.group_remove_frame(p->lcp_group, p->lcp_frames[i]);
            for (long i = 0; i < p->n_lcp_frames; ++i) p->api.group_add_frame(p->lcp_group, p->lcp_frames[i]);
            p->n_cache = 0;
        }
        p->api.world_step(p->world, true);
    }
}

/* --split: n plant steps, logging the coefficients each applies (4 per step into mu) */
void qt_bench_plant_mu(qt_plant *p, int n, double *mu)
{
    for (int k = 0; k < n; ++k) {
        for (int b = 0; b < NFEET; ++b) mu[NFEET * k + b] = p->fric_mu[b];
        qt_plant_step(p);
    }
}

/* --split: n bare steps, each after giving the feet the coefficients the plant's step k applied (apply_friction) */
void qt_bench_bare_mu(qt_plant *p, int n, const double *mu)
{
    for (int k = 0; k < n; ++k) {
        for (int b = 0; b < NFEET; ++b) p->fric_mu[b] = mu[NFEET * k + b];
        if (p->fric_on) apply_friction(p);
        qt_bench_bare(p, 1);
    }
}

/* --split: n plant steps, each followed by fmi2DoStep of a second controller instance (inputs held) */
void qt_bench_plant_fmu(qt_plant *p, int n, int (*do_step)(void *, double, double, int), void *c, double t, double h)
{
    for (int k = 0; k < n; ++k) {
        qt_plant_step(p);
        do_step(c, t + k * h, h, 1);
    }
}

/* --split: the second instance's fmi2DoStep alone, n times */
void qt_bench_fmu(int n, int (*do_step)(void *, double, double, int), void *c, double t, double h)
{
    for (int k = 0; k < n; ++k) do_step(c, t + k * h, h, 1);
}
"""


@functools.cache
def bare_library() -> ctypes.CDLL:
    """``native.c`` with :data:`BARE_C` appended, built like the plant's (cached by the hash of the whole text)."""
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "bench_bare.c"
        src.write_text(plant_native.SOURCE.read_text() + BARE_C)
        lib = ctypes.CDLL(str(native.build(src)))
    ref = ctypes.POINTER(plant_native.QtPlant)
    lib.qt_bench_bare.argtypes, lib.qt_bench_bare.restype = [ref, ctypes.c_int], None
    lib.qt_bench_plant_mu.argtypes = lib.qt_bench_bare_mu.argtypes = [ref, ctypes.c_int, ctypes.c_void_p]
    lib.qt_bench_plant_fmu.argtypes = [ref, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double,
                                       ctypes.c_double]
    lib.qt_bench_fmu.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
    lib.qt_bench_plant_mu.restype = lib.qt_bench_bare_mu.restype = lib.qt_bench_plant_fmu.restype = None
    lib.qt_bench_fmu.restype = None
    return lib


def study_robots() -> dict[str, list[str]]:
    """The robot studies' robots (the ``robot`` axis of :data:`STUDIES`' grid), each with its ``--set`` items."""
    grid = yaml.safe_load(STUDIES.read_text())["grid"]["robot"]
    return {r["model"]: [f"robot.{k}={v}" for k, v in r.items()] for r in grid}


def robot_sets(names: list[str] | None) -> dict[str, list[str]]:
    """``--robot`` values -> (label, ``--set`` items): a study robot with its study's collision setting, another
    name with the scenario's, ``scenario`` with nothing changed."""
    studies = study_robots()
    if not names or names == ["all-tuning"]:
        return studies
    out = {}
    for name in names:
        if name == "all-tuning":
            out.update(studies)
        elif name == "scenario":
            out[name] = []
        else:
            out[name] = studies.get(name, [f"robot.model={name}"])
    return out


def measure(args, backend: str, solver: str, robot: list[str]) -> dict[str, float]:
    """One probed run with ``backend``, ``solver`` and the ``robot`` items; prints its lines and returns its
    medians (s per step) and the load average at its end."""
    sets = [f"duration={args.warmup + args.seconds}", f"outputs.interval={args.interval}",
            f"terrain.contact_solver={solver}", *robot]
    sc = scenario.load(args.scenario, sets)
    h = sc.steps.communication
    n_warm, n = round(args.warmup / h), round(args.seconds / h)
    chunk = args.chunk

    native = backend == "native"
    ex = Execution(sc, native=native)
    plant = ex.plant
    skel, world = plant.skeleton, plant.world
    if native:
        import ctypes

        lib, ptr = plant.c_plant()
        c_step, ref = lib.qt_plant_step, ctypes.cast(ptr, ctypes.POINTER(type(plant._st)))

        def pstep():
            c_step(ref)

        bare_c = bare_library().qt_bench_bare

        def bare_steps(forces):
            bare_c(ref, BARE)
    else:
        pstep = plant.python_step
        cold = plant._cold_start if plant.contact_solver == "nsgs" else None

        def bare_steps(forces):
            for _ in range(BARE):
                skel.setForces(forces)
                if cold:
                    cold()
                world.step()
    assert plant.contact_solver == solver
    from quadturn.master.slave import RealBuffer, Slave

    split = args.split and native
    if split:  # a second controller instance, its inputs held at the start values: only its doStep's cost counts
        lib_b, plan = bare_library(), ex.plans["ctrl"]
        other = Slave(plan.model, "split")
        other.write([s for s, _ in plan.start], [v for _, v in plan.start])
        other.initialize(0.0, 1e3)
        other_step = ctypes.cast(other.do_step, ctypes.c_void_p).value
        mu = (ctypes.c_double * (4 * BARE))()
        t_other = [0.0]
    clock, wall = time.thread_time, time.perf_counter
    bare, full, closed, closed_wall = [], [], [], []
    bare_mu, plant_fmu, fmu_c, closed_c = [], [], [], []
    in_c = [0.0]  # --split: thread CPU time inside the C stretches (qt_steps) of the current closed-loop chunk

    def timed_steps(steps):
        def run(k0, k1):
            t0 = clock()
            r = steps(k0, k1)
            in_c[0] += clock() - t0
            return r
        return run
    outs: list[np.ndarray] = []
    mark: list[float] = []

    def progress(t: float) -> None:
        c1, w1 = clock(), wall()
        k = round(t / h)
        if mark:  # the closed-loop chunk that just ended
            closed.append((c1 - mark[0]) / chunk)
            closed_wall.append((w1 - mark[1]) / chunk)
            if split:
                closed_c.append(in_c[0] / chunk)
        if split and isinstance(ex._algorithm.steps, functools.partial):  # time qt_steps itself
            ex._algorithm.steps = timed_steps(ex._algorithm.steps)
        if not n_warm <= k < n_warm + n:
            mark.clear()
            return
        outs.append(plant.outputs.copy())
        st = plant.save_state()
        t0 = clock()
        bare_steps(st.forces)
        bare.append((clock() - t0) / BARE)
        plant.restore_state(st)
        t0 = clock()
        if split:
            lib_b.qt_bench_plant_mu(ref, BARE, mu)
        else:
            for _ in range(BARE):
                pstep()
        full.append((clock() - t0) / BARE)
        plant.restore_state(st)
        if split:
            t0 = clock()
            lib_b.qt_bench_bare_mu(ref, BARE, mu)
            bare_mu.append((clock() - t0) / BARE)
            plant.restore_state(st)
            t0 = clock()
            lib_b.qt_bench_plant_fmu(ref, BARE, other_step, other.c, t_other[0], h)
            plant_fmu.append((clock() - t0) / BARE)
            plant.restore_state(st)
            t0 = clock()
            lib_b.qt_bench_fmu(BARE, other_step, other.c, t_other[0] + BARE * h, h)
            fmu_c.append((clock() - t0) / BARE)
            t_other[0] += 2 * BARE * h
            in_c[0] = 0.0
        mark[:] = [clock(), wall()]

    # progress(t) is called at every multiple of chunk steps; the first window chunk starts at the warm-up's end.
    if n_warm % chunk:
        raise SystemExit("--warmup must be a whole number of chunks")
    res = ex.run(progress=progress, progress_every=chunk * h)
    ref = Execution(sc, native=native).run()
    same = res.status == ref.status and np.array_equal(res.recorder.table(), ref.recorder.table())

    if split:
        other.close()
    # The controller FMU alone on the recorded plant outputs, in chunks of the same length.
    plan = ex.plans["ctrl"]
    slave = Slave(plan.model, "bench")
    slave.write([s for s, _ in plan.start], [v for _, v in plan.start])
    slave.initialize(0.0, 1e3)
    ib, ob = RealBuffer([s.vr for s in plan.inputs]), RealBuffer([s.vr for s in plan.outputs])
    ((_, gidx, _, _),) = plan.gathers
    c, sr, ds, gr = slave.c, slave.set_real, slave.do_step, slave.get_real
    fmu = []
    k = 0
    for o in outs:
        t0 = clock()
        for _ in range(chunk):
            np.take(o, gidx, out=ib.array)
            sr(c, ib.vr, ib.n, ib.values)
            ds(c, k * h, h, 1)
            gr(c, ob.vr, ob.n, ob.values)
            k += 1
        fmu.append((clock() - t0) / chunk)
    slave.close()

    med = {name: float(np.median(v)) if v else float("nan") for name, v in
           (("bare", bare), ("plant", full), ("closed", closed), ("wall", closed_wall), ("fmu", fmu),
            ("bare_mu", bare_mu), ("plant_fmu", plant_fmu), ("fmu_c", fmu_c), ("closed_c", closed_c))}
    med["load"], med["same"] = os.getloadavg()[0], same
    us = 1e6
    default = " (default)" if solver == CONTACT_SOLVERS[0] else ""
    print(f"[{ex.backend} backend, {solver}{default}] scenario {args.scenario.name} {' '.join(robot)}: "
          f"{len(closed)} chunks of {chunk} "
          f"closed-loop "
          f"steps after {args.warmup:g} s warm-up, each preceded by {BARE} bare and {BARE} plant steps from the "
          f"same state "
          f"(h = {h * 1e3:g} ms; thread CPU time, medians over chunks)")
    print(f"  bare DART world.step()          {med['bare'] * us:8.1f} µs/step  (torques, "
          f"{'NSGS renewal, ' if solver == 'nsgs' else ''}World::step{' in C' if native else ''})")
    print(f"  plant step                      {med['plant'] * us:8.1f} µs/step  (sensor/contact refresh "
          f"{(med['plant'] - med['bare']) * us:+.1f})")
    print(f"  controller FMU via ctypes       {med['fmu'] * us:8.1f} µs/step  (set/doStep/get from Python)")
    print(f"  closed loop (master)            {med['closed'] * us:8.1f} µs/step  (FMUs, gathers, events, recording: "
          f"{(med['closed'] - med['plant']) * us:+.1f}; wall {med['wall'] * us:.1f})")
    if split:
        print(f"  --split: bare step with the plant's coefficients {med['bare_mu'] * us:8.1f} µs/step  (friction "
              f"{(med['bare_mu'] - med['bare']) * us:+.1f}; the rest of the plant step, refresh and status, "
              f"{(med['plant'] - med['bare_mu']) * us:+.1f})")
        print(f"           plant step + a 2nd controller's doStep {med['plant_fmu'] * us:8.1f} µs/step  (doStep "
              f"alone in C {med['fmu_c'] * us:.1f}; the plant step's extra after it "
              f"{(med['plant_fmu'] - med['plant'] - med['fmu_c']) * us:+.1f})")
        print(f"           closed loop inside C (qt_steps)      {med['closed_c'] * us:8.1f} µs/step  (Python between "
              f"stretches, a progress call every {chunk} steps: {(med['closed'] - med['closed_c']) * us:+.1f})")
    print(f"  probes left the trajectory unchanged: {'yes' if same else 'NO'}")
    print(f"  ratio closed loop / bare DART = {med['closed'] / med['bare']:.2f}")
    return med


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", action="append", metavar="NAME",
                    help="robot.model to measure (repeatable; default all-tuning: the robot studies' robots with "
                         "their collision settings; 'scenario': the scenario's own robot)")
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "robot_turn.yaml")
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--chunk", type=int, default=50, help="closed-loop steps per chunk")
    ap.add_argument("--interval", type=float, default=0.01, help="output (recording) interval, s")
    ap.add_argument("--backend", choices=("native", "python", "both"), default="native")
    ap.add_argument("--solver", choices=(*CONTACT_SOLVERS, "both"), default="both",
                    help=f"terrain.contact_solver to measure (default: both, {CONTACT_SOLVERS[0]}, the default, first)")
    ap.add_argument("--new-objects", action="store_true", help="the plant renews with new collision objects "
                    "(NSGS's renewal before DART's engine did it: plant.native.Renewal refused)")
    ap.add_argument("--split", action="store_true", help="native backend: also time, from the same states, bare steps "
                    "with the coefficients the plant steps applied, plant steps each followed by a second controller "
                    "instance's doStep, and that doStep alone in C (where the closed loop's extra time goes)")
    args = ap.parse_args()
    if args.new_objects:
        def refuse(plant):
            raise native.NativeUnavailable("--new-objects")

        plant_native.Renewal = refuse
    backends = ("native", "python") if args.backend == "both" else (args.backend,)
    solvers = CONTACT_SOLVERS if args.solver == "both" else (args.solver,)
    robots = robot_sets(args.robot)
    meds = {(r, b, s): measure(args, b, s, items) for r, items in robots.items() for s in solvers for b in backends}
    for b in backends:
        for s in solvers:
            default = ", the default" if s == CONTACT_SOLVERS[0] else ""
            print(f"\n{s}{default} ({b} backend; {args.scenario.name}; µs per {args.warmup:g} + {args.seconds:g} s "
                  f"run's step, thread CPU, medians over chunks; goal closed / bare <= {GOAL})")
            extra = " Bare + friction µs | Plant + doStep µs | doStep (C) µs |" if args.split and b == "native" else ""
            print(f"| Robot | Bare step µs | Plant step µs | Closed loop µs | Closed / bare | Load |{extra}")
            print("| --- | ---: | ---: | ---: | ---: | ---: |" + " ---: |" * (3 if extra else 0))
            for r in robots:
                m = meds[(r, b, s)]
                flag = "" if m["same"] else " (probes changed the run!)"
                print(f"| {r} | {m['bare'] * 1e6:.1f} | {m['plant'] * 1e6:.1f} | {m['closed'] * 1e6:.1f} | "
                      f"{m['closed'] / m['bare']:.2f}{flag} | {m['load']:.1f} |"
                      + (f" {m['bare_mu'] * 1e6:.1f} | {m['plant_fmu'] * 1e6:.1f} | {m['fmu_c'] * 1e6:.1f} |"
                         if extra else ""))


if __name__ == "__main__":
    main()
