"""Leg kinematics: IK(FK(q)) = q on a workspace grid (with the hip-pitch joint on the abduction axis and below it),
boundary policy, Jacobian against finite differences."""

import itertools

import numpy as np
import pytest

from quadturn.controller import kinematics
from quadturn.robot import SIDE, default

ROBOT = default()
L1, L2, D = ROBOT.thigh, ROBOT.shank, ROBOT.abd_offset


def fk_numpy(q, side, drop=0.0):
    """Independent forward kinematics by homogeneous rotation matrices (the hip-pitch joint ``drop`` below the
    abduction axis)."""
    def rx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    r0 = rx(q[0])
    knee = r0 @ (np.array([0, side * D, -drop]) + ry(q[1]) @ np.array([0, 0, -L1]))
    return knee + r0 @ ry(q[1]) @ ry(q[2]) @ np.array([0, 0, -L2])


@pytest.mark.parametrize("drop", [0.0, 0.08, -0.03])
@pytest.mark.parametrize("leg", ["LF", "RF"])
def test_ik_of_fk_is_identity_on_grid(leg, drop):
    side = SIDE[leg]
    fk, ik, _ = kinematics.leg_functions(L1, L2, D, side, drop=drop)
    worst = 0.0
    for q in itertools.product(np.linspace(-0.5, 0.5, 7), np.linspace(-1.2, 1.2, 9), np.linspace(-2.4, -0.2, 9)):
        q = np.array(q)
        p = np.array(fk(q)).ravel()
        np.testing.assert_allclose(p, fk_numpy(q, side, drop), atol=1e-14)
        zs = -L1 * np.cos(q[1]) - L2 * np.cos(q[1] + q[2])  # below the hip-pitch joint
        reach = np.hypot(p[0], zs) / (L1 + L2)
        if zs - drop > -0.02 or not kinematics.REACH_MIN < reach < kinematics.REACH_MAX:
            continue  # outside the documented branch (foot below the hip) or beyond the reach shell
        qi, cl = ik(p)
        assert float(cl) == 0.0
        worst = max(worst, np.max(np.abs(np.array(qi).ravel() - q)))
    assert worst < 1e-9


def test_a_hip_drop_of_zero_is_no_term_and_a_drop_moves_the_leg_along_its_abduction_axis():
    """A drop of 0 gives the expressions of no drop (the generated code of every robot without one is unchanged);
    with abduction 90 deg the leg points sideways, so a drop moves the foot along y by exactly the drop."""
    import casadi as ca

    q = ca.SX.sym("q", 3)
    for side in (1.0, -1.0):
        assert str(ca.vertcat(*kinematics.leg_fk(q[0], q[1], q[2], L1, L2, D, side, drop=0.0))) == str(
            ca.vertcat(*kinematics.leg_fk(q[0], q[1], q[2], L1, L2, D, side)))
        fk, ik, _ = kinematics.leg_functions(L1, L2, D, side, drop=0.1)
        np.testing.assert_allclose(np.array(fk([0.0, 0.0, 0.0])).ravel(), [0.0, side * D, -(L1 + L2 + 0.1)],
                                   atol=1e-15)
        np.testing.assert_allclose(np.array(fk([np.pi / 2, 0.0, 0.0])).ravel(), [0.0, L1 + L2 + 0.1, side * D],
                                   atol=1e-15)
        # straight below the hip-pitch joint at 0.3 m: the knee angle of a 0.3 m leg, whatever the drop
        qd, cl = ik([0.0, side * D, -0.3 - 0.1])
        q0, c0 = kinematics.leg_functions(L1, L2, D, side)[1]([0.0, side * D, -0.3])
        assert float(cl) == float(c0) == 0.0
        np.testing.assert_allclose(np.array(qd).ravel(), np.array(q0).ravel(), atol=1e-12)


def test_ik_outside_workspace_projects_onto_boundary():
    fk, ik, _ = kinematics.leg_functions(L1, L2, D, 1.0)
    target = np.array([0.1, D, -1.0])  # far below: out of reach
    q, cl = ik(target)
    q = np.array(q).ravel()
    assert float(cl) == 1.0 and np.all(np.isfinite(q))
    p = np.array(fk(q)).ravel()
    zp = -np.sqrt(p[1] ** 2 + p[2] ** 2 - D**2)
    assert np.hypot(p[0], zp) == pytest.approx(kinematics.REACH_MAX * (L1 + L2), rel=1e-9)
    # same direction in the sagittal plane as the target
    assert np.arctan2(p[0], -zp) == pytest.approx(np.arctan2(0.1, 1.0), abs=1e-9)
    q, cl = ik(np.array([0.0, 0.0, 0.0]))  # at the hip: inside the abduction radius
    assert float(cl) == 1.0 and np.all(np.isfinite(np.array(q)))


def test_jacobian_matches_finite_differences():
    _, _, jac = kinematics.leg_functions(L1, L2, D, -1.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform([-0.5, -1.2, -2.4], [0.5, 1.2, -0.2])
        j = np.array(jac(q))
        eps = 1e-6
        fd = np.column_stack([(fk_numpy(q + eps * e, -1.0) - fk_numpy(q - eps * e, -1.0)) / (2 * eps)
                              for e in np.eye(3)])
        np.testing.assert_allclose(j, fd, atol=1e-8)


def _robots():
    from quadturn import models
    from quadturn.robot import RobotError

    out = []
    for name in models.names():
        try:
            out.append((name, models.resolve(name)))
        except RobotError:  # example-robot-data not installed
            continue
    return out


def test_numpy_ik_and_jacobian_equal_casadis_on_random_poses_of_every_robot():
    """The check before a run evaluates leg_ik and the Jacobian in numpy (no CasADi): the same numbers as the
    CasADi Functions of every robot's legs, inside and outside the reach shell and near the abduction axis."""
    rng = np.random.default_rng(30)
    robots = _robots()
    assert "hunter" in dict(robots)
    for name, robot in robots:
        l1, l2, d, drop = robot.thigh, robot.shank, robot.abd_offset, robot.hip_drop
        for leg in robot.legs:
            side = SIDE[leg.name]
            fk, ik, jac = kinematics.leg_functions(l1, l2, d, side, leg.knee, drop)
            q = rng.uniform([-0.6, -1.5, 0.2], [0.6, 1.5, 2.6], size=(60, 3))
            q[:, 2] *= leg.knee  # the leg's own knee branch
            for qi in q:
                np.testing.assert_allclose(kinematics.leg_jac(qi, l1, l2, d, side, drop), np.array(jac(qi)),
                                           rtol=0, atol=1e-12, err_msg=f"{name} {leg.name} q = {qi}")
            p = np.array([np.array(fk(qi)).ravel() for qi in q])
            p *= rng.uniform(0.05, 1.6, size=(len(p), 1))  # in reach, beyond it and at the hip
            p[:5, 1:] = [side * d, 0.0]  # on the abduction radius: the y-z clamp
            got = kinematics.leg_ik(p[:, 0], p[:, 1], p[:, 2], l1, l2, d, side, leg.knee, m=kinematics.NUMPY,
                                    drop=drop)
            want = [ik(pi) for pi in p]
            np.testing.assert_allclose(np.column_stack(got[:3]), [np.array(w[0]).ravel() for w in want], rtol=0,
                                       atol=1e-12, err_msg=f"{name} {leg.name}")
            np.testing.assert_array_equal(got[3], [float(w[1]) for w in want])
            assert 0 < got[3].sum() < len(p)  # both sides of the boundary policy were met
