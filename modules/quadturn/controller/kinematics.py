"""3-DOF leg kinematics: abduction (about x), hip pitch (about y), knee pitch (about y).

Leg frame: origin on the abduction axis, axes parallel to the trunk's. At q = 0 the leg hangs straight down; the
foot sits ``side * d`` out along the abduction-rotated y axis, and the hip-pitch joint ``drop`` below the abduction
axis along the abduction-rotated z axis (0 where the two axes meet, the robot description's
:attr:`~quadturn.robot.RobotDescription.hip_drop`). Knee branch per leg (``knee``): backward (-1, q_knee <= 0, the
default) or forward (+1, q_knee >= 0), the robot description's knee direction. ``knee`` and ``drop`` are numbers
(the robot's structure, fixed in the generated code); a ``drop`` of 0 adds no term.

Forward: in the abduction-rotated frame x = -l1 sin q1 - l2 sin(q1+q2), y' = side d,
z' = -drop - l1 cos q1 - l2 cos(q1+q2); then (y, z) = R(q0) (y', z').

Branch of the inverse: the leg's knee direction and foot below the abduction axis in the abduction frame (z' < 0).

Workspace boundary policy of the inverse: a target whose distance from the hip-pitch joint (in the leg's sagittal
plane, ``x`` and ``z' + drop``) lies outside
[REACH_MIN, REACH_MAX] x (l1 + l2) is projected radially onto that shell (in the leg's sagittal plane), and one
closer than d to the abduction axis is pushed out to d; the leg then reaches the nearest point and the caller is
told by a flag. The inverse never returns NaN.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

REACH_MAX = 0.995
REACH_MIN = 0.25


NUMPY = SimpleNamespace(sin=np.sin, cos=np.cos, sqrt=np.sqrt, fabs=np.fabs, fmin=np.fmin, fmax=np.fmax,
                        atan2=np.arctan2, acos=np.arccos, if_else=np.where, logic_or=np.logical_or)
"""The functions of CasADi that :func:`leg_fk` and :func:`leg_ik` use, from numpy (``m=NUMPY``): the same formulas
evaluated on floats and arrays without CasADi (the check before a run, :mod:`quadturn.controller.feasibility`)."""


def leg_fk(q0, q1, q2, l1, l2, d, side, m=None, drop=0.0):
    """Foot position (x, y, z) in the leg frame. ``m``: the module whose sin and cos take the angles, CasADi
    (imported on first use) by default, numpy or :data:`NUMPY` for numpy arrays (the replay, :func:`leg_jac`)."""
    if m is None:
        import casadi as m
    x = -l1 * m.sin(q1) - l2 * m.sin(q1 + q2)
    zp = -l1 * m.cos(q1) - l2 * m.cos(q1 + q2)
    if drop:
        zp = zp - drop
    yp = side * d
    return x, m.cos(q0) * yp - m.sin(q0) * zp, m.sin(q0) * yp + m.cos(q0) * zp


def leg_ik(x, y, z, l1, l2, d, side, knee=-1.0, m=None, drop=0.0):
    """Analytic inverse of :func:`leg_fk` on the ``knee`` branch (-1 backward, +1 forward). Returns (q0, q1, q2,
    clamped) with clamped 1.0 where the target was projected onto the workspace boundary. ``m``: CasADi (imported
    on first use) by default, :data:`NUMPY` for floats and numpy arrays."""
    if m is None:
        import casadi as m

    ryz2 = y * y + z * z
    zp_sq = ryz2 - d * d
    clamp_yz = zp_sq < 1e-8
    zp = -m.sqrt(m.fmax(zp_sq, 1e-8))
    yp = side * d
    q0 = m.atan2(z, y) - m.atan2(zp, yp)
    q0 = m.atan2(m.sin(q0), m.cos(q0))
    if drop:
        zp = zp + drop
    length = m.sqrt(x * x + zp * zp)
    lmax, lmin = REACH_MAX * (l1 + l2), m.fmax(REACH_MIN * (l1 + l2), m.fabs(l1 - l2) * 1.01)
    lc = m.fmin(m.fmax(length, lmin), lmax)
    scale = lc / m.fmax(length, 1e-12)
    xc, zc = x * scale, zp * scale
    cos_knee = (lc * lc - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    bend = m.acos(m.fmin(m.fmax(cos_knee, -1.0), 1.0))
    q2 = -bend if knee < 0 else bend
    q1 = m.atan2(-xc, -zc) - m.atan2(l2 * m.sin(q2), l1 + l2 * m.cos(q2))
    clamped = m.if_else(m.logic_or(clamp_yz, m.logic_or(length > lmax, length < lmin)), 1.0, 0.0)
    return q0, q1, q2, clamped


def leg_jacobian(q, l1, l2, d, side, drop=0.0):
    """dp/dq (3x3 CasADi SX) of :func:`leg_fk` at the joint angles ``q`` (a 3-vector expression)."""
    import casadi as ca

    qs = ca.SX.sym("q", 3)
    jac = ca.jacobian(ca.vertcat(*leg_fk(qs[0], qs[1], qs[2], l1, l2, d, side, drop=drop)), qs)
    return ca.substitute(jac, qs, q)


def leg_functions(l1, l2, d, side, knee=-1.0, drop=0.0):
    """CasADi Functions fk(q) -> p, ik(p) -> (q, clamped) and jac(q) -> dp/dq (3x3) for one leg with numeric
    geometry."""
    import casadi as ca

    q = ca.SX.sym("q", 3)
    p = ca.vertcat(*leg_fk(q[0], q[1], q[2], l1, l2, d, side, drop=drop))
    fk = ca.Function("leg_fk", [q], [p], ["q"], ["p"])
    jac = ca.Function("leg_jac", [q], [leg_jacobian(q, l1, l2, d, side, drop)], ["q"], ["J"])
    t = ca.SX.sym("p", 3)
    *qs, clamped = leg_ik(t[0], t[1], t[2], l1, l2, d, side, knee, drop=drop)
    ik = ca.Function("leg_ik", [t], [ca.vertcat(*qs), clamped], ["p"], ["q", "clamped"])
    return fk, ik, jac


def leg_jac(q, l1, l2, d, side, drop=0.0) -> np.ndarray:
    """dp/dq (3x3) of :func:`leg_fk` at the joint angles ``q`` in numpy, by complex-step differentiation of
    leg_fk itself: Im fk(q + i h e_k) / h is the derivative to rounding (no difference is taken), so the
    Jacobian comes from the one definition of the kinematics, as CasADi's ``jac`` of :func:`leg_functions`."""
    h = 1e-30
    qc = np.asarray(q, dtype=float) + 1j * h * np.eye(3)  # row k: q with q_k + i h
    return np.imag(np.array(leg_fk(qc[:, 0], qc[:, 1], qc[:, 2], l1, l2, d, side, m=np, drop=drop),
                            dtype=complex)) / h
