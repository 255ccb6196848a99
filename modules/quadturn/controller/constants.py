"""The controller's numbers that code outside the CasADi step needs too, in a module that imports nothing: the
scenario's loading (:mod:`~quadturn.controller.variables` -> :mod:`~quadturn.controller.scaling`) and the check
before a run (:mod:`~quadturn.controller.feasibility`) read them without importing CasADi;
:mod:`~quadturn.controller.trajectory` and :mod:`~quadturn.controller.turning` take them from here.
"""

from __future__ import annotations

GRAVITY = 9.81
"""g (m/s^2) of the bank angle (eq. 10) and of the scaling rules' groups."""

FOOT_X_STRIDE = 0.10
"""The stride l_f (m) at which ``foot_x`` applies as it is: the paper's (section V), where it was tuned."""


def ellipse_centre(foot_x, slope, stride):
    """c1 of eq. (1) for stride l_f: foot_x + slope (l_f - FOOT_X_STRIDE), for floats and CasADi expressions alike.
    The paper leaves c1 free; in DART the value that puts the support under the centre of mass at l_f = 0.1 m
    leaves it behind at 0.2 m, where the trunk then pitches over its front swing foot on bumps
    (docs/background/dart.md, What DART needed beyond the paper)."""
    return foot_x + slope * (stride - FOOT_X_STRIDE)
