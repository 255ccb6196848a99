"""3-DOF leg kinematics: abduction (about x), hip pitch (about y), knee pitch (about y).

Leg frame: origin at the abduction joint, axes parallel to the trunk's. At q = 0 the leg hangs straight down; the
hip-pitch joint sits ``side * d`` out along the abduction-rotated y axis. Knee branch per leg (``knee``): backward
(-1, q_knee <= 0, the default) or forward (+1, q_knee >= 0), the robot description's knee direction.

Forward: in the abduction-rotated frame x = -l1 sin q1 - l2 sin(q1+q2), y' = side d, z' = -l1 cos q1 - l2 cos(q1+q2);
then (y, z) = R(q0) (y', z').

Branch of the inverse: the leg's knee direction and foot below the hip in the abduction frame (z' < 0).

Workspace boundary policy of the inverse: a target whose distance from the hip-pitch joint lies outside
[REACH_MIN, REACH_MAX] x (l1 + l2) is projected radially onto that shell (in the leg's sagittal plane), and one
closer than d to the abduction axis is pushed out to d; the leg then reaches the nearest point and the caller is
told by a flag. The inverse never returns NaN.
"""

from __future__ import annotations

REACH_MAX = 0.995
REACH_MIN = 0.25


def leg_fk(q0, q1, q2, l1, l2, d, side, m=None):
    """Foot position (x, y, z) in the leg frame. ``m``: the module whose sin and cos take the angles, CasADi
    (imported on first use: the replay calls this with numpy arrays and ``m=numpy``) by default."""
    if m is None:
        import casadi as m
    x = -l1 * m.sin(q1) - l2 * m.sin(q1 + q2)
    zp = -l1 * m.cos(q1) - l2 * m.cos(q1 + q2)
    yp = side * d
    return x, m.cos(q0) * yp - m.sin(q0) * zp, m.sin(q0) * yp + m.cos(q0) * zp


def leg_ik(x, y, z, l1, l2, d, side, knee=-1.0):
    """Analytic inverse of :func:`leg_fk` on the ``knee`` branch (-1 backward, +1 forward). Returns (q0, q1, q2,
    clamped) with clamped 1.0 where the target was projected onto the workspace boundary."""
    import casadi as ca

    ryz2 = y * y + z * z
    zp_sq = ryz2 - d * d
    clamp_yz = zp_sq < 1e-8
    zp = -ca.sqrt(ca.fmax(zp_sq, 1e-8))
    yp = side * d
    q0 = ca.atan2(z, y) - ca.atan2(zp, yp)
    q0 = ca.atan2(ca.sin(q0), ca.cos(q0))
    length = ca.sqrt(x * x + zp * zp)
    lmax, lmin = REACH_MAX * (l1 + l2), ca.fmax(REACH_MIN * (l1 + l2), ca.fabs(l1 - l2) * 1.01)
    lc = ca.fmin(ca.fmax(length, lmin), lmax)
    scale = lc / ca.fmax(length, 1e-12)
    xc, zc = x * scale, zp * scale
    cos_knee = (lc * lc - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    bend = ca.acos(ca.fmin(ca.fmax(cos_knee, -1.0), 1.0))
    q2 = -bend if knee < 0 else bend
    q1 = ca.atan2(-xc, -zc) - ca.atan2(l2 * ca.sin(q2), l1 + l2 * ca.cos(q2))
    clamped = ca.if_else(ca.logic_or(clamp_yz, ca.logic_or(length > lmax, length < lmin)), 1.0, 0.0)
    return q0, q1, q2, clamped


def leg_functions(l1, l2, d, side, knee=-1.0):
    """CasADi Functions fk(q) -> p, ik(p) -> (q, clamped) and jac(q) -> dp/dq (3x3) for one leg with numeric
    geometry."""
    import casadi as ca

    q = ca.SX.sym("q", 3)
    p = ca.vertcat(*leg_fk(q[0], q[1], q[2], l1, l2, d, side))
    fk = ca.Function("leg_fk", [q], [p], ["q"], ["p"])
    jac = ca.Function("leg_jac", [q], [ca.jacobian(p, q)], ["q"], ["J"])
    t = ca.SX.sym("p", 3)
    *qs, clamped = leg_ik(t[0], t[1], t[2], l1, l2, d, side, knee)
    ik = ca.Function("leg_ik", [t], [ca.vertcat(*qs), clamped], ["p"], ["q", "clamped"])
    return fk, ik, jac
