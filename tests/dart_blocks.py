"""A rigid block pushed along x on a quadturn terrain, in a bare DART world: what the friction tests measure."""

from __future__ import annotations

import dartpy as dart
import numpy as np

from quadturn.plant.contact import ContactParameters, set_contact_parameters
from quadturn.plant.terrain import Terrain, TerrainSpec


def push_block(shapes: list[tuple[object, tuple[float, float, float]]], mass: float, z0: float, push: float,
               steps: int, terrain: TerrainSpec | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Push one free body (``shapes``: (DART shape, offset in the body frame), each with friction 1.0, so the
    terrain's coefficient decides) with ``push`` m g along x for ``steps`` 1 ms steps, starting at height ``z0``.
    Returns the body's generalized velocities and the sum of the last step's contact forces (world frame). A bare
    world has neither the plant's NSGS nor its static/dynamic switch: Dantzig, and ``terrain``'s shapes hold its
    static coefficient if it has one (default: one coefficient, 0.6)."""
    set_contact_parameters(ContactParameters.from_spring_damper())
    w = dart.simulation.World()
    w.setTimeStep(1e-3)
    opts = w.getDeactivationOptions()
    opts.mEnabled = False
    w.setDeactivationOptions(opts)
    w.addSkeleton(Terrain(terrain or TerrainSpec.flat(friction_static=None)).skeleton)
    s = dart.dynamics.Skeleton("block")
    _, b = s.createFreeJointAndBodyNodePair()
    for shape, offset in shapes:
        sn = b.createShapeNode(shape)
        T = dart.math.Isometry3()
        T.set_translation(np.array(offset))
        sn.setRelativeTransform(T)
        sn.createCollisionAspect()
        sn.createDynamicsAspect().setFrictionCoeff(1.0)
    b.setMass(mass)
    w.addSkeleton(s)
    w.getConstraintSolver().setCollisionDetector(dart.collision.DARTCollisionDetector())
    q = s.getPositions()
    q[5] = z0
    s.setPositions(q)
    for _ in range(steps):
        b.setExtForce(np.array([push * mass * 9.81, 0.0, 0.0]))
        w.step()
    return s.getVelocities(), sum(c.force for c in w.getLastCollisionResult().getContacts())


def use_iterative_lcp(world, kind: str) -> None:
    """Solve ``world``'s contacts with one of DART's iterative boxed-LCP solvers, which bound each friction row by
    its normal's current value on every sweep (Dantzig, the default, takes the bound once, from the frictionless
    normals): ``pgs`` (projected Gauss-Seidel, the world's own fallback) or ``nsgs`` (non-smooth Gauss-Seidel,
    Coulomb cone), with Dantzig as the fallback. For measurements only: these solvers are not reproducible here."""
    cs = world.getConstraintSolver()
    dantzig, pgs = cs.getBoxedLcpSolver(), cs.getSecondaryBoxedLcpSolver()
    assert dantzig.getType() == "DantzigBoxedLcpSolver" and pgs.getType() == "PgsBoxedLcpSolver"
    cs.setSecondaryBoxedLcpSolver(None)  # DART ignores a primary that is also the secondary
    cs.setBoxedLcpSolver({"pgs": pgs, "nsgs": dart.constraint.NsgsFrictionSolver()}[kind])
    cs.setSecondaryBoxedLcpSolver(dantzig)
    assert cs.getBoxedLcpSolver().getType() == {"pgs": "PgsBoxedLcpSolver", "nsgs": "NsgsFrictionSolver"}[kind]
