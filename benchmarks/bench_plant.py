"""Cost of the DART plant per step: bare ``world.step()`` per collision detector and terrain, and the full loop.

Run: ``.venv/bin/python benchmarks/bench_plant.py [--steps N] [--repeats R]``. For every detector and terrain it
holds the standing crouch with a joint PD computed in numpy (the stand-in for the controller) and reports, in µs
per step, the minimum over R interleaved chunks of N steps (bare and plant alternate, so load from other processes on
a shared machine hits both alike; the minimum is the least disturbed chunk). Times are process CPU time
(``time.process_time``), which waiting for a busy CPU does not inflate:

* ``bare``:   ``skel.setForces`` + ``world.step()`` only (what DART itself costs; the PD is timed alone and removed),
* ``plant``:  ``plant.set_input("tau", ...)`` + ``plant.step()`` (step includes the sensor refresh and status),
* ``ratio``:  plant / bare, and a breakdown of the refresh (positions/velocities, attitude, feet, contacts).

Also compares time steps (0.5, 1, 2 ms) for the chosen detector: penetration and force error while standing.

``--renewal`` instead times the NSGS plant step standing on flat ground, the paper terrain and the turning
envelope's 12 m random field, renewing the side of the contact pairs with fewer shapes against all the terrain's.

``--fields`` instead runs ``flat_turn`` closed loop (controller FMU, native plant) on random fields of side 6, 12,
24, 48 and 100 m (1 box per m², bumps up to 2 cm, seed 0: 36 to 10 000 boxes) with every detector and each contact
solver (``--solver``), and prints the real-time factor (simulated s per process CPU s: the median over the loop's
stretches of 50 steps between progress reports, so that neither the set-up nor a burst of load on a shared machine
counts) with the cropped collision
set (the default, :meth:`~quadturn.plant.Plant._setup_crop`) and without it (``crop=False``: every box in the
collision group; shorter runs on the larger fields, where it is slow), each field's ratio to the 6 m field's, and
whether the two runs ended in the same state bit for bit (positions, velocities and outputs), and the plant's build
on that field in a fresh process (:func:`build_cost`: process CPU s drawing the boxes and building the plant, wall
s, the resident memory it adds). ``--build`` prints only the build columns, per detector and field.

``--robot NAME`` (repeatable: a robot name or a URDF file; ``all``: the default robot and every example-robot-data
robot, in one run) instead times each robot standing on flat ground with the default detector, every collision shape
and body of its file against ``collision="feet_and_trunk"`` and ``"primitives"`` (which also merge the welded
bodies: :func:`quadturn.plant.plant.merge_welded`), and prints a Markdown table of the plant step in µs, the plant's
real-time factor on one core (1 ms / step time), the robot's collision shapes and the bodies DART steps, with the
load average before and after; its PD gains are scaled from the default robot's like the controller's
(:data:`quadturn.controller.variables.SCALING`).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from quadturn.plant import DETECTORS, Plant, TerrainSpec
from quadturn.plant.sensors import rpy_from_rotvec, rpy_rates

KP, KD = 300.0, 5.0
ROOT = Path(__file__).resolve().parents[1]


def _settled(det: str, terrain: TerrainSpec, dt: float = 0.001, **kw) -> tuple[Plant, np.ndarray]:
    p = Plant(terrain=terrain, detector=det, time_step=dt, **kw)
    q0 = p.read("q").copy()
    for _ in range(int(0.5 / dt)):
        p.set_input("tau", KP * (q0 - p.read("q")) - KD * p.read("dq"))
        p.step()
    return p, q0


def bench_robots(names: list[str], steps: int, repeats: int) -> None:
    """Plant step (µs) and real-time factor per robot and collision option, as one Markdown table (``all``: the
    default robot and every example-robot-data robot; a robot quadturn refuses gets its reason), with the load
    average before and after (the figures are comparable within one run only)."""
    global KP, KD
    from quadturn import models
    from quadturn.controller import params
    from quadturn.robot import RobotError

    if "all" in names:
        names = [n for n in names if n != "all"] + [n for n in models.names() if n not in names]
    kp0, kd0 = KP, KD
    options = ("all", "feet_and_trunk", "primitives")
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    print("| robot | " + " | ".join(f"`{c}` µs (RTF)" for c in options) + " | collision shapes | bodies |")
    print("| --- | " + " | ".join("---:" for _ in options) + " | ---: | ---: |")
    for name in names:
        try:
            robot = models.resolve(name)
        except RobotError as e:
            print(f"| {name} | cannot run: {Path(e.file).name}: {e.message} | | | | |", flush=True)
            continue
        gains = params.defaults(robot)
        KP, KD = gains["kp"][0], gains["kd"][0]
        cells, shapes, bodies = [], [], []
        for collision in options:
            p, q0 = _settled("dart", TerrainSpec.flat(), robot=robot, collision=collision)
            us = min(bench_plant(p, q0, steps) for _ in range(repeats))
            cells.append(f"{us:.1f} ({1000.0 / us:.1f}×)")
            shapes.append(str(sum(sn.hasCollisionAspect() for i in range(p.skeleton.getNumBodyNodes())
                                  for sn in p.skeleton.getBodyNode(i).getShapeNodes())))
            bodies.append(str(p.bodies))
        print(f"| {name} | " + " | ".join(cells) + f" | {' / '.join(shapes)} | {' / '.join(bodies)} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    KP, KD = kp0, kd0


def bench_bare(p: Plant, q0: np.ndarray, n: int) -> float:
    skel, world, idx = p.skeleton, p.world, p._idx
    f = np.zeros(18)
    s = p.save_state()
    t = time.process_time()
    for _ in range(n):
        pos = skel.getPositions()
        vel = skel.getVelocities()
        f[idx] = KP * (q0 - pos[idx]) - KD * vel[idx]
        skel.setForces(f)
        world.step()
    dt = time.process_time() - t
    # time the controller stand-in alone and remove it, so 'bare' is DART only
    t = time.process_time()
    for _ in range(n):
        pos = skel.getPositions()
        vel = skel.getVelocities()
        f[idx] = KP * (q0 - pos[idx]) - KD * vel[idx]
        skel.setForces(f)
    dt -= time.process_time() - t
    p.restore_state(s)
    return dt / n * 1e6


def bench_plant(p: Plant, q0: np.ndarray, n: int) -> float:
    q, dq = p.read("q"), p.read("dq")
    tau = np.zeros(12)
    s = p.save_state()
    t = time.process_time()
    for _ in range(n):
        np.subtract(q0, q, out=tau)
        tau *= KP
        tau -= KD * dq
        p.set_input("tau", tau)
        p.step()
    dt = time.process_time() - t
    t = time.process_time()
    for _ in range(n):
        np.subtract(q0, q, out=tau)
        tau *= KP
        tau -= KD * dq
    dt -= time.process_time() - t
    p.restore_state(s)
    return dt / n * 1e6


def bench_parts(p: Plant, n: int) -> dict[str, float]:
    skel = p.skeleton
    tau = np.zeros(12)
    parts = {
        "set_input": lambda: p.set_input("tau", tau),
        "get_pos_vel": lambda: (skel.getPositions().tolist(), skel.getVelocities().tolist()),
        "rpy+rates": lambda: rpy_rates(*rpy_from_rotvec(0.01, 0.02, 0.3)[1:], 0.1, 0.2, 0.3),
        "foot_pos(4 getCOM)": lambda: [f.getCOM() for f in p._feet],
        "contacts": p._contacts,
        "refresh(total)": p._refresh,
    }
    out = {}
    for name, fn in parts.items():
        t = time.process_time()
        for _ in range(n):
            fn()
        out[name] = (time.process_time() - t) / n * 1e6
    return out


def standing_quality(det: str, dt: float) -> tuple[float, float, float]:
    """Max penetration (mm), |sum f_n / (m g) - 1| (%) over 1-2 s, and µs per bare step, standing at dt."""
    p, q0 = _settled(det, TerrainSpec.flat(), dt)
    pen, err = 0.0, 0.0
    r = p.robot.foot_radius
    for _ in range(int(1.0 / dt)):
        p.set_input("tau", KP * (q0 - p.read("q")) - KD * p.read("dq"))
        p.step()
        pen = max(pen, r - float(p.read("foot_pos")[2::3].min()))
        err = max(err, abs(p.read("f_n").sum() / (p.mass * 9.81) - 1))
    us = bench_bare(p, q0, 2000)
    return pen * 1e3, err * 100, us


RENEWAL_TERRAINS = {
    "flat": {"kind": "flat"},
    "paper": {"kind": "paper"},
    "random 12 m": {"kind": "random", "extent": 6, "density": 1.0, "max_height": 0.03, "seed": 0},
}
"""The NSGS renewal's terrains: flat ground, the paper's and the turning envelope's 12 m random field."""


