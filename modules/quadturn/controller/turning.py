"""Turning: 4WS-like steering (eq. 4), differential stride (eqs. 5-7), banked roll (eq. 10) and the turning-radius
estimate used by the stepwise compensation (Figs. 15-16, eq. 14).

Turning is expressed through the signed curvature ``kappa = dir / r`` (+ left, counter-clockwise; 0 straight), so
that a straight trot and a change of direction are continuous and need no special case.
"""

from __future__ import annotations

import casadi as ca

from quadturn.controller.constants import GRAVITY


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


def arc_length(chord, heading_change):
    """Length of the circular arc with this chord and heading change: chord (dpsi/2) / sin(dpsi/2)."""
    half = 0.5 * ca.fabs(heading_change)
    return chord * ca.if_else(half > 1e-6, half / ca.sin(ca.fmax(half, 1e-6)), 1.0)


def arc_radius(path_length, heading_change, direction):
    """Turning radius from the trunk's travel over a window of whole step periods: path length / heading change,
    r = sum arc_k / (dir sum dpsi_k), both sampled at the same gait phase so the in-step sway cancels; capped at
    1e4 m for a straight path or one curving the wrong way. The estimate of the stepwise compensation (Fig. 15)."""
    return ca.fmin(path_length / ca.fmax(direction * heading_change, 1e-4), 1e4)


def wrap_angle(a):
    """Wrap an angle to (-pi, pi]."""
    return ca.atan2(ca.sin(a), ca.cos(a))
