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
envelope's 12 m random field, renewing the side of the contact pairs with fewer shapes against all the terrain's,
and natively through DART's engine (the default, :class:`quadturn.plant.native.Renewal`) against new collision
objects (the frames out of the group and back in, the renewal before it). ``--new-objects`` makes every plant of
the run renew with new collision objects (with ``--robot``: the rows to compare with a run without it).

``--fields`` instead runs ``flat_turn`` closed loop (controller FMU, native plant) on random fields of side 6, 12,
24, 48 and 100 m (1 box per m², bumps up to 2 cm, seed 0: 36 to 10 000 boxes) with every detector (``--detector``)
and each contact solver (``--solver``), each cell in a fresh process (:func:`field_cell`) with ``robot.crop: on``
and ``off``. It prints a Markdown table of the real-time factor (simulated s per process CPU s: the median over
the loop's stretches of 50 steps between progress reports, so that neither the set-up nor a burst of load on a
shared machine counts; the best of up to :data:`REPEATS` runs), each field's ratio to the 6 m field's, the
largest difference of the final positions and velocities between the cropped and the uncropped run (0: bit for
bit), the plant's build on that field cropped and uncropped (process CPU s drawing the boxes and building the
plant, wall s, the resident memory it adds) and the load average. A run is stopped after ``--cap`` s of CPU
("stopped after"), and a cell's process killed after 3 cap + 30 s of wall time or at 4 GB. ``--build`` prints
only the build columns of the default crop, per detector and field. ``--fields --rounds K`` prints only the
cropped runs' ratios to the 6 m field with the fields interleaved K times in one process (:func:`bench_rounds`):
the figure for the issue's 1.1x goal on a machine whose speed drifts.