def bench_renewal(steps: int, repeats: int) -> None:
    """Plant step (µs, standing) with NSGS per terrain: every shape frame of the side with fewer renewed each step
    (the plant's choice, :meth:`~quadturn.plant.Plant._cold_start`), against the terrain's all renewed (the
    Python backend for both, the renewal being the same DART calls on either), and Dantzig's step for scale."""
    print(f"{'terrain':12} {'shapes':>6} {'dantzig':>8} {'nsgs: fewer':>11} {'all terrain':>11} {'native fewer':>12}")
    for tname, spec in RENEWAL_TERRAINS.items():
        row = []
        for solver, native, side in (("dantzig", False, None), ("nsgs", False, "fewer"),
                                     ("nsgs", False, "terrain"), ("nsgs", True, "fewer")):
            p, q0 = _settled("dart", TerrainSpec.from_dict({**spec, "contact_solver": solver}), native=native)
            ground = p.terrain.skeleton
            frames = [sn for b in range(ground.getNumBodyNodes())
                      for sn in ground.getBodyNode(b).getShapeNodes() if sn.hasCollisionAspect()]
            if side == "terrain":
                p._lcp_frames = frames
            row.append(min(bench_plant(p, q0, steps) for _ in range(repeats)))
        cells = " ".join(f"{us:{w}.1f}" for us, w in zip(row, (8, 11, 11, 12), strict=True))
        print(f"{tname:12} {len(frames):6d} {cells}")


