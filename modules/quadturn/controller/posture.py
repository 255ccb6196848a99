"""Geometric roll compensation, eq. (12), Figs. 9-11 and 14.

O_i = (b/2) sin(phi_r - theta_b) is computed from the roll sampled every 20 ms (a 1 ms sample is too noisy,
Fig. 10) and interpolated between samples by a cubic with zero slope at the samples (Fig. 11), then multiplied by a
gain (Fig. 14) and added to z̄ of eq. (3): + on the left legs, - on the right ones.
"""

from __future__ import annotations

import casadi as ca

from quadturn.controller.trajectory import smoothstep


def geometric_offset(body_width, roll, roll_ref):
    """Eq. (12): O_i = (b/2) sin(phi_r - phi_ref)."""
    return 0.5 * body_width * ca.sin(roll - roll_ref)


def interpolate_samples(previous, current, elapsed, sample_time):
    """Fig. 11: cubic from the previous sample's value to the current one over one sample interval (C1 in time)."""
    return previous + (current - previous) * smoothstep(elapsed / sample_time)
