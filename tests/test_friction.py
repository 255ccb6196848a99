"""Ground friction measured against its setting (issue 17): single bodies, the robot with rigid legs, a slope,
and the robot on its PD legs (the known shortfall, see the README's "Friction")."""

from __future__ import annotations

import math

import dartpy as dart
import numpy as np
import pytest

from quadturn.plant import Plant, TerrainSpec
from quadturn.plant.contact import ContactParameters, set_contact_parameters
from quadturn.plant.terrain import Terrain

MU = 0.6


def _rigid_four_feet(mu: float = MU) -> float:
    """F_t / F_n of one rigid body on four 2 cm sphere feet (the robot's footprint) pushed at 0.9 m g along x."""
    set_contact_parameters(ContactParameters.from_spring_damper())
    w = dart.simulation.World()
    w.setTimeStep(1e-3)
    opts = w.getDeactivationOptions()
    opts.mEnabled = False
    w.setDeactivationOptions(opts)
    w.addSkeleton(Terrain(TerrainSpec.flat(friction=mu)).skeleton)
    s = dart.dynamics.Skeleton("block")
    _, b = s.createFreeJointAndBodyNodePair()
    for x, y in ((0.3, 0.175), (0.3, -0.175), (-0.3, 0.175), (-0.3, -0.175)):
        sn = b.createShapeNode(dart.dynamics.SphereShape(0.02))
        T = dart.math.Isometry3()
        T.set_translation(np.array([x, y, -0.3]))
        sn.setRelativeTransform(T)
        sn.createCollisionAspect()
        sn.createDynamicsAspect().setFrictionCoeff(1.0)
    b.setMass(24.0)
    w.addSkeleton(s)
    w.getConstraintSolver().setCollisionDetector(dart.collision.DARTCollisionDetector())
    q = s.getPositions()
    q[5] = 0.32
    s.setPositions(q)
    for _ in range(600):
        b.setExtForce(np.array([0.9 * 24.0 * 9.81, 0.0, 0.0]))
        w.step()
    f = sum(c.force for c in w.getLastCollisionResult().getContacts())
    return float(math.hypot(f[0], f[1]) / abs(f[2]))


def _lock_legs(p: Plant) -> None:
    for j in range(p.skeleton.getNumJoints()):
        joint = p.skeleton.getJoint(j)
        if joint.getNumDofs() == 1:
            joint.setActuatorType(dart.dynamics.ActuatorType.LOCKED)


def _robot_slide(locked: bool, mu: float = MU) -> float:
    """Median whole-robot F_t / F_n while pushed to sliding (0.9 m g along x), legs locked or on joint PD."""
    p = Plant(terrain=TerrainSpec.flat(friction=mu), native=False)
    q0 = p.read("q").copy()
    if locked:
        _lock_legs(p)

    def hold():
        if not locked:
            p.set_tau(400.0 * (q0 - p.read("q")) - 8.0 * p.read("dq"))

    for _ in range(300):
        hold()
        p.step()
    p.push([0.9 * p.mass * 9.81, 0.0, 0.0], 1.0)
    ratio = []
    for k in range(700):
        hold()
        p.step()
        if k > 300:
            ratio.append(p.read("f_t").sum() / p.read("f_n").sum())
    assert p.read("contact").sum() == 4 and p.read("vel")[0] > 0.5  # sliding on four feet
    return float(np.median(ratio))


def test_rigid_bodies_slide_at_the_set_coefficient():
    assert _rigid_four_feet() == pytest.approx(MU, rel=0.03)
    assert _rigid_four_feet(0.3) == pytest.approx(0.3, rel=0.03)


def test_robot_with_rigid_legs_slides_at_the_set_coefficient():
    assert _robot_slide(locked=True) == pytest.approx(MU, rel=0.03)


@pytest.mark.xfail(strict=True, reason="on its PD legs the robot slides at F_t/F_n = 0.42 (README, Friction)")
def test_robot_on_pd_legs_slides_at_the_set_coefficient():
    assert _robot_slide(locked=False) == pytest.approx(MU, rel=0.03)


@pytest.mark.parametrize("degrees,slides", [(math.degrees(math.atan(MU)) - 1.5, False),
                                            (math.degrees(math.atan(MU)) + 1.5, True)])
def test_robot_on_a_slope_slides_at_atan_mu(degrees, slides):
    """Gravity tilted by the slope angle: the rigid-legged robot holds below atan(0.6) = 31.0 deg, slides above."""
    p = Plant(native=False)
    _lock_legs(p)
    th = math.radians(degrees)
    for _ in range(200):
        p.step()
    x0 = p.read("pos")[0]
    p.world.setGravity(np.array([9.81 * math.sin(th), 0.0, -9.81 * math.cos(th)]))
    for _ in range(1000):
        p.step()
    moved = p.read("pos")[0] - x0
    assert (moved > 0.05) if slides else (abs(moved) < 1e-3), moved
