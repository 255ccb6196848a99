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

``--robot NAME`` (repeatable: a robot name or a URDF file) instead times each robot standing on flat ground with the
default detector, every collision shape and body of its file against ``collision="feet_and_trunk"`` and
``"primitives"`` (which also merge the welded bodies: :func:`quadturn.plant.plant.merge_welded`), and prints the
plant step in µs, the plant's real-time factor on one core (1 ms / step time), the robot's collision shapes and the
bodies DART steps; its PD gains are scaled from the default robot's like the controller's
(:data:`quadturn.controller.variables.SCALING`).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from quadturn.plant import DETECTORS, Plant, TerrainSpec
from quadturn.plant.sensors import rpy_from_rotvec, rpy_rates

KP, KD = 300.0, 5.0


def _settled(det: str, terrain: TerrainSpec, dt: float = 0.001, **kw) -> tuple[Plant, np.ndarray]:
    p = Plant(terrain=terrain, detector=det, time_step=dt, **kw)
    q0 = p.read("q").copy()
    for _ in range(int(0.5 / dt)):
        p.set_input("tau", KP * (q0 - p.read("q")) - KD * p.read("dq"))
        p.step()
    return p, q0


def bench_robots(names: list[str], steps: int, repeats: int) -> None:
    """Plant step (µs) and real-time factor per robot, with every collision shape and with the feet and trunk's."""
    global KP, KD
    from quadturn import models
    from quadturn.controller import params

    kp0, kd0 = KP, KD
    print(f"{'robot':10} {'collision':15} {'plant µs':>9} {'RTF':>6} {'shapes':>6} {'bodies':>6}")
    for name in names:
        robot = models.resolve(name)
        gains = params.defaults(robot)
        KP, KD = gains["kp"][0], gains["kd"][0]
        for collision in ("all", "feet_and_trunk", "primitives"):
            p, q0 = _settled("dart", TerrainSpec.flat(), robot=robot, collision=collision)
            us = min(bench_plant(p, q0, steps) for _ in range(repeats))
            n = sum(sn.hasCollisionAspect() for i in range(p.skeleton.getNumBodyNodes())
                    for sn in p.skeleton.getBodyNode(i).getShapeNodes())
            print(f"{name:10} {collision:15} {us:9.1f} {1000.0 / us:6.1f} {n:6d} {p.bodies:6d}")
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000, help="steps per chunk")
    ap.add_argument("--repeats", type=int, default=10, help="interleaved chunks")
    ap.add_argument("--robot", action="append", help="time this robot (a name or a URDF file) instead")
    ap.add_argument("--renewal", action="store_true", help="time NSGS's per-step renewal per terrain instead")
    a = ap.parse_args()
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
