"""Turning: 4WS-like steering (eq. 4), differential stride (eqs. 5-7), banked roll (eq. 10) and the turning-radius
estimate used by the stepwise compensation (Figs. 15-16, eq. 14).

Turning is expressed through the signed curvature ``kappa = dir / r`` (+ left, counter-clockwise; 0 straight), so
that a straight trot and a change of direction are continuous and need no special case.
"""

from __future__ import annotations

import casadi as ca

GRAVITY = 9.81


def steering_angles(body_length, body_width, radius):
    """Inner and outer steering angles (alpha, beta) of eq. (4)'s Ackermann-Jeantaud relation:
    alpha = atan(h/(2r - b)), beta = atan(h/(2r + b))."""
    return ca.atan(body_length / (2 * radius - body_width)), ca.atan(body_length / (2 * radius + body_width))


def leg_steer(kappa, body_length, body_width, fore, side):
    """phi_alpha_beta of eq. (4) for one leg: opposite-phase 4WS, fore legs rotate into the turn and hind legs the
    other way. With kappa = 1/r > 0 (left turn) the left (inner) legs get alpha and the right (outer) legs beta:
    phi = fore * atan(h kappa / (2 - side b kappa)), which equals ±alpha or ±beta and is 0 at kappa = 0."""
    return fore * ca.atan(body_length * kappa / (2.0 - side * body_width * kappa))


def rotate_z(phi, x, y, z):
    """Eq. (4): rotation of the foot trajectory about the z axis by phi. The paper's matrix has a zero in its
    (3,3) entry, which would flatten the trajectory; we keep z unchanged (entry 1), the evident intent."""
    c, s = ca.cos(phi), ca.sin(phi)
    return c * x - s * y, s * x + c * y, z


def leg_stride(stride, kappa, body_width, side):
    """Eqs. (5)-(7): stride of one leg, l_f ± l̄_f with l̄_f = l_f b |kappa| / 2 (= v_o T since v_o = v b / 2r,
    eq. 6), + for the outer legs and - for the inner: l_f (1 - side b kappa / 2)."""
    return stride * (1.0 - 0.5 * side * body_width * kappa)


def stride_change(stride, kappa, body_width):
    """l̄_f of eq. (7) (unsigned magnitude for the outer legs): l_f b |kappa| / 2."""
    return 0.5 * stride * body_width * ca.fabs(kappa)


def bank_angle(stride, period, kappa):
    """Eq. (10): theta_b = atan(v^2 / (g r)), v the stride per second (l_f / T), signed by the turning direction
    (+ means the trunk leans to the left, into a left turn)."""
    v = stride / period
    return ca.atan(v * v * kappa / GRAVITY)


def path_curvature(x1, y1, x2, y2, x3, y3):
    """Signed curvature (+ counter-clockwise) of the circle through three trunk positions taken in order,
    4 A / (|p1p2| |p2p3| |p3p1|) with A the signed triangle area. The radius estimate of the stepwise compensation
    uses positions two and four step periods old: one sample a period is too noisy (the trunk sways within a
    step), a four-period baseline is not. Collinear points give 0."""
    ax, ay, bx, by = x2 - x1, y2 - y1, x3 - x1, y3 - y1
    cross = ax * by - ay * bx
    a = ca.sqrt(ax * ax + ay * ay)
    b = ca.sqrt(bx * bx + by * by)
    c = ca.sqrt((x3 - x2) ** 2 + (y3 - y2) ** 2)
    return 2.0 * cross / ca.fmax(a * b * c, 1e-12)


def radius_from_curvature(kappa, direction):
    """Turning radius in the commanded direction from a signed curvature: 1 / (dir kappa), capped at 1e4 m
    (a straight path or one curving the wrong way)."""
    return 1.0 / ca.fmax(direction * kappa, 1e-4)


def wrap_angle(a):
    """Wrap an angle to (-pi, pi]."""
    return ca.atan2(ca.sin(a), ca.cos(a))