``--robot NAME`` (repeatable: a robot name or a URDF file; ``all``: the default robot and every example-robot-data
robot, in one run) instead times each robot standing on flat ground with the default detector, every collision shape
and body of its file against ``collision="feet_and_trunk"`` and ``"primitives"`` (which also merge the welded
bodies: :func:`quadturn.plant.plant.merge_welded`), and prints a Markdown table of the plant step in µs, the plant's
real-time factor on one core (1 ms / step time), the robot's collision shapes and the bodies DART steps, with the
load average before and after; its PD gains are scaled from the default robot's like the controller's
(:data:`quadturn.controller.variables.SCALING`). ``--robot NAME --solver`` chooses the contact solver (``both``, the
default: a row per solver); an NSGS row also gives the robot's joints with a Coulomb friction and NSGS's sweeps per
solve (the share stopped unconverged at its cap, the share failed over to Dantzig): the measure of issue 27's go1;
``--sweeps K`` (repeatable) adds an NSGS row with DART's cap on its sweeps set to K (quadturn's: 100);
``--joint-friction MODE`` (repeatable) a row per ``robot.joint_friction`` (default ``file``) and ``--collision
OPTION`` (repeatable) only those columns; ``--keep-visual`` a row more per row with the plant's skeleton keeping its
shape nodes that do not collide (what the plant did before :func:`quadturn.plant.plant.drop_visual`: the measure of
issue 27's go1 gap; the shape nodes column counts every shape node). Every plant of the run is settled first and their
chunks are timed in turn, round after round, so that the rows of one run (HUNTER's and go1's) compare.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from pathlib import Path
from unittest import mock

import numpy as np

from quadturn import native
from quadturn.plant import DETECTORS, Plant, TerrainSpec
from quadturn.plant import native as plant_native
from quadturn.plant.plant import COLLISION, JOINT_FRICTION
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


def bench_robots(names: list[str], steps: int, repeats: int, solvers: tuple[str, ...] = ("nsgs",),
                 caps: tuple[int, ...] = (), frictions: tuple[str, ...] = ("file",),
                 options: tuple[str, ...] = COLLISION, keep_visual: bool = False) -> None:
    """Plant step (µs) and real-time factor per robot, contact solver, joint friction and collision option, as one
    Markdown table (``all``: the default robot and every example-robot-data robot; a robot quadturn refuses gets its
    reason), with the robot's joints that have a Coulomb friction in DART, NSGS's sweeps per solve in the timed steps
    of the last collision option's plant (DART's ``NsgsFrictionSolver`` statistics: the mean, the share of solves
    stopped at its cap of ``maxSweeps`` unconverged and of those that failed over to Dantzig) and the load average
    before and after (the figures are comparable within one run only). Every plant is built and settled first, then
    their chunks are timed in turn, ``repeats`` rounds over every plant of every robot, so that a change of the
    machine's speed hits every cell alike. ``caps``: NSGS rows with these caps on its sweeps as well (DART's
    ``NsgsFrictionSolver.Options.maxSweeps``, 100 as quadturn sets it up), set after the settling. ``frictions``:
    a row per ``joint_friction`` (:data:`quadturn.plant.plant.JOINT_FRICTION`). ``keep_visual``: each row once more
    with the plants built keeping every shape node (:func:`quadturn.plant.plant.drop_visual` made a no-op)."""
    global KP, KD
    from quadturn import models
    from quadturn.controller import params
    from quadturn.plant import plant as plant_module
    from quadturn.robot import RobotError

    if "all" in names:
        names = [n for n in names if n != "all"] + [n for n in models.names() if n not in names]
    kp0, kd0 = KP, KD
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    rows: list[tuple[str, str, list[dict]]] = []
    for name in names:
        try:
            robot = models.resolve(name)
        except RobotError as e:
            rows.append((name, f"cannot run: {Path(e.file).name}: {e.message}", []))
            continue
        gains = params.defaults(robot)
        KP, KD = gains["kp"][0], gains["kd"][0]
        for solver, cap in [(s, None) for s in solvers] + [("nsgs", c) for c in caps]:
            for friction, keep in [(f, k) for f in frictions for k in ((False, True) if keep_visual else (False,))]:
                cells = []
                for collision in options:
                    with mock.patch.object(plant_module, "drop_visual", lambda s: 0) if keep \
                            else contextlib.nullcontext():
                        p, q0 = _settled("dart", TerrainSpec.flat(contact_solver=solver), robot=robot,
                                         collision=collision, joint_friction=friction)
                    lcp = p.world.getConstraintSolver().getBoxedLcpSolver()
                    if cap is not None:
                        o = lcp.getOptions()
                        o.maxSweeps = cap
                        lcp.setOptions(o)
                    cells.append({"plant": p, "q0": q0, "gains": (KP, KD), "lcp": lcp, "us": [],
                                  "before": lcp.getStats() if solver == "nsgs" else None})
                label = (solver if cap is None else f"nsgs, cap {cap}") + f" | {friction}" + (
                    ", shapes kept" if keep else "")
                rows.append((name, label, cells))
    for _ in range(repeats):
        for _, _, cells in rows:
            for c in cells:
                KP, KD = c["gains"]
                c["us"].append(bench_plant(c["plant"], c["q0"], steps))
    print("| robot | solver | joint_friction | " + " | ".join(f"`{c}` µs (RTF)" for c in options)
          + " | friction joints | NSGS sweeps / solve (at cap, to Dantzig) | collision shapes | shape nodes | bodies |")
    print("| --- | --- | --- | " + " | ".join("---:" for _ in options) + " | ---: | ---: | ---: | ---: | ---: |")
    for name, label, cells in rows:
        if not cells:
            print(f"| {name} | {label} | | " + " | " * len(options) + " | | | |")
            continue
        last = cells[-1]
        sweeps = _sweeps(last["before"], last["lcp"].getStats()) if last["before"] is not None else ""
        skel = last["plant"].skeleton
        friction = sum(skel.getDof(i).getCoulombFriction() != 0.0 for i in range(skel.getNumDofs()))
        shapes = [str(sum(sn.hasCollisionAspect() for i in range(c["plant"].skeleton.getNumBodyNodes())
                          for sn in c["plant"].skeleton.getBodyNode(i).getShapeNodes())) for c in cells]
        nodes = [str(sum(c["plant"].skeleton.getBodyNode(i).getNumShapeNodes()
                         for i in range(c["plant"].skeleton.getNumBodyNodes()))) for c in cells]
        print(f"| {name} | {label} | " + " | ".join(f"{min(c['us']):.1f} ({1000.0 / min(c['us']):.1f}×)"
                                                   for c in cells)
              + f" | {friction} | {sweeps or '-'} | {' / '.join(shapes)} | {' / '.join(nodes)} | "
              f"{' / '.join(str(c['plant'].bodies) for c in cells)} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    KP, KD = kp0, kd0


def _sweeps(before, after) -> str:
    """NSGS's sweeps per solve between two of its statistics, with the shares stopped at the cap and failed over."""
    n = after.numSolves - before.numSolves
    if not n:
        return ""
    cap = (after.numAcceptedAtCap - before.numAcceptedAtCap) / n
    failed = (after.numFailed - before.numFailed) / n
    return f"{(after.numIterations - before.numIterations) / n:.1f} ({cap:.0%}, {failed:.0%})"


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


class _NewObjects:
    """Within it, plants renew with new collision objects (:class:`quadturn.plant.native.Renewal` refused)."""

    def __enter__(self):
        self._renewal = plant_native.Renewal

        def refuse(plant):
            raise native.NativeUnavailable("--new-objects")

        plant_native.Renewal = refuse

    def __exit__(self, *exc):
        plant_native.Renewal = self._renewal


def bench_renewal(steps: int, repeats: int) -> None:
    """Plant step (µs, standing) with NSGS per terrain: every shape frame of the side with fewer renewed each step
    (the plant's choice, :meth:`~quadturn.plant.Plant._cold_start`), against the terrain's all renewed (the
    Python backend for both), natively through DART's engine (the default) and with new collision objects, and
    Dantzig's step for scale."""
    print(f"{'terrain':12} {'shapes':>6} {'dantzig':>8} {'nsgs: fewer':>11} {'all terrain':>11} {'native fewer':>12}"
          f" {'new objects':>11}")
    for tname, spec in RENEWAL_TERRAINS.items():
        row = []
        for solver, backend, side in (("dantzig", False, None), ("nsgs", False, "fewer"), ("nsgs", False, "terrain"),
                                      ("nsgs", True, "fewer"), ("nsgs", True, "new objects")):
            if side == "new objects":
                with _NewObjects():
                    p, q0 = _settled("dart", TerrainSpec.from_dict({**spec, "contact_solver": solver}), native=True)
            else:
                p, q0 = _settled("dart", TerrainSpec.from_dict({**spec, "contact_solver": solver}), native=backend)
            ground = p.terrain.skeleton
            frames = [sn for b in range(ground.getNumBodyNodes())
                      for sn in ground.getBodyNode(b).getShapeNodes() if sn.hasCollisionAspect()]
            if side == "terrain":
                p._lcp_frames = frames
                p._renewal = plant_native.Renewal(p)
            row.append(min(bench_plant(p, q0, steps) for _ in range(repeats)))
        cells = " ".join(f"{us:{w}.1f}" for us, w in zip(row, (8, 11, 11, 12, 11), strict=True))
        print(f"{tname:12} {len(frames):6d} {cells}")


FIELDS = (6, 12, 24, 48, 100)
"""Sides (m) of the random fields ``--fields`` times."""

_CELL = """
import json, sys, time
import numpy as np
from quadturn import scenario
from quadturn.master import execution
from quadturn.plant import Plant, TerrainSpec
Plant()  # the native library loaded and the robot built once: what follows is the field's own cost
def rss():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * 4096
file, side, det, solver, crop = sys.argv[1], float(sys.argv[2]), *sys.argv[3:6]
seconds, cap, REPEATS, BUDGET = float(sys.argv[6]), float(sys.argv[7]), int(sys.argv[8]), float(sys.argv[9])
ground = max(40, side + 4)
r0, c0, w0 = rss(), time.process_time(), time.perf_counter()
spec = TerrainSpec.random(extent=side / 2, ground_size=ground, contact_solver=solver)
p = Plant(spec, detector=det, crop=crop == 'on')
c1, w1 = time.process_time(), time.perf_counter()
print(json.dumps({'build': c1 - c0, 'wall': w1 - w0, 'mb': (rss() - r0) / 1e6, 'boxes': len(spec.boxes())}), flush=True)
del p
sets = [f'duration={seconds}', 'terrain.kind=random', f'terrain.extent={side / 2:g}', 'terrain.max_height=0.02',
        f'terrain.ground_size={ground:g}', f'robot.detector={det}', f'terrain.contact_solver={solver}',
        f'robot.crop={crop}']
out, spent = {}, 0.0
for k in range(REPEATS):  # the same run again while it is cheap: the least disturbed one counts
    ex = execution.Execution(scenario.load(file, sets))
    marks = []
    start = time.process_time()
    ex.run(progress=lambda t: marks.append((t, time.process_time())), progress_every=0.05,
           stop=lambda: time.process_time() - start > cap)
    rates = [(t1 - t0) / (c1 - c0) for (t0, c0), (t1, c1) in zip(marks[:-1], marks[1:]) if c1 > c0]
    rtf = float(np.median(rates)) if rates else None
    spent += time.process_time() - start
    sk = ex.plant.skeleton
    if not out or (rtf or 0) > (out['rtf'] or 0):
        out = {'rtf': rtf, 'sim': ex.plant.time, 'runs': k + 1,
               'end': np.concatenate([sk.getPositions(), sk.getVelocities()]).tolist()}
    out['runs'] = k + 1
    if ex.plant.time < seconds - 1e-9 or spent > BUDGET:
        break
print(json.dumps(out), flush=True)
"""
REPEATS, BUDGET = 3, 3.0
"""``--fields``: a cell's run is repeated up to REPEATS times while the runs have taken less than BUDGET s of CPU
(the cropped ones and the small fields: a load burst on the shared machine can outlast a whole 0.2 s run); the
highest real-time factor of them counts, as the other benchmarks take the least disturbed chunk."""


def field_cell(side: int, det: str, solver: str, crop: str, seconds: float, cap: float) -> dict:
    """One cell of ``--fields`` in a fresh process: the plant's build on the random field of ``side`` (process CPU
    s drawing the boxes and building the plant, its wall s, the resident memory it adds, after a flat plant), then
    ``flat_turn`` on it for ``seconds`` with ``robot.crop: crop`` (repeated: :data:`REPEATS`), stopped after
    ``cap`` s of CPU (``stopped``), or the process killed after ``3 cap + 30`` s of wall time (a build that does
    not end: ``failed``). ``rtf``: the median real-time factor over the loop's 50-step stretches (simulated s per
    process CPU s); ``end``: the final positions and velocities."""
    import json
    import resource
    import subprocess
    import sys

    def limit() -> None:  # a build that runs away (Bullet's, uncropped, on 10 000 boxes) stops at 4 GB
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    args = [sys.executable, "-c", _CELL, str(ROOT / "scenarios" / "flat_turn.yaml"), str(side), det, solver, crop,
            str(seconds), str(cap), str(REPEATS), str(BUDGET)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, preexec_fn=limit)
    wall = 3 * cap + 30
    try:
        out, _ = proc.communicate(timeout=wall)
        failed = f"failed (exit {proc.returncode}, 4 GB limit)" if proc.returncode else ""
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        failed = f"stopped after {wall:.0f} s"
    except BaseException:  # interrupted: the cell's process goes too
        proc.kill()
        raise
    cell: dict = {"failed": failed}
    for line in out.splitlines():
        cell.update(json.loads(line))
    cell["stopped"] = "sim" in cell and cell["sim"] < seconds - 1e-9
    return cell


_ROUNDS = """
import json, sys, time
import numpy as np
from quadturn import scenario
from quadturn.master import execution
file, det, solver, seconds, rounds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), int(sys.argv[5])
sides = [int(x) for x in sys.argv[6:]]
def sets(side):
    return [f'duration={seconds}', 'terrain.kind=random', f'terrain.extent={side / 2:g}', 'terrain.max_height=0.02',
            f'terrain.ground_size={max(40, side + 4):g}', f'robot.detector={det}',
            f'terrain.contact_solver={solver}', 'robot.crop=on']
loaded = {side: scenario.load(file, sets(side)) for side in sides}
out = {side: [] for side in sides}
for _ in range(rounds):
    for side in sides:
        ex = execution.Execution(loaded[side])
        marks = []
        ex.run(progress=lambda t: marks.append((t, time.process_time())), progress_every=0.05)
        rates = [(t1 - t0) / (c1 - c0) for (t0, c0), (t1, c1) in zip(marks[:-1], marks[1:]) if c1 > c0]
        out[side].append(float(np.median(rates)))
print(json.dumps(out), flush=True)
"""


def bench_rounds(seconds: float, solvers: list[str], detectors: list[str], rounds: int) -> None:
    """``--rounds K``: the cropped closed loop's real-time factor per field as a ratio to the 6 m field's, the
    fields interleaved (6, 12, 24, 48, 100 m, then again, K times, in one process per detector and solver), so that
    a change of the machine's speed hits every field alike; per field the median, min and max over the rounds of
    its rate over the same round's 6 m rate."""
    import json
    import subprocess
    import sys

    print(f"load average before: {os.getloadavg()[0]:.1f}; {seconds:g} s runs, {rounds} interleaved rounds, cropped")
    print("| solver | detector | 6 m RTF (median) | " + " | ".join(f"{s} m / 6 m" for s in FIELDS[1:]) + " | load |")
    print("| --- | --- | ---: | " + " | ".join("---:" for _ in FIELDS[1:]) + " | ---: |")
    for solver in solvers:
        for det in detectors:
            res = subprocess.run([sys.executable, "-c", _ROUNDS, str(ROOT / "scenarios" / "flat_turn.yaml"), det,
                                  solver, str(seconds), str(rounds), *map(str, FIELDS)],
                                 capture_output=True, text=True, check=True)
            rtf = {int(k): np.array(v) for k, v in json.loads(res.stdout.splitlines()[-1]).items()}
            base = rtf[FIELDS[0]]
            cols = []
            for side in FIELDS[1:]:
                r = rtf[side] / base
                cols.append(f"{np.median(r):.2f} ({r.min():.2f}-{r.max():.2f})")
            print(f"| {solver} | {det} | {np.median(base):.2f} | " + " | ".join(cols)
                  + f" | {os.getloadavg()[0]:.1f} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")


def _rtf(c: dict, cap: float) -> str:
    if "rtf" not in c:
        return f"{c['failed']} ({'building' if 'build' not in c else 'running'})"
    text = "-" if c["rtf"] is None else f"{c['rtf']:.2f}"
    return text + (f" (stopped after {cap:g} s CPU, {c['sim']:.2f} s simulated)" if c["stopped"] else "")


def bench_fields(seconds: float, solvers: list[str], cap: float, detectors: list[str]) -> None:
    """The closed-loop real-time factor per field and detector, cropped (``robot.crop: on``) and not (``off``),
    each field's ratio to the 6 m field's, the largest difference of the final positions and velocities between
    the two (0: bit for bit; only where both ran the whole ``seconds``), and the cropped and uncropped builds."""
    print(f"load average before: {os.getloadavg()[0]:.1f}; {seconds:g} s runs, each stopped after {cap:g} s of CPU")
    for solver in solvers:
        print(f"\nsolver {solver}: real-time factor of flat_turn on random fields (1 box per m², 2 cm)")
        print("| detector | field | boxes | RTF cropped | / 6 m | RTF uncropped | / 6 m | end |Δ| | build CPU s "
              "cropped / uncropped | build wall s | MB | load |")
        print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
        for det in detectors:
            base: dict[str, float] = {}
            for side in FIELDS:
                c, u = (field_cell(side, det, solver, crop, seconds, cap) for crop in ("on", "off"))
                ratios = []
                for key, cell in (("c", c), ("u", u)):
                    r = cell.get("rtf")
                    if r and key not in base:
                        base[key] = r
                    ratios.append(f"{r / base[key]:.2f}" if r and key in base else "-")
                same = "-"
                if "end" in c and "end" in u and not (c["stopped"] or u["stopped"]):
                    same = f"{float(np.abs(np.subtract(c['end'], u['end'])).max()):.1e}"
                builds = " / ".join(f"{x['build']:.3f}" if "build" in x else "-" for x in (c, u))
                walls = " / ".join(f"{x['wall']:.2f}" if "build" in x else "-" for x in (c, u))
                mbs = " / ".join(f"{x['mb']:.1f}" if "build" in x else "-" for x in (c, u))
                print(f"| {det} | {side} m | {c.get('boxes', '-')} | {_rtf(c, cap)} | {ratios[0]} | {_rtf(u, cap)} | "
                      f"{ratios[1]} | {same} | {builds} | {walls} | {mbs} | {os.getloadavg()[0]:.1f} |", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.1f}")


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
    ap.add_argument("--cap", type=float, default=20.0, help="--fields: CPU seconds after which a run is stopped")
    ap.add_argument("--detector", action="append", choices=list(DETECTORS), help="--fields: only these detectors")
    ap.add_argument("--solver", choices=("dantzig", "nsgs", "both"), default="both",
                    help="--fields, --robot: contact solver")
    ap.add_argument("--sweeps", type=int, action="append", help="--robot: an NSGS row with this cap on its sweeps "
                    "too (repeatable; quadturn's: DART's 100)")
    ap.add_argument("--joint-friction", action="append", choices=JOINT_FRICTION,
                    help="--robot: a row per robot.joint_friction (repeatable; default: file)")
    ap.add_argument("--collision", action="append", choices=COLLISION,
                    help="--robot: only these robot.collision columns (repeatable; default: all three)")
    ap.add_argument("--keep-visual", action="store_true", help="--robot: each row once more with the plant keeping "
                    "its shape nodes that do not collide (as before issue 27's drop_visual)")
    ap.add_argument("--rounds", type=int, default=0, help="--fields: only the cropped runs' ratios to the 6 m "
                    "field, the fields interleaved in this many rounds")
    ap.add_argument("--build", action="store_true", help="only the terrain's build time and memory per field and "
                    "detector (--fields prints them beside the real-time factors)")
    ap.add_argument("--new-objects", action="store_true", help="every plant renews with new collision objects "
                    "(NSGS's renewal before DART's engine did it)")
    a = ap.parse_args()
    if a.new_objects:
        _NewObjects().__enter__()
    if a.build:
        bench_build(list(DETECTORS))
        return
    if a.fields and a.rounds:
        bench_rounds(a.seconds, ["dantzig", "nsgs"] if a.solver == "both" else [a.solver],
                     a.detector or list(DETECTORS), a.rounds)
        return
    if a.fields:
        bench_fields(a.seconds, ["dantzig", "nsgs"] if a.solver == "both" else [a.solver], a.cap,
                     a.detector or list(DETECTORS))
        return
    if a.renewal:
        bench_renewal(a.steps, a.repeats)
        return
    if a.robot:
        bench_robots(a.robot, a.steps, a.repeats, ("dantzig", "nsgs") if a.solver == "both" else (a.solver,),
                     tuple(a.sweeps or ()), tuple(a.joint_friction or ("file",)), tuple(a.collision or COLLISION),
                     a.keep_visual)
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
