"""Admittance (impedance) control on z per leg, eqs. (11) and (13), Fig. 8.

The filter M delta'' + B delta' + K delta = f (eq. 11, B = 2 sqrt(M K), critical damping) is discretised at the
controller sample time by the bilinear (Tustin) transform of its state-space form with the force held over the
sample: A-stable for every K > 0, second-order accurate, no overshoot of a force step beyond the continuous one.
"""

from __future__ import annotations

import casadi as ca


def critical_damping(mass, stiffness):
    """B = 2 sqrt(M K) (§III)."""
    return 2.0 * ca.sqrt(mass * stiffness)


def admittance_step(delta, ddelta, force, mass, stiffness, damping, dt):
    """One Tustin step of eq. (11)/(13): returns (delta, delta') at k+1.

    x' = A x + b f with A = [[0, 1], [-K/M, -B/M]], b = [0, 1/M];
    x_{k+1} = (I - A dt/2)^{-1} ((I + A dt/2) x_k + b dt f_k)."""
    a21, a22 = -stiffness / mass, -damping / mass
    h = 0.5 * dt
    # right-hand side (I + A h) x + b dt f
    r1 = delta + h * ddelta
    r2 = h * a21 * delta + (1.0 + h * a22) * ddelta + dt * force / mass
    # solve [[1, -h], [-h a21, 1 - h a22]] x = r
    det = (1.0 - h * a22) - h * h * a21
    x1 = ((1.0 - h * a22) * r1 + h * r2) / det
    x2 = (h * a21 * r1 + r2) / det
    return x1, x2


def variable_stiffness(stiffness, vsz, isz, roll, roll_ref, side, k_min, k_max):
    """K_i of eq. (13), Fig. 13: a linear function of the roll error, one sign per side, clipped to
    [k_min, k_max] so the admittance stays stable and positive.

    K_i = K - side (v_sz (phi_r - phi_r,r) + i_sz). Positive roll lifts the left side (Fig. 3a): the left legs soften
    (their delta grows, they shorten) and the right legs stiffen, which levels the trunk. The paper writes the
    reference with a + (phi_r + phi_r,r); we use the error to a signed reference, phi_r,r = -theta_b for the bank."""
    k = stiffness - side * (vsz * (roll - roll_ref) + isz)
    return ca.fmin(ca.fmax(k, k_min), k_max)
