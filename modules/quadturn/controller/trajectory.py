"""Half-ellipsoidal foot trajectory and trot phasing, eqs. (1)-(3), (7) and (14); added to the paper: the stumble
reflex of a swing foot (the schedule of the centre c1 with the stride is :func:`quadturn.controller.constants.
ellipse_centre`).

All functions take CasADi expressions or floats. The gait phase ``psi = 2*pi*t/T + theta_i``: the foot swings
forward while ``cos(psi) > 0`` and is in stance (moving backward relative to the trunk) while ``cos(psi) < 0``.
"""

from __future__ import annotations

import math

import casadi as ca

from quadturn.controller.turning import wrap_angle

TROT_PHASE = {"LF": -0.5 * math.pi, "RH": -0.5 * math.pi, "RF": 0.5 * math.pi, "LH": 0.5 * math.pi}
"""theta_i of eqs. (1)-(3): diagonal pairs LF+RH and RF+LH in antiphase. At t = 0 the pair LF+RH lifts off
(psi = -pi/2) while RF+LH touches down (psi = pi/2), so a trot can start from a symmetric stance."""

BLEND = 0.06
"""Half-width (rad of psi) of the cubic p̄(t) pieces around lift-off and touch-down."""


def smoothstep(s):
    """Cubic 3s^2 - 2s^3 on s clipped to [0, 1]: 0 -> 1 with zero slope at both ends (the paper's 3rd-order
    polynomials l̄_f(t), m̄(t) and the roll-sample interpolation all use it)."""
    s = ca.fmin(ca.fmax(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def _lift_profile(psi):
    """g(psi) in [0, 1]: cos(psi) in swing, 0 in stance, and a cubic Hermite piece on |psi -+ pi/2| < BLEND that
    matches value and slope on both sides, so g is C1 everywhere (no non-differentiable point, §II-A)."""
    w = BLEND
    c = ca.cos(psi)
    u = wrap_angle(psi)
    a = ca.fabs(u)  # distance structure is symmetric about psi = 0
    s = (a - (0.5 * math.pi - w)) / (2.0 * w)  # 0 on the swing side of the window, 1 on the stance side
    y0, m0 = math.sin(w), -math.cos(w) * 2.0 * w  # value and slope (per unit s) at s = 0
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    cubic = h00 * y0 + h10 * m0
    return ca.if_else(a < 0.5 * math.pi - w, c, ca.if_else(a > 0.5 * math.pi + w, 0.0, cubic))


def pbar(psi, foot_height):
    """p̄(t) of eq. (3): the term that turns the ellipse into a half-ellipse with a flat stance.

    Chosen so that (h_f/2) cos(psi) + p̄ = h_f g(psi): swing peak h_f above c3 (h_f is "the maximum foot height"),
    stance exactly at c3, with cubic pieces at lift-off and touch-down."""
    return foot_height * _lift_profile(psi) - 0.5 * foot_height * ca.cos(psi)


STANCE_BLEND = 0.3
"""Half-width (rad of psi) of the cubic stance weight around touch-down and lift-off."""


def stance_weight(psi):
    """1 in stance (cos psi < 0), 0 in swing, a cubic in cos(psi) over |psi -+ pi/2| < STANCE_BLEND (the load
    feed-forward's share of a leg)."""
    a = math.sin(STANCE_BLEND)
    return smoothstep((a - ca.cos(psi)) / (2.0 * a))


REFLEX_START = 0.2
"""Phase (rad of psi) after lift-off from which a contact force on a swinging foot counts as an obstruction (the
foot has unloaded by then; the blend around lift-off is BLEND wide)."""
REFLEX_END = 0.0
"""Phase (rad of psi) up to which an obstruction is detected: mid-swing; later, a contact is an early touchdown."""
REFLEX_HOLD = 0.1
"""Seconds of obstruction, counted over one swing's detection window, before the stumble reflex lifts the foot."""
REFLEX_RISE = 0.04
"""Seconds in which the stumble reflex's extra swing height rises to its maximum."""


def in_swing(psi):
    """1 while the foot swings (cos psi > 0), 0 in stance."""
    return ca.fabs(wrap_angle(psi)) < 0.5 * math.pi


def obstructed(psi, f_n, force):
    """Stumble detection (added to the paper): a contact force above ``force`` on a foot in its early swing (from
    REFLEX_START after lift-off to REFLEX_END) means the foot has met the side of an obstacle."""
    u = wrap_angle(psi)
    early = ca.logic_and(u > -0.5 * math.pi + REFLEX_START, u < REFLEX_END)
    return ca.logic_and(early, f_n > force)


def reflex_lift(lift, blocked, psi, f_n, force, lift_max, dt, active):
    """Next (extra swing height (m), obstructed time (s)) of the stumble reflex. The obstructed time adds up the
    obstructed samples of the swing while ``active`` (after the start-up ramp, whose low swings stay on the ground),
    gaps included, and is reset in stance: a foot held against a box face chatters (at most 61 ms of contact at a
    time in the r = 8 m run it trapped), so an uninterrupted count missed it. Once the time reaches REFLEX_HOLD
    the height grows to ``lift_max`` in REFLEX_RISE and is held for the rest of that swing. The hold passes a
    trot's scuffs on flat ground (at most 67 ms of the window in flat_turn, straight_trot and r = 1 m at
    l_f = 0.2 m) and catches a foot held against a box face (up to 218 ms, the whole window)."""
    swing = in_swing(psi)
    hit = ca.logic_and(active, obstructed(psi, f_n, force))
    blocked_next = ca.if_else(swing, blocked + ca.if_else(hit, dt, 0.0), 0.0)
    grown = ca.if_else(blocked_next >= REFLEX_HOLD - 0.5 * dt, ca.fmin(lift + lift_max * dt / REFLEX_RISE, lift_max),
                       lift)
    return ca.if_else(swing, grown, 0.0), blocked_next


def lift_fade(psi):
    """Weight of the extra swing height over the swing: 1 up to mid-swing, then a cubic down to 0 at touchdown, so
    the foot lands where eq. (3) puts it; 0 in stance."""
    u = wrap_angle(psi)
    return ca.if_else(in_swing(psi), smoothstep((0.5 * math.pi - u) / (0.5 * math.pi)), 0.0)


def foot_trajectory(psi, stride, foot_height, c1, c2, c3, shift=0.0):
    """Eqs. (1)/(7), (2)/(14), (3): foot position (x̄, ȳ, z̄) in the leg frame for phase psi.

    ``stride`` is l_f ± l̄_f(t) of eq. (7) (the differential stride already applied); ``shift`` is m̄(t) of
    eq. (14)."""
    x = 0.5 * stride * ca.sin(psi) + c1
    y = c2 + shift
    z = 0.5 * foot_height * ca.cos(psi) + pbar(psi, foot_height) + c3
    return x, y, z