FIELDS = (6, 12, 24, 48, 100)
"""Sides (m) of the random fields ``--fields`` times."""
UNCROPPED_SECONDS = {48: 1.0, 100: 0.3}
"""Shorter uncropped runs on the large fields (s of simulated time; the others run ``--seconds``)."""


def _field(side: int, det: str, solver: str, seconds: float, crop: bool) -> tuple[float, np.ndarray]:
    """Real-time factor of ``flat_turn`` on the random field of ``side`` and the run's final state."""
    import functools

    import quadturn.plant
    from quadturn import scenario
    from quadturn.master import execution

    sets = [f"duration={seconds}", "terrain.kind=random", f"terrain.extent={side / 2:g}", "terrain.max_height=0.02",
            f"terrain.ground_size={max(40, side + 4)}", f"robot.detector={det}", f"terrain.contact_solver={solver}"]
    if solver == "nsgs":
        sets.append("terrain.friction_static=0.9")
    sc = scenario.load(str(ROOT / "scenarios" / "flat_turn.yaml"), sets)
    quadturn.plant.Plant = functools.partial(Plant, crop=crop)  # what Execution imports
    try:
        ex = execution.Execution(sc)
    finally:
        quadturn.plant.Plant = Plant
    marks: list[tuple[float, float]] = []
    ex.run(progress=lambda t: marks.append((t, time.process_time())), progress_every=0.05)
    rates = [(t1 - t0) / (c1 - c0) for (t0, c0), (t1, c1) in zip(marks[:-1], marks[1:], strict=True) if c1 > c0]
    p = ex.plant
    return float(np.median(rates)), np.concatenate([p.skeleton.getPositions(), p.skeleton.getVelocities(), p.outputs])


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def bench_fields(seconds: float, solvers: list[str]) -> None:
    """The closed-loop real-time factor per field and detector, cropped and not; build time and memory."""
    for solver in solvers:
        print(f"\nsolver {solver}: real-time factor of flat_turn (cropped: {seconds:g} s runs; uncropped: "
              f"{seconds:g} s, {', '.join(f'{v:g} s on {k} m' for k, v in UNCROPPED_SECONDS.items())})")
        print(f"{'detector':8} {'field':>6} {'boxes':>6} {'cropped':>8} {'/ 6 m':>6} {'uncropped':>9} {'/ 6 m':>6}"
              f" {'same end':>8} {'build CPU s':>11} {'build wall s':>12} {'MB':>6}")
        for det in DETECTORS:
            base = {}
            for side in FIELDS:
                n = len(TerrainSpec.random(extent=side / 2, ground_size=max(40, side + 4)).boxes())
                rtf, end = _field(side, det, solver, seconds, True)
                d = UNCROPPED_SECONDS.get(side, seconds)
                full, end_full = _field(side, det, solver, d, False)
                if d != seconds:  # the cropped run again, as long as the uncropped one
                    end = _field(side, det, solver, d, True)[1]
                same = "yes" if np.array_equal(end, end_full) else "NO"
                base.setdefault("c", rtf)
                base.setdefault("u", full)
                c = build_cost(side, det)
                print(f"{det:8} {side:4d} m {n:6d} {rtf:8.1f} {rtf / base['c']:6.2f} {full:9.2f}"
                      f" {full / base['u']:6.2f} {same:>8} {c['draw'] + c['plant']:11.3f} {c['wall']:12.3f}"
                      f" {c['mb']:6.1f}", flush=True)


