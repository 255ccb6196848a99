"""The stepwise turning-error compensation (Figs. 15-16, eq. 14), as the following of the desired circle.

Fig. 16 measures the turning error as r_a - r_d, the radial distance between the circle the robot runs and the
desired one. Here the desired circle is anchored once: radius r_d, tangent to the trunk's heading at its position
after the start-up (re-anchored when r or the direction changes). Once per step (comp_updates = 2: at the end of
the period and at the pair switch; 1: at the end only), the trunk's radial error d = |p - c| - r_d (+ outside) and
the heading error e_psi of its path over the last whole period (+ pointing into the circle) give a curvature
correction, a PID in path length s (:func:`correction`), whose gains put the three poles of
d''' + k_psi d'' + k_d d' + k_i d = 0 at -g: k_psi = 3 g, k_d = 3 g^2, k_i = g^3, with
g = comp_gain / (2 l_f) (1/m), comp_gain per step period over the trunk's travel of about 2 l_f per period (two
steps of l_f), so the loop's gain per period, which its sampling bounds, is the same at any stride. Sampling per
step rather than per period halves the loop's delay (the hold between samples and the correction's cubic, one
sample interval each), which is what lets it settle at r <= 1 m with a doubled stride, where the trunk turns
0.5 rad per period.
Its integral removes the plant's curvature bias; its noise does not grow with r, unlike a radius estimate's.
A sample whose chord is shorter than l_f (the trunk caught on a bump) takes its heading error from the trunk's
yaw (:func:`yaw_error`) and leaves the integral as it is.

Fig. 15's stages split the correction u (1/m, + means "turn more"): within its bounds (:func:`stage_bounds`:
tighter by up to comp_threshold, or out of the circle down to a path curvature of -comp_threshold) it goes to the
stride and the steering (stage 1: eqs. (4)-(7) use kappa_d + u1); the excess moves the feet laterally (stage 2,
eq. 14, m = -dir shift_gain u2, bounded by the leg workspace). The threshold is a curvature, not a fraction of
1/r: the disturbances it must absorb (a bump's heading kick, the gait's path wander) do not shrink with 1/r.

The straight trot (turn_dir = 0) follows a line the same way (added to the paper, whose Figs. 15-16 follow a
circle; a line is the circle of infinite radius): anchored once on the trunk's position and heading at the end of
the second period (the gait phase the drift metrics start from), with d the signed lateral offset from it
(:func:`line_errors`, + to the right of the line) and e_psi the chord's heading error (+ pointing left), so the line
is the limit of a left-turn circle (direction +1, kappa_d = 0) and the same :func:`correction`, bounds
(+-comp_threshold around kappa_d = 0) and stage-2 shift apply, with its own pole line_gain (0.3, chosen on the
four tuning robots: docs/background/results.md, "The straight trot follows a line").
"""

from __future__ import annotations

import casadi as ca

from quadturn.controller.turning import wrap_angle


def circle_centre(x, y, yaw, radius, direction):
    """Centre of the desired circle through (x, y), tangent to the heading yaw: r dir (-sin yaw, cos yaw) away."""
    return x - direction * radius * ca.sin(yaw), y + direction * radius * ca.cos(yaw)


def tangent(x, y, cx, cy, direction):
    """Direction (rad) of travel along the desired circle at the point (x, y): atan2(p - c) + dir pi/2."""
    return ca.atan2(y - cy, x - cx) + direction * 0.5 * ca.pi


def circle_errors(x0, y0, x1, y1, cx, cy, radius, direction):
    """(d, e_psi) over one period's chord from (x0, y0) to (x1, y1): radial error |p1 - c| - r (m, + outside the
    circle) and heading error (rad, + pointing into it), dir wrap(chord direction - :func:`tangent` at the chord's
    midpoint). The chord's direction is the path's, free of the trunk's crab angle (its yaw is not), and exact for
    an arc of the circle."""
    along = tangent(0.5 * (x0 + x1), 0.5 * (y0 + y1), cx, cy, direction)
    heading = ca.atan2(y1 - y0, x1 - x0)
    dx, dy = x1 - cx, y1 - cy
    return ca.sqrt(dx * dx + dy * dy) - radius, direction * wrap_angle(heading - along)


def yaw_error(x, y, yaw, cx, cy, direction):
    """Heading error (rad, + pointing into the circle) of the trunk's yaw against the circle's tangent at its
    position (x, y): the stand-in for the chord's direction when the trunk has not travelled (a chord shorter than
    l_f, caught on a bump and pivoting), where the chord's direction means nothing but the yaw still does."""
    return direction * wrap_angle(yaw - tangent(x, y, cx, cy, direction))


def line_errors(x0, y0, x1, y1, ax, ay, yaw):
    """(d, e_psi) over one period's chord from (x0, y0) to (x1, y1) against the anchored line through (ax, ay) with
    heading yaw: lateral offset d = (p1 - a) . (sin yaw, -cos yaw) (m, + to the right of the line) and heading
    error e_psi = wrap(chord direction - yaw) (rad, + pointing left). These are :func:`circle_errors` of the
    left-turn circle tangent to the line at its anchor in the limit of infinite radius (right is outside it, left
    is into it), so a positive correction turns left (the line's steering sign is +1)."""
    heading = ca.atan2(y1 - y0, x1 - x0)
    return line_offset(x1, y1, ax, ay, yaw), wrap_angle(heading - yaw)


def line_offset(x, y, ax, ay, yaw):
    """Signed lateral offset (m, + to the right) of the point (x, y) from the line through (ax, ay) with heading
    yaw: (p - a) . (sin yaw, -cos yaw)."""
    return (x - ax) * ca.sin(yaw) - (y - ay) * ca.cos(yaw)


def line_yaw_error(yaw, line_yaw):
    """Heading error (rad, + pointing left) of the trunk's yaw against the line's heading: :func:`yaw_error`'s
    stand-in for a chord shorter than l_f, on a line."""
    return wrap_angle(yaw - line_yaw)


def correction(d, e_psi, integral, gain):
    """Curvature correction u = 3 g^2 d - 3 g e_psi + g^3 integral (1/m; + turns more), integral = sum d ds."""
    return 3.0 * gain * gain * d - 3.0 * gain * e_psi + gain ** 3 * integral


def stage_bounds(threshold, kappa_d):
    """Stage 1's bounds (less, more) in 1/m on the correction u: down to -(kappa_d + comp_threshold), so the path's
    curvature can reach -comp_threshold and a trunk that a bump has turned into the circle can turn back out of
    it (with -comp_threshold alone it could at best run straight, crossing the circle on a chord), and up to
    +comp_threshold."""
    return kappa_d + threshold, threshold


def stage_split(u, less, more):
    """Fig. 15's two stages of a correction u (1/m): stage 1 gets u1 = clip(u, -less, +more), stage 2 the excess
    u2 = u - u1 (0 while u is within the bounds)."""
    u1 = ca.fmin(ca.fmax(u, -less), more)
    return u1, u - u1


def lateral_shift(u2, direction, shift_gain, shift_max):
    """Eq. (14)'s m̄ for the stage-2 excess u2: -dir shift_gain u2, clipped to +-shift_max. A turn too wide
    (u2 > 0: turn more) moves the feet away from the turn centre, the trunk toward it."""
    return ca.fmin(ca.fmax(-direction * shift_gain * u2, -shift_max), shift_max)