_BUILD = """
import json, sys, time
from quadturn.plant import Plant, TerrainSpec
Plant()  # the native library loaded and the robot built once: what follows is the field's own cost
def rss():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * 4096
side, det = float(sys.argv[1]), sys.argv[2]
r0, c0, w0 = rss(), time.process_time(), time.perf_counter()
spec = TerrainSpec.random(extent=side / 2, ground_size=max(40, side + 4))
c1 = time.process_time()
p = Plant(spec, detector=det)
c2, w2 = time.process_time(), time.perf_counter()
print(json.dumps({"draw": c1 - c0, "plant": c2 - c1, "wall": w2 - w0, "mb": (rss() - r0) / 1e6,
                  "boxes": len(spec.boxes()), "built": p.terrain.built}))
"""


def build_cost(side: int, det: str) -> dict:
    """A fresh process's cost of one Plant on the random field of ``side`` with ``det``, after a flat plant: process
    CPU s drawing the boxes (``draw``) and building the plant (``plant``), wall s of both, the resident memory they
    add (MB), the boxes and how many of them have a DART shape (``built``)."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _BUILD, str(side), det], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.splitlines()[-1])


def bench_build(detectors: list[str]) -> None:
    """The terrain's build time and memory per field and detector (:func:`build_cost`), as a Markdown table."""
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    print("| detector | field | boxes | DART shapes built | draw CPU s | plant CPU s | draw + plant wall s | MB |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for det in detectors:
        for side in FIELDS:
            c = build_cost(side, det)
            print(f"| {det} | {side} m | {c['boxes']} | {c['built']} | {c['draw']:.3f} | {c['plant']:.3f} | "
                  f"{c['wall']:.3f} | {c['mb']:.1f} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000, help="steps per chunk")
    ap.add_argument("--repeats", type=int, default=10, help="interleaved chunks")
    ap.add_argument("--robot", action="append", help="time this robot (a name or a URDF file; all: the default "
                    "robot and every example-robot-data robot) instead")
    ap.add_argument("--renewal", action="store_true", help="time NSGS's per-step renewal per terrain instead")
    ap.add_argument("--fields", action="store_true", help="time the closed loop on random fields of 6-100 m instead")
    ap.add_argument("--seconds", type=float, default=3.0, help="--fields: simulated seconds per run")
    ap.add_argument("--solver", choices=("dantzig", "nsgs", "both"), default="both", help="--fields: contact solver")
    ap.add_argument("--build", action="store_true", help="only the terrain's build time and memory per field and "
                    "detector (--fields prints them beside the real-time factors)")
    a = ap.parse_args()
    if a.build:
        bench_build(list(DETECTORS))
        return
    if a.fields:
        bench_fields(a.seconds, ["dantzig", "nsgs"] if a.solver == "both" else [a.solver])
        return
    if a.renewal:
        bench_renewal(a.steps, a.repeats)
        return
    if a.robot:
        bench_robots(a.robot, a.steps, a.repeats)
        return
    terrains = {"flat": TerrainSpec.flat(), "paper": TerrainSpec.paper()}
    print(f"{'detector':8} {'terrain':6} {'bare µs':>9} {'plant µs':>9} {'ratio':>6}")
    for det in DETECTORS:
        for tname, terr in terrains.items():
            p, q0 = _settled(det, terr)
            bare, full = [], []
            for _ in range(a.repeats):
                bare.append(bench_bare(p, q0, a.steps))
                full.append(bench_plant(p, q0, a.steps))
            bare, full = min(bare), min(full)
            print(f"{det:8} {tname:6} {bare:9.1f} {full:9.1f} {full / bare:6.2f}")
    p, _ = _settled("dart", terrains["paper"])
    print("\nrefresh breakdown (dart, paper terrain, standing), µs per call:")
    runs = [bench_parts(p, a.steps) for _ in range(a.repeats)]
    for name in runs[0]:
        us = min(r[name] for r in runs)
        print(f"  {name:20} {us:6.2f}")
    print("\ntime step (dart, flat, standing 1 s after settling):")
    print(f"  {'dt ms':>6} {'max pen mm':>10} {'|Σf_n/mg-1| %':>14} {'bare µs/step':>12} {'µs per sim s':>12}")
    for dt in (0.0005, 0.001, 0.002):
        pen, err, us = standing_quality("dart", dt)
        print(f"  {dt * 1e3:6.1f} {pen:10.4f} {err:14.3f} {us:12.1f} {us / dt / 1e3:12.0f}")


if __name__ == "__main__":
    main()
